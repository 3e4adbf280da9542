"""How the VAE planner's recipe and our deviations from the paper are named, in start-up lines
and results (no dependency: the launcher prints it before any service starts)."""

from __future__ import annotations

# What ``vaeloco run planner`` also reads each deviation from (compose sets them); the launcher
# keeps them out of its services' environment, so only its command lines count.
DEVIATION_ENVVARS = {
    "cadence_map": "VAELOCO_CADENCE_MAP",
    "joint_lead_s": "VAELOCO_JOINT_LEAD_S",
    "twist_feedback_per_s": "VAELOCO_TWIST_FEEDBACK_PER_S",
    "stand_at_zero_amplitude": "VAELOCO_STAND_AT_ZERO_AMPLITUDE",
}


def recipe_label(recipe: str, cadence_map: bool = False, joint_lead_s: float = 0.0,
                 twist_feedback_per_s: float = 0.0, stand_at_zero_amplitude: bool = False) -> str:
    """The recipe and our deviations as start-up lines and results name them, e.g.
    ``paper + cadence map + twist feedback 1/s``."""
    return (recipe + (" + cadence map" if cadence_map else "")
            + (f" + joint lead {1e3 * joint_lead_s:.0f} ms" if joint_lead_s else "")
            + (f" + twist feedback {twist_feedback_per_s:g}/s" if twist_feedback_per_s else "")
            + (" + stance at amplitude 0" if stand_at_zero_amplitude else ""))

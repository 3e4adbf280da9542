"""How the VAE planner's recipe and our deviations from the paper are named, in start-up lines
and results (no dependency: the launcher prints it before any service starts)."""

from __future__ import annotations


def recipe_label(recipe: str, cadence_map: bool = False, joint_lead_s: float = 0.0,
                 twist_feedback_per_s: float = 0.0, stand_at_zero_amplitude: bool = False) -> str:
    """The recipe and our deviations as start-up lines and results name them, e.g.
    ``paper + cadence map + twist feedback 1/s``."""
    return (recipe + (" + cadence map" if cadence_map else "")
            + (f" + joint lead {1e3 * joint_lead_s:.0f} ms" if joint_lead_s else "")
            + (f" + twist feedback {twist_feedback_per_s:g}/s" if twist_feedback_per_s else "")
            + (" + stance at amplitude 0" if stand_at_zero_amplitude else ""))

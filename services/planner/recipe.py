"""How the VAE planner's recipe and our deviations from the paper are named and passed on, in
start-up lines, command lines and results (no heavy dependency: the launcher uses it before
any service starts)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any

from vaeloco.shared.vae_filter import CUTOFF_HZ

# What ``vaeloco run planner`` also reads each deviation from (compose sets them); the launcher
# keeps them out of its services' environment, so only its command lines count.
DEVIATION_ENVVARS = {
    "cadence_map": "VAELOCO_CADENCE_MAP",
    "joint_lead_s": "VAELOCO_JOINT_LEAD_S",
    "twist_feedback_per_s": "VAELOCO_TWIST_FEEDBACK_PER_S",
    "stand_at_zero_amplitude": "VAELOCO_STAND_AT_ZERO_AMPLITUDE",
    "latent_cutoff_hz": "VAELOCO_LATENT_CUTOFF_HZ",
}


@dataclass(frozen=True)
class Deviations:
    """The VAE planner's departures from the paper (ours, all off by default); the fields are
    ``VaePlannerConfig``'s of the same names (BENCHMARKS.md measures each)."""

    cadence_map: bool = False  # drive at the checkpoint's measured cadence map
    joint_lead_s: float = 0.0  # track the decoded joint angles this far ahead [s]
    twist_feedback_per_s: float = 0.0  # integral twist feedback on the decoder's action [1/s]
    stand_at_zero_amplitude: bool = False  # plan all four feet in stance at amplitude 0
    latent_cutoff_hz: float = CUTOFF_HZ  # the latent low-pass's cut-off [Hz]

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> Deviations:
        """The deviations among ``values`` (e.g. an evaluation's recorded config); missing
        ones off."""
        return cls(**{f.name: values[f.name] for f in fields(cls) if f.name in values})

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    def names(self) -> str:
        """These deviations as results and logs name them, e.g. ``cadence map + twist
        feedback 1/s`` (empty: the paper's planner)."""
        parts = ((["cadence map"] if self.cadence_map else [])
                 + ([f"joint lead {1e3 * self.joint_lead_s:.0f} ms"] if self.joint_lead_s else [])
                 + ([f"twist feedback {self.twist_feedback_per_s:g}/s"]
                    if self.twist_feedback_per_s else [])
                 + (["stance at amplitude 0"] if self.stand_at_zero_amplitude else [])
                 + ([f"latent cut-off {self.latent_cutoff_hz:g} Hz"]
                    if self.latent_cutoff_hz != CUTOFF_HZ else []))
        return " + ".join(parts)

    def label(self, recipe: str) -> str:
        """The recipe and these deviations as start-up lines and results name them, e.g.
        ``paper + cadence map + twist feedback 1/s``."""
        names = self.names()
        return f"{recipe} + {names}" if names else recipe

    def planner_args(self) -> list[str]:
        """The ``vaeloco run planner`` options that set them (none for the paper's planner)."""
        return ((["--cadence-map"] if self.cadence_map else [])
                + (["--joint-lead-s", f"{self.joint_lead_s:g}"] if self.joint_lead_s else [])
                + (["--twist-feedback-per-s", f"{self.twist_feedback_per_s:g}"]
                   if self.twist_feedback_per_s else [])
                + (["--stand-at-zero-amplitude"] if self.stand_at_zero_amplitude else [])
                + (["--latent-cutoff-hz", f"{self.latent_cutoff_hz:g}"]
                   if self.latent_cutoff_hz != CUTOFF_HZ else []))

    def folder_suffix(self) -> str:
        """Folder-name suffix of results made with them, e.g. ``_cadence_lead15ms_twist1``."""
        return (("_cadence" if self.cadence_map else "")
                + (f"_lead{1e3 * self.joint_lead_s:.0f}ms" if self.joint_lead_s else "")
                + (f"_twist{self.twist_feedback_per_s:g}" if self.twist_feedback_per_s else "")
                + ("_stand0" if self.stand_at_zero_amplitude else "")
                + (f"_cutoff{self.latent_cutoff_hz:g}hz"
                   if self.latent_cutoff_hz != CUTOFF_HZ else ""))


NO_DEVIATIONS = Deviations()  # the paper's planner

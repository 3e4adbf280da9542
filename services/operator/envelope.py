"""The gait envelope: the gait parameters a planner was measured to walk, enforced by the operator.

The message contract's ranges (:class:`~vaeloco.shared.messages.GaitParams`) say what a request may
*say*; the envelope says what the robot can *do* with the planner it runs. ``vaeloco envelope``
measures one (every combination of its limits, walked in lockstep from a stand; see
:mod:`vaeloco.envelope`) and writes it beside the model as ``envelope_<recipe>.json``; the
operator loads it and refuses any request whose target lies outside.

Amplitude 0 is the stand and is always inside; a walking amplitude lies in ``amplitude``. The
twist limits are a box: each component on its own, all three at once included. A twist needs a
cadence no slower than ``moving_swing_max_s``: slower swings are walked in place only (at a fixed
speed the steps grow with the stride period, and the shipped model falls taking 0.3 m/s in 0.6 s
swings).
"""

from __future__ import annotations

import itertools
import json
from dataclasses import asdict, dataclass
from pathlib import Path

from vaeloco.services.planner.recipe import NO_DEVIATIONS, Deviations
from vaeloco.shared.messages import DEFAULT_RECIPE, GaitParams, MessageError
from vaeloco.shared.model_paths import DEFAULT_MODEL

ENVELOPE_VERSION = 1


@dataclass(frozen=True)
class GaitEnvelope:
    """Closed ranges of the gait parameters; ``source`` says where they came from."""

    swing_s: tuple[float, float]  # s, one diagonal pair's swing
    moving_swing_max_s: float  # s, the slowest swing at which a non-zero twist is allowed
    stance_s: tuple[float, float]  # s, full support between swings
    amplitude: tuple[float, float]  # walking drive amplitudes (0 = stand is always allowed)
    vx_max_mps: float  # |vx| [m/s, base frame]
    vy_max_mps: float  # |vy| [m/s, base frame]
    wz_max_radps: float  # |wz| [rad/s]
    source: str = "the message contract's ranges"

    def __post_init__(self) -> None:
        for name in ("swing_s", "stance_s", "amplitude"):
            low, high = getattr(self, name)
            if not low <= high:
                raise ValueError(f"envelope {name}: low {low} above high {high}")
        if min(self.vx_max_mps, self.vy_max_mps, self.wz_max_radps) < 0.0:
            raise ValueError("envelope twist limits must be >= 0")
        if not self.swing_s[0] <= self.moving_swing_max_s <= self.swing_s[1]:
            raise ValueError(f"envelope moving_swing_max_s {self.moving_swing_max_s} outside the "
                             f"swing range {self.swing_s}")

    @classmethod
    def contract(cls) -> GaitEnvelope:
        """The widest envelope: the ranges of the GaitParams contract (nothing measured)."""
        specs = GaitParams.field_specs()

        def span(name: str) -> tuple[float, float]:
            return (specs[name].low, specs[name].high)

        return cls(swing_s=span("swing_s"), moving_swing_max_s=specs["swing_s"].high,
                   stance_s=span("stance_s"),
                   amplitude=(0.0, specs["amplitude"].high), vx_max_mps=specs["vx"].high,
                   vy_max_mps=specs["vy"].high, wz_max_radps=specs["wz"].high)

    def violations(self, gait: GaitParams) -> list[str]:
        """What of ``gait`` lies outside; empty if all of it is inside."""
        found = []
        for name in ("swing_s", "stance_s"):
            low, high = getattr(self, name)
            value = getattr(gait, name)
            if not low <= value <= high:
                found.append(f"{name} {value:g} s outside [{low:g}, {high:g}] s")
        low, high = self.amplitude
        if gait.amplitude != 0.0 and not low <= gait.amplitude <= high:
            found.append(f"amplitude {gait.amplitude:g} outside 0 (stand) or [{low:g}, {high:g}]")
        for name, limit, unit in (("vx", self.vx_max_mps, "m/s"), ("vy", self.vy_max_mps, "m/s"),
                                  ("wz", self.wz_max_radps, "rad/s")):
            value = getattr(gait, name)
            if abs(value) > limit:
                found.append(f"|{name}| {abs(value):g} {unit} above {limit:g} {unit}")
        moving = any(getattr(gait, name) != 0.0 for name in ("vx", "vy", "wz"))
        if moving and gait.swing_s > self.moving_swing_max_s:
            found.append(f"a twist at swing_s {gait.swing_s:g} s: moving needs swing_s <= "
                         f"{self.moving_swing_max_s:g} s (slower only in place)")
        return found

    def check(self, gait: GaitParams) -> None:
        """Raise :class:`MessageError` naming every parameter of ``gait`` outside the envelope."""
        found = self.violations(gait)
        if found:
            raise MessageError("outside the gait envelope this planner was measured to walk ("
                               f"{self.source}): " + "; ".join(found))

    def corners(self, nominal: GaitParams) -> list[GaitParams]:
        """Every combination of the limits: moving, the swing at its low end or the slowest
        moving one, stance and amplitude each at its low or high end, the twist at every sign
        combination of its three limits; in place, the slowest swing with each stance and
        amplitude; plus the stand."""
        twist_signs = list(itertools.product((1.0, -1.0), repeat=3))
        corners = []
        moving_swings = (self.swing_s[0], self.moving_swing_max_s)
        for swing, stance, amplitude in itertools.product(moving_swings, self.stance_s,
                                                          self.amplitude):
            for sx, sy, sz in twist_signs:
                corners.append(GaitParams(swing_s=swing, stance_s=stance, amplitude=amplitude,
                                          vx=sx * self.vx_max_mps, vy=sy * self.vy_max_mps,
                                          wz=sz * self.wz_max_radps))
        for stance, amplitude in itertools.product(self.stance_s, self.amplitude):
            corners.append(GaitParams(swing_s=self.swing_s[1], stance_s=stance,
                                      amplitude=amplitude))
        corners.append(GaitParams(swing_s=nominal.swing_s, stance_s=nominal.stance_s,
                                  amplitude=0.0))
        return _unique(corners)

    def to_json(self) -> dict:
        return {"version": ENVELOPE_VERSION, **asdict(self)}

    def save(self, path: Path) -> None:
        path.write_text(json.dumps(self.to_json(), indent=2) + "\n")

    @classmethod
    def load(cls, path: Path) -> GaitEnvelope:
        """Read an envelope file; raises ValueError with the path if it is not one."""
        try:
            data = json.loads(Path(path).read_text())
            if data.pop("version") != ENVELOPE_VERSION:
                raise ValueError(f"version is not {ENVELOPE_VERSION}")
            for name in ("swing_s", "stance_s", "amplitude"):
                data[name] = tuple(float(v) for v in data[name])
            return cls(**data)
        except (OSError, KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"{path}: not a gait envelope ({exc})") from None


def envelope_path(model_path: Path, recipe: str, deviations: Deviations = NO_DEVIATIONS) -> Path:
    """Where the envelope of a VAE checkpoint with a latent recipe and our deviations lives:
    beside the model, ``envelope_<recipe><deviations' suffix>.json`` (each planner set-up walks
    differently, so each has its own measured envelope)."""
    return Path(model_path).parent / f"envelope_{recipe}{deviations.folder_suffix()}.json"


def envelope_for(planner_mode: str, model_path: Path | None = None,
                 recipe: str = DEFAULT_RECIPE,
                 deviations: Deviations = NO_DEVIATIONS) -> tuple[GaitEnvelope, str | None]:
    """The envelope the operator enforces for the planner it serves, and a warning when it was
    not measured for exactly that planner. ``vae``: the file beside the model (``model_path``
    None: the shipped default model) for this recipe and these deviations; without one, the
    recipe's own file (measured without the deviations: the nearest measured bound); without
    either, the message contract's ranges."""
    if planner_mode != "vae":
        return GaitEnvelope.contract(), (f"no gait envelope is measured for the {planner_mode} "
                                         "planner: only the message contract's ranges apply")
    model_path = Path(model_path or DEFAULT_MODEL)
    path = envelope_path(model_path, recipe, deviations)
    if path.exists():
        return GaitEnvelope.load(path), None
    measure_hint = "measure one with `vaeloco envelope --write` and the same options"
    nearest = envelope_path(model_path, recipe)
    if deviations != NO_DEVIATIONS and nearest.exists():
        return GaitEnvelope.load(nearest), (
            f"no gait envelope at {path} for {deviations.label(recipe)} ({measure_hint}): "
            f"applying {nearest.name}, measured without the deviations")
    return GaitEnvelope.contract(), (f"no gait envelope at {path} for {deviations.label(recipe)} "
                                     f"({measure_hint}): only the message contract's ranges "
                                     "apply")


def _unique(gaits: list[GaitParams]) -> list[GaitParams]:
    seen, out = set(), []
    for gait in gaits:
        key = tuple(getattr(gait, n) for n in GaitParams.field_specs())
        if key not in seen:
            seen.add(key)
            out.append(gait)
    return out

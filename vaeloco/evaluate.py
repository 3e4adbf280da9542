"""Closed-loop evaluation of a VAE checkpoint: ``vaeloco evaluate MODEL [--recipe paper]``.

In one process, lockstep (sim + VAE planner + WBC + operator: :func:`vaeloco.loops.vae_loop`),
each row a
fresh run from the standing pose that first trots at the dataset's gait (swing 0.5 s, stance
0.075 s) for ``warmup_s``, then asks the operator for the row's gait (rate-limited as over
Zenoh), settles and measures. Everything is measured from the sim's RobotState (contacts from
the foot forces, the base twist and height); the trot dimension's phase is measured from the
*encoder's* output (``VaePlanner.last_z_encoded``), not from what the planner wrote.

Rows:
- one per commanded swing (0.6 ... 0.1 s): fell or not, measured swing median and error; the
  swing range that walks (no fall, median within ``walk_tolerance`` of the command);
- stance 0 at swing 0.25 s: the median full-support time;
- amplitude 0 -> stand (no foot lifts in the last second), then the amplitude back -> trot;
- a mid-swing change 0.25 -> 0.125 s requested while a pair is half-way through its swing;
- twist tracking: vx 0.3 m/s and wz 0.4 rad/s at swing 0.25 s (mean over the steady part);
- swing height (§V-G): walking at vx 0.3 m/s and swing 0.25 s, the drive amplitude lowered to
  0.8× (the demo square's last side): fell or not, the swing, and the feet's median apex
  clearance before and after;
- per swing row: the encoder's trot dim against the drive phase phi, z_trot ~ a sin(phi + lag)
  (the paper's "90 degrees out of phase", §III-A), with the lag at the dataset's cadence the
  reference; and where that lag comes from: the encoder's own drive dim against phi (the robot
  as the encoder sees it), the robot's measured swings (+1 pair A, -1 pair B) against phi, and
  the trot dim against the encoder's drive dim (the encoder's own quadrature).

Writes ``evaluation.json``, ``evaluation.md`` and ``evaluation.png`` to the output folder.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from vaeloco import gait_metrics
from vaeloco.loops import vae_loop
from vaeloco.services.planner.recipe import Deviations
from vaeloco.services.planner.vae_planner import VaePlannerConfig
from vaeloco.shared.clock import TICK_S
from vaeloco.shared.geometry import feet_world
from vaeloco.shared.messages import DEFAULT_RECIPE
from vaeloco.shared.model_paths import DEFAULT_MODEL, path_for_results
from vaeloco.shared.robots import get_robot
from vaeloco.shared.vae_filter import CUTOFF_HZ
from vaeloco.shared.vae_latent import swing_sign
from vaeloco.shared.vae_model import LatentInfo, load_model

DATASET_GAIT = {"swing_s": 0.5, "stance_s": 0.075}  # the expert's trot in the dataset (§IV-A)


@dataclass(frozen=True)
class EvaluationConfig:
    robot: str = "anymal_b"
    recipe: str = DEFAULT_RECIPE
    cadence_map: bool = False  # drive at the checkpoint's measured cadence map (ours)
    joint_lead_s: float = 0.0  # the planner's joint reference this far ahead (ours)
    twist_feedback_per_s: float = 0.0  # the planner's twist feedback gain, 1/s (ours)
    stand_at_zero_amplitude: bool = False  # the planner's all-stance plan at amplitude 0 (ours)
    latent_cutoff_hz: float = CUTOFF_HZ  # the planner's latent low-pass (the paper's 10 Hz)
    swings_s: tuple[float, ...] = (0.6, 0.5, 0.4, 0.3125, 0.25, 0.2, 0.15, 0.125, 0.1)
    warmup_s: float = 3.0  # trotting at the dataset's gait before each row's request
    settle_s: float = 2.0  # after a request, before measuring
    measure_s: float = 5.0
    walk_tolerance: float = 0.15  # |measured / commanded - 1| for a swing that "walks"
    vx_mps: float = 0.3
    wz_radps: float = 0.4
    operating_swing_s: float = 0.25  # the paper's operating cadence for the other rows (§V)
    # the lowered amplitude of the swing-height row (the demo square's); None: no such row
    swing_height_fraction: float | None = 0.8
    swings_s_fast: tuple[float, ...] = (0.125,)  # stance 0 here too: the paper's fastest (§V-E)
    # the swing rows' full support, as a fraction of their swing (the dataset's 0.075 / 0.5 =
    # 0.15 keeps every row on a time-scaled dataset's duty); None: the dataset's 0.075 s
    stance_per_swing: float | None = None
    seed: int = 0

    def swing_row_stance_s(self, swing_s: float) -> float:
        """The full support [s] a swing row requests with ``swing_s``."""
        if self.stance_per_swing is None:
            return DATASET_GAIT["stance_s"]
        return self.stance_per_swing * swing_s

    @property
    def deviations(self) -> Deviations:
        """The planner's departures from the paper this evaluation runs with."""
        return Deviations.from_mapping(asdict(self))

    @classmethod
    def quick(cls, **overrides: Any) -> EvaluationConfig:
        """A small budget (about a minute): three cadences, short windows."""
        return cls(**{"swings_s": (0.5, 0.25, 0.15), "warmup_s": 2.0, "settle_s": 1.5,
                      "measure_s": 2.5, **overrides})


@dataclass
class Trace:
    """Per-tick measurements of one run (from the sim) and the planner's drive / encoder."""

    t: list[float] = field(default_factory=list)
    contact: list[np.ndarray] = field(default_factory=list)
    height: list[float] = field(default_factory=list)
    twist: list[np.ndarray] = field(default_factory=list)
    phase: list[float] = field(default_factory=list)
    trot_encoded: list[float] = field(default_factory=list)
    drive_encoded: list[float] = field(default_factory=list)  # sign (z[d] - offset), encoder's
    swing_s: list[float] = field(default_factory=list)  # the effective gait's swing, per tick
    planned_contact: list[np.ndarray] = field(default_factory=list)  # the plan's first row
    foot_z_world: list[np.ndarray] = field(default_factory=list)  # (4,) m

    def arrays(self, since_s: float = -math.inf) -> dict[str, np.ndarray]:
        t = np.asarray(self.t)
        keep = t >= since_s
        return {"t": t[keep], "contact": np.asarray(self.contact)[keep],
                "height": np.asarray(self.height)[keep], "twist": np.asarray(self.twist)[keep],
                "phase": np.asarray(self.phase)[keep],
                "trot_encoded": np.asarray(self.trot_encoded)[keep],
                "drive_encoded": np.asarray(self.drive_encoded)[keep],
                "swing_s": np.asarray(self.swing_s)[keep],
                "planned_contact": np.asarray(self.planned_contact)[keep],
                "foot_z_world": np.asarray(self.foot_z_world)[keep]}


class Run:
    """A fresh closed loop that trots at the dataset's gait first."""

    def __init__(self, model_path: Path, config: EvaluationConfig) -> None:
        planner_config = VaePlannerConfig(model_path=Path(model_path), recipe=config.recipe,
                                          **config.deviations.as_dict())
        self.loop = vae_loop(config.robot, seed=config.seed, planner_config=planner_config)
        self.latent = self.loop.planner.latent
        self.amplitude = float(self.latent.drive_amplitude)
        self.trace = Trace()
        self.fell: str | None = None
        self.loop.request(amplitude=self.amplitude, **DATASET_GAIT)
        self.advance(config.warmup_s)

    @property
    def t_s(self) -> float:
        return float(self.loop.state.t)

    def advance(self, seconds: float) -> bool:
        """Step for ``seconds`` of robot time, recording; False once the robot has fallen."""
        planner = self.loop.planner
        trot_dim = self.latent.trot_dim
        for _ in range(round(seconds / TICK_S)):
            if self.fell is not None:
                return False
            tick = self.loop.step()
            state = tick.next_state
            self.trace.t.append(float(state.t))
            self.trace.contact.append(np.asarray(state.contact, dtype=float))
            self.trace.height.append(float(state.base_pos_world[2]))
            self.trace.twist.append(np.asarray(state.base_twist_base, dtype=float))
            self.trace.phase.append(planner.drive.phase_unwrapped_rad)
            self.trace.swing_s.append(math.nan if tick.gait is None else tick.gait.swing_s)
            self.trace.planned_contact.append(np.atleast_2d(tick.plan.contact)[0] > 0.5)
            self.trace.foot_z_world.append(feet_world(
                state.base_pos_world[None], state.base_quat_world[None],
                state.foot_pos_base[None])[0, :, 2])
            encoded = planner.last_z_encoded
            self.trace.trot_encoded.append(
                math.nan if encoded is None or trot_dim is None else float(encoded[trot_dim]))
            self.trace.drive_encoded.append(
                math.nan if encoded is None else self.latent.drive_sign
                * (float(encoded[self.latent.drive_dim]) - self.latent.drive_offset))
            self.fell = tick.fell
        return self.fell is None


def swing_median_s(contact: np.ndarray) -> tuple[float, int]:
    swings = gait_metrics.swing_durations_s(contact, TICK_S)
    return (float(np.median(swings)) if swings.size else math.nan), int(swings.size)


def dataset_trot_lag_deg(latent: LatentInfo) -> float:
    """The held-out data's trot lag against the drive phase phi [deg, -180 ... 180], as
    :func:`trot_phase_lag` measures it in closed loop. Discovery measures the trot dim's phase
    against z[d] itself, and z[d] - offset = sign A sin^3(phi): with sign -1 that is phi + 180°."""
    lag_deg = math.degrees(latent.trot_phase_rad) + (180.0 if latent.drive_sign < 0 else 0.0)
    return math.remainder(lag_deg, 360.0)


def trot_phase_lag(phase_rad: np.ndarray, trot: np.ndarray) -> dict[str, float]:
    """Fit trot = a sin(phi + lag) + c over the drive phase phi: lag [deg], a, and the fit's R²."""
    keep = np.isfinite(trot)
    if keep.sum() < 50:
        return {"lag_deg": math.nan, "amplitude": math.nan, "r2": math.nan}
    phi, y = phase_rad[keep], trot[keep]
    basis = np.column_stack([np.sin(phi), np.cos(phi), np.ones_like(phi)])
    coef, *_ = np.linalg.lstsq(basis, y, rcond=None)
    residual = y - basis @ coef
    r2 = 1.0 - float(residual.var() / y.var()) if y.var() > 0 else math.nan
    return {"lag_deg": math.degrees(math.atan2(coef[1], coef[0])),
            "amplitude": float(math.hypot(coef[0], coef[1])), "r2": r2}


def walking_range(rows: list[dict[str, Any]]) -> list[float] | None:
    """[lowest, highest] commanded swing of the unbroken run of walking rows that holds the one
    closest to the dataset's swing (rows in any order); None if that one does not walk."""
    ordered = sorted(rows, key=lambda r: r["swing_s"])
    if not ordered:
        return None
    home = min(range(len(ordered)),
               key=lambda i: abs(ordered[i]["swing_s"] - DATASET_GAIT["swing_s"]))
    if not ordered[home]["walks"]:
        return None
    low = high = home
    while low > 0 and ordered[low - 1]["walks"]:
        low -= 1
    while high < len(ordered) - 1 and ordered[high + 1]["walks"]:
        high += 1
    return [ordered[low]["swing_s"], ordered[high]["swing_s"]]


def swing_row(model_path: Path, config: EvaluationConfig, swing_s: float) -> dict[str, Any]:
    run = Run(model_path, config)
    stance_s = config.swing_row_stance_s(swing_s)
    run.loop.request(swing_s=swing_s, stance_s=stance_s)
    return {**settled_swing_row(run, config, swing_s), "stance_s": stance_s}


def settled_swing_row(run: Run, config: EvaluationConfig, swing_s: float) -> dict[str, Any]:
    """A swing row of a run that was just asked for ``swing_s``: settle, measure."""
    run.advance(config.settle_s)
    start = run.t_s
    run.advance(config.measure_s)
    data = run.trace.arrays(since_s=start)
    median, count = swing_median_s(data["contact"])
    error = median / swing_s - 1.0 if math.isfinite(median) else math.nan
    phase = trot_phase_lag(data["phase"], data["trot_encoded"])
    drive_lag = trot_phase_lag(data["phase"], data["drive_encoded"])["lag_deg"]
    robot_lag = trot_phase_lag(data["phase"], swing_sign(data["contact"]))["lag_deg"]
    plan_lag = trot_phase_lag(data["phase"], swing_sign(data["planned_contact"]))["lag_deg"]
    walks = run.fell is None and count >= 4 and abs(error) <= config.walk_tolerance
    return {"swing_s": swing_s, "fell": run.fell, "swings": count, "measured_swing_s": median,
            "error": error, "walks": bool(walks), "min_height_m": float(data["height"].min()),
            "trot_lag_deg": phase["lag_deg"], "trot_amplitude": phase["amplitude"],
            "trot_fit_r2": phase["r2"], "encoder_drive_lag_deg": drive_lag,
            "robot_swing_lag_deg": robot_lag, "plan_swing_lag_deg": plan_lag,
            "trot_to_encoder_drive_deg": math.remainder(phase["lag_deg"] - drive_lag, 360.0)}


def stance_zero_row(model_path: Path, config: EvaluationConfig,
                    swing_s: float) -> dict[str, Any]:
    run = Run(model_path, config)
    run.loop.request(swing_s=swing_s, stance_s=0.0)
    run.advance(config.settle_s + 1.0)  # the stance ramp is slower than the swing's
    start = run.t_s
    run.advance(config.measure_s)
    data = run.trace.arrays(since_s=start)
    full = gait_metrics.full_stance_durations_s(data["contact"], TICK_S)
    return {"swing_s": swing_s, "stance_s": 0.0, "fell": run.fell,
            "full_support_median_s": float(np.median(full)) if full.size else math.nan,
            "full_supports": int(full.size)}


def stand_and_resume_row(model_path: Path, config: EvaluationConfig) -> dict[str, Any]:
    run = Run(model_path, config)
    run.loop.request(swing_s=config.operating_swing_s)
    run.advance(config.settle_s)
    run.loop.request(amplitude=0.0)
    run.advance(3.0)
    standing = run.trace.arrays(since_s=run.t_s - 1.0)
    lifts = int((standing["contact"] < 0.5).any(axis=1).sum())
    run.loop.request(amplitude=run.amplitude)
    resume_start = run.t_s
    run.advance(config.measure_s)
    resumed = run.trace.arrays(since_s=resume_start + 1.0)
    median, count = swing_median_s(resumed["contact"])
    return {"fell": run.fell, "stands": lifts == 0, "ticks_with_a_foot_up_standing": lifts,
            "resumes": run.fell is None and count >= 4, "swings_after_resume": count,
            "measured_swing_after_resume_s": median}


def advance_to_mid_swing(run: Run, swing_s: float) -> None:
    """Step until a foot has been in the air for half of ``swing_s`` (at most two swings)."""
    for _ in range(round(2.0 * swing_s / TICK_S)):
        air = np.asarray(run.trace.contact[-round(0.5 * swing_s / TICK_S):]) < 0.5
        if air.all(axis=0).any() or run.fell is not None:
            break
        run.advance(TICK_S)


def mid_swing_row(model_path: Path, config: EvaluationConfig, from_s: float = 0.25,
                  to_s: float = 0.125) -> dict[str, Any]:
    run = Run(model_path, config)
    run.loop.request(swing_s=from_s)
    run.advance(config.settle_s)
    advance_to_mid_swing(run, from_s)
    changed_at = run.t_s
    run.loop.request(swing_s=to_s)
    run.advance(config.settle_s + config.measure_s)
    after = run.trace.arrays(since_s=changed_at + config.settle_s)
    median, count = swing_median_s(after["contact"])
    return {"from_swing_s": from_s, "to_swing_s": to_s, "requested_at_s": changed_at,
            "fell": run.fell, "measured_swing_s": median, "swings": count,
            "error": median / to_s - 1.0 if math.isfinite(median) else math.nan}


def twist_row(model_path: Path, config: EvaluationConfig, axis: str) -> dict[str, Any]:
    run = Run(model_path, config)
    command = config.vx_mps if axis == "vx" else config.wz_radps
    run.loop.request(swing_s=config.operating_swing_s, **{axis: command})
    run.advance(config.settle_s + 1.0)
    start = run.t_s
    run.advance(config.measure_s)
    data = run.trace.arrays(since_s=start)
    column = 0 if axis == "vx" else 5
    measured = float(data["twist"][:, column].mean()) if len(data["t"]) else math.nan
    return {"axis": axis, "commanded": command, "measured": measured, "fell": run.fell,
            "error": measured / command - 1.0}


def apex_median_m(run: Run, data: dict[str, np.ndarray]) -> float:
    """Median apex clearance of the feet's complete swings in ``data`` [m] (NaN without one)."""
    apex = gait_metrics.apex_clearances_m(data["foot_z_world"], data["contact"],
                                          get_robot(run.loop.sim.config.robot).foot_radius_m,
                                          TICK_S)
    return float(np.median(apex)) if apex.size else math.nan


def swing_height_row(model_path: Path, config: EvaluationConfig) -> dict[str, Any]:
    run = Run(model_path, config)
    run.loop.request(swing_s=config.operating_swing_s, vx=config.vx_mps)
    run.advance(config.settle_s + 1.0)
    start = run.t_s
    run.advance(config.measure_s)
    apex_full_m = apex_median_m(run, run.trace.arrays(since_s=start))
    run.loop.request(amplitude=config.swing_height_fraction * run.amplitude)
    run.advance(config.settle_s)
    start = run.t_s
    run.advance(config.measure_s)
    data = run.trace.arrays(since_s=start)
    median, count = swing_median_s(data["contact"])
    return {"amplitude_fraction": config.swing_height_fraction, "fell": run.fell,
            "apex_full_amplitude_m": apex_full_m, "apex_m": apex_median_m(run, data),
            "measured_swing_s": median, "swings": count,
            "error": (median / config.operating_swing_s - 1.0 if math.isfinite(median)
                      else math.nan)}


def evaluate(model_path: Path = DEFAULT_MODEL, config: EvaluationConfig | None = None,
             progress: bool = True) -> dict[str, Any]:
    """Every row of the evaluation (module docstring) for one checkpoint and recipe."""
    config = config or EvaluationConfig()
    model_path = Path(model_path)
    # (progress label, result key, row); the swing rows are collected in a list
    jobs: list[tuple[str, str, Any]] = [
        (f"swing {s:g} s", "swings", lambda s=s: swing_row(model_path, config, s))
        for s in config.swings_s]
    jobs += [("stance 0", "stance_0",
              lambda: stance_zero_row(model_path, config, config.operating_swing_s)),
             ("stance 0 fastest", "stance_0_fastest",
              lambda: stance_zero_row(model_path, config, min(config.swings_s_fast))),
             ("stand and resume", "stand_and_resume",
              lambda: stand_and_resume_row(model_path, config)),
             ("mid-swing change", "mid_swing_change", lambda: mid_swing_row(model_path, config)),
             ("vx", "vx", lambda: twist_row(model_path, config, "vx")),
             ("wz", "wz", lambda: twist_row(model_path, config, "wz"))]
    if config.swing_height_fraction is not None:
        jobs.append(("swing height", "swing_height",
                     lambda: swing_height_row(model_path, config)))
    rows: dict[str, Any] = {"swings": []}
    bar = tqdm(jobs, desc=f"evaluate ({recipe_label(asdict(config))})", disable=not progress)
    for label, key, job in bar:
        bar.set_postfix_str(label)
        row = job()
        if key == "swings":
            rows["swings"].append(row)
        else:
            rows[key] = row
    walking = [r["swing_s"] for r in rows["swings"] if r["walks"]]
    model = load_model(model_path)
    latent = model.latent
    return {
        "model": path_for_results(model_path), "model_steps": model.card.get("steps"),
        "config": asdict(config),
        "walks_swing_range_s": walking_range(rows["swings"]),
        "walks_at_s": walking,
        "dataset_trot_lag_deg": dataset_trot_lag_deg(latent)
        if latent is not None and latent.trot_dim is not None else None,
        **rows,
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
    }


def model_name(model_path: str | Path) -> str:
    """The run's name of a checkpoint: its folder, with the milestone when it is one."""
    folder = Path(model_path).parent
    if folder.name.startswith("step_") and folder.parent.name == "milestones":
        return f"{folder.parent.parent.name} {folder.name}"
    return folder.name


def _fmt(value: Any, digits: int = 3) -> str:
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else f"{value:.{digits}f}"
    return str(value)


def _stance_label(config: dict[str, Any]) -> str:
    per_swing = config.get("stance_per_swing")
    if per_swing is None:
        return f"{DATASET_GAIT['stance_s']:g} s (the dataset's)"
    return f"{per_swing:g} × the swing"


def recipe_label(config: dict[str, Any]) -> str:
    """The recipe of an evaluation's config, as results name it (``paper + cadence map``, ...);
    options an older evaluation did not have count as off."""
    return Deviations.from_mapping(config).label(config["recipe"])


def markdown(result: dict[str, Any]) -> str:
    """The evaluation as a markdown table (what BENCHMARKS.md quotes)."""
    cfg = result["config"]
    lines = [f"# Closed-loop evaluation: {model_name(result['model'])} "
             f"({result['model_steps']} steps), recipe `{recipe_label(cfg)}`", "",
             f"Walks (no fall, swing within {100 * cfg['walk_tolerance']:.0f} %) from the "
             f"dataset's cadence without a gap: {result['walks_swing_range_s']} s; at all: "
             f"{result['walks_at_s']} s. Trot dim lag to the drive at the dataset's "
             f"cadence (held-out data): {_fmt(result['dataset_trot_lag_deg'], 1)}°. "
             f"The swing rows' full support: {_stance_label(cfg)}.", "",
             "| swing cmd [s] | fell | swings | measured [s] | error | walks | encoder trot lag "
             "[°] | trot amplitude | fit R² | encoder drive lag [°] | plan's swings lag [°] | "
             "robot's swings lag [°] | trot to encoder drive [°] |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in result["swings"]:
        lines.append(f"| {r['swing_s']:g} | {r['fell'] or 'no'} | {r['swings']} | "
                     f"{_fmt(r['measured_swing_s'])} | {_fmt(100 * r['error'], 1)} % | "
                     f"{_fmt(r['walks'])} | {_fmt(r['trot_lag_deg'], 1)} | "
                     f"{_fmt(r['trot_amplitude'])} | {_fmt(r['trot_fit_r2'], 2)} | "
                     f"{_fmt(r.get('encoder_drive_lag_deg'), 1)} | "
                     f"{_fmt(r.get('plan_swing_lag_deg'), 1)} | "
                     f"{_fmt(r.get('robot_swing_lag_deg'), 1)} | "
                     f"{_fmt(r.get('trot_to_encoder_drive_deg'), 1)} |")
    st, mid = result["stand_and_resume"], result["mid_swing_change"]
    vx, wz = result["vx"], result["wz"]
    lines.append("")
    for s0 in (result["stance_0"], result["stance_0_fastest"]):
        lines.append(f"- stance 0 at swing {s0['swing_s']:g} s: full support median "
                     f"{_fmt(1e3 * s0['full_support_median_s'], 1)} ms over "
                     f"{s0['full_supports']} (fell: {s0['fell'] or 'no'})")
    lines += [
              f"- amplitude 0: stands {_fmt(st['stands'])} ({st['ticks_with_a_foot_up_standing']} "
              f"ticks with a foot up in the last second); back: resumes {_fmt(st['resumes'])}, "
              f"swing {_fmt(st['measured_swing_after_resume_s'])} s (fell: {st['fell'] or 'no'})",
              f"- mid-swing {mid['from_swing_s']:g} → {mid['to_swing_s']:g} s: measured "
              f"{_fmt(mid['measured_swing_s'])} s ({_fmt(100 * mid['error'], 1)} %), fell: "
              f"{mid['fell'] or 'no'}",
              f"- twist: vx {_fmt(vx['measured'])} m/s for {vx['commanded']:g} "
              f"({_fmt(100 * vx['error'], 1)} %), wz {_fmt(wz['measured'])} rad/s for "
              f"{wz['commanded']:g} ({_fmt(100 * wz['error'], 1)} %)"]
    height = result.get("swing_height")  # absent from evaluations made before the row
    if height is not None:
        lines.append(
            f"- swing height: amplitude {height['amplitude_fraction']:g}× at swing "
            f"{cfg['operating_swing_s']:g} s, vx {cfg['vx_mps']:g} m/s: fell: "
            f"{height['fell'] or 'no'}, swing {_fmt(height['measured_swing_s'])} s "
            f"({_fmt(100 * height['error'], 1)} %), apex {_fmt(1e3 * height['apex_m'], 0)} mm "
            f"(at the full amplitude {_fmt(1e3 * height['apex_full_amplitude_m'], 0)} mm)")
    lines.append("")
    return "\n".join(lines)


def plot(result: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = result["swings"]
    commanded = np.array([r["swing_s"] for r in rows])
    measured = np.array([r["measured_swing_s"] for r in rows], dtype=float)
    walks = np.array([r["walks"] for r in rows])
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    line = np.linspace(0.1, 0.6, 2)
    ax1.plot(line, line, "k:", lw=1, label="commanded")
    ax1.fill_between(line, line * (1 - result["config"]["walk_tolerance"]),
                     line * (1 + result["config"]["walk_tolerance"]), color="0.9")
    ax1.plot(commanded[walks], measured[walks], "o", color="tab:green", label="walks")
    ax1.plot(commanded[~walks], measured[~walks], "x", color="tab:red", label="does not")
    ax1.set_xlabel("commanded swing [s]")
    ax1.set_ylabel("measured swing (median) [s]")
    ax1.legend()
    lag = np.array([r["trot_lag_deg"] for r in rows], dtype=float)
    ax2.axhspan(60, 120, color="0.9")
    ax2.axhspan(-120, -60, color="0.9")
    ax2.plot(commanded, lag, "o-")
    if result["dataset_trot_lag_deg"] is not None:
        ax2.axhline(result["dataset_trot_lag_deg"], color="k", ls=":", label="held-out data")
        ax2.legend()
    ax2.set_xlabel("commanded swing [s]")
    ax2.set_ylabel("encoder trot dim lag to the drive [°]")
    ax2.set_ylim(-180, 180)
    fig.suptitle(f"{model_name(result['model'])}, {result['model_steps']} steps, "
                 f"recipe {recipe_label(result['config'])}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_evaluation(result: dict[str, Any], out_dir: Path) -> Path:
    """evaluation.json, evaluation.md and evaluation.png in ``out_dir``; returns the JSON path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "evaluation.json"
    path.write_text(json.dumps(result, indent=2, default=float) + "\n")
    (out_dir / "evaluation.md").write_text(markdown(result))
    plot(result, out_dir / "evaluation.png")
    return path


SUMMARY_SWINGS_S = (0.3125, 0.25, 0.15, 0.125)  # the paper's cadence sweep (§V-E)


def summary_row(result: dict[str, Any]) -> str:
    """One markdown row of an evaluation: steps, recipe, walking range, swing errors at the
    paper's cadences, full support at stance 0 (fastest swing), twist errors, trot lags, the
    lowered swing height (– for evaluations made before that row)."""
    by_swing = {r["swing_s"]: r for r in result["swings"]}

    def error(swing_s: float) -> str:
        row = by_swing.get(swing_s)
        if row is None:
            return "–"
        return "fell" if row["fell"] else f"{100 * row['error']:+.0f} %"

    def lag(swing_s: float) -> str:
        row = by_swing.get(swing_s)
        return "–" if row is None or row["fell"] else f"{row['trot_lag_deg']:.0f}"

    full = result.get("stance_0_fastest") or result["stance_0"]
    full_text = "fell" if full["fell"] else f"{1e3 * full['full_support_median_s']:.1f}"
    walks = result["walks_swing_range_s"]
    twist = " / ".join("fell" if result[a]["fell"] else f"{100 * result[a]['error']:+.0f} %"
                       for a in ("vx", "wz"))
    return (f"| {result['model_steps']} | {recipe_label(result['config'])} | "
            f"{'–' if walks is None else f'{walks[0]:g}–{walks[1]:g}'} | "
            + " | ".join(error(s) for s in SUMMARY_SWINGS_S)
            + f" | {full_text} | {twist} | " + " / ".join(lag(s) for s in (0.3125, 0.25, 0.15))
            + f" | {swing_height_text(result.get('swing_height'))} |")


def swing_height_text(row: dict[str, Any] | None) -> str:
    """The swing-height row in a few characters: fell, or the apex before → after."""
    if row is None:
        return "–"
    if row["fell"]:
        return "fell"
    return (f"{_fmt(1e3 * row['apex_full_amplitude_m'], 0)} → {_fmt(1e3 * row['apex_m'], 0)} mm")


SUMMARY_HEADER = ("| steps | recipe | walks [s] | "
                  + " | ".join(f"swing error at {s:g} s" for s in SUMMARY_SWINGS_S)
                  + " | full support at stance 0, fastest swing [ms] | vx / wz error | encoder "
                  "trot lag at 0.3125 / 0.25 / 0.15 s [°] | apex, full → lowered amplitude [mm] |\n"
                  + "|---" * 11 + "|")


def milestone_table(run_dir: Path) -> str | None:
    """The summary rows of every evaluation under ``run_dir/milestones`` (None if none)."""
    paths = sorted(Path(run_dir).glob("milestones/step_*/evaluate_*/evaluation.json"))
    if not paths:
        return None
    rows = [summary_row(json.loads(p.read_text())) for p in paths]
    return "\n".join([SUMMARY_HEADER, *rows])

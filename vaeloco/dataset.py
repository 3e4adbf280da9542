"""The VAE's training dataset (paper §IV-A): the expert trotting in MuJoCo under random twist
commands, recorded as episodes.

Each worker process steps SimCore + ExpertPlanner + WbcCore in lockstep (no Zenoh; see
``vaeloco.loops.expert_loop``). An episode starts from the standing pose and lasts
``episode_s``; every ``resample_s`` the twist command is drawn uniformly from COMMAND_RANGES
(base frame). Each tick records the RobotState the tick started from, the command in effect
(``command_twist``), the planner's contact for that tick (``planned_contact``) and the gait
(swing_s, stance_s, step height) as ``episode_<index>.npz`` (``shared.episodes``). The paper's
dataset trots at one cadence (§IV-A: swing 0.5 s, full support 75 ms, our default); ``swings_s``
gives several, one per episode in turn (episode i at ``swings_s[i % len(swings_s)]``), and
``stances_s`` the full support of each (one for all, or one per swing): options for measuring what
gait coverage in the data does to the closed loop, not the paper's recipe. An episode
in which the robot falls (base below 0.3 m, or a body other than a foot on the ground) is dropped
and listed in the card. Everything is seeded from (seed, episode index), so a seed gives the same
arrays whatever the number of workers.

Generation resumes: each finished episode (kept or fallen) leaves ``summary_<index>.npz`` beside
it, and a run into a folder that holds the summary of a job with the same seed and duration
takes it instead of simulating that episode again, so an interrupted generation loses at most
the episodes in flight.

``dataset.json`` (the card) holds the parameters, per-episode seeds and summaries, counts, the
dropped episodes, the distribution of the ZMP's signed distance to the support line in two-foot
stance (paper Sec. V-F; ``vaeloco.shared.zmp``) and the generation speed.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import multiprocessing as mp
import queue
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from vaeloco import gait_metrics
from vaeloco.loops import expert_loop, expert_wbc_config
from vaeloco.services.planner.expert import ExpertPlannerConfig
from vaeloco.shared import zmp
from vaeloco.shared.clock import CONTROL_RATE_HZ, TICK_S
from vaeloco.shared.episodes import Episode, EpisodeRecorder
from vaeloco.shared.geometry import feet_world
from vaeloco.shared.messages import GaitParams
from vaeloco.shared.robots import get_robot

# Uniform twist command ranges, base frame (ours: what the expert tracks; paper §IV-A samples
# the twist uniformly).
COMMAND_RANGES: dict[str, tuple[float, float]] = {
    "vx_mps": (-0.3, 0.5), "vy_mps": (-0.2, 0.2), "wz_radps": (-0.5, 0.5)}
PERCENTILES = (1, 5, 25, 50, 75, 95, 99)
CARD_NAME = "dataset.json"
PROGRESS_EVERY_TICKS = round(CONTROL_RATE_HZ)  # a worker reports every simulated second
# The dataset's WBC setting: the joint PD's swing kp [N m/rad] the ANYmal B dataset was generated
# with (softer than the WBC default, which ran the swing legs ahead of the plan while the WBC held
# the end-of-tick reference over the tick). Kept, so the dataset's definition does not change.
DATASET_WBC_SWING_KP = 20.0
# How the WBC's joint PD reference is formed (``services.wbc.core``); a card without this field
# was made with the end-of-tick reference.
WBC_JOINT_REFERENCE = "tick-average"


def episode_seed(seed: int, index: int) -> int:
    """The seed of episode ``index`` of a dataset seeded with ``seed``."""
    return int(np.random.SeedSequence([seed, index]).generate_state(1)[0])


def sample_command(rng: np.random.Generator) -> np.ndarray:
    """(vx [m/s], vy [m/s], wz [rad/s]) drawn uniformly from COMMAND_RANGES."""
    return np.array([rng.uniform(*bounds) for bounds in COMMAND_RANGES.values()])


@dataclasses.dataclass(frozen=True)
class EpisodeJob:
    robot: str
    index: int
    seed: int
    duration_s: float
    resample_s: float
    out: str
    swing_s: float = ExpertPlannerConfig.swing_s
    stance_s: float = ExpertPlannerConfig.stance_s


def _distance_summary(values: np.ndarray) -> dict[str, Any]:
    values = values[np.isfinite(values)]
    if values.size == 0:
        return {"n": 0}
    out: dict[str, Any] = {f"p{p}": float(np.percentile(values, p)) for p in PERCENTILES}
    out.update(mean=float(values.mean()), std=float(values.std()), n=int(values.size))
    return out


def run_episode(job: EpisodeJob, progress: Any = None) -> dict[str, Any]:
    """Simulate, measure and (unless the robot fell) save one episode; returns its summary
    with the ZMP distances (arrays, popped by the caller)."""
    start = time.perf_counter()
    config = ExpertPlannerConfig(swing_s=job.swing_s, stance_s=job.stance_s)
    loop = expert_loop(job.robot, seed=job.seed, planner_config=config,
                       wbc_config=expert_wbc_config(job.robot, DATASET_WBC_SWING_KP))
    rng = np.random.default_rng(job.seed)
    ticks = round(job.duration_s * CONTROL_RATE_HZ)
    resample_ticks = max(1, round(job.resample_s * CONTROL_RATE_HZ))
    gait_row = np.array([config.swing_s, config.stance_s, config.step_height_m])
    recorder = EpisodeRecorder()
    plan_rows: dict[str, list[np.ndarray]] = {name: [] for name in (
        "base_pos_world", "base_quat_world", "base_twist_base", "q", "qd", "foot_pos_world",
        "contact")}
    commands: list[list[float]] = []
    command = np.zeros(3)
    fell: str | None = None
    reported = 0
    for k in range(ticks):
        if k % resample_ticks == 0:
            command = sample_command(rng)
            commands.append([k * TICK_S, *command.tolist()])
        tick = loop.step(config.gait(*command))
        state, plan = tick.state, tick.plan
        recorder.add(state, command_twist=command, planned_contact=plan.contact[0],
                     gait=gait_row)
        for name, rows in plan_rows.items():
            rows.append(getattr(plan, name)[0])
        fell = tick.fell
        if progress is not None and (k + 1) % PROGRESS_EVERY_TICKS == 0:
            progress.put((k + 1 - reported) * TICK_S)
            reported = k + 1
        if fell is not None:
            break
    if progress is not None:
        progress.put((ticks - reported) * TICK_S)  # the rest, also for a fallen episode
    wall_s = time.perf_counter() - start
    summary: dict[str, Any] = {
        "index": job.index, "seed": job.seed, "duration_s": job.duration_s,
        "swing_s": job.swing_s, "stance_s": job.stance_s, "commands": commands, "wall_s": wall_s,
        "sim_s_per_wall_s": len(recorder) * TICK_S / wall_s}
    if fell is not None:
        summary.update(fell=True, fell_at_s=len(recorder) * TICK_S, reason=fell)
        return summary

    planner_config = dataclasses.asdict(config)
    episode = recorder.episode(robot=job.robot, index=job.index, seed=job.seed, fell=False,
                               rate_hz=CONTROL_RATE_HZ, commands=commands, planner=planner_config,
                               wbc_swing_kp=DATASET_WBC_SWING_KP,
                               wbc_joint_reference=WBC_JOINT_REFERENCE)
    file = Path(job.out) / f"episode_{job.index:04d}.npz"
    episode.save(file)
    summary.update(fell=False, file=file.name, ticks=episode.ticks, **_measure(episode, job))
    summary["zmp"] = _zmp_distances(episode, job.robot,
                                    {name: np.array(rows) for name, rows in plan_rows.items()})
    return summary


def _measure(episode: Episode, job: EpisodeJob) -> dict[str, float]:
    """Gait statistics of an episode, from the recorded states."""
    contact = episode["contact"]
    feet = feet_world(episode["base_pos_world"], episode["base_quat_world"],
                                     episode["foot_pos_base"])
    swings = gait_metrics.swing_durations_s(contact, TICK_S)
    stances = gait_metrics.full_stance_durations_s(contact, TICK_S)
    apex = gait_metrics.apex_clearances_m(feet[:, :, 2], contact,
                                            get_robot(job.robot).foot_radius_m, TICK_S)
    lin, ang = gait_metrics.twist_tracking_errors(episode["t"], episode["base_twist_base"],
                                                    episode["command_twist"])

    def median(values: np.ndarray) -> float | None:
        return float(np.median(values)) if values.size else None

    return {"swing_median_s": median(swings), "full_stance_median_s": median(stances),
            "apex_clearance_median_m": median(apex),
            "twist_error_linear_mps": float(lin.mean()) if lin.size else None,
            "twist_error_yaw_radps": float(ang.mean()) if ang.size else None}


def _zmp_distances(episode: Episode, robot: str,
                   plan_rows: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Signed ZMP-to-support-line distances [m] in planned two-foot stance, per ZMP source."""
    model = get_robot(robot)
    contact = episode["planned_contact"]
    feet = feet_world(episode["base_pos_world"], episode["base_quat_world"],
                                     episode["foot_pos_base"])
    args = (episode["base_pos_world"], episode["base_quat_world"], episode["base_twist_base"],
            episode["q"], episode["qd"], CONTROL_RATE_HZ)
    sources = {
        "executed_centroidal": zmp.zmp_from_trajectory(model, *args),
        "executed_com_only": zmp.zmp_from_trajectory(model, *args,
                                                     include_angular_momentum=False),
        "executed_cop": zmp.center_of_pressure(feet, episode["foot_force_world"]),
    }
    out = {name: zmp.support_line_distances(point, feet, contact, episode["base_quat_world"])
           for name, point in sources.items()}
    planned = zmp.zmp_from_trajectory(
        model, plan_rows["base_pos_world"], plan_rows["base_quat_world"],
        plan_rows["base_twist_base"], plan_rows["q"], plan_rows["qd"], CONTROL_RATE_HZ)
    out["planned_centroidal"] = zmp.support_line_distances(
        planned, plan_rows["foot_pos_world"], plan_rows["contact"], plan_rows["base_quat_world"])
    return {name: values[np.isfinite(values)] for name, values in out.items()}


def summary_path(out: str | Path, index: int) -> Path:
    """Where a finished episode's summary lies (not ``episode_*``: that glob is the data)."""
    return Path(out) / f"summary_{index:04d}.npz"


def save_summary(summary: dict[str, Any], out: str | Path) -> None:
    """Write one finished episode's summary (its ZMP distances as arrays), atomically."""
    summary = dict(summary)
    arrays = {f"zmp_{name}": values for name, values in summary.pop("zmp", {}).items()}
    file = summary_path(out, summary["index"])
    partial = file.with_name(file.stem + ".partial.npz")
    np.savez(partial, summary=np.array(json.dumps(summary)), **arrays)
    partial.replace(file)


def load_summary(job: EpisodeJob) -> dict[str, Any] | None:
    """The summary a previous run left for ``job``, or None (missing, unreadable, another seed
    or duration, or a kept episode whose file is gone)."""
    file = summary_path(job.out, job.index)
    if not file.exists():
        return None
    try:
        with np.load(file) as data:
            summary = json.loads(str(data["summary"]))
            zmp_arrays = {key[len("zmp_"):]: data[key] for key in data.files
                          if key.startswith("zmp_")}
    except (OSError, ValueError, KeyError):
        return None
    swing_s = summary.get("swing_s", ExpertPlannerConfig.swing_s)  # older: the one gait
    stance_s = summary.get("stance_s", ExpertPlannerConfig.stance_s)
    if (summary.get("seed") != job.seed or summary.get("index") != job.index
            or not math.isclose(summary.get("duration_s", -1.0), job.duration_s)
            or not math.isclose(swing_s, job.swing_s)
            or not math.isclose(stance_s, job.stance_s)):
        return None
    if not summary["fell"]:
        if not (Path(job.out) / summary["file"]).exists():
            return None
        summary["zmp"] = zmp_arrays
    return summary


def _worker(job: EpisodeJob, progress: Any) -> dict[str, Any]:
    summary = run_episode(job, progress)
    save_summary(summary, job.out)
    return summary


def _within_gait_contract(field: str, what: str, values_s: tuple[float, ...]) -> None:
    """Each of ``values_s`` [s] within the gait contract's range of ``field`` (ValueError)."""
    spec = GaitParams.field_specs()[field]
    for value_s in values_s:
        if not spec.low <= value_s <= spec.high:
            raise ValueError(f"{what} {value_s} s outside the gait contract's "
                             f"[{spec.low}, {spec.high}] s")


def check_swings(swings_s: tuple[float, ...]) -> tuple[float, ...]:
    """The dataset's swing durations [s], each within the gait contract's range (ValueError)."""
    swings_s = tuple(float(v) for v in swings_s)
    if not swings_s:
        raise ValueError("give at least one swing duration")
    _within_gait_contract("swing_s", "swing", swings_s)
    return swings_s


def check_stances(stances_s: tuple[float, ...], swings_s: tuple[float, ...]) -> tuple[float, ...]:
    """The full support [s] of each of ``swings_s`` (one value: the same for all), each within
    the gait contract's range (ValueError)."""
    stances_s = tuple(float(v) for v in stances_s)
    if len(stances_s) == 1:
        stances_s = stances_s * len(swings_s)
    if len(stances_s) != len(swings_s):
        raise ValueError(f"give one full support for all swings or one per swing "
                         f"({len(swings_s)}), got {len(stances_s)}")
    _within_gait_contract("stance_s", "full support", stances_s)
    return stances_s


def generate_dataset(robot: str, minutes: float, workers: int, seed: int, out: Path,
                     episode_s: float = 60.0, resample_s: float = 5.0,
                     progress: bool = True,
                     swings_s: tuple[float, ...] = (ExpertPlannerConfig.swing_s,),
                     stances_s: tuple[float, ...] = (ExpertPlannerConfig.stance_s,)) -> dict:
    """Generate ``minutes`` of expert trotting as episodes in ``out``; returns the card (also
    written to ``out / "dataset.json"``). Episodes last ``episode_s`` (the last one the rest);
    episode i trots at swing ``swings_s[i % n]`` with full support ``stances_s[i % n]`` [s]
    (``stances_s``: one value for all swings, or one per swing)."""
    if minutes <= 0.0 or episode_s <= 0.0 or resample_s <= 0.0:
        raise ValueError("minutes, episode_s and resample_s must be > 0")
    swings_s = check_swings(swings_s)
    stances_s = check_stances(stances_s, swings_s)
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    get_robot(robot)  # fail early on an unknown name
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    total_s = minutes * 60.0
    count = math.ceil(total_s / episode_s - 1e-9)
    jobs = [EpisodeJob(robot, i, episode_seed(seed, i),
                       min(episode_s, total_s - i * episode_s), resample_s, str(out),
                       swings_s[i % len(swings_s)], stances_s[i % len(swings_s)])
            for i in range(count)]
    done = [summary for summary in map(load_summary, jobs) if summary is not None]
    done_indices = {summary["index"] for summary in done}
    todo = [job for job in jobs if job.index not in done_indices]
    if done and progress:
        print(f"dataset {robot}: {len(done)} of {len(jobs)} episodes already in {out}, "
              f"resuming with {len(todo)}")
    start = time.perf_counter()
    bar = tqdm(total=round(sum(job.duration_s for job in todo), 3), unit="sim-s",
               desc=f"dataset {robot}", disable=not progress, dynamic_ncols=True)
    if workers == 1 or len(todo) <= 1:
        summaries = [_worker(job, _BarQueue(bar)) for job in todo]
    else:
        summaries = _run_in_pool(todo, workers, bar)
    bar.close()
    elapsed_s = time.perf_counter() - start
    fresh_sim_s = sum(_simulated_s(summary) for summary in summaries)
    card = _card(robot, minutes, workers, seed, episode_s, resample_s, swings_s, stances_s,
                 summaries + done, elapsed_s, fresh_sim_s, resumed=len(done))
    (out / CARD_NAME).write_text(json.dumps(card, indent=2) + "\n")
    return card


class _BarQueue:
    """What a worker reports progress to, in-process: the bar itself."""

    def __init__(self, bar: tqdm) -> None:
        self.bar = bar

    def put(self, sim_s: float) -> None:
        self.bar.update(sim_s)


def _run_in_pool(jobs: list[EpisodeJob], workers: int, bar: tqdm) -> list[dict[str, Any]]:
    context = mp.get_context("spawn")
    with context.Manager() as manager, context.Pool(min(workers, len(jobs))) as pool:
        progress = manager.Queue()
        pending = [pool.apply_async(_worker, (job, progress)) for job in jobs]
        while not all(result.ready() for result in pending):
            with contextlib.suppress(queue.Empty):
                bar.update(progress.get(timeout=0.2))
        while True:  # drain what arrived after the last check
            try:
                bar.update(progress.get_nowait())
            except queue.Empty:
                break
        return [result.get() for result in pending]


def _simulated_s(summary: dict[str, Any]) -> float:
    return summary["fell_at_s"] if summary["fell"] else summary["ticks"] * TICK_S


def _card(robot: str, minutes: float, workers: int, seed: int, episode_s: float,
          resample_s: float, swings_s: tuple[float, ...], stances_s: tuple[float, ...],
          summaries: list[dict[str, Any]],
          elapsed_s: float, fresh_sim_s: float, resumed: int) -> dict:
    """The dataset card; ``elapsed_s`` and ``fresh_sim_s`` are this run's (``resumed`` episodes
    came from an earlier run's summaries)."""
    config = ExpertPlannerConfig()
    summaries = sorted(summaries, key=lambda s: s["index"])
    kept = [s for s in summaries if not s["fell"]]
    dropped = [s for s in summaries if s["fell"]]
    distances = {}
    for s in kept:
        for name, values in s.pop("zmp").items():
            distances.setdefault(name, []).append(values)
    zmp_card = {name: _distance_summary(np.concatenate(chunks))
                for name, chunks in distances.items()}
    sim_s = sum(_simulated_s(s) for s in summaries)
    episode_wall_s = sum(s["wall_s"] for s in summaries)
    return {
        "name": f"vaeloco expert trot, {robot}",
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        "parameters": {
            "robot": robot, "minutes": minutes, "workers": workers, "seed": seed,
            "episode_s": episode_s, "resample_s": resample_s, "rate_hz": CONTROL_RATE_HZ,
            "command_ranges": {k: list(v) for k, v in COMMAND_RANGES.items()},
            "gait": {"swing_s": swings_s[0], "stance_s": stances_s[0],
                     "step_height_m": config.step_height_m, "swings_s": list(swings_s),
                     "stances_s": list(stances_s)},
            "planner": dataclasses.asdict(config),
            "wbc_swing_kp": DATASET_WBC_SWING_KP,
            "wbc_joint_reference": WBC_JOINT_REFERENCE,
            "fall": "base height < 0.3 m, or a body other than a foot touching the ground",
            "start": ("each episode starts standing; the planner walks its first gait cycle "
                      f"({config.start_stance_s + 2 * (config.swing_s + config.stance_s):.3f} "
                      "s) in place whatever the command, then follows it (rate limited)"),
        },
        "counts": {
            "episodes_planned": len(summaries), "episodes_kept": len(kept),
            "episodes_dropped": len(dropped), "ticks": int(sum(s["ticks"] for s in kept)),
            "minutes_kept": sum(s["ticks"] for s in kept) * TICK_S / 60.0,
        },
        "episodes": kept,
        "dropped": [{"index": s["index"], "seed": s["seed"], "fell_at_s": s["fell_at_s"],
                     "reason": s["reason"], "commands": s["commands"]} for s in dropped],
        "zmp_support_line_distance_m": {
            "note": ("signed distance of the ZMP to the line between the two stance feet in "
                     "planned two-foot stance (positive towards the base's forward axis); "
                     "executed_*: from the recorded states (centroidal = full centroidal "
                     "dynamics, equal to the CoP by physics; com_only = without the angular "
                     "momentum), planned_centroidal: of the plans' current-tick references"),
            **zmp_card},
        "speed": {
            "sim_s": sim_s, "wall_s": elapsed_s, "episodes_resumed": resumed,
            "sim_s_per_wall_s_per_worker": sim_s / episode_wall_s if episode_wall_s else None,
            "sim_s_per_wall_s_overall": (fresh_sim_s / elapsed_s
                                         if elapsed_s and fresh_sim_s else None),
        },
    }


def _gait_text(gait: dict[str, Any]) -> str:
    swings_s = gait.get("swings_s", [gait["swing_s"]])
    stances_s = gait.get("stances_s", [gait["stance_s"]] * len(swings_s))
    if len(swings_s) == 1:
        return f"swing {swings_s[0]} s, full stance {stances_s[0]} s"
    swings = "swings " + ", ".join(f"{v}" for v in swings_s) + " s"
    if len(set(stances_s)) == 1:
        return f"{swings} (one per episode in turn), full stance {stances_s[0]} s"
    return (f"{swings} with full stances " + ", ".join(f"{v}" for v in stances_s)
            + " s (one pair per episode in turn)")


def dataset_info(path: Path) -> str:
    """A human-readable summary of a dataset card (``path``: the folder or its json)."""
    path = Path(path)
    card_path = path / CARD_NAME if path.is_dir() else path
    card = json.loads(card_path.read_text())
    p, c, speed = card["parameters"], card["counts"], card["speed"]
    gait = p["gait"]
    lines = [
        f"{card['name']}  ({card_path})",
        f"  created {card['created']}, seed {p['seed']}, {p['workers']} worker(s)",
        f"  gait: {_gait_text(gait)}, step height {gait['step_height_m']} m; commands resampled "
        f"every {p['resample_s']} s from "
        + ", ".join(f"{k} {v}" for k, v in p["command_ranges"].items()),
        f"  episodes: {c['episodes_kept']} kept of {c['episodes_planned']} "
        f"({c['minutes_kept']:.2f} min, {c['ticks']} ticks at {p['rate_hz']:.0f} Hz), "
        f"{c['episodes_dropped']} dropped",
    ]
    for d in card["dropped"]:
        lines.append(f"    dropped #{d['index']} (seed {d['seed']}): fell at "
                     f"{d['fell_at_s']:.2f} s, {d['reason']}")
    episodes = card["episodes"]
    if episodes:
        def mean_of(key: str) -> float:
            values = [e[key] for e in episodes if e.get(key) is not None]
            return float(np.mean(values)) if values else float("nan")

        lines.append(f"  gait measured (mean of episode medians): swing "
                     f"{mean_of('swing_median_s'):.4f} s, full stance "
                     f"{mean_of('full_stance_median_s'):.4f} s, apex clearance "
                     f"{mean_of('apex_clearance_median_m'):.3f} m")
        lines.append(f"  twist tracking error (mean): {mean_of('twist_error_linear_mps'):.3f} "
                     f"m/s, {mean_of('twist_error_yaw_radps'):.3f} rad/s")
    lines.append("  ZMP to support line [mm] (p5 / p50 / p95, n):")
    for name, stats in card["zmp_support_line_distance_m"].items():
        if name == "note" or not stats.get("n"):
            continue
        lines.append(f"    {name:22s} {1e3 * stats['p5']:7.2f} {1e3 * stats['p50']:7.2f} "
                     f"{1e3 * stats['p95']:7.2f}  ({stats['n']})")
    per_worker = speed.get("sim_s_per_wall_s_per_worker")
    lines.append(f"  speed: {per_worker:.2f} sim-s per wall-s per worker, "
                 f"{speed['wall_s']:.0f} s wall" if per_worker else "  speed: n/a")
    return "\n".join(lines)

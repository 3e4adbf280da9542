"""The monitor's experiments (paper §V-H, §V-I), in one process, lockstep
(:func:`vaeloco.loops.walk_loop`: sim, planner, WBC, operator and monitor cores).

``push``: the range of rejectable pushes. The robot walks in place at a constant swing duration,
is pushed sideways (world y) for 0.1 s, and survives if it has not fallen ``observe_s`` after
the push (fall: base below 0.3 m or a body other than a foot on the ground). Three policies as in
the paper's rejectable-disturbance figure: constant swing 313 ms, constant 250 ms, and reactive
from 250 ms (the monitor halves the swing for 1.5 s when the ELBO crosses its threshold).
Each force is tried ``trials`` times at different gait phases (push times); the largest push
survived by a policy is the largest force of the sweep all of whose trials it survived. Every
trial also records whether and when the monitor detected the push (latency from the push's
onset to the ``start`` event) and the peak lateral base velocity (the paper's disturbance size).

``transfer``: ANYmal C with the ANYmal B model, no retraining (torques in the features are
divided by each robot's torque limit). Both robots walk nominally; the monitor records KL and
reconstruction samples on each, and scipy's Mann-Whitney U test compares the distributions.

Planner: ``planner="vae"`` (the paper's, the default) or ``"expert"`` (the model-based trot
planner); the monitor (and its ELBO) is the same whoever plans.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from vaeloco.loops import WalkConfig, walk_loop
from vaeloco.services.monitor.core import MonitorConfig
from vaeloco.shared.clock import CONTROL_RATE_HZ
from vaeloco.shared.model_paths import DEFAULT_MODEL

PUSH_DURATION_S = 0.1  # ours: a kick, short against a step (0.25 s swing)
DETECTION_WINDOW_S = 0.05  # ours: detected within a fifth of a 0.25 s swing, in time to respond


@dataclass(frozen=True)
class Policy:
    name: str
    swing_s: float
    respond: bool


POLICIES = (Policy("constant 313 ms", 0.3125, False), Policy("constant 250 ms", 0.25, False),
            Policy("reactive from 250 ms", 0.25, True))


def push_trial(force_n: float, swing_s: float | None = None, respond: bool = False,
               planner: str = "vae", robot: str = "anymal_b", push_at_s: float = 3.0,
               observe_s: float = 3.0, threshold: float | None = None,
               model_path: Path = DEFAULT_MODEL, seed: int = 0,
               direction: tuple[float, float, float] = (0.0, 1.0, 0.0)) -> dict[str, Any]:
    """Walk in place, push for 0.1 s at ``push_at_s``, watch ``observe_s``; what happened."""
    monitor = MonitorConfig(model_path=model_path, threshold=threshold, respond=respond)
    loop = walk_loop(WalkConfig(robot=robot, planner=planner, seed=seed, monitor=monitor,
                               swing_s=swing_s))
    push_tick = round(push_at_s * CONTROL_RATE_HZ)
    end_tick = push_tick + round(observe_s * CONTROL_RATE_HZ)
    onset_k: int | None = None
    pre_max = 0.0
    post_max = 0.0
    detect_k: int | None = None
    early_events = 0
    peak_vy = 0.0
    swings: list[float] = []
    fell = None
    for i in range(end_tick):
        if i == push_tick and force_n > 0.0:
            onset_k = loop.state.k  # the force acts from this state's tick on
            loop.push(force_n * np.asarray(direction, dtype=float), PUSH_DURATION_S,
                      fall_test=True)  # the sweep looks for the largest survived
        record = loop.step()
        sample, event = record.monitor.sample, record.monitor.event
        after = onset_k is not None or i >= push_tick
        if sample is not None and sample.armed:
            if after:
                post_max = max(post_max, sample.elbo)
            else:
                pre_max = max(pre_max, sample.elbo)
        if event is not None and event.kind == "start":
            if not after:
                early_events += 1
            elif detect_k is None:
                detect_k = event.k
        if after:
            peak_vy = max(peak_vy, abs(float(record.state.base_twist_base[1])))
            swings.append(record.gait.swing_s)
        if record.fell is not None:
            fell = {"t_s": float(record.state.t), "reason": record.fell, "before_push": not after}
            break
    onset = push_tick if onset_k is None else onset_k
    latency_ms = None if detect_k is None else 1e3 * (detect_k - onset) / CONTROL_RATE_HZ
    return {
        "force_n": force_n, "swing_s": loop.gait0.swing_s,
        "respond": respond, "planner": planner, "robot": robot, "push_at_s": push_at_s,
        "seed": seed, "threshold": loop.monitor.threshold,
        "threshold_source": loop.monitor.threshold_source,
        "pre_push_max_elbo": pre_max, "post_push_max_elbo": post_max,
        "events_before_push": early_events,
        "detected": detect_k is not None, "detect_latency_ms": latency_ms,
        "detected_within_50ms": latency_ms is not None and latency_ms <= 1e3 * DETECTION_WINDOW_S,
        "overrides": loop.overrides, "min_swing_s": min(swings) if swings else None,
        "peak_lateral_velocity_mps": peak_vy, "fell": fell, "survived": fell is None,
    }


def push_experiment(forces_n: list[float], trials: int = 3, planner: str = "vae",
                    robot: str = "anymal_b", model_path: Path = DEFAULT_MODEL,
                    policies: tuple[Policy, ...] = POLICIES, observe_s: float = 3.0,
                    out: Path | None = None, plot: Path | None = None,
                    progress: bool = True) -> dict[str, Any]:
    """Sweep pushes for each policy; largest push survived per policy, optional JSON and PNG."""
    rows: list[dict[str, Any]] = []
    bar = tqdm(total=len(policies) * len(forces_n) * trials, desc="pushes", disable=not progress)
    for policy in policies:
        for force in forces_n:
            for trial in range(trials):
                # Trials differ in the gait phase at the push: 3.0 s, then a third of a step on.
                push_at = 3.0 + trial * policy.swing_s / max(trials, 1)
                row = push_trial(force, policy.swing_s, policy.respond, planner, robot,
                                 push_at, observe_s, model_path=model_path, seed=trial)
                row.update(policy=policy.name, trial=trial)
                if row["fell"] is not None and row["fell"]["before_push"]:
                    raise RuntimeError(f"the robot fell before the push ({policy.name}, "
                                       f"{planner} planner: {row['fell']['reason']}): it does "
                                       "not walk at this swing")
                rows.append(row)
                bar.update(1)
    bar.close()
    summary = {}
    for policy in policies:
        mine = [r for r in rows if r["policy"] == policy.name]
        survived = [f for f in forces_n if all(r["survived"] for r in mine if r["force_n"] == f)]
        summary[policy.name] = {
            "largest_push_survived_n": max(survived) if survived else None,
            "survival_by_force": {f"{f:g}": float(np.mean([r["survived"] for r in mine
                                                          if r["force_n"] == f]))
                                  for f in forces_n}}
    result = {"planner": planner, "robot": robot, "trials": trials, "forces_n": forces_n,
              "push_duration_s": PUSH_DURATION_S, "observe_s": observe_s,
              "summary": summary, "trials_detail": rows}
    if out is not None:
        Path(out).write_text(json.dumps(result, indent=2, default=float) + "\n")
    if plot is not None:
        plot_push(result, Path(plot))
    return result


def plot_push(result: dict[str, Any], path: Path) -> None:
    """Survival rate against push size (and the peak lateral base velocity) per policy."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_force, ax_vel) = plt.subplots(1, 2, figsize=(11, 4))
    for name, summary in result["summary"].items():
        forces = [float(f) for f in summary["survival_by_force"]]
        rates = list(summary["survival_by_force"].values())
        best = summary["largest_push_survived_n"]
        ax_force.plot(forces, rates, marker="o", label=f"{name} (largest survived: {best} N)")
        rows = [r for r in result["trials_detail"] if r["policy"] == name]
        ax_vel.scatter([r["peak_lateral_velocity_mps"] for r in rows],
                       [1.0 if r["survived"] else 0.0 for r in rows], label=name, alpha=0.6)
    ax_force.set(xlabel="lateral push for 0.1 s [N]", ylabel="trials survived",
                 title=f"rejectable pushes ({result['planner']} planner, {result['robot']})")
    ax_vel.set(xlabel="peak lateral base velocity [m/s]", ylabel="survived (1) / fell (0)")
    ax_force.legend()
    ax_vel.legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def transfer_experiment(samples: int = 25_000, planner: str = "vae",
                        model_path: Path = DEFAULT_MODEL, swing_s: float | None = None,
                        seed: int = 0, out: Path | None = None,
                        progress: bool = True) -> dict[str, Any]:
    """KL and reconstruction samples on ANYmal B and C with one (B) model; Mann-Whitney U."""
    from scipy.stats import mannwhitneyu

    from vaeloco.calibrate import nominal_walk, summary

    monitor = MonitorConfig(model_path=model_path, threshold=1e12, respond=False)
    values: dict[str, dict[str, np.ndarray]] = {}
    walks: dict[str, Any] = {}
    for robot in ("anymal_b", "anymal_c"):
        loop = walk_loop(WalkConfig(robot=robot, planner=planner, seed=seed, monitor=monitor,
                                   swing_s=swing_s))
        # Samples come every `every_ticks`, after the window and warm-up (~1.4 s).
        seconds = samples * monitor.every_ticks / CONTROL_RATE_HZ + 2.0
        walk = nominal_walk(loop, seconds, seed, "random", progress=progress,
                            desc=f"{robot} ({planner})")
        if walk["fell"] is not None:
            raise RuntimeError(f"{robot} fell at {walk['fell']['t_s']:.2f} s with the {planner} "
                               f"planner: {walk['fell']['reason']}")
        values[robot] = {name: walk[name][:samples] for name in ("kl", "recon", "elbo")}
        walks[robot] = {name: summary(values[robot][name]) for name in ("kl", "recon", "elbo")}
    tests = {}
    for name in ("kl", "recon"):
        u, p = mannwhitneyu(values["anymal_b"][name], values["anymal_c"][name],
                            alternative="two-sided")
        tests[name] = {"U": float(u), "p": float(p),
                       "median_b": float(np.median(values["anymal_b"][name])),
                       "median_c": float(np.median(values["anymal_c"][name])),
                       "n_b": int(values["anymal_b"][name].size),
                       "n_c": int(values["anymal_c"][name].size)}
    result = {"planner": planner, "model": str(Path(model_path).name), "samples": samples,
              "seed": seed, "stats": walks, "mann_whitney_u": tests}
    if out is not None:
        Path(out).write_text(json.dumps(result, indent=2) + "\n")
    return result

"""The cadence changed in mid-swing (paper §I: "we can accelerate the cadence of the swing feet
from four steps a second at take off to eight at touch down within the duration of a single
footstep"), measured in the sim against its ideal.

One in-process lockstep run (the VAE planner, :class:`vaeloco.evaluate.Run`): a trot at the
dataset's gait, then swing ``from_swing_s``; once a foot has been in the air for half of it the
operator is asked for ``to_swing_s``. From the robot's contacts: every swing's take-off and
touch-down; for the swing in the air at the request (the *changed* swing) its duration against
three references: the ideal (the rest of the swing at the new cadence, as if the change were
instantaneous), the drive's (the phase integrated at the effective cadence, which the operator
ramps at its rate limit) and the plan's (when the planner's contact for that foot turns to
stance), and the step rate (1 / the drive's swing) at its take-off and its touch-down; the swings
after it against the new command. The curve: commanded and effective step rate over time, each
measured swing as a point at its touch-down, and the contact schedule.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from vaeloco import gait_metrics  # noqa: E402
from vaeloco.evaluate import EvaluationConfig, Run, advance_to_mid_swing  # noqa: E402
from vaeloco.paper.results import write_results  # noqa: E402
from vaeloco.shared.clock import TICK_S  # noqa: E402
from vaeloco.shared.model_paths import DEFAULT_MODEL, path_for_results  # noqa: E402

PAPER = {"steps_per_s_at_take_off": 4.0, "steps_per_s_at_touch_down": 8.0}  # §I
LEGS = ("LF", "RF", "LH", "RH")


@dataclass(frozen=True)
class MidSwingConfig:
    from_swing_s: float = 0.25  # four steps a second (§I)
    to_swing_s: float = 0.125  # eight (§I)
    settle_s: float = 2.0  # at from_swing_s before the mid-swing request
    after_s: float = 2.0  # after it
    recipe: str = "quadrature"
    robot: str = "anymal_b"

    @classmethod
    def quick(cls) -> MidSwingConfig:
        return cls(settle_s=1.5, after_s=1.0)


def swings_s(contact: np.ndarray, t_s: np.ndarray) -> list[dict[str, Any]]:
    """Every complete swing: leg, take-off and touch-down time [s], duration [s]."""
    out = []
    for leg, start, end in gait_metrics.swing_runs(contact):
        duration = (end - start) * TICK_S
        if duration >= gait_metrics.MIN_SWING_S:
            out.append({"leg": LEGS[leg], "take_off_s": float(t_s[start]),
                        "touch_down_s": float(t_s[end]), "duration_s": duration})
    return sorted(out, key=lambda s: s["take_off_s"])


def mid_swing(model_path: Path = DEFAULT_MODEL, config: MidSwingConfig | None = None) -> dict:
    """The run, the changed swing against its ideal, and the swings after it."""
    config = config or MidSwingConfig()
    run = Run(Path(model_path), EvaluationConfig(robot=config.robot, recipe=config.recipe))
    run.loop.request(swing_s=config.from_swing_s)
    run.advance(config.settle_s)
    start_s = run.t_s - 1.0  # one second of the old cadence in the figure
    advance_to_mid_swing(run, config.from_swing_s)
    requested_at_s = run.t_s
    run.loop.request(swing_s=config.to_swing_s)
    run.advance(config.after_s)
    data = run.trace.arrays(since_s=start_s)
    t_s, effective_swing_s = data["t"], data["swing_s"]
    all_swings = swings_s(data["contact"], t_s)
    in_air = [s for s in all_swings if s["take_off_s"] < requested_at_s < s["touch_down_s"]]
    changed = None
    if in_air:
        swing = in_air[0]

        def rate_at(time_s: float) -> float:
            return float(1.0 / effective_swing_s[np.searchsorted(t_s, time_s)])

        elapsed_s = requested_at_s - swing["take_off_s"]
        ideal_s = elapsed_s + max(0.0, 1.0 - elapsed_s / config.from_swing_s) * config.to_swing_s
        # the drive: one swing of phase at 1 / effective swing per second, from the take-off
        from_take_off = t_s >= swing["take_off_s"]
        swings_done = np.cumsum(TICK_S / effective_swing_s[from_take_off])
        drive_s = TICK_S * (int(np.searchsorted(swings_done, 1.0)) + 1)
        leg = LEGS.index(swing["leg"])
        planned_down = np.flatnonzero((t_s > requested_at_s) & data["planned_contact"][:, leg])
        planned_s = (float(t_s[planned_down[0]]) - swing["take_off_s"] if planned_down.size
                     else math.nan)
        changed = {**swing, "elapsed_at_request_s": elapsed_s, "ideal_duration_s": ideal_s,
                   "drive_duration_s": drive_s, "planned_duration_s": planned_s,
                   "error": swing["duration_s"] / ideal_s - 1.0,
                   "error_to_drive": swing["duration_s"] / drive_s - 1.0,
                   "steps_per_s_at_take_off": rate_at(swing["take_off_s"]),
                   "steps_per_s_at_touch_down": rate_at(swing["touch_down_s"])}
    after = [s["duration_s"] for s in all_swings if s["take_off_s"] > requested_at_s + 0.25]
    after_median = float(np.median(after)) if after else math.nan
    effective_at = t_s[np.flatnonzero(effective_swing_s <= config.to_swing_s + 1e-9)]
    return {"model": path_for_results(model_path), "config": asdict(config), "paper": PAPER,
            "requested_at_s": requested_at_s, "fell": run.fell, "changed_swing": changed,
            "effective_swing_reached_s": (float(effective_at[0] - requested_at_s)
                                          if effective_at.size else None),
            "swings_after": {"count": len(after), "median_s": after_median,
                             "error": after_median / config.to_swing_s - 1.0},
            "swings": all_swings,
            "trace": {"t_s": t_s.tolist(), "effective_swing_s": effective_swing_s.tolist(),
                      "contact": data["contact"].astype(bool).tolist()}}


def plot(result: dict[str, Any], path: Path) -> None:
    trace, config = result["trace"], result["config"]
    t0 = result["requested_at_s"]
    t = np.asarray(trace["t_s"]) - t0
    fig, (rate_ax, schedule_ax) = plt.subplots(2, 1, figsize=(10, 6), sharex=True,
                                                constrained_layout=True,
                                                gridspec_kw={"height_ratios": [2, 1]})
    commanded = np.where(t < 0, 1.0 / config["from_swing_s"], 1.0 / config["to_swing_s"])
    rate_ax.step(t, commanded, where="post", color="tab:blue", linestyle="--",
                 label="commanded (ideal: instantaneous)")
    rate_ax.plot(t, 1.0 / np.asarray(trace["effective_swing_s"]), color="tab:blue",
                 label="the drive's (operator ramp)")
    for swing in result["swings"]:
        rate_ax.plot(swing["touch_down_s"] - t0, 1.0 / swing["duration_s"], "o", color="black",
                     markersize=4)
    rate_ax.plot([], [], "o", color="black", markersize=4, label="measured swing (at touch-down)")
    changed = result["changed_swing"]
    if changed is not None:
        rate_ax.plot(changed["touch_down_s"] - t0, 1.0 / changed["duration_s"], "o",
                     color="tab:red", markersize=8, label=f"the changed swing ({changed['leg']})")
        take_off = changed["take_off_s"] - t0
        for key, marker, label in (("ideal_duration_s", "x", "its ideal (instantaneous)"),
                                   ("drive_duration_s", "+", "the drive's"),
                                   ("planned_duration_s", "^", "the plan's")):
            if math.isfinite(changed[key]):
                rate_ax.plot(take_off + changed[key], 1.0 / changed[key], marker,
                             color="tab:red", markersize=8, label=label)
    rate_ax.set_ylabel("steps per second (1 / swing)")
    rate_ax.legend(fontsize=8, loc="upper left")
    rate_ax.grid(alpha=0.3)
    contact = np.asarray(trace["contact"])
    for leg in range(contact.shape[1]):
        in_air = ~contact[:, leg]
        schedule_ax.fill_between(t, leg - 0.4, leg + 0.4, where=in_air, color="tab:orange",
                                 step="post")
    schedule_ax.set_yticks(range(len(LEGS)), LEGS)
    schedule_ax.axvline(0.0, color="tab:red", linewidth=0.8)
    schedule_ax.set_xlabel("time from the mid-swing request [s]")
    schedule_ax.set_ylabel("in the air")
    fig.suptitle(f"Cadence changed in mid-swing: {config['from_swing_s']:g} → "
                 f"{config['to_swing_s']:g} s ({config['recipe']} recipe)")
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write(result: dict[str, Any], out_dir: Path) -> Path:
    """The figure (from the whole trace) and the numbers (without it)."""
    numbers = {key: value for key, value in result.items() if key != "trace"}
    return write_results(out_dir, "mid_swing", numbers, lambda _numbers, path: plot(result, path))

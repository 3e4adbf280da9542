"""``vaeloco report RUN.mcap``: the plots a legged-robotics engineer looks at after a run.

Everything is measured from the recorded ``sim/state`` stream (contact flags from the foot
forces, the base twist), set against what was commanded (``operator/gait``, the effective gait
the planner followed); the latent comes from ``planner/latent`` when the VAE planned. Writes,
into the output folder:

- ``gait_diagram.png``: the contact schedule of the four feet (black = in contact, as in the
  paper's figures), over the whole run and over a 4 s window in its middle;
- ``durations.png``: every measured swing and full-support phase against the commanded swing_s
  and stance_s;
- ``twist.png``: the measured base twist (vx, vy, wz, base frame) against the command;
- ``latent.png``: z[drive] and z[trot] over time and as a phase portrait (VAE runs only);
- ``summary.json``: the numbers behind them.

Gait messages carry no robot time: each is placed at the robot time of the state that was
recorded closest to it (the recorder's receive clock is common to both).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from vaeloco import (
    gait_metrics,  # noqa: E402
    log,  # noqa: E402
)
from vaeloco.shared.clock import TICK_S  # noqa: E402
from vaeloco.shared.robots import LEGS  # noqa: E402

DT_S = TICK_S  # one control tick [s]
GAIT_FIELDS = ("swing_s", "stance_s", "amplitude", "vx", "vy", "wz")


@dataclass
class RunData:
    """A run's measured states, its effective gait per state, and the planner's latent."""

    robot: str
    states: Any  # vaeloco.shared.episodes.Episode
    gait: dict[str, np.ndarray]  # field -> (T,) effective value at each state
    latent_t_s: np.ndarray  # (L,) robot time of each latent sample
    latent_drive: np.ndarray  # (L,) z[drive_dim]
    latent_trot: np.ndarray  # (L,) z[trot_dim] (NaN without a trot dim)
    drive_signal: np.ndarray  # (L,) A sin^3(phi) written into z[drive_dim]


def load_run(path: Path) -> RunData:
    """Read what the report needs from a vaeloco MCAP log."""
    run = log.load(path, topics=["sim/state", "operator/gait", "planner/latent"])
    if "sim/state" not in run:
        raise ValueError(f"{path}: no vaeloco sim/state channel")
    states = run.states()
    if states.ticks < 2:
        raise ValueError(f"{path}: fewer than two states recorded")
    t_s = states["t"]
    gait = {name: np.full(len(t_s), np.nan) for name in GAIT_FIELDS}
    if "operator/gait" in run:
        gait_channel = run["operator/gait"]
        # Each state takes the last gait received before it.
        index = np.searchsorted(gait_channel.log_time_ns, run["sim/state"].log_time_ns,
                                side="right") - 1
        for name in GAIT_FIELDS:
            values = gait_channel[name]
            gait[name] = np.where(index >= 0, values[np.clip(index, 0, None)], np.nan)
    empty = np.zeros(0)
    if "planner/latent" not in run:
        return RunData(run.robot, states, gait, empty, empty, empty, empty)
    latent = run["planner/latent"]
    k0 = int(states["k"][0])
    latent_t = t_s[0] + (latent["k"] - k0) * DT_S
    rows = np.arange(len(latent))
    z = latent["z"]
    drive = z[rows, latent["drive_dim"]]
    trot_dim = latent["trot_dim"]
    trot = np.where(trot_dim >= 0, z[rows, np.clip(trot_dim, 0, None)], np.nan)
    return RunData(run.robot, states, gait, latent_t, drive, trot,
                   np.asarray(latent["drive"], dtype=float))


def _phases(contact: np.ndarray) -> tuple[list[tuple[float, float]], list[tuple[float, float]]]:
    """(start index, duration s) of each measured swing and each full-support phase."""
    swings = [(a, (b - a) * DT_S) for _, a, b in gait_metrics.swing_runs(contact)
              if (b - a) * DT_S >= 0.05]
    full = [(a, (b - a) * DT_S) for a, b in gait_metrics.full_stance_runs(contact)]
    return sorted(swings), full


def summarize_run(run: RunData) -> dict[str, Any]:
    """The numbers: per commanded swing_s held long enough for a swing to start in it, the
    measured swing and full-support medians; the
    twist tracking errors; the base height range; the latent range."""
    ep = run.states
    contact, t_s = ep["contact"], ep["t"]
    swings, full = _phases(contact)
    out: dict[str, Any] = {
        "robot": run.robot, "duration_s": float(t_s[-1] - t_s[0]), "states": int(ep.ticks),
        "base_height_m": {"min": float(ep["base_pos_world"][:, 2].min()),
                          "max": float(ep["base_pos_world"][:, 2].max())},
        "swings": len(swings), "full_support_phases": len(full), "by_commanded_swing": [],
    }
    swing_cmd = run.gait["swing_s"]
    if np.isfinite(swing_cmd).any():
        for value in np.unique(np.round(swing_cmd[np.isfinite(swing_cmd)], 4)):
            measured = [d for a, d in swings if abs(swing_cmd[a] - value) < 1e-4]
            stance = [d for a, d in full if abs(swing_cmd[a] - value) < 1e-4]
            if not measured:  # a value the operator's rate limit only passed through
                continue
            out["by_commanded_swing"].append({
                "swing_s": float(value), "measured_swing_median_s": float(np.median(measured)),
                "swings": len(measured),
                "full_support_median_s": float(np.median(stance)) if stance else None})
        command = np.column_stack([np.nan_to_num(run.gait[n]) for n in ("vx", "vy", "wz")])
        lin, ang = gait_metrics.twist_tracking_errors(t_s, ep["base_twist_base"], command,
                                                        settle_s=1.0)
        out["twist_error"] = {"linear_mps_per_command": np.round(lin, 4).tolist(),
                              "yaw_radps_per_command": np.round(ang, 4).tolist()}
    if run.latent_t_s.size:
        out["latent"] = {"samples": int(run.latent_t_s.size),
                         "drive_range": [float(run.latent_drive.min()),
                                         float(run.latent_drive.max())]}
    return out


def _gait_diagram(run: RunData, out: Path) -> None:
    ep = run.states
    t_s, contact = ep["t"], ep["contact"] > 0.5
    mid = 0.5 * (t_s[0] + t_s[-1])
    windows = [(t_s[0], t_s[-1], "whole run"), (mid - 2.0, mid + 2.0, "4 s in the middle")]
    fig, axes = plt.subplots(2, 1, figsize=(11, 4.5), constrained_layout=True)
    for ax, (a, b, title) in zip(axes, windows, strict=True):
        m = (t_s >= a) & (t_s <= b)
        for i in range(4):
            ax.fill_between(t_s[m], i + 0.1, i + 0.9, where=contact[m, i], step="post",
                            color="black", linewidth=0)
        ax.set_yticks(np.arange(4) + 0.5, LEGS)
        ax.set_ylim(0, 4)
        ax.invert_yaxis()
        ax.set_xlim(max(a, t_s[0]), min(b, t_s[-1]))
        ax.set_title(f"measured contact (black: in contact), {title}")
    axes[-1].set_xlabel("robot time [s]")
    fig.savefig(out / "gait_diagram.png", dpi=120)
    plt.close(fig)


def _durations(run: RunData, out: Path) -> None:
    ep = run.states
    t_s = ep["t"]
    swings, full = _phases(ep["contact"])
    fig, axes = plt.subplots(2, 1, figsize=(11, 6), sharex=True, constrained_layout=True)
    axes[0].plot(t_s, run.gait["swing_s"], color="tab:blue", label="commanded swing_s")
    axes[0].plot([t_s[a] for a, _ in swings], [d for _, d in swings], ".", color="black",
                 label="measured swing (contact forces)")
    axes[0].set_ylabel("swing [s]")
    axes[1].plot(t_s, run.gait["stance_s"], color="tab:orange", label="commanded stance_s")
    axes[1].plot([t_s[a] for a, _ in full], [d for _, d in full], ".", color="black",
                 label="measured full support")
    axes[1].set_ylabel("full support [s]")
    axes[1].set_xlabel("robot time [s]")
    for ax in axes:
        ax.legend(loc="upper right")
        ax.grid(alpha=0.3)
    fig.savefig(out / "durations.png", dpi=120)
    plt.close(fig)


def _twist(run: RunData, out: Path) -> None:
    ep = run.states
    t_s, twist = ep["t"], ep["base_twist_base"]
    fig, axes = plt.subplots(3, 1, figsize=(11, 7), sharex=True, constrained_layout=True)
    for ax, (col, name, unit) in zip(axes, [(0, "vx", "m/s"), (1, "vy", "m/s"),
                                            (5, "wz", "rad/s")], strict=True):
        ax.plot(t_s, twist[:, col], color="0.6", linewidth=0.6, label="measured")
        kernel = np.ones(160) / 160  # 0.4 s mean: the trot's own oscillation removed
        if len(t_s) > len(kernel):
            ax.plot(t_s, np.convolve(twist[:, col], kernel, mode="same"), color="black",
                    label="measured, 0.4 s mean")
        ax.plot(t_s, run.gait[name], color="tab:red", label="commanded")
        ax.set_ylabel(f"{name} [{unit}]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right")
    axes[-1].set_xlabel("robot time [s]")
    fig.savefig(out / "twist.png", dpi=120)
    plt.close(fig)


def _latent(run: RunData, out: Path) -> None:
    fig, (ax_t, ax_p) = plt.subplots(1, 2, figsize=(12, 4),
                                     gridspec_kw={"width_ratios": [2.5, 1]},
                                     constrained_layout=True)
    ax_t.plot(run.latent_t_s, run.latent_drive, label="z[drive] (low-passed)")
    ax_t.plot(run.latent_t_s, run.drive_signal, "--", linewidth=0.8, label="drive A sin³φ")
    if np.isfinite(run.latent_trot).any():
        ax_t.plot(run.latent_t_s, run.latent_trot, label="z[trot]")
        ax_p.plot(run.latent_drive, run.latent_trot, linewidth=0.5)
    ax_p.set_xlabel("z[drive]")
    ax_p.set_ylabel("z[trot]")
    ax_p.set_title("phase portrait")
    ax_t.set_xlabel("robot time [s]")
    ax_t.legend(loc="upper right")
    ax_t.grid(alpha=0.3)
    fig.savefig(out / "latent.png", dpi=120)
    plt.close(fig)


def report(path: Path, out_dir: Path | None = None) -> tuple[Path, dict[str, Any]]:
    """Write the plots and summary of ``path`` into ``out_dir`` (default: beside the log)."""
    run = load_run(path)
    out = out_dir or path.with_suffix("")
    out.mkdir(parents=True, exist_ok=True)
    _gait_diagram(run, out)
    _durations(run, out)
    _twist(run, out)
    if run.latent_t_s.size:
        _latent(run, out)
    summary = summarize_run(run)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return out, summary

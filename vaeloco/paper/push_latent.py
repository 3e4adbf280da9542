"""The latent trajectory during a push (paper §V-H, Fig. 11): the encoder's gait dims, the ELBO
against its threshold and the contact schedule around a shove, with and without the reactive
cadence (the monitor halving the swing for 1.5 s when the ELBO crosses its threshold).

The VAE planner walks in place at swing 250 ms (the paper's), is pushed sideways for 0.1 s,
and the whole system runs in one process in lockstep (:func:`vaeloco.loops.walk_loop`). The
paper: the push drives the ELBO over its threshold, the cadence rises 250 → 125 ms, and the robot
recovers in three to four steps.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from vaeloco.experiment import PUSH_DURATION_S  # noqa: E402
from vaeloco.loops import WalkConfig, walk_loop  # noqa: E402
from vaeloco.paper.results import write_results  # noqa: E402
from vaeloco.services.monitor.core import MonitorConfig  # noqa: E402
from vaeloco.shared.clock import ticks_in  # noqa: E402
from vaeloco.shared.model_paths import DEFAULT_MODEL, path_for_results  # noqa: E402
from vaeloco.shared.robots import LEGS  # noqa: E402

PAPER = {"threshold": 11.0, "swing_ms": [250.0, 125.0], "recovery_steps": [3, 4]}


def push_run(force_n: float, respond: bool, push_at_s: float, after_s: float,
             model_path: Path = DEFAULT_MODEL, robot: str = "anymal_b") -> dict[str, Any]:
    """One run: walking in place at 250 ms, pushed along world y at ``push_at_s``."""
    monitor = MonitorConfig(model_path=model_path, respond=respond)
    loop = walk_loop(WalkConfig(robot=robot, monitor=monitor, swing_s=0.25))
    latent = loop.planner.latent
    trace: dict[str, list] = {name: [] for name in (
        "t_s", "drive_z", "trot_z", "contact", "swing_s", "height_m", "elbo_t_s", "elbo",
        "disturbed")}
    fell = None
    for i in range(ticks_in(push_at_s + after_s)):
        if i == ticks_in(push_at_s):
            loop.push(np.array([0.0, force_n, 0.0]), PUSH_DURATION_S, fall_test=True)
        tick = loop.step()
        encoded = loop.planner.last_z_encoded
        trace["t_s"].append(float(tick.state.t))
        trace["drive_z"].append(math.nan if encoded is None else float(encoded[latent.drive_dim]))
        trace["trot_z"].append(math.nan if encoded is None else float(encoded[latent.trot_dim]))
        trace["contact"].append([float(c) for c in tick.state.contact])
        trace["swing_s"].append(float(tick.gait.swing_s))
        trace["height_m"].append(float(tick.state.base_pos_world[2]))
        elbo = tick.monitor.elbo if tick.monitor is not None else None
        if elbo is not None:
            trace["elbo_t_s"].append(float(tick.state.t))
            trace["elbo"].append(float(elbo.elbo))
            trace["disturbed"].append(bool(elbo.disturbed))
        if tick.fell:
            fell = tick.fell
            break
    elbo = np.asarray(trace["elbo"])
    elbo_t = np.asarray(trace["elbo_t_s"])
    after = elbo_t >= push_at_s
    before = (elbo_t < push_at_s) & (elbo_t > push_at_s - 2.0)
    return {"force_n": force_n, "respond": respond, "push_at_s": push_at_s,
            "threshold": float(loop.monitor.threshold), "fell": fell,
            "elbo_before_max": float(elbo[before].max()) if before.any() else None,
            "elbo_after_max": float(elbo[after].max()) if after.any() else None,
            "disturbed_after": bool(np.asarray(trace["disturbed"])[after].any()),
            "min_swing_s": float(min(trace["swing_s"])), "trace": trace}


def push_latent(force_n: float, push_at_s: float = 3.0, after_s: float = 3.0,
                model_path: Path = DEFAULT_MODEL) -> dict[str, Any]:
    runs = {name: push_run(force_n, respond, push_at_s, after_s, model_path)
            for name, respond in (("constant", False), ("reactive", True))}
    return {"paper": PAPER, "force_n": force_n, "push_duration_s": PUSH_DURATION_S,
            "model": path_for_results(model_path), "runs": runs}


def plot(result: dict[str, Any], path: Path) -> None:
    names = list(result["runs"])
    fig, axes = plt.subplots(4, len(names), figsize=(7 * len(names), 9), sharex=True,
                             squeeze=False, constrained_layout=True)
    for col, name in enumerate(names):
        run = result["runs"][name]
        tr = {k: np.asarray(v) for k, v in run["trace"].items()}
        push = run["push_at_s"]
        ax = axes[0, col]
        ax.plot(tr["t_s"], tr["drive_z"], label="encoded z[drive]")
        ax.plot(tr["t_s"], tr["trot_z"], label="encoded z[trot]")
        ax.set_title(f"{name}: {result['force_n']:g} N for {result['push_duration_s']:g} s"
                     + (f" — fell ({run['fell']})" if run["fell"] else ""))
        ax.legend(loc="upper left")
        ax = axes[1, col]
        ax.plot(tr["elbo_t_s"], tr["elbo"], color="black", linewidth=0.8, label="ELBO")
        ax.axhline(run["threshold"], color="tab:red", label="threshold")
        if tr["elbo_t_s"].size:
            ax.fill_between(tr["elbo_t_s"], 0, 1, where=tr["disturbed"], color="tab:red",
                            alpha=0.2, transform=ax.get_xaxis_transform())
        ax.set_yscale("log")
        ax.legend(loc="upper left")
        ax = axes[2, col]
        contact = tr["contact"] > 0.5
        for leg in range(4):
            ax.fill_between(tr["t_s"], leg + 0.1, leg + 0.9, where=contact[:, leg], step="post",
                            color="black", linewidth=0)
        ax.set_yticks(np.arange(4) + 0.5, LEGS)
        ax.invert_yaxis()
        ax = axes[3, col]
        ax.plot(tr["t_s"], tr["swing_s"], label="swing_s in effect")
        ax.set_ylabel("swing [s]")
        ax.set_xlabel("robot time [s]")
        for row in axes[:, col]:
            row.axvline(push, color="tab:orange", linewidth=1.0)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write(result: dict[str, Any], out_dir: Path) -> Path:
    return write_results(out_dir, "push_latent", result, plot, drop_from_runs="trace")

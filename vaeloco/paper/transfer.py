"""ANYmal C with the ANYmal B model, in real time and in lockstep, both recorded (paper §V-I).

Each run is the demo as a user runs it: ``vaeloco up --robot R --record DIR --duration S
[--lockstep]`` (every service a process, the square scenario, the monitor detecting only). From
each MCAP: the monitor's KL and reconstruction samples while the robot trots (from 2 s after the
first gait with a drive amplitude until the first one back at 0), and the sim's deadline misses
(its last heartbeat). Per mode, scipy's Mann-Whitney U test compares B with C. The paper (real
robots, real time) found C's KL below B's and put it down to B's missed deadlines; lockstep has
no missed deadline by construction, so the two modes side by side show what misses do.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np

from vaeloco import log
from vaeloco.paper.results import write_results
from vaeloco.shared.model_paths import path_for_results

ROBOTS = ("anymal_b", "anymal_c")
MODES = ("realtime", "lockstep")
SETTLE_S = 2.0  # after the trot starts, before samples count (the monitor's warm-up is 1 s)


def record_run(robot: str, lockstep: bool, seconds: float, out_dir: Path) -> Path:
    """One recorded ``vaeloco up`` of the demo; the MCAP's path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    argv = [sys.executable, "-m", "vaeloco.cli", "up", "--robot", robot, "--record",
            str(out_dir), "--duration", f"{seconds:g}", "--port", "0"]
    if lockstep:
        argv.append("--lockstep")
    done = subprocess.run(argv, capture_output=True, text=True, timeout=60 + 20 * seconds)
    if done.returncode != 0:
        raise RuntimeError(f"vaeloco up ({robot}) exited {done.returncode}: "
                           f"{done.stdout[-2000:]}{done.stderr[-2000:]}")
    lines = [line for line in done.stdout.splitlines() if line.startswith("MCAP: ")]
    if not lines:
        raise RuntimeError(f"vaeloco up ({robot}) printed no MCAP path: {done.stdout[-2000:]}")
    return Path(lines[-1].removeprefix("MCAP: ").strip())


def walking_samples(path: Path) -> dict[str, Any]:
    """KL and reconstruction while trotting, and the sim's deadline misses, from one MCAP."""
    run = log.load(path)
    gait = run["operator/gait"]
    amplitude = np.asarray(gait["amplitude"], dtype=float)
    walking = np.flatnonzero(amplitude > 0.0)
    if walking.size == 0:
        raise ValueError(f"{path}: the robot never trotted")
    start_ns = int(gait.log_time_ns[walking[0]]) + int(SETTLE_S * 1e9)
    stops = np.flatnonzero((amplitude == 0.0) & (np.arange(amplitude.size) > walking[0]))
    end_ns = int(gait.log_time_ns[stops[0]]) if stops.size else np.iinfo(np.int64).max
    elbo = run["monitor/elbo"]
    keep = (elbo.log_time_ns >= start_ns) & (elbo.log_time_ns < end_ns)
    stats = run["sim/stats"]
    states = run["sim/state"]
    return {"kl": np.asarray(elbo["kl"], dtype=float)[keep],
            "recon": np.asarray(elbo["recon"], dtype=float)[keep],
            "deadline_misses": int(np.asarray(stats["deadline_misses"])[-1]),
            "ticks": int(len(states)), "mcap": path_for_results(path)}


def transfer(seconds: float, out_dir: Path, modes: tuple[str, ...] = MODES) -> dict[str, Any]:
    """Record B and C in each mode; summaries and the U tests."""
    from scipy.stats import mannwhitneyu

    runs: dict[str, Any] = {}
    tests: dict[str, Any] = {}
    for mode in modes:
        samples = {}
        for robot in ROBOTS:
            path = record_run(robot, mode == "lockstep", seconds, out_dir / "runs" / mode)
            samples[robot] = walking_samples(path)
            s = samples[robot]
            runs[f"{robot} {mode}"] = {
                "robot": robot, "mode": mode, "samples": int(s["kl"].size),
                "kl_median": float(np.median(s["kl"])),
                "recon_median": float(np.median(s["recon"])),
                "deadline_misses": s["deadline_misses"], "ticks": s["ticks"],
                "miss_percent": 100.0 * s["deadline_misses"] / max(s["ticks"], 1),
                "mcap": s["mcap"], "kl": s["kl"].tolist(), "recon": s["recon"].tolist()}
        tests[mode] = {}
        for name in ("kl", "recon"):
            u, p = mannwhitneyu(samples["anymal_b"][name], samples["anymal_c"][name],
                                alternative="two-sided")
            tests[mode][name] = {"U": float(u), "p": float(p),
                                 "median_b": float(np.median(samples["anymal_b"][name])),
                                 "median_c": float(np.median(samples["anymal_c"][name]))}
    return {"seconds": seconds, "runs": runs, "mann_whitney_u": tests,
            "paper": "KL median C < B on the real robots, p < 0.001 (§V-I)"}


def plot(result: dict[str, Any], path: Path) -> None:
    """KL and reconstruction of B and C, per mode, as box plots."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(result["runs"])
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, term in zip(axes, ("kl", "recon"), strict=True):
        ax.boxplot([result["runs"][n][term] for n in names], showfliers=False)
        ax.set_xticks(range(1, len(names) + 1),
                      [f"{n}\n{result['runs'][n]['miss_percent']:.1f} % missed" for n in names],
                      fontsize=8)
        ax.set(ylabel=term, title=f"{term}: ANYmal B model on B and C")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write(result: dict[str, Any], out_dir: Path) -> Path:
    return write_results(out_dir, "transfer", result, plot, drop_from_runs=("kl", "recon"))

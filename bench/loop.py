"""The whole loop over Zenoh in real time with every service and the recorder running:
deadline misses of the sim (command k not in by tick k+1) and state → command latency.

    python -m bench.loop [--seconds 30] [--robot anymal_b] [--planner-mode stand|expert|vae]
        [--walk]

With ``--planner-mode vae`` the monitor runs too (detect only, as ``vaeloco up``), so every
service is in the loop; ``--walk`` sends the operator a trot at 0.3 m/s before the sim starts
(swing ``--swing``, default 0.25 s, the paper's; the VAE at its drive amplitude) and reports the
lowest base height, so a fall shows.

In the same run: the CPU of every process (router and services, from /proc, over the robot
seconds between the first state and the last few), and the machine's bare-sleep floor
(:mod:`bench.sleep_floor`, a process that only sleeps to each 400 Hz deadline, beside the stack).
Latencies and the base height come from the recorder's MCAP afterwards (each message's send time
is recorded): the bench subscribes only to the 1 Hz heartbeats, so it adds no load of its own.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import zenoh

from bench.common import percentiles_ms, save
from tests.helpers import loopback_system, wait_alive
from vaeloco import log
from vaeloco.services.monitor.core import MonitorConfig
from vaeloco.shared.clock import CONTROL_RATE_HZ, ticks_in
from vaeloco.shared.keys import Keys
from vaeloco.shared.messages import Stats, decode
from vaeloco.shared.vae_model import load_model
from vaeloco.shared.zenoh_settings import ZenohSettings


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process so far (all its threads), from /proc."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def descendants(pid: int) -> list[int]:
    """The live processes started by ``pid`` and by them (the recorder's log-form process)."""
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:  # gone meanwhile
            continue
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    out, todo = [], [pid]
    while todo:
        found = children.get(todo.pop(), [])
        out += found
        todo += found
    return out


def machine_ticks() -> tuple[int, int]:
    """(all CPU time, the part the hypervisor stole) of the machine so far, in clock ticks
    (/proc/stat: user nice system idle iowait irq softirq steal)."""
    fields = [int(x) for x in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:9]]
    return sum(fields), fields[7]


class CpuMeter:
    """CPU of named processes and their children between two snapshots, per wall second."""

    def __init__(self) -> None:
        self.pids: dict[str, int] = {}
        self._start: tuple[float, dict[str, float]] | None = None
        self._family: dict[str, list[int]] = {}  # each named process with its children
        self._machine: tuple[int, int] = (0, 0)
        self.cores: dict[str, float] = {}
        self.steal_percent: float | None = None  # of the machine's CPU time, while measuring

    def _cpu_s(self, name: str) -> float:
        total = 0.0
        for pid in self._family[name]:
            with contextlib.suppress(OSError):  # a child that ended: its CPU is not counted
                total += cpu_s(pid)
        return total

    def snapshot(self) -> tuple[float, dict[str, float]]:
        return time.monotonic(), {name: self._cpu_s(name) for name in self._family}

    def start(self) -> None:
        self._family = {name: [pid, *descendants(pid)] for name, pid in self.pids.items()}
        self._machine = machine_ticks()
        self._start = self.snapshot()

    def start_once(self) -> None:
        if self._start is None:
            self.start()

    def stop(self) -> None:
        if self._start is None or self.cores:
            return
        (t0, c0), (t1, c1) = self._start, self.snapshot()
        self.cores = {name: (c1[name] - c0[name]) / (t1 - t0) for name in c0}
        (total0, steal0), (total1, steal1) = self._machine, machine_ticks()
        self.steal_percent = 100.0 * (steal1 - steal0) / max(1, total1 - total0)


def first_publish_ns(channel: log.Channel) -> dict[int, int]:
    """Tick → the send time of the first message for it on a recorded channel."""
    ticks = np.asarray(channel["k"], dtype=np.int64)
    out: dict[int, int] = {}
    for k, t in zip(ticks.tolist(), channel.publish_time_ns.tolist(), strict=True):
        out.setdefault(k, t)
    return out


def monitor_samples_expected(ticks: int) -> int:
    """The ELBO samples a monitor that keeps up judges in ``ticks`` states: one per
    ``every_ticks`` once its encoder window is full and the first prediction's rows are in."""
    config = MonitorConfig()
    model = load_model(config.model_path).config
    first = model.stride * (model.n_states - 1) + model.horizon - 1  # its tick index
    return max(0, (ticks - 1 - first) // config.every_ticks + 1)


def from_log(path: Path) -> dict:
    """Latencies, commands and the lowest base height of a run, from the recorder's MCAP (the
    bench itself subscribes to nothing at 400 Hz: the system measured is the system)."""
    run = log.load(path)
    states = first_publish_ns(run["sim/state"])
    commands = first_publish_ns(run["wbc/command"])
    plans = first_publish_ns(run["planner/plan"]) if "planner/plan" in run else {}
    heights = np.asarray(run["sim/state"]["base_pos_world"], dtype=float)[:, 2]
    # the monitor's ELBO samples: one per 2 ticks once its window is full (DESIGN: f_enc)
    elbo_samples = len(run["monitor/elbo"]["k"]) if "monitor/elbo" in run else 0
    return {"commands": len(commands), "plans": len(plans),
            "elbo_samples": elbo_samples,
            "elbo_expected": monitor_samples_expected(len(states)),
            "state_to_command": [(commands[k] - t) * 1e-9 for k, t in states.items()
                                 if k in commands],
            "state_to_plan": [(plans[k] - t) * 1e-9 for k, t in states.items() if k in plans],
            "min_base_height_m": float(heights.min()) if heights.size else None}


def measure(robot: str, seconds: float, planner_mode: str, walk: bool = False,
            swing_s: float = 0.25,
            while_running: Callable[[dict[str, int]], None] | None = None) -> dict:
    """One run; ``while_running(pids)`` is called once the sim is up (a profiler's hook)."""
    keys = Keys(robot)
    meter = CpuMeter()
    ticks = ticks_in(seconds)
    stats: list[Stats] = []
    own: dict[str, Stats] = {}  # each service's newest heartbeat: its own loop timer

    def on_stats(sample: zenoh.Sample) -> None:
        heartbeat = decode(sample.payload.to_bytes(), Stats)
        if heartbeat.service == "sim":
            stats.append(heartbeat)
            # The CPU window: from the first heartbeat with states sent to 1.5 s before the end
            # (the sim counts the states it sent; it stops and exits after the last).
            if heartbeat.msgs_out > 0:
                meter.start_once()
            if heartbeat.msgs_out >= ticks - 600:
                meter.stop()
        if not meter.cores:  # while the robot runs: a timer after the sim stopped is empty
            own[heartbeat.service] = heartbeat

    with tempfile.TemporaryDirectory() as runs:
        with loopback_system() as procs:
            session = zenoh.open(ZenohSettings(connect=(procs.endpoint,)).to_config())
            stats_sub = session.declare_subscriber(keys.all_stats, on_stats)
            services = [("recorder", ["--out", str(Path(runs))]),
                        ("operator", ["--planner-mode", planner_mode]), ("wbc", []),
                        ("planner", ["--planner-mode", planner_mode])]
            if planner_mode == "vae":
                services.append(("monitor", ["--no-respond"]))
            meter.pids["router"] = procs.procs[0].pid
            for service, args in services:
                meter.pids[service] = procs.start("run", service, "--robot", robot, *args).pid
                wait_alive(session, keys.alive(service))
            if walk:
                from vaeloco.launcher import scenario_amplitude

                amplitude = scenario_amplitude() if planner_mode == "vae" else 1.0
                session.put(keys.gait_set, json.dumps({"swing_s": swing_s, "stance_s": 0.075,
                                                       "amplitude": amplitude, "vx": 0.3}))
                time.sleep(0.5)
            floor = subprocess.Popen([sys.executable, "-m", "bench.sleep_floor", "--seconds",
                                      f"{seconds:g}"], stdout=subprocess.PIPE, text=True)
            sim = procs.start("run", "sim", "--robot", robot, "--duration", f"{seconds:g}")
            meter.pids["sim"] = sim.pid
            if while_running is not None:
                while_running(dict(meter.pids))
            sim.wait(timeout=seconds + 60)
            meter.stop()
            floor_result = json.loads(floor.communicate(timeout=60)[0])
            time.sleep(1.2)  # the sim's last heartbeat
            stats_sub.undeclare()
            session.close()
        recorded = from_log(next(Path(runs).glob("*.mcap")))
    misses = stats[-1].deadline_misses if stats else -1
    judged = ((recorded["elbo_samples"], recorded["elbo_expected"]) if planner_mode == "vae"
              else (0, 0))  # the monitor runs beside the VAE planner only
    return {"ticks": ticks, "deadline_misses": misses, "miss_percent": 100.0 * misses / ticks,
            "commands": recorded["commands"], "plans": recorded["plans"],
            "monitor_samples": judged[0], "monitor_samples_expected": judged[1],
            "monitor_judged_percent": 100.0 * judged[0] / judged[1] if judged[1] else None,
            "state_to_command": percentiles_ms(recorded["state_to_command"]),
            "state_to_plan": percentiles_ms(recorded["state_to_plan"]),
            "sim_loop_p99_ms": stats[-1].loop_p99_ms if stats else None,
            "min_base_height_m": recorded["min_base_height_m"],
            "cpu_cores": meter.cores, "cpu_cores_total": sum(meter.cores.values()),
            "steal_percent": meter.steal_percent,
            # the kernel's real-time budget per second (-1: no throttling of SCHED_FIFO tasks)
            "sched_rt_runtime_us": int(Path("/proc/sys/kernel/sched_rt_runtime_us").read_text()),
            # per tick: the process's CPU beside its own timer (the core's work, last heartbeat)
            "cpu_ms_per_tick": {name: 1e3 * cores / CONTROL_RATE_HZ
                                for name, cores in meter.cores.items()},
            "own_loop_ms": {name: {"p50_ms": h.loop_p50_ms, "p99_ms": h.loop_p99_ms}
                            for name, h in own.items()},
            "sleep_floor": floor_result}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--robot", default="anymal_b")
    parser.add_argument("--planner-mode", default="stand", choices=("stand", "expert", "vae"))
    parser.add_argument("--walk", action="store_true", help="trot at 0.3 m/s (not stand)")
    parser.add_argument("--swing", type=float, default=0.25, help="walk: swing_s [s]")
    args = parser.parse_args()
    r = measure(args.robot, args.seconds, args.planner_mode, args.walk, args.swing)
    s2c, s2p = r["state_to_command"], r["state_to_plan"]
    print(f"{args.robot}, planner {args.planner_mode}, {args.seconds:g} s real time: deadline "
          f"misses {r['deadline_misses']} / {r['ticks']} ({r['miss_percent']:.2f} %); "
          f"{r['plans']} ticks planned, {r['commands']} commanded")
    if r["monitor_judged_percent"] is not None:
        print(f"monitor: {r['monitor_samples']} of {r['monitor_samples_expected']} ELBO samples "
              f"judged ({r['monitor_judged_percent']:.1f} %)")
    print(f"state → command p50 {s2c['p50_ms']:.3f} ms, p99 {s2c['p99_ms']:.3f} ms, "
          f"max {s2c['max_ms']:.1f} ms; state → plan p50 {s2p['p50_ms']:.3f} ms, "
          f"p99 {s2p['p99_ms']:.3f} ms; lowest base height {r['min_base_height_m']:.3f} m")
    floor = r["sleep_floor"]
    print(f"bare-sleep floor ({floor['scheduling']}): late > {floor['late_threshold_ms']:g} ms "
          f"{floor['floor_misses']} / {floor['ticks']} ({floor['floor_miss_percent']:.2f} %), "
          f"p99 {floor['late_p99_ms']:.3f} ms, max {floor['late_max_ms']:.1f} ms")
    print(f"CPU time stolen by the hypervisor: {r['steal_percent']:.2f} % of the machine's; "
          f"kernel real-time budget {r['sched_rt_runtime_us']} µs/s")
    print(f"CPU {r['cpu_cores_total']:.2f} cores: " + ", ".join(
        f"{name} {cores:.2f}" for name, cores in sorted(r["cpu_cores"].items(),
                                                        key=lambda item: -item[1])))
    print("CPU per tick vs the service's own timer (p50): " + ", ".join(
        f"{name} {r['cpu_ms_per_tick'][name]:.2f} / {own['p50_ms']:.2f} ms"
        for name, own in sorted(r["own_loop_ms"].items()) if name in r["cpu_ms_per_tick"]))
    name = f"loop_{args.robot}_{args.planner_mode}{'_walk' if args.walk else ''}"
    save(name, r | {"robot": args.robot, "planner_mode": args.planner_mode, "walk": args.walk,
                    "swing_s": args.swing if args.walk else None})


if __name__ == "__main__":
    main()

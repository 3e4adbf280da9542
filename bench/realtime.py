"""A trot over Zenoh in real time (expert or VAE planner), measured from the recorded MCAP.

Router, recorder, operator, WBC, planner and sim run as separate processes on loopback (what
``vaeloco up`` starts; with the VAE planner the monitor too, detect only), the sim the clock. The
gait timing is set through the operator (``operator/gait/set``) before the sim starts; then the
twist commands are sent the same way: ``--twists random`` a new twist every ``--resample``
seconds, drawn uniformly from the dataset's COMMAND_RANGES; ``--twists walk-turn`` vx = 0.3 m/s
for the first half of the run, then wz = 0.4 rad/s (the VAE planner's real-time acceptance).
Everything reported comes from the recording: swing and full-stance durations from the
contact flags (foot forces), foot apex clearance, base height and tilt, the twist tracking error
from 1 s after each command (against the command sent and against the operator's rate-limited
effective gait), states the planner skipped (plans per state), and the sim's deadline misses.
If the robot falls (base below 0.3 m), the gait and tracking numbers cover the run up to 0.5 s
before the fall, and the fall time is reported.

    python -m bench.realtime [--planner-mode expert|vae] [--seconds 60] [--robot anymal_b]
        [--swing 0.5] [--stance 0.075] [--twists random|walk-turn] [--seed 0]
"""

from __future__ import annotations

import argparse
import json
import signal
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import zenoh
from mcap.exceptions import McapError
from mcap.reader import make_reader

from bench.common import save
from tests.helpers import loopback_system, wait_alive
from vaeloco import gait_metrics
from vaeloco import log as vaeloco_log
from vaeloco.dataset import sample_command
from vaeloco.launcher import scenario_amplitude
from vaeloco.services.recorder.log_tools import recover
from vaeloco.shared.clock import TICK_S
from vaeloco.shared.geometry import feet_world, rotation_matrix_from_quat_wxyz
from vaeloco.shared.keys import Keys
from vaeloco.shared.messages import GaitParams, decode
from vaeloco.shared.robots import get_robot
from vaeloco.shared.zenoh_settings import ZenohSettings

SETTLE_S = 1.0  # ours: tracking error from 1 s after each command (the operator's ramps end)
RECORDER_DRAIN_S = 120.0  # a recorder behind on a busy machine gets this long to finish its file


def _query_gait(session: zenoh.Session, key: str) -> GaitParams | None:
    for reply in session.get(key, timeout=1.0):
        if reply.ok is not None:
            return decode(reply.ok.payload.to_bytes(), GaitParams)
    return None


WALK_TURN = ((0.3, 0.0, 0.0), (0.0, 0.0, 0.4))  # vx [m/s], then wz [rad/s] (issue acceptance)


def twist_schedule(twists: str, seconds: float, resample_s: float,
                   seed: int) -> list[tuple[float, list[float]]]:
    """(start [s after the first state], twist) commands of a run."""
    if twists == "walk-turn":
        return [(0.0, list(WALK_TURN[0])), (seconds / 2.0, list(WALK_TURN[1]))]
    if twists != "random":
        raise ValueError(f"twists must be 'random' or 'walk-turn', not {twists!r}")
    rng = np.random.default_rng(seed)
    return [(i * resample_s, sample_command(rng).tolist())
            for i in range(int(np.ceil(seconds / resample_s)))]


def run_system(robot: str, seconds: float, swing_s: float, stance_s: float,
               schedule: list[tuple[float, list[float]]], out_dir: Path,
               planner_mode: str = "expert") -> tuple[Path, list[tuple[int, list[float]]]]:
    """Run the system; returns the MCAP path and the (wall time ns, twist) commands sent."""
    keys = Keys(robot)
    mcap_name = f"realtime_{planner_mode}_{robot}.mcap"
    sent: list[tuple[int, list[float]]] = []
    first_state = threading.Event()
    with loopback_system() as procs:
        session = zenoh.open(ZenohSettings(connect=(procs.endpoint,)).to_config())
        started = {}
        services = [("recorder", ["--out", str(out_dir), "--file-name", mcap_name]),
                    ("operator", ["--planner-mode", planner_mode]), ("wbc", []),
                    ("planner", ["--planner-mode", planner_mode])]
        if planner_mode == "vae":
            services.append(("monitor", ["--no-respond"]))
        for service, args in services:
            started[service] = procs.start("run", service, "--robot", robot, *args)
            wait_alive(session, keys.alive(service))
        gait_set = keys.gait_set
        amplitude = scenario_amplitude() if planner_mode == "vae" else 1.0
        session.put(gait_set, json.dumps({"swing_s": swing_s, "stance_s": stance_s,
                                          "amplitude": amplitude, "vx": 0.0, "vy": 0.0,
                                          "wz": 0.0}))
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:  # the operator ramps its effective gait
            gait = _query_gait(session, keys.gait)
            if gait and abs(gait.swing_s - swing_s) < 1e-9 and abs(
                    gait.stance_s - stance_s) < 1e-9:
                break
            time.sleep(0.1)
        else:
            raise RuntimeError(f"the operator did not take swing {swing_s} / stance {stance_s}")
        sub = session.declare_subscriber(keys.state, lambda _sample: first_state.set())
        sim = procs.start("run", "sim", "--robot", robot, "--duration", f"{seconds:g}")
        if not first_state.wait(60.0):
            raise RuntimeError("no state from the sim")
        sub.undeclare()
        start = time.monotonic()
        for at_s, twist in schedule:
            time.sleep(max(0.0, start + at_s - time.monotonic()))
            if sim.poll() is not None:
                break
            session.put(gait_set, json.dumps({"vx": twist[0], "vy": twist[1], "wz": twist[2]}))
            sent.append((time.time_ns(), twist))
        sim.wait(timeout=seconds + 60)
        stop_order = [name for name, _ in services[::-1]]  # the recorder drains last
        for service in stop_order:
            started[service].send_signal(signal.SIGTERM)
            started[service].wait(timeout=RECORDER_DRAIN_S)
        session.close()
    path = out_dir / mcap_name
    try:
        with open(path, "rb") as stream:
            make_reader(stream).get_summary()
    except (McapError, EOFError, ValueError, OSError):  # damaged: keep the complete records
        recovered = path.with_suffix(".recovered.mcap")
        report = recover(path, recovered)
        print(f"MCAP damaged ({report.reason}): {report.messages} messages recovered")
        path = recovered
    return path, sent


def _log(path: Path, topics: list[str]) -> dict[str, list[tuple[int, dict]]]:
    run = vaeloco_log.load(path, topics=topics)
    out: dict[str, list[tuple[int, dict]]] = {t: [] for t in topics}
    for topic in topics:
        if topic in run:
            channel = run[topic]
            out[topic] = list(zip(channel.log_time_ns.tolist(), channel.rows(), strict=True))
    return out


def analyse(mcap: Path, robot: str, swing_s: float, stance_s: float,
            sent: list[tuple[int, list[float]]]) -> dict[str, Any]:
    """Gait, tracking and timing numbers from the recording."""
    keys = Keys(robot)
    ep = vaeloco_log.load(mcap, topics=[keys.state]).states()
    log = _log(mcap, [keys.state, keys.gait, keys.plan, keys.stats("sim"),
                      keys.stats("planner")])
    state_log_ns = np.array([t for t, _ in log[keys.state]])
    k = np.asarray(ep["k"], dtype=int)
    t = np.asarray(ep["t"], dtype=float)

    # Command sent (target) and the operator's effective gait at each state, by recorder time.
    starts = np.searchsorted(state_log_ns, [ns for ns, _ in sent])
    target = np.full((len(t), 3), np.nan)
    for i, (a, (_, twist)) in enumerate(zip(starts, sent, strict=True)):
        b = starts[i + 1] if i + 1 < len(starts) else len(t)
        target[a:b] = twist
    gait_ns = np.array([ns for ns, _ in log[keys.gait]])
    gait_rows = np.array([[g["vx"], g["vy"], g["wz"]] for _, g in log[keys.gait]])
    idx = np.searchsorted(gait_ns, state_log_ns, side="right") - 1
    effective = np.where(idx[:, None] >= 0, gait_rows[np.maximum(idx, 0)], 0.0)
    measured = ep["base_twist_base"][:, [0, 1, 5]]
    plan_k = np.array([p["k"] for _, p in log[keys.plan] if "k" in p], dtype=int)
    # Everything below is measured up to the first fall (base below 0.3 m), less 0.5 s.
    height = ep["base_pos_world"][:, 2]
    fell = bool((height < 0.3).any())
    fall_index = int(np.argmax(height < 0.3)) if fell else len(t)
    end = max(fall_index - round(0.5 / TICK_S), 0) if fell else len(t)
    lin_t, ang_t, lin_e, ang_e = [], [], [], []
    for i, a in enumerate(starts):
        b = min(starts[i + 1] if i + 1 < len(starts) else len(t), end)
        window = np.arange(a, b)[t[a:b] >= t[a] + SETTLE_S] if b > a else np.arange(0)
        if window.size < 10:
            continue
        err_t = (measured[window] - target[window]).mean(axis=0)
        err_e = (measured[window] - effective[window]).mean(axis=0)
        lin_t.append(float(np.hypot(*err_t[0:2])))
        ang_t.append(float(abs(err_t[2])))
        lin_e.append(float(np.hypot(*err_e[0:2])))
        ang_e.append(float(abs(err_e[2])))

    contact = ep["contact"][:end]
    swings = gait_metrics.swing_durations_s(contact, TICK_S)
    stances = gait_metrics.full_stance_durations_s(contact, TICK_S)
    feet = feet_world(ep["base_pos_world"][:end], ep["base_quat_world"][:end],
                                     ep["foot_pos_base"][:end])
    apex = gait_metrics.apex_clearances_m(feet[:, :, 2], contact,
                                            get_robot(robot).foot_radius_m, TICK_S)
    up_z = rotation_matrix_from_quat_wxyz(ep["base_quat_world"])[:, 2, 2]  # base z · world z
    tilt = np.degrees(np.arccos(np.clip(up_z, -1.0, 1.0)))
    sim_stats = [s for _, s in log[keys.stats("sim")]]
    planner_stats = [s for _, s in log[keys.stats("planner")]]

    def summary(values: np.ndarray) -> dict[str, float]:
        values = np.asarray(values, dtype=float)
        if values.size == 0:
            return {"n": 0}
        return {"median": float(np.median(values)), "mean": float(values.mean()),
                "p5": float(np.percentile(values, 5)), "p95": float(np.percentile(values, 95)),
                "min": float(values.min()), "max": float(values.max()), "n": int(values.size)}

    return {
        "states": int(len(t)), "state_k_gaps": int((np.diff(k) != 1).sum()),
        "sim_s": float(t[-1] - t[0]) if len(t) else 0.0,
        "measured_until_s": float(t[end - 1] - t[0]) if end > 0 else 0.0,
        "plan_coverage_until_fall": float(np.isin(k[:end], plan_k).mean()) if end else 0.0,
        "commanded": {"swing_s": swing_s, "stance_s": stance_s},
        "swing_s": summary(swings), "full_stance_s": summary(stances),
        "apex_clearance_m": summary(apex),
        "base_height_min_m": float(ep["base_pos_world"][:, 2].min()),
        "base_tilt_max_deg": float(tilt.max()),
        "fell": fell, "fell_at_s": float(t[fall_index] - t[0]) if fell else None,
        "tracking_vs_sent": {"linear_mps": summary(lin_t), "yaw_radps": summary(ang_t)},
        "tracking_vs_effective": {"linear_mps": summary(lin_e), "yaw_radps": summary(ang_e)},
        "plans": int(plan_k.size), "states_without_plan": int(len(set(k) - set(plan_k))),
        "sim_deadline_misses": int(sim_stats[-1]["deadline_misses"]) if sim_stats else -1,
        "planner_loop_ms_last_heartbeat": ({key: planner_stats[-1][key] for key in (
            "loop_p50_ms", "loop_p99_ms", "loop_max_ms")} if planner_stats else None),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--planner-mode", default="expert", choices=("expert", "vae"))
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--robot", default="anymal_b")
    parser.add_argument("--swing", type=float, default=0.5, help="swing_s [s]")
    parser.add_argument("--stance", type=float, default=0.075, help="stance_s [s]")
    parser.add_argument("--twists", default="random", choices=("random", "walk-turn"))
    parser.add_argument("--resample", type=float, default=5.0,
                        help="random twists: resampling period [s]")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--keep", type=Path, default=None, help="keep the MCAP in this folder")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        out = args.keep or Path(tmp)
        out.mkdir(parents=True, exist_ok=True)
        schedule = twist_schedule(args.twists, args.seconds, args.resample, args.seed)
        mcap, sent = run_system(args.robot, args.seconds, args.swing, args.stance, schedule,
                                out, args.planner_mode)
        r = analyse(mcap, args.robot, args.swing, args.stance, sent)
    sw, st, apex = r["swing_s"], r["full_stance_s"], r["apex_clearance_m"]
    tv, te = r["tracking_vs_sent"], r["tracking_vs_effective"]
    print(f"{args.robot}, {args.planner_mode} planner over Zenoh, real time, {r['sim_s']:.1f} s, "
          f"swing {args.swing} / stance {args.stance} s commanded, twists {args.twists}")
    print(f"  swing median {sw.get('median', float('nan')):.4f} s (n {sw['n']}), full stance "
          f"median {st.get('median', float('nan')):.4f} s (n {st['n']}); apex "
          f"{apex.get('min', float('nan')):.3f}..{apex.get('max', float('nan')):.3f} m")
    print(f"  tracking (mean over {tv['linear_mps']['n']} commands, from 1 s after each): vs sent "
          f"{tv['linear_mps'].get('mean', float('nan')):.3f} m/s, "
          f"{tv['yaw_radps'].get('mean', float('nan')):.3f} rad/s; vs operator's effective "
          f"{te['linear_mps'].get('mean', float('nan')):.3f} m/s, "
          f"{te['yaw_radps'].get('mean', float('nan')):.3f} rad/s")
    print(f"  base height min {r['base_height_min_m']:.3f} m, tilt max "
          f"{r['base_tilt_max_deg']:.1f} deg, fell {r['fell']} (at {r['fell_at_s']} s; gait and "
          f"tracking above measured over the first {r['measured_until_s']:.1f} s, plans for "
          f"{100 * r['plan_coverage_until_fall']:.0f} % of its states); states without a plan "
          f"{r['states_without_plan']} / {r['states']}; sim deadline misses "
          f"{r['sim_deadline_misses']}")
    name = (f"realtime_{args.planner_mode}_{args.robot}_swing{round(1e3 * args.swing)}ms"
            f"_{args.twists}")
    save(name, r | {"robot": args.robot, "planner_mode": args.planner_mode,
                    "seconds": args.seconds, "seed": args.seed, "twists": args.twists,
                    "twists_sent": [twist for _, twist in sent]})


if __name__ == "__main__":
    main()

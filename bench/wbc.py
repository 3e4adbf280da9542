"""WBC cost per 400 Hz tick with four, three and two stance feet, both robots, on one core.

    python -m bench.wbc [--ticks 10000] [--formulation weighted] [--compare]

States (and plans) come from real lockstep closed-loop runs of SimCore + StandPlanner + WbcCore:
four feet from a sway (5 cm, 10 deg, 0.5 Hz), three feet from a three-leg stand (LF lifted). The
two-feet rows replay the sway's states with the plan's contact set changed to the diagonal pair
LF + RH (RF and LH swinging 5 cm above their stance points): a QP of the real two-stance size
and structure on real states; there is no walking planner yet to record a trot from.

Each replay uses a fresh WbcCore (its first, cold solve is in the max), gc enabled. Timed:
    step     WbcCore.step wall time (model update, references, QP build + solve, command)
    own      per-tick minimum of ``step`` over identical replays (the controller's own cost,
             without the machine's random preemptions)
    qp       proxsuite update + solve alone (wall)
A fixed numpy workload, timed the same way, shows what the machine itself adds to any code (on a
shared VM, milliseconds at the max).
``--compare`` also runs both formulations closed loop (sway and three-leg) and reports tracking
errors next to their step times. Results: bench/results/wbc.json.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

if __package__ in (None, ""):  # run as a script: python bench/wbc.py
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import percentiles_ms, pin_to_one_core, save
from vaeloco.services.planner.stand import StandPlanner, StandPlannerConfig
from vaeloco.services.sim.core import SimConfig, SimCore
from vaeloco.services.wbc.config import FORMULATIONS, WbcConfig
from vaeloco.services.wbc.core import WbcCore
from vaeloco.shared.clock import ticks_in
from vaeloco.shared.geometry import rotation_matrix_from_quat_wxyz
from vaeloco.shared.messages import Plan, RobotState
from vaeloco.shared.robots import LEGS, ROBOT_NAMES, get_robot

SWAY = StandPlannerConfig(sway_lateral_m=0.05, sway_yaw_rad=math.radians(10.0),
                          sway_frequency_hz=0.5)
THREE_LEGS = StandPlannerConfig(lift_leg="LF", lift_start_s=0.5, shift_duration_s=1.5,
                                rise_duration_s=1.0)
THREE_LEGS_UP_S = 3.0  # lift_start + shift + rise
DIAGONAL_STANCE = np.array([1.0, 0.0, 0.0, 1.0])  # LF + RH in stance, RF + LH swinging


def closed_loop(robot: str, planner_config: StandPlannerConfig, ticks: int,
                formulation: str = "weighted") -> dict:
    """Run the loop; the (state, plan) pairs, step times and tracking errors of every tick."""
    sim = SimCore(SimConfig(robot=robot))
    planner = StandPlanner(planner_config, get_robot(robot))
    wbc = WbcCore(WbcConfig(robot=robot, formulation=formulation))
    pairs: list[tuple[RobotState, Plan]] = []
    step_s, pos_err, rot_err, lifted_z, statuses = [], [], [], [], []
    state = sim.state
    lift = None if planner_config.lift_leg is None else LEGS.index(planner_config.lift_leg)
    for _ in range(ticks):
        plan = planner.plan(state)
        t0 = time.perf_counter()
        out = wbc.step(state, plan)
        step_s.append(time.perf_counter() - t0)
        statuses.append(str(out.status))
        pairs.append((state, plan))
        rot = rotation_matrix_from_quat_wxyz(state.base_quat_world)
        rot_ref = rotation_matrix_from_quat_wxyz(plan.base_quat_world[0])
        pos_err.append(float(np.linalg.norm(state.base_pos_world - plan.base_pos_world[0])))
        rot_err.append(float(np.linalg.norm(pin.log3(rot_ref.T @ rot))))
        if lift is not None:
            foot = state.base_pos_world + rot @ state.foot_pos_base[3 * lift:3 * lift + 3]
            lifted_z.append(float(foot[2] - plan.foot_pos_world[0, 3 * lift + 2]))
        sim.accept_command(out.command)
        state, _ = sim.step()
    return {"pairs": pairs, "step_s": np.array(step_s), "pos_err_m": np.array(pos_err),
            "rot_err_rad": np.array(rot_err), "lifted_z_err_m": np.array(lifted_z),
            "statuses": statuses, "level2_failures": wbc.qp.level2_failures}


def diagonal_plan(plan: Plan) -> Plan:
    """The same plan with only LF and RH in stance; RF and LH 5 cm above their stance points."""
    feet = plan.foot_pos_world.copy()
    for leg in (1, 2):
        feet[:, 3 * leg + 2] += 0.05
    fields = {f: getattr(plan, f) for f in plan.field_specs()}
    horizon = plan.contact.shape[0]
    return Plan(**{**fields, "contact": np.tile(DIAGONAL_STANCE, (horizon, 1)),
                   "foot_pos_world": feet})


def replay(robot: str, pairs: list[tuple[RobotState, Plan]], formulation: str,
           repeats: int) -> dict:
    """Time WbcCore.step on recorded (state, plan) pairs, each repeat with a fresh core.

    ``step`` is the wall time of the first repeat as it came. Each repeat does exactly the same
    computation, so the per-tick minimum over the repeats (``step_min_of_repeats``) removes the
    random preemptions of a shared machine and estimates the controller's own cost.
    """
    step_s = np.empty((repeats, len(pairs)))
    qp_s = np.empty((repeats, len(pairs)))
    iters, failures = [], 0
    for rep in range(repeats):
        wbc = WbcCore(WbcConfig(robot=robot, formulation=formulation))
        for i, (state, plan) in enumerate(pairs):
            t0 = time.perf_counter()
            out = wbc.step(state, plan)
            step_s[rep, i] = time.perf_counter() - t0
            qp_s[rep, i] = out.solver_time_s
            if rep == 0:
                if out.solution is None:
                    failures += 1
                else:
                    iters.append(out.solution.iterations)
    return {"step": percentiles_ms(step_s[0]), "qp": percentiles_ms(qp_s[0]),
            "step_min_of_repeats": percentiles_ms(step_s.min(axis=0)),
            "qp_min_of_repeats": percentiles_ms(qp_s.min(axis=0)), "repeats": repeats,
            "iterations_mean": float(np.mean(iters)) if iters else 0.0,
            "iterations_max": int(np.max(iters)) if iters else 0, "failures": failures}


def platform_jitter(ticks: int) -> dict:
    """A fixed numpy workload of about a third of a WBC step, timed the same way."""
    a = np.random.default_rng(0).random((24, 24))
    wall_s = np.empty(ticks)
    for i in range(ticks):
        t0 = time.perf_counter()
        for _ in range(100):
            a @ a
        wall_s[i] = time.perf_counter() - t0
    return percentiles_ms(wall_s)


def bench_robot(robot: str, ticks: int, formulation: str, repeats: int) -> dict:
    sway = closed_loop(robot, SWAY, ticks)["pairs"]
    up_ticks = ticks_in(THREE_LEGS_UP_S)
    three = closed_loop(robot, THREE_LEGS, up_ticks + ticks)["pairs"][up_ticks:]
    two = [(s, diagonal_plan(p)) for s, p in sway]
    return {"four_stance": replay(robot, sway, formulation, repeats),
            "three_stance": replay(robot, three, formulation, repeats),
            "two_stance": replay(robot, two, formulation, repeats)}


def compare_formulations(robot: str, seconds: float, repeats: int) -> dict:
    """Closed-loop tracking and step time of each formulation (sway; three legs, LF up), and
    each formulation's own cost replayed on the same recorded sway (four and two stance)."""
    out = {}
    window = ticks_in(1.0)  # skip the planner's settle and fade-in
    for formulation in FORMULATIONS:
        sway = closed_loop(robot, SWAY, ticks_in(seconds), formulation)
        up = ticks_in(THREE_LEGS_UP_S)
        three = closed_loop(robot, THREE_LEGS, up + ticks_in(seconds), formulation)
        out[formulation] = {
            "sway_pos_rms_mm": 1e3 * float(np.sqrt(np.mean(sway["pos_err_m"][window:] ** 2))),
            "sway_rot_rms_deg": math.degrees(float(np.sqrt(np.mean(
                sway["rot_err_rad"][window:] ** 2)))),
            "three_legs_pos_rms_mm": 1e3 * float(np.sqrt(np.mean(three["pos_err_m"][up:] ** 2))),
            "three_legs_lifted_foot_rms_mm": 1e3 * float(np.sqrt(np.mean(
                three["lifted_z_err_m"][up:] ** 2))),
            "sway_step": percentiles_ms(sway["step_s"]),
            "three_legs_step": percentiles_ms(three["step_s"][up:]),
            "not_ok_ticks": sum(s != "ok" for s in sway["statuses"] + three["statuses"]),
            "level2_fallbacks": sway["level2_failures"] + three["level2_failures"],
        }
    pairs = closed_loop(robot, SWAY, ticks_in(seconds))["pairs"]
    two = [(s, diagonal_plan(p)) for s, p in pairs]
    for formulation in FORMULATIONS:
        out[formulation]["four_stance"] = replay(robot, pairs, formulation, repeats)
        out[formulation]["two_stance"] = replay(robot, two, formulation, repeats)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=10_000, help="timed ticks per case")
    parser.add_argument("--formulation", choices=FORMULATIONS, default="weighted")
    parser.add_argument("--robots", nargs="+", choices=ROBOT_NAMES, default=list(ROBOT_NAMES))
    parser.add_argument("--repeats", type=int, default=3,
                        help="identical replays per case (per-tick minimum = own cost)")
    parser.add_argument("--compare", action="store_true",
                        help="also compare the formulations closed loop (tracking + time)")
    parser.add_argument("--compare-seconds", type=float, default=8.0)
    args = parser.parse_args()
    pin_to_one_core()
    results: dict = {"formulation": args.formulation, "ticks": args.ticks,
                     "target": {"p99_ms": 0.5, "max_ms": 2.0}}
    for robot in args.robots:
        results[robot] = bench_robot(robot, args.ticks, args.formulation, args.repeats)
    results["platform_jitter"] = platform_jitter(args.ticks)
    print(f"\nWBC ({args.formulation}), {args.ticks} ticks per case, one core; ms. "
          f"'own' = per-tick min over {args.repeats} identical replays")
    print(f"{'robot':<9} {'stance':<6} {'step p50':>8} {'p99':>6} {'max':>7}  "
          f"{'own p50':>7} {'p99':>6} {'max':>6}  {'qp p50':>6} {'p99':>6} {'max':>7}  "
          f"{'iter':>4} {'fail':>4}")
    for robot in args.robots:
        for case in ("four_stance", "three_stance", "two_stance"):
            r = results[robot][case]
            s, c, q = r["step"], r["step_min_of_repeats"], r["qp"]
            print(f"{robot:<9} {case.split('_')[0]:<6} {s['p50_ms']:>8.3f} {s['p99_ms']:>6.3f} "
                  f"{s['max_ms']:>7.3f}  {c['p50_ms']:>7.3f} {c['p99_ms']:>6.3f} "
                  f"{c['max_ms']:>6.3f}  {q['p50_ms']:>6.3f} {q['p99_ms']:>6.3f} "
                  f"{q['max_ms']:>7.3f}  {r['iterations_mean']:>4.1f} {r['failures']:>4}")
    j = results["platform_jitter"]
    print(f"{'fixed numpy workload':<16} {j['p50_ms']:>8.3f} {j['p99_ms']:>6.3f} "
          f"{j['max_ms']:>7.3f}  (what the machine adds to any code)")
    if args.compare:
        results["compare"] = {robot: compare_formulations(robot, args.compare_seconds,
                                                          args.repeats)
                              for robot in args.robots}
        print(f"\nformulations, closed loop ({args.compare_seconds:.0f} s each): RMS errors "
              f"(mm, deg); own step time replayed (ms)")
        print(f"{'robot':<9} {'formulation':<10} {'sway pos':>8} {'rot':>6} {'3-leg pos':>9} "
              f"{'foot':>6}  {'4-st p50':>8} {'p99':>6} {'max':>6}  {'2-st p50':>8} {'p99':>6} "
              f"{'max':>6}  {'l2 fb':>5}")
        for robot, by_form in results["compare"].items():
            for form, r in by_form.items():
                s4 = r["four_stance"]["step_min_of_repeats"]
                s2 = r["two_stance"]["step_min_of_repeats"]
                print(f"{robot:<9} {form:<10} {r['sway_pos_rms_mm']:>8.3f} "
                      f"{r['sway_rot_rms_deg']:>6.3f} {r['three_legs_pos_rms_mm']:>9.3f} "
                      f"{r['three_legs_lifted_foot_rms_mm']:>6.3f}  {s4['p50_ms']:>8.3f} "
                      f"{s4['p99_ms']:>6.3f} {s4['max_ms']:>6.3f}  {s2['p50_ms']:>8.3f} "
                      f"{s2['p99_ms']:>6.3f} {s2['max_ms']:>6.3f}  {r['level2_fallbacks']:>5}")
    save("wbc", results)


if __name__ == "__main__":
    main()

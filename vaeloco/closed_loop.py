"""The robot in one process, lockstep, no Zenoh: sim -> planner -> WBC -> sim, each tick.

The in-process twin of ``vaeloco up`` (the same cores the services run): the dataset generator,
calibration, the experiments, ``vaeloco evaluate``, the benchmarks and the closed-loop tests step
it. Each tick k: the operator (if any) advances its effective gait by one tick (rate limits, the
monitor's override); the planner plans for state k with that gait; the WBC turns the plan into
command k; the monitor (if any) takes state k and the same gait, and its override goes to the
operator for the next tick; the sim steps to state k + 1. Everything is measured from the sim's
RobotState; a run is repeatable for a given seed.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from vaeloco.services.monitor.core import MonitorCore, MonitorOutput
from vaeloco.services.operator.core import OperatorCore
from vaeloco.services.sim.core import SimCore
from vaeloco.services.wbc.core import WbcCore, WbcOutput
from vaeloco.shared.clock import TICK_S
from vaeloco.shared.messages import GaitParams, Plan, Push, RobotState

# Below this base height [m] the robot has fallen: standing, ANYmal's base is at ≈ 0.5 m (B) and
# 0.55 m (C), walking it stays within a few cm of that (ours).
MIN_BASE_HEIGHT_M = 0.3


class Planner(Protocol):
    """What the loop needs of a plan source (stand, expert, vae)."""

    def plan(self, state: RobotState, gait: GaitParams | None) -> Plan: ...


def fall_reason(sim: SimCore, min_base_height_m: float = MIN_BASE_HEIGHT_M) -> str | None:
    """Why the robot counts as fallen (None if it has not): base too low, or a body other than
    a foot touching the ground (base, hip, thigh or shank), as the robot interface reports it."""
    state = sim.state
    if state.base_pos_world[2] < min_base_height_m:
        return f"base height {state.base_pos_world[2]:.3f} m < {min_base_height_m} m"
    bodies = sim.backend.non_foot_ground_contacts()
    return f"{bodies[0]} touches the ground" if bodies else None


@dataclass
class Tick:
    """One step of the loop."""

    state: RobotState  # the state the tick started from (what planner, WBC and monitor saw)
    gait: GaitParams | None  # the gait of the tick
    plan: Plan
    output: WbcOutput
    monitor: MonitorOutput | None  # None without a monitor
    next_state: RobotState  # the state after the sim step
    fell: str | None  # why the robot counts as fallen after the step, or None


class ClosedLoop:
    """Sim, planner and WBC cores stepped together; an operator and a monitor if given."""

    def __init__(self, sim: SimCore, planner: Planner, wbc: WbcCore,
                 operator: OperatorCore | None = None, monitor: MonitorCore | None = None) -> None:
        if monitor is not None and operator is None:
            raise ValueError("a monitor needs an operator to send its override to")
        self.sim = sim
        self.planner = planner
        self.wbc = wbc
        self.operator = operator
        self.monitor = monitor
        self.gait0 = None if operator is None else operator.gait  # the gait the loop began with
        self.state: RobotState = sim.state
        self.plan: Plan | None = None
        self.output: WbcOutput | None = None
        self.overrides = 0  # monitor overrides sent to the operator

    @property
    def t_s(self) -> float:
        """Robot time of the current state [s]."""
        return float(self.state.t)

    def _operator(self) -> OperatorCore:
        if self.operator is None:
            raise ValueError("this loop has no operator")
        return self.operator

    def request(self, **fields: float) -> GaitParams:
        """A gait request to the operator (as ``operator/gait/set`` carries); its new target."""
        return self._operator().apply_request(json.dumps(fields).encode())

    def set_twist(self, vx: float, vy: float, wz: float) -> None:
        """A new twist target [m/s, m/s, rad/s; base frame] (the operator ramps to it)."""
        operator = self._operator()
        operator.target = dataclasses.replace(operator.target, vx=float(vx), vy=float(vy),
                                              wz=float(wz))

    def push(self, force_world: np.ndarray, duration_s: float, fall_test: bool = False) -> None:
        """A constant force [N, world frame] on the base from the next step on; beyond the
        robot's survivable push limits only as a ``fall_test`` (else MessageError)."""
        self.sim.push(Push(force_world=np.asarray(force_world, dtype=float),
                           duration_s=duration_s, fall_test=fall_test))

    def fall_reason(self) -> str | None:
        return fall_reason(self.sim)

    def step(self, gait: GaitParams | None = None) -> Tick:
        """One tick: plan and command for the current state, then step the sim.

        ``gait``: the gait of this tick; None = the operator's effective gait, advanced by one
        tick first (without an operator: None goes to the planner, which uses its own).
        """
        state = self.state
        t_s = float(state.t)
        if gait is None and self.operator is not None:
            self.operator.tick(t_s, TICK_S)
            gait = self.operator.gait
        plan = self.planner.plan(state, gait)
        output = self.wbc.step(state, plan)
        monitor = None
        if self.monitor is not None:
            monitor = self.monitor.step(state, gait)
            if monitor.override is not None:
                self._operator().apply_override(monitor.override, t_s)
                self.overrides += 1
        self.sim.accept_command(output.command)
        self.state, _ = self.sim.step()
        self.plan, self.output = plan, output
        return Tick(state, gait, plan, output, monitor, self.state, self.fall_reason())

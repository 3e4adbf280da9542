"""Zenoh adapter of the whole-body controller: ``sim/state`` + ``planner/plan`` → ``wbc/command``.

One command per state, computed as soon as the state arrives. The plan's arrival is stamped with
the robot time of the newest state then, which is what the core's 20 ms staleness rule uses. In
lockstep the WBC also waits for the plan of the same tick while a planner is alive, up to
``LOCKSTEP_PLAN_WAIT_S`` (a slow first VAE plan on a loaded machine; reported after
``LOCKSTEP_PLAN_REPORT_S``), so runs repeat exactly. No state for ``STATE_TIMEOUT_S`` (lockstep:
``LOCKSTEP_STATE_TIMEOUT_S``) makes it command damping and say so; a ``sim/reset`` clears it. A
state sent again (a lockstep sim that waited too long for someone) gets the command already sent
for it, not a second solve: the QP's warm start would make that a different run.
"""

from __future__ import annotations

import logging
import threading
import time

import zenoh

from vaeloco.services.wbc.config import WbcConfig
from vaeloco.services.wbc.core import WbcCore
from vaeloco.shared.mailbox import Mailbox
from vaeloco.shared.messages import Plan, Reset, RobotState
from vaeloco.shared.runtime import ServiceRuntime

log = logging.getLogger("vaeloco.wbc")
STATE_TIMEOUT_S = 0.020  # ours: 8 ticks without a state and the WBC stops trusting its estimate
# Lockstep: the sim waits for each command, so a slow tick on a loaded machine is not a fault;
# longer than the sim's resend of a state whose command did not come (SimNodeConfig, 1 s).
LOCKSTEP_STATE_TIMEOUT_S = 5.0
LOCKSTEP_PLAN_REPORT_S = 1.0  # a plan this late in lockstep is reported (and still waited for)
# ... up to this long; then the newest plan is used (a controller never blocks for good)
LOCKSTEP_PLAN_WAIT_S = 5.0
STOP_POLL_S = 0.1


class WbcNode:
    def __init__(self, runtime: ServiceRuntime, core: WbcCore, lockstep: bool = False) -> None:
        self.runtime = runtime
        self.core = core
        self.lockstep = lockstep
        keys = runtime.keys
        self._states: Mailbox[RobotState] = Mailbox()
        self._plans: Mailbox[tuple[Plan, float]] = Mailbox()
        self._reset = threading.Event()
        self._command_pub = runtime.publisher(keys.command, express=True)
        runtime.subscribe(keys.state, RobotState, self._on_state)
        runtime.subscribe(keys.plan, Plan, self._on_plan)
        runtime.subscribe(keys.reset, Reset, lambda _msg, _key: self._reset.set())
        self._planner_alive = threading.Event()
        self._alive_sub = runtime.session.liveliness().declare_subscriber(
            keys.alive("planner"), self._on_planner_liveliness, history=True)

    def _on_planner_liveliness(self, sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.PUT:
            self._planner_alive.set()
        else:
            self._planner_alive.clear()

    def _on_state(self, state: RobotState, _key: str) -> None:
        self._states.put(state)

    def _on_plan(self, plan: Plan, _key: str) -> None:
        latest = self._states.peek()
        self._plans.put((plan, latest.t if latest is not None else 0.0))

    def _wait_for_plan(self, k: int) -> None:
        """Lockstep: until the plan for state ``k`` is in, the planner dies, we stop, or
        ``LOCKSTEP_PLAN_WAIT_S`` has passed.

        Long: a command made from an older plan would be a different run (the first VAE plan
        took over 1 s on a loaded CI machine). A plan lost on the way comes again with the sim's
        resend of the state (the planner answers a repeated state with the plan it made for
        it)."""
        waited_s = 0.0
        reported = False
        while (self.runtime.running and self._planner_alive.is_set()  # a dead one: no wait
               and waited_s < LOCKSTEP_PLAN_WAIT_S):
            if self._plans.wait_for(lambda item: item[0].k >= k, timeout_s=STOP_POLL_S):
                return
            waited_s += STOP_POLL_S
            if waited_s >= LOCKSTEP_PLAN_REPORT_S and not reported:
                self.runtime.report_error(self.runtime.keys.plan,
                                          f"lockstep: no plan for tick {k} after "
                                          f"{LOCKSTEP_PLAN_REPORT_S:.0f} s; waiting")
                reported = True

    def run(self) -> None:
        runtime = self.runtime
        runtime.ready()
        last_state: RobotState | None = None
        last_command = None
        state_stale_reported = False
        state_timeout_s = LOCKSTEP_STATE_TIMEOUT_S if self.lockstep else STATE_TIMEOUT_S
        last_state_at = time.monotonic()
        while runtime.running:
            # short waits, so a stop is seen at once, even in lockstep's long state timeout
            state = self._states.take(timeout_s=min(state_timeout_s, STOP_POLL_S))
            if self._reset.is_set():
                self._reset.clear()
                self.core.reset()
                log.info("sim reset: controller state cleared")
            if state is None:
                if time.monotonic() - last_state_at < state_timeout_s:
                    continue
                if last_state is not None and not state_stale_reported:
                    runtime.report_error(runtime.keys.state,
                                         f"no state for {1e3 * state_timeout_s:.0f} ms after tick "
                                         f"{last_state.k}: commanding damping")
                    self._command_pub.put(self.core.damping_command(last_state.k))
                    runtime.mode = "damping"
                    state_stale_reported = True
                continue
            state_stale_reported = False
            last_state_at = time.monotonic()
            if (last_state is not None and last_command is not None
                    and state.k == last_state.k and state.t == last_state.t):
                self._command_pub.put(last_command)  # the same state again
                continue
            last_state = state
            if self.lockstep:
                self._wait_for_plan(state.k)
            latest = self._plans.peek()
            plan, received_t_s = latest if latest is not None else (None, None)
            out = self.core.step(state, plan, received_t_s)
            self._command_pub.put(out.command)
            last_command = out.command
            runtime.timer.record(out.solve_time_s)
            runtime.mode = str(out.status)
            if out.error:
                runtime.report_error(runtime.keys.command, out.error)


def main(robot: str, lockstep: bool = False) -> None:
    with ServiceRuntime("wbc", robot, priority="realtime") as runtime:
        WbcNode(runtime, WbcCore(WbcConfig(robot=robot)), lockstep=lockstep).run()

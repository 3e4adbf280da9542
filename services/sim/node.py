"""Zenoh adapter of the sim: publishes `sim/state` (and `sim/clock` with every 8th state);
takes `wbc/command`, `sim/push`, `sim/reset`.

Two clocks (DESIGN §4):

* real time (default): the sim is the clock. It publishes state k, sleeps until tick k+1, then
  steps with the latest command it holds (zero-order hold). Command k not in by then is a miss.
* lockstep: after publishing state k the sim waits for command k, and for every lockstep
  participant (operator, scenario, a responding monitor: ``shared/lockstep.py``) to have handled
  state k, before stepping, so a run is repeatable whatever the load. While no controller's
  liveliness token is seen it keeps real time (the drives hold the robot in freeze), so a
  lockstep sim never hangs for want of a controller.

Messages from Zenoh threads are queued and applied by the loop thread at the start of a tick; the
core is only ever touched by the loop thread.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass

import zenoh

from vaeloco.services.sim.core import SimConfig, SimCore
from vaeloco.services.sim.drives import DriveConfig
from vaeloco.shared.clock import is_clock_tick
from vaeloco.shared.lockstep import LockstepBarrier
from vaeloco.shared.messages import Clock, JointCommand, MessageError, Push, Reset, RobotState
from vaeloco.shared.runtime import ServiceRuntime

log = logging.getLogger("vaeloco.sim")
CATCH_UP_LIMIT_S = 0.1  # further behind than this, real time re-anchors instead of racing
STARTUP_WAIT_S = 2.0  # how long the first state waits for the network to know its subscribers
# Lockstep: how long the first state waits for every participant to say it follows. Long: one that
# starts late on a loaded machine would otherwise miss what it decides at the first ticks.
LOCKSTEP_FOLLOW_WAIT_S = 20.0


@dataclass(frozen=True)
class SimNodeConfig:
    sim: SimConfig = SimConfig()
    lockstep: bool = False
    duration_s: float | None = None  # stop after this much robot time (None: until signalled)
    lockstep_timeout_s: float = 1.0  # a controller silent this long is reported, then waited on


class SimNode:
    def __init__(self, runtime: ServiceRuntime, config: SimNodeConfig) -> None:
        self.runtime = runtime
        self.config = config
        self.core = SimCore(config.sim)
        keys = runtime.keys
        self._state_pub = runtime.publisher(keys.state, express=True)
        self._clock_pub = runtime.publisher(keys.clock, express=True)
        self._last_clock: Clock | None = None  # what a lockstep resend repeats
        self._lock = threading.Condition()
        self._command: JointCommand | None = None
        self._pending: list[Push | Reset] = []
        self._controller_alive = False
        runtime.subscribe(keys.command, JointCommand, self._on_command)
        runtime.subscribe(keys.push, Push, self._on_event)
        runtime.subscribe(keys.reset, Reset, self._on_event)
        self._alive_sub = runtime.session.liveliness().declare_subscriber(
            keys.alive("wbc"), self._on_controller_liveliness, history=True)
        self._barrier = LockstepBarrier(runtime, self._lock) if config.lockstep else None
        if config.lockstep:  # give a controller that is already up the time to be seen
            with self._lock:
                self._lock.wait_for(lambda: self._controller_alive,
                                    timeout=config.lockstep_timeout_s)

    # ------------------------------------------------------------------ Zenoh threads
    def _on_command(self, cmd: JointCommand, _key: str) -> None:
        with self._lock:
            # Refuse here, not only in the core, so a bad command can never shadow good ones.
            if cmd.k > self.core.k:
                raise MessageError(f"command for tick {cmd.k} arrived at tick {self.core.k} "
                                 "(from the future)")
            if self._command is not None and cmd.k < self._command.k:
                raise MessageError(f"command for tick {cmd.k} after one for "
                                   f"{self._command.k}")
            self._command = cmd
            self._lock.notify_all()

    def _on_event(self, msg: Push | Reset, _key: str) -> None:
        if isinstance(msg, Push):
            self.core.check_push(msg)  # refused here, so the rejection reaches its sender
        with self._lock:
            self._pending.append(msg)

    def _on_controller_liveliness(self, sample: zenoh.Sample) -> None:
        with self._lock:
            self._controller_alive = sample.kind == zenoh.SampleKind.PUT
            self._lock.notify_all()

    # ------------------------------------------------------------------ loop thread
    def _publish(self, state: RobotState, again: bool = False) -> None:
        """State k, then (every ``CLOCK_TICKS``) the robot clock at k. ``again`` (a lockstep
        resend) repeats the last clock too: a participant on the clock that lost it (matched
        late at start-up) would otherwise wait for the next one, which never comes while the
        sim waits for it."""
        self._state_pub.put(state)
        if is_clock_tick(state.k):
            self._last_clock = Clock(k=state.k, t=state.t)
            self._clock_pub.put(self._last_clock)
        elif again and self._last_clock is not None:
            self._clock_pub.put(self._last_clock)

    def _take_inputs(self) -> None:
        with self._lock:
            cmd, pending = self._command, self._pending
            self._pending = []
        for msg in pending:
            if isinstance(msg, Push):
                self.core.push(msg)
                log.info("push %s N for %.3f s%s", list(msg.force_world), msg.duration_s,
                         " (fall test)" if msg.fall_test else "")
            else:
                self.core.reset(msg)
                log.info("reset to (%.2f, %.2f) yaw %.2f", msg.x_m, msg.y_m, msg.yaw_rad)
        if cmd is not None and cmd.k != self.core.last_command_k:
            try:
                self.core.accept_command(cmd)
            except ValueError as exc:
                self.runtime.reject(self.runtime.keys.command, str(exc))

    def _ready_to_step(self, k: int) -> bool:
        if self._command is None or self._command.k < k:
            return False
        return self._barrier is None or not self._barrier.behind(k)

    def _wait_for_command(self, k: int) -> None:
        """Lockstep: block until command k is in and every participant has handled state k,
        or no controller is alive.

        Every ``lockstep_timeout_s`` without it, state k is published again: a state lost on
        the way (a subscriber matched late at start-up, a congested link) would otherwise leave
        sim and controller each waiting for the other.
        """
        resends = 0
        deadline = time.monotonic() + self.config.lockstep_timeout_s
        with self._lock:
            while (self.runtime.running and self._controller_alive
                   and not self._ready_to_step(k)):
                self._lock.wait(timeout=0.05)
                if time.monotonic() > deadline:
                    resends += 1
                    deadline = time.monotonic() + self.config.lockstep_timeout_s
                    self._publish(self.core.state, again=True)
                    if resends == 1:
                        waiting_for = (["wbc"] if self._command is None or self._command.k < k
                                       else []) + (self._barrier.behind(k) if self._barrier
                                                   else [])
                        self.runtime.report_error(
                            self.runtime.keys.command,
                            f"lockstep: {', '.join(waiting_for)} not done with tick {k} after "
                            f"{self.config.lockstep_timeout_s} s; state {k} sent again, waiting")

    def run(self) -> None:
        core, runtime = self.core, self.runtime
        dt_s = 1.0 / self.config.sim.control_rate_hz
        max_ticks = (None if self.config.duration_s is None
                     else round(self.config.duration_s * self.config.sim.control_rate_hz))
        runtime.mode = core.mode.value
        runtime.ready()
        # Whoever started before the sim (recorder, controller) gets the stream from tick 0.
        if not self._state_pub.wait_for_subscribers(STARTUP_WAIT_S):
            log.info("no subscriber to %s after %.0f s: starting anyway", runtime.keys.state,
                     STARTUP_WAIT_S)
        if self._barrier is not None and not self._barrier.wait(-1, LOCKSTEP_FOLLOW_WAIT_S):
            runtime.report_error(runtime.keys.state,
                                 f"lockstep: {', '.join(self._barrier.behind(-1))} not following "
                                 f"after {LOCKSTEP_FOLLOW_WAIT_S:.0f} s: starting anyway")
        self._publish(core.state)
        next_tick_s = time.monotonic() + dt_s
        while runtime.running and (max_ticks is None or core.k < max_ticks):
            if self.config.lockstep and self._controller_alive:
                self._wait_for_command(core.k)
                next_tick_s = time.monotonic()
            else:
                now = time.monotonic()
                if next_tick_s - now > 0:
                    time.sleep(next_tick_s - now)
                elif now - next_tick_s > CATCH_UP_LIMIT_S:
                    log.warning("sim %.0f ms behind real time; re-anchoring",
                                1e3 * (now - next_tick_s))
                    next_tick_s = now
                next_tick_s += dt_s
            t0 = time.perf_counter()
            self._take_inputs()
            if core.mode.value == "command" and core.last_command_k < core.k:
                runtime.timer.miss()  # command k did not arrive by tick k+1
            state, events = core.step()
            self._publish(state)
            runtime.timer.record(time.perf_counter() - t0)
            runtime.mode = core.mode.value
            for event in events:
                runtime.report_error(runtime.keys.command, event)
        log.info("sim stopped at tick %d (t = %.3f s)", core.k, core.state.t)

    def close(self) -> None:
        self._alive_sub.undeclare()
        if self._barrier is not None:
            self._barrier.close()


def main(robot: str, lockstep: bool = False, duration_s: float | None = None,
         friction: float = 0.8, seed: int = 0, drive_hold_s: float | None = None) -> None:
    drives = DriveConfig() if drive_hold_s is None else DriveConfig(hold_s=drive_hold_s)
    config = SimNodeConfig(sim=SimConfig(robot=robot, friction=friction, seed=seed,
                                         drives=drives),
                           lockstep=lockstep, duration_s=duration_s)
    with ServiceRuntime("sim", robot, priority="realtime") as runtime:
        node = SimNode(runtime, config)
        try:
            node.run()
        finally:
            node.close()

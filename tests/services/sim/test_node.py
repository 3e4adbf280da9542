"""The sim's Zenoh adapter in lockstep, with real processes over a loopback router: a
participant on the 50 Hz robot clock that lost a clock (matched late at start-up) is sent it
again with the state the sim repeats, so the run goes on instead of waiting forever.

The case seen in the suite: the sim passed tick 0 without waiting (its controller's token not
seen yet) while the operator's clock subscription was not yet matched; at tick 1 the sim waited
for an operator that waited for a clock, and resending state 1 (no clock tick) never ended it."""

from __future__ import annotations

import threading
import time

from tests.helpers import loopback_system, wait_alive
from vaeloco.shared.keys import Keys
from vaeloco.shared.lockstep import LockstepParticipant
from vaeloco.shared.messages import Clock, RobotState
from vaeloco.shared.runtime import ServiceRuntime
from vaeloco.shared.zenoh_settings import ZenohSettings

KEYS = Keys("anymal_b")


def test_a_participant_that_lost_the_first_clock_gets_it_again_and_the_run_goes_on() -> None:
    with loopback_system() as procs:
        settings = ZenohSettings(mode="client", connect=(procs.endpoint,), listen=())
        with ServiceRuntime("scenario", "anymal_b", settings,
                            install_signal_handlers=False) as runtime:
            clocks: list[int] = []
            ticks: list[int] = []
            lock = threading.Lock()
            participant = LockstepParticipant(runtime)

            def on_clock(clock: Clock, _key: str) -> None:
                with lock:
                    clocks.append(clock.k)
                    if len(clocks) == 1:  # the first clock "lost", tick 0 passed anyway
                        participant.done(0)
                        return
                participant.done_until_next_clock(clock.k)

            def on_state(state: RobotState, _key: str) -> None:
                with lock:
                    ticks.append(state.k)

            runtime.subscribe(KEYS.clock, Clock, on_clock)
            runtime.subscribe(KEYS.state, RobotState, on_state)
            procs.start("run", "wbc", "--robot", "anymal_b", "--lockstep")
            procs.start("run", "planner", "--robot", "anymal_b", "--planner-mode", "stand")
            for service in ("wbc", "planner"):
                wait_alive(runtime.session, KEYS.alive(service))
            procs.start("run", "sim", "--robot", "anymal_b", "--lockstep", "--duration", "2")
            deadline = time.monotonic() + 30.0  # the sim resends after 1 s
            while time.monotonic() < deadline:
                with lock:
                    if ticks and ticks[-1] >= 40:
                        break
                time.sleep(0.05)
            with lock:
                assert ticks and ticks[-1] >= 40, f"the sim stopped at tick {ticks[-1:]}"
                # the lost clock 0 came again (a resend), then the run went on clock by clock
                assert clocks[:2] == [0, 0], clocks[:6]
                assert clocks[2:5] == [8, 16, 24], clocks[:6]
            participant.close()

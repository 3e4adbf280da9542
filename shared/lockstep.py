"""Lockstep beyond the control loop: every service whose output feeds back into it steps too.

In lockstep the sim publishes state k and steps only once the WBC's command k is in (DESIGN §4).
That alone repeats the control loop, but not what steers it: the scenario's gait requests, the
operator's ramps and the monitor's override would land at whatever tick they happen to arrive.
So each such service is a *participant*: it declares the token ``<service>/lockstep`` and, while
the sim runs in lockstep (the sim's own token ``sim/lockstep``), publishes ``<service>/tick``
(:class:`TickDone`) once it has handled state k and sent everything it decided from it (a
participant on the 50 Hz robot clock, the operator or the scenario, says the last tick before the
next clock: nothing it decides can change in between). The sim
steps from k only when every live participant has said so (:class:`LockstepBarrier`). A
participant says ``tick -1`` as soon as it sees the sim's token, and the sim publishes its first
state only once every participant has: a state that a participant missed would have to be sent
again, and a state seen twice is a different run.

Why that fixes the tick of every decision: a participant sends its outputs and then its
``tick``, on one session, so through the router they travel in that order; the sim sends state
k+1 only after the ``tick``; so everything decided from state k reaches its reader before state
k+1 does. The readers take their inputs in the order of the state stream: the planner uses the
gait it holds when state k arrives (not when it gets round to planning), the operator applies a
request between the states it came between. This holds for services that are clients of one
router (the default of ``vaeloco up`` and compose); between peers, two links may reorder.
"""

from __future__ import annotations

import logging
import threading

import zenoh

from vaeloco.shared.clock import CLOCK_TICKS
from vaeloco.shared.messages import TickDone
from vaeloco.shared.runtime import ServiceRuntime

log = logging.getLogger("vaeloco.lockstep")


def _service_of_token(key: str) -> str:
    return str(key).split("/")[2]


class LockstepParticipant:
    """A service that takes part: call :meth:`done` after handling each state."""

    def __init__(self, runtime: ServiceRuntime) -> None:
        self.runtime = runtime
        keys = runtime.keys
        self._active = threading.Event()
        self._done_pub = runtime.publisher(keys.tick_done(runtime.service), express=True,
                                           count=False)
        self._sim_sub = runtime.session.liveliness().declare_subscriber(
            keys.lockstep("sim"), self._on_sim_lockstep, history=True)
        self._token = runtime.session.liveliness().declare_token(
            keys.lockstep(runtime.service))

    def _on_sim_lockstep(self, sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.PUT:
            self._active.set()
            self._done_pub.put(TickDone(k=-1))  # following: the sim may start
        else:
            self._active.clear()

    @property
    def active(self) -> bool:
        """Whether the sim runs in lockstep now (only then is :meth:`done` sent)."""
        return self._active.is_set()

    def done(self, k: int) -> None:
        """State ``k`` is handled and everything decided from it is sent."""
        if self._active.is_set():
            self._done_pub.put(TickDone(k=k))

    def done_until_next_clock(self, clock_k: int) -> None:
        """A participant on the 50 Hz robot clock has handled the clock of state ``clock_k``:
        it decides nothing before the next clock, so the ticks up to that one are done too."""
        self.done(clock_k + CLOCK_TICKS - 1)

    def close(self) -> None:
        self._token.undeclare()
        self._sim_sub.undeclare()


class LockstepBarrier:
    """The sim's side: the live participants and the newest tick each has handled.

    ``cond``: the condition the sim waits on for its command, notified here too, so that one
    wait covers both (default: a condition of its own)."""

    def __init__(self, runtime: ServiceRuntime, cond: threading.Condition | None = None) -> None:
        self.runtime = runtime
        keys = runtime.keys
        self._cond = cond or threading.Condition()
        # live participant -> newest tick handled (-1: following, none yet; -2: not following)
        self._done: dict[str, int] = {}
        # every sender's newest tick, a participant's token seen or not yet: its ``tick -1`` can
        # overtake the token (they travel different ways), and must not be lost then
        self._latest: dict[str, int] = {}
        # through the runtime's dispatch: a tick is never seen before what its sender sent
        # ahead of it (the scenario's push). Declared before the token: a participant answers
        # the token at once with ``tick -1``, which must find this subscriber in place.
        runtime.subscribe(keys.ticks_done, TickDone, self._on_done)
        self._participants_sub = runtime.session.liveliness().declare_subscriber(
            keys.lockstep_participants, self._on_participant, history=True)
        self._token = runtime.session.liveliness().declare_token(keys.lockstep("sim"))

    def _on_participant(self, sample: zenoh.Sample) -> None:
        service = _service_of_token(sample.key_expr)
        if service == "sim":
            return
        with self._cond:
            if sample.kind == zenoh.SampleKind.PUT:
                self._done.setdefault(service, self._latest.get(service, -2))
                log.info("lockstep: %s takes part", service)
            else:
                self._done.pop(service, None)
                self._latest.pop(service, None)  # a restarted one starts over
                log.info("lockstep: %s left", service)
            self._cond.notify_all()

    def _on_done(self, done: TickDone, key: str) -> None:
        service = _service_of_token(key)
        k = done.k
        with self._cond:
            self._latest[service] = max(self._latest.get(service, -2), k)
            if service in self._done:
                self._done[service] = max(self._done[service], k)
                self._cond.notify_all()

    def behind(self, k: int) -> list[str]:
        """The live participants that have not handled state ``k`` yet."""
        with self._cond:
            return sorted(s for s, done in self._done.items() if done < k)

    def wait(self, k: int, timeout_s: float) -> bool:
        """Until every live participant has handled state ``k`` (False after ``timeout_s``)."""
        with self._cond:
            return self._cond.wait_for(lambda: not self.behind(k), timeout=timeout_s)

    def close(self) -> None:
        self._participants_sub.undeclare()
        self._token.undeclare()

"""Key expressions `vaeloco/<robot>/<service>/<topic>`: the owner service in the key (DESIGN §3)."""

from __future__ import annotations

import re
from dataclasses import dataclass

PREFIX = "vaeloco"
SERVICES = ("sim", "planner", "wbc", "monitor", "operator", "recorder", "scenario", "foxglove",
            "launcher")
_CHUNK = re.compile(r"^[A-Za-z0-9_\-]+$")


def _check_chunk(what: str, value: str) -> str:
    if not _CHUNK.match(value):
        raise ValueError(f"{what} {value!r} must be letters, digits, '_' or '-' (one key chunk)")
    return value


@dataclass(frozen=True)
class Keys:
    """All key expressions of one robot's system."""

    robot: str

    def __post_init__(self) -> None:
        _check_chunk("robot name", self.robot)

    def of(self, service: str, topic: str) -> str:
        return f"{PREFIX}/{self.robot}/{_check_chunk('service', service)}/{topic}"

    @property
    def all(self) -> str:
        """Every key of this robot (what the recorder subscribes to)."""
        return f"{PREFIX}/{self.robot}/**"

    # data flow
    @property
    def state(self) -> str:
        return self.of("sim", "state")

    @property
    def clock(self) -> str:
        return self.of("sim", "clock")

    @property
    def push(self) -> str:
        return self.of("sim", "push")

    @property
    def reset(self) -> str:
        return self.of("sim", "reset")

    @property
    def plan(self) -> str:
        return self.of("planner", "plan")

    @property
    def latent(self) -> str:
        return self.of("planner", "latent")

    @property
    def command(self) -> str:
        return self.of("wbc", "command")

    @property
    def gait_set(self) -> str:
        return self.of("operator", "gait/set")

    @property
    def gait(self) -> str:
        return self.of("operator", "gait")

    @property
    def override(self) -> str:
        return self.of("monitor", "override")

    @property
    def elbo(self) -> str:
        return self.of("monitor", "elbo")

    @property
    def event(self) -> str:
        return self.of("monitor", "event")

    # every service
    def stats(self, service: str) -> str:
        return self.of(service, "stats")

    def error(self, service: str) -> str:
        return self.of(service, "error")

    def alive(self, service: str) -> str:
        return self.of(service, "alive")

    # lockstep (shared/lockstep.py)
    def lockstep(self, service: str) -> str:
        """Liveliness token: the sim runs in lockstep (``sim``), or a service takes part."""
        return self.of(service, "lockstep")

    @property
    def lockstep_participants(self) -> str:
        return f"{PREFIX}/{self.robot}/*/lockstep"

    def tick_done(self, service: str) -> str:
        return self.of(service, "tick")

    @property
    def all_stats(self) -> str:
        """Every service's heartbeat (:meth:`stats`)."""
        return f"{PREFIX}/{self.robot}/*/stats"

    @property
    def ticks_done(self) -> str:
        return f"{PREFIX}/{self.robot}/*/tick"


def service_of(key: str) -> str | None:
    """The owner service named in a key, or None for a key outside the scheme."""
    parts = key.split("/")
    return parts[2] if len(parts) >= 4 and parts[0] == PREFIX else None

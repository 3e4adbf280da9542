"""Zenoh session settings: mode and endpoints from flags or environment, loopback by default.

Multicast scouting is always off: services find each other through the router they connect to
(gossip scouting over that link), never by flooding the network.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field

import zenoh

DEFAULT_ROUTER_ENDPOINT = "tcp/127.0.0.1:7447"
ENV_MODE = "VAELOCO_ZENOH_MODE"
ENV_CONNECT = "VAELOCO_ZENOH_CONNECT"
ENV_LISTEN = "VAELOCO_ZENOH_LISTEN"
MODES = ("peer", "client", "router")


def _split(value: str | None) -> tuple[str, ...]:
    return tuple(part.strip() for part in (value or "").split(",") if part.strip())


@dataclass(frozen=True)
class ZenohSettings:
    """How a process joins the Zenoh network."""

    mode: str = "peer"
    connect: tuple[str, ...] = (DEFAULT_ROUTER_ENDPOINT,)
    listen: tuple[str, ...] = field(default=("tcp/127.0.0.1:0",))

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"zenoh mode {self.mode!r} is not one of {MODES}")

    @classmethod
    def from_env(cls, mode: str | None = None, connect: str | None = None,
                 listen: str | None = None) -> ZenohSettings:
        """Flags win over the environment, the environment over the loopback defaults."""
        mode = mode or os.environ.get(ENV_MODE) or "peer"
        connect_eps = _split(connect or os.environ.get(ENV_CONNECT)) or (DEFAULT_ROUTER_ENDPOINT,)
        default_listen = () if mode == "client" else ("tcp/127.0.0.1:0",)
        listen_eps = _split(listen or os.environ.get(ENV_LISTEN)) or default_listen
        return cls(mode=mode, connect=connect_eps, listen=listen_eps)

    def to_config(self) -> zenoh.Config:
        config = zenoh.Config()
        config.insert_json5("mode", json.dumps(self.mode))
        config.insert_json5("connect/endpoints", json.dumps(list(self.connect)))
        config.insert_json5("listen/endpoints", json.dumps(list(self.listen)))
        config.insert_json5("scouting/multicast/enabled", "false")
        config.insert_json5("timestamping/enabled", "true")
        return config

    def as_env(self) -> dict[str, str]:
        """The environment that makes a child process join with these settings."""
        return {ENV_MODE: self.mode, ENV_CONNECT: ",".join(self.connect),
                ENV_LISTEN: ",".join(self.listen)}


def router_settings(listen_endpoint: str = DEFAULT_ROUTER_ENDPOINT) -> ZenohSettings:
    """A router listening on one endpoint and connecting nowhere (what ``vaeloco router`` runs)."""
    return ZenohSettings(mode="router", connect=(), listen=(listen_endpoint,))

"""Zenoh session settings: mode and endpoints from flags or environment, loopback by default.

Multicast scouting is always off: services find each other through the router they connect to
(gossip scouting over that link), never by flooding the network.

With credentials (a folder made by ``vaeloco credentials make``, ``$VAELOCO_CREDENTIALS``) a
session logs in as its identity (``$VAELOCO_ZENOH_USER``: a service's name, or ``user``) and is
a client of the router; the router checks every login and applies the ACL of
:mod:`shared.zenoh_access`. Without credentials nothing is checked (the open system of tests).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from vaeloco.shared.zenoh_access import USER, access_control, dictionary_file, read_login

DEFAULT_ROUTER_ENDPOINT = "tcp/127.0.0.1:7447"
ENV_MODE = "VAELOCO_ZENOH_MODE"
ENV_CONNECT = "VAELOCO_ZENOH_CONNECT"
ENV_LISTEN = "VAELOCO_ZENOH_LISTEN"
ENV_CREDENTIALS = "VAELOCO_CREDENTIALS"
ENV_USER = "VAELOCO_ZENOH_USER"
MODES = ("peer", "client", "router")
ZENOH_RUNTIME_ENV = "ZENOH_RUNTIME"  # zenoh's own variable for its thread pools
# Ours: one network thread, one transmit thread and one for the rest, instead of zenoh's pools
# of several each. At 400 Hz every message otherwise wakes a pool's parked threads in turn
# (`python -m bench.message_cost`: a wake-up costs ≈ 40 µs of CPU on a 2-core VM), and with
# one network thread every subscription's samples arrive in one order, on one thread.
LEAN_RUNTIME = ("(app: (worker_threads: 1), rx: (worker_threads: 1), tx: (worker_threads: 1), "
                "net: (handover: app), acc: (handover: app))")


def _split(value: str | None) -> tuple[str, ...]:
    return tuple(part.strip() for part in (value or "").split(",") if part.strip())


@dataclass(frozen=True)
class ZenohSettings:
    """How a process joins the Zenoh network."""

    mode: str = "peer"
    connect: tuple[str, ...] = (DEFAULT_ROUTER_ENDPOINT,)
    listen: tuple[str, ...] = field(default=("tcp/127.0.0.1:0",))
    credentials: Path | None = None  # the credentials folder; None: no authentication, no ACL
    user: str = USER  # the identity this session logs in as (with credentials)

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"zenoh mode {self.mode!r} is not one of {MODES}")
        if self.credentials is not None and self.mode == "peer":
            raise ValueError("with credentials a session is a client of the router (or the "
                             "router), not a peer: see shared/zenoh_access.py")

    @classmethod
    def from_env(cls, mode: str | None = None, connect: str | None = None,
                 listen: str | None = None, credentials: str | Path | None = None,
                 user: str | None = None) -> ZenohSettings:
        """Flags win over the environment, the environment over the loopback defaults (peer
        without credentials, client with them)."""
        credentials = credentials or os.environ.get(ENV_CREDENTIALS) or None
        mode = mode or os.environ.get(ENV_MODE) or ("client" if credentials else "peer")
        connect_eps = _split(connect or os.environ.get(ENV_CONNECT)) or (DEFAULT_ROUTER_ENDPOINT,)
        default_listen = () if mode == "client" else ("tcp/127.0.0.1:0",)
        listen_eps = _split(listen or os.environ.get(ENV_LISTEN)) or default_listen
        return cls(mode=mode, connect=connect_eps, listen=listen_eps,
                   credentials=None if credentials is None else Path(credentials),
                   user=user or os.environ.get(ENV_USER) or USER)

    def to_config(self) -> zenoh.Config:
        config = zenoh.Config()
        config.insert_json5("mode", json.dumps(self.mode))
        config.insert_json5("connect/endpoints", json.dumps(list(self.connect)))
        config.insert_json5("listen/endpoints", json.dumps(list(self.listen)))
        config.insert_json5("scouting/multicast/enabled", "false")
        config.insert_json5("timestamping/enabled", "true")
        if self.credentials is not None:
            self._insert_access(config, self.credentials)
        return config

    def _insert_access(self, config: zenoh.Config, credentials: Path) -> None:
        """The router: the dictionary and the ACL; anyone else: its login."""
        if self.mode == "router":
            dictionary = dictionary_file(credentials)
            if not dictionary.is_file():
                raise ValueError(f"no {dictionary.name} in {credentials} (make it with "
                                 "`vaeloco credentials make DIR`)")
            config.insert_json5("transport/auth/usrpwd/dictionary_file",
                                json.dumps(str(dictionary.resolve())))
            config.insert_json5("access_control", json.dumps(access_control()))
        else:
            user, password = read_login(credentials, self.user)
            config.insert_json5("transport/auth/usrpwd/user", json.dumps(user))
            config.insert_json5("transport/auth/usrpwd/password", json.dumps(password))

    def as_env(self) -> dict[str, str]:
        """The environment that makes a child process join with these settings (a service's
        identity is its name, set by ``vaeloco run``)."""
        env = {ENV_MODE: self.mode, ENV_CONNECT: ",".join(self.connect),
               ENV_LISTEN: ",".join(self.listen)}
        env[ENV_CREDENTIALS] = "" if self.credentials is None else str(self.credentials)
        return env


def router_settings(listen_endpoint: str = DEFAULT_ROUTER_ENDPOINT,
                    credentials: Path | None = None) -> ZenohSettings:
    """A router listening on one endpoint and connecting nowhere (what ``vaeloco router`` runs);
    with credentials it authenticates every session and enforces the ACL."""
    return ZenohSettings(mode="router", connect=(), listen=(listen_endpoint,),
                         credentials=credentials)

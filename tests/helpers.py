"""Test helpers: valid and corrupted messages, and real service processes on loopback."""

from __future__ import annotations

import contextlib
import math
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import msgpack
import numpy as np
import zenoh

from vaeloco.launcher import free_port, service_environment, wait_for_port
from vaeloco.shared.messages import ANY, Message, to_map
from vaeloco.shared.zenoh_settings import ZenohSettings


def valid_message(cls: type[Message], rng: np.random.Generator, horizon: int = 5) -> Message:
    """A random message that satisfies its contract."""
    values = {}
    for name, spec in cls.field_specs().items():
        if spec.kind == "array":
            shape = tuple(horizon if n == ANY else n for n in spec.shape)
            values[name] = rng.uniform(max(spec.low, -10.0), min(spec.high, 10.0), size=shape)
        elif spec.kind == "message":
            values[name] = valid_message(spec.message, rng)
        elif spec.kind == "int":
            values[name] = int(rng.integers(0, 1000))
        elif spec.kind == "float":
            values[name] = float(rng.uniform(max(spec.low, -10.0), min(spec.high, 10.0)))
        elif spec.kind == "bool":
            values[name] = bool(rng.integers(0, 2))
        else:
            values[name] = spec.choices[0] if spec.choices else "text"
    return cls(**values)


CORRUPTIONS = ("unknown_schema", "wrong_version", "unknown_field", "missing_field", "wrong_shape",
               "wrong_dtype", "short_data", "nan", "inf", "wrong_type", "out_of_range")


def corrupt(cls: type[Message], obj: dict, how: str, rng: np.random.Generator) -> dict:
    """One kind of contract violation applied to a valid message map ({} if none applies)."""
    obj = dict(obj)
    specs = cls.field_specs()
    bounded = [k for k, spec in specs.items() if math.isfinite(spec.low) or
               math.isfinite(spec.high)]
    fields = sorted(set(obj) - {"schema", "v"})
    arrays = [k for k in fields if isinstance(obj[k], dict) and "data" in obj[k]]
    numbers = [k for k in fields if isinstance(obj[k], float)]
    if how == "unknown_schema":
        obj["schema"] = "vaeloco.Nope"
    elif how == "wrong_version":
        obj["v"] = 99
    elif how == "unknown_field":
        obj["bogus"] = 1.0
    elif how == "missing_field":
        del obj[fields[0]]
    elif how == "wrong_shape" and arrays:
        obj[arrays[0]] = dict(obj[arrays[0]], shape=[7, 7], data=b"\0" * 392)
    elif how == "wrong_dtype" and arrays:
        obj[arrays[0]] = dict(obj[arrays[0]], dtype="<f4")
    elif how == "short_data" and arrays:
        obj[arrays[0]] = dict(obj[arrays[0]], data=obj[arrays[0]]["data"][:-3])
    elif how in ("nan", "inf") and arrays:
        name = arrays[int(rng.integers(len(arrays)))]
        values = np.frombuffer(obj[name]["data"], dtype=np.float64).copy()
        values[int(rng.integers(values.size))] = math.nan if how == "nan" else -math.inf
        obj[name] = dict(obj[name], data=values.tobytes())
    elif how in ("nan", "inf") and numbers:
        obj[numbers[0]] = math.nan if how == "nan" else math.inf
    elif how == "wrong_type":
        obj[fields[0]] = [[1.0], [2.0, 3.0]]  # ragged: fits no field kind
    elif how == "out_of_range" and bounded:
        name = bounded[int(rng.integers(len(bounded)))]
        spec = specs[name]
        value = spec.high + 1.0 if math.isfinite(spec.high) else spec.low - 1.0
        if spec.kind == "int":
            obj[name] = int(spec.low) - 1  # counters and ticks start at 0
        elif spec.kind == "array":
            values = np.frombuffer(obj[name]["data"], dtype=np.float64).copy()
            obj[name] = dict(obj[name], data=np.full_like(values, value).tobytes())
        else:
            obj[name] = float(value)
    else:
        return {}
    return obj


def bad_payloads(cls: type[Message], seed: int = 0, partial: bool = False) -> list[bytes]:
    """Malformed msgpack and JSON plus every applicable contract violation of ``cls``.

    ``partial``: the key takes partial updates, so a missing field is no violation there.
    """
    rng = np.random.default_rng(seed)
    payloads = [b"", b"\xc1\xff\x00", b"not msgpack at all", b'{"json": ', b"[1, 2, 3]",
                msgpack.packb([1, 2, 3]), msgpack.packb({"schema": cls.SCHEMA})]
    for how in CORRUPTIONS:
        if partial and how == "missing_field":
            continue
        bad = corrupt(cls, to_map(valid_message(cls, rng)), how, rng)
        if bad:
            payloads.append(msgpack.packb(bad, use_bin_type=True))
    return payloads


class Processes:
    """Service processes started by a test; every one is stopped at the end, whatever happens."""

    def __init__(self, endpoint: str, credentials: Path | None = None) -> None:
        self.endpoint = endpoint
        self.credentials = credentials  # with them the router checks logins and the ACL
        settings = (ZenohSettings(connect=(endpoint,)) if credentials is None else
                    ZenohSettings(mode="client", connect=(endpoint,), listen=(),
                                  credentials=credentials))
        self.env = service_environment(settings.as_env())  # as the launcher's services
        self.procs: list[subprocess.Popen] = []

    def start(self, *argv: str) -> subprocess.Popen:
        proc = subprocess.Popen([sys.executable, "-m", "vaeloco.cli", "--log-level", "WARNING",
                                 *argv], env=self.env, start_new_session=True)
        self.procs.append(proc)
        return proc

    def stop_all(self) -> None:
        for proc in reversed(self.procs):
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
        for proc in self.procs:
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


@contextlib.contextmanager
def loopback_system(credentials: Path | None = None) -> Iterator[Processes]:
    """A router on a free loopback port, and a place to start services connected to it (with
    ``credentials``: a router that checks them and every service its client)."""
    port = free_port()
    procs = Processes(f"tcp/127.0.0.1:{port}", credentials)
    try:
        procs.start("router", "--listen", procs.endpoint)
        wait_for_port(port, 30.0)
        yield procs
    finally:
        procs.stop_all()


def client_session(endpoint: str, credentials: Path | None = None,
                   user: str = "user") -> zenoh.Session:
    return zenoh.open(ZenohSettings(mode="client", connect=(endpoint,), listen=(),
                                    credentials=credentials, user=user).to_config())


def blocking_publisher(session: zenoh.Session, key: str) -> zenoh.Publisher:
    """A publisher that waits rather than drops when congested: a test's input is never shed
    on a loaded machine (zenoh's default drops)."""
    return session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)


def wait_alive(session: zenoh.Session, key: str, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if any(r.ok is not None for r in session.liveliness().get(key, timeout=0.5)):
            return
        time.sleep(0.05)
    raise TimeoutError(f"no liveliness token on {key}")

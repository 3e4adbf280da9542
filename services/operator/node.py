"""Zenoh adapter of the operator: ``operator/gait/set`` in, ``operator/gait`` out and queryable."""

from __future__ import annotations

import threading

import zenoh

from services.operator.core import OperatorCore
from shared.messages import encode
from shared.runtime import ServiceRuntime


def run_operator(runtime: ServiceRuntime, core: OperatorCore | None = None) -> None:
    """Serve until stopped. The effective gait is re-published on every change and answered to
    queries on the same key, so a late joiner gets it with one ``get``."""
    core = core or OperatorCore()
    keys = runtime.keys
    gait_pub = runtime.publisher(keys.gait, express=False)
    lock = threading.Lock()

    def on_request(payload: bytes, _key: str) -> None:
        with lock:
            gait = core.apply_request(payload)
        gait_pub.put(gait)

    def on_query(query: zenoh.Query) -> None:
        with lock:
            payload = encode(core.gait)
        query.reply(keys.gait, payload)

    runtime.subscribe(keys.gait_set, None, on_request)
    queryable = runtime.session.declare_queryable(keys.gait, on_query)
    runtime.mode = "serving"
    gait_pub.put(core.gait)
    try:
        runtime.wait()
    finally:
        queryable.undeclare()


def main(robot: str) -> None:
    with ServiceRuntime("operator", robot) as runtime:
        run_operator(runtime)

"""When the sender put a sample (its vaeloco send-time attachment, else its Zenoh timestamp),
and the inbox of a service that takes every key of a robot as it arrives (recorder, live view)."""

from __future__ import annotations

import queue
import time

import zenoh

from vaeloco.shared.runtime import send_time_ns


def zenoh_timestamp_ns(sample: zenoh.Sample) -> int | None:
    """The sample's Zenoh timestamp (NTP64 of the sender's hybrid logical clock) in ns since the
    UNIX epoch, or None if the sender's session does not stamp."""
    stamp = sample.timestamp
    if stamp is None:
        return None
    return int(stamp.get_time_as_ntp64().as_nanos())


def sender_time_ns(sample: zenoh.Sample) -> int | None:
    """The sender's clock when it put ``sample``: the send time a vaeloco publisher attaches, or
    the Zenoh timestamp of any other sender (a ``zenoh put``), or None."""
    return send_time_ns(sample) or zenoh_timestamp_ns(sample)


Received = tuple[str, bytes, int, int | None]  # key, payload, receive time, sender time (ns)


def new_inbox() -> queue.Queue[Received]:
    """An unbounded queue whose ``get(timeout=...)`` always returns by its deadline. Not a
    ``queue.SimpleQueue``: on CPython 3.11 its ``get(timeout=...)`` can wait forever once the
    deadline has passed inside it (after a ``put`` that a ``get_nowait`` consumed), which left a
    recorder blocked, deaf to SIGTERM, after the traffic stopped (tests/shared/test_zenoh_time.py
    repeats the pattern)."""
    return queue.Queue()


def subscribe_inbox(session: zenoh.Session, key_expr: str
                    ) -> tuple[zenoh.Subscriber, queue.Queue[Received]]:
    """Subscribe to ``key_expr``; every sample is queued with its receive and sender times. The
    Zenoh callback only enqueues, so a slow consumer never blocks the network threads."""
    inbox = new_inbox()

    def on_sample(sample: zenoh.Sample) -> None:
        inbox.put((str(sample.key_expr), sample.payload.to_bytes(), time.time_ns(),
                   sender_time_ns(sample)))

    return session.declare_subscriber(key_expr, on_sample), inbox

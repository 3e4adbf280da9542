"""When the sender put a sample: its vaeloco send-time attachment, else its Zenoh timestamp."""

from __future__ import annotations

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

"""The services' inbox (recorder, live view): a get with a timeout returns by its deadline in
the pattern that made CPython 3.11's SimpleQueue wait forever (a put consumed by get_nowait,
then a get whose deadline passes inside it)."""

import contextlib
import queue
import threading

from vaeloco.shared.zenoh_time import new_inbox


def get_with_timeout(inbox: queue.Queue, returned: threading.Event) -> None:
    with contextlib.suppress(queue.Empty):
        inbox.get(timeout=1e-9)
    returned.set()


def test_a_get_with_a_timeout_always_returns_after_a_drained_put():
    inbox = new_inbox()
    for attempt in range(2000):
        inbox.put(("key", b"", 0, None))
        inbox.get_nowait()
        returned = threading.Event()
        threading.Thread(target=get_with_timeout, args=(inbox, returned), daemon=True).start()
        assert returned.wait(2.0), f"get(timeout=1e-9) still waiting after 2 s (attempt {attempt})"

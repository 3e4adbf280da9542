"""A one-slot, latest-only mailbox between a Zenoh callback thread and a service's loop thread."""

from __future__ import annotations

import threading
from typing import Generic, TypeVar

T = TypeVar("T")


class Mailbox(Generic[T]):
    """Holds the newest item; ``take`` waits for one newer than the last taken."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._item: T | None = None
        self._version = 0
        self._taken = 0

    def put(self, item: T) -> None:
        with self._cond:
            self._item = item
            self._version += 1
            self._cond.notify_all()

    def take(self, timeout_s: float) -> T | None:
        """The newest item not yet taken, or None after ``timeout_s`` without one."""
        with self._cond:
            if not self._cond.wait_for(lambda: self._version > self._taken, timeout=timeout_s):
                return None
            self._taken = self._version
            return self._item

    def peek(self) -> T | None:
        with self._cond:
            return self._item

    def wait_for(self, predicate, timeout_s: float) -> bool:
        """Wait until ``predicate(item)`` holds for the newest item (False on timeout)."""
        with self._cond:
            return self._cond.wait_for(
                lambda: self._item is not None and predicate(self._item), timeout=timeout_s)

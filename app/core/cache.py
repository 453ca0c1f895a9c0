"""A small in-process cache: least recently used entries go first, entries may expire.

    LruCache(max_items, ttl_s=None, clock=time.monotonic)
        .get(key) -> value | None      None when absent or older than ttl_s
        .put(key, value)
        .clear()

Thread-safe (sync routes run in a thread pool). Each API process has its own caches; nothing is
shared between processes, so what is cached must be either checked against the database on each
use (reports: gaitlab.app.services.reports.subject_report_version) or bounded in age (tokens: ttl_s).
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Generic, TypeVar

V = TypeVar("V")


class LruCache(Generic[V]):
    def __init__(
        self, max_items: int, ttl_s: float | None = None, clock: Callable[[], float] = time.monotonic
    ):
        self.max_items, self.ttl_s, self.clock = max_items, ttl_s, clock
        self._items: OrderedDict[Hashable, tuple[float, V]] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, key: Hashable) -> V | None:
        with self._lock:
            entry = self._items.get(key)
            if entry is None:
                return None
            stored_at, value = entry
            if self.ttl_s is not None and self.clock() - stored_at >= self.ttl_s:
                del self._items[key]
                return None
            self._items.move_to_end(key)
            return value

    def put(self, key: Hashable, value: V) -> None:
        if self.max_items <= 0 or self.ttl_s == 0:
            return
        with self._lock:
            self._items[key] = (self.clock(), value)
            self._items.move_to_end(key)
            while len(self._items) > self.max_items:
                self._items.popitem(last=False)

    def clear(self) -> None:
        with self._lock:
            self._items.clear()

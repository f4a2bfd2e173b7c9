"""Answers about every frame (the timeline's states, the mistakes, the scores over all frames, the group
tracks behind the colours) that a page shows but must not wait for.

On a recording of tens of thousands of frames each of them takes seconds, and they change with every
action; computed inside a request handler they would hold the page for that long after every key. A
`Deferred` computes its answer on a thread of its own and hands out the last one computed meanwhile
(the page redraws when a newer one is ready). On data whose frames hold up to INLINE_WORK person pairs
in all (`small`) the answer takes milliseconds and is computed at once.
"""

from __future__ import annotations

import queue
import sys
import threading
import time
import traceback
from collections.abc import Callable, Hashable
from typing import Generic, TypeVar

INLINE_WORK = 1_000_000  # up to this many person pairs over all frames an answer is computed at once
FIRST_DELAY = 3.0  # seconds a first background answer waits: the page's first frame and panel go out first ...
FIRST_DRAW_WAIT = 10.0  # ... or, given a page's first-draw event, until a page has drawn (at most this long)


def small(dataset) -> bool:
    """Whether answers about every frame of `dataset` take milliseconds (SALSA: 1,145 frames of 18 people,
    0.37 million pairs): computed at once, not in the background."""
    return sum(f.n * f.n for f in dataset.frames) <= INLINE_WORK

T = TypeVar("T")


class Deferred(Generic[T]):
    """The answer of `compute(key)` for the latest key asked, computed in the background (or at once where
    `inline`); `on_ready()` runs after each background answer."""

    def __init__(self, compute: Callable[[Hashable], T], inline: bool, on_ready: Callable[[], None] | None = None,
                 name: str = "deferred", first_draw: threading.Event | None = None):
        self.compute, self.inline, self.on_ready, self.name = compute, inline, on_ready, name
        self.first_draw = first_draw  # set once a page has drawn its first frame: the first answer waits for it
        self.lock = threading.Lock()
        self.key: Hashable = None  # the key of `value`
        self.value: T | None = None
        self.wanted: Hashable = None  # the key asked for last, not yet answered
        self.busy = False

    def get(self, key: Hashable) -> T | None:
        """The answer for `key` where it is known, else the last one known (None before the first), while
        the one for `key` is computed."""
        if self.inline:
            with self.lock:
                if self.key != key or self.value is None:
                    self.key, self.value = key, self.compute(key)
                return self.value
        with self.lock:
            if self.key != key:
                self.wanted = key
                if not self.busy:
                    self.busy = True
                    threading.Thread(target=self._work, daemon=True, name=self.name).start()
            return self.value

    def fresh(self, key: Hashable) -> bool:
        """Whether the answer handed out is the one for `key`."""
        with self.lock:
            return self.key == key and self.value is not None

    def _work(self) -> None:
        if self.value is None:  # pure Python over every frame holds the interpreter: let the first frame out
            if self.first_draw is not None:
                self.first_draw.wait(FIRST_DRAW_WAIT)
            else:
                time.sleep(FIRST_DELAY)
        while True:
            with self.lock:
                key = self.wanted
                if key is None or key == self.key:
                    self.busy = False
                    return
            try:
                value = self.compute(key)
            except Exception:
                traceback.print_exc(file=sys.stderr)
                with self.lock:
                    self.busy, self.wanted = False, None
                return
            with self.lock:
                self.key, self.value = key, value
                if self.wanted == key:
                    self.wanted = None
            if self.on_ready is not None:
                try:
                    self.on_ready()
                except Exception:
                    traceback.print_exc(file=sys.stderr)


class Worker(Generic[T]):
    """A thread of its own that takes items put to it and hands each batch of those waiting to
    `handle` (a burst of puts is one call); started at the first put."""

    def __init__(self, handle: Callable[[list[T]], None], name: str):
        self.handle, self.name = handle, name
        self.items: queue.SimpleQueue[T] = queue.SimpleQueue()
        self.lock = threading.Lock()
        self.thread: threading.Thread | None = None

    def put(self, item: T) -> None:
        self.items.put(item)
        with self.lock:
            if self.thread is None:
                self.thread = threading.Thread(target=self._work, daemon=True, name=self.name)
                self.thread.start()

    def _work(self) -> None:
        while True:
            batch = [self.items.get()]
            while not self.items.empty():
                batch.append(self.items.get())
            try:
                self.handle(batch)
            except Exception:
                traceback.print_exc(file=sys.stderr)

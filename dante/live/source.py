"""A live source: a background thread per stream, every frame queued for each reader (the base of the
simulated stream in dante/live/sources.py and the Azure Kinect's in dante/live/kinect.py)."""

from __future__ import annotations

import queue
import threading
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence

import numpy as np

from dante.live.agents import Agent, add_agents

KINECT_BOUNDS = (np.array([-3.0, 0.5]), np.array([3.0, 6.0]))  # metres: what an Azure Kinect sees (NFOV)


class LiveSource(ABC):
    name = "live"
    angle_names: tuple[str, ...] = ("head", "body")

    def __init__(self, agents: Sequence[Agent] = ()):
        self.agents = list(agents)
        self._subscribers: list[queue.Queue] = []
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.error: Exception | None = None  # why the stream ended, if it failed
        self.finished = threading.Event()  # set when the stream has ended, for whatever reason

    @property
    def has_body(self) -> bool:
        """Whether its people have a body angle beside the head's (as Dataset.has_body)."""
        return len(self.angle_names) > 1

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The floor area (lower-left, upper-right corner) where people can appear."""
        return KINECT_BOUNDS

    @abstractmethod
    def frames(self, stop: Callable[[], bool]):
        """Yield frames as they arrive until stop() is true (runs in the background thread)."""

    def _run(self) -> None:
        try:
            for frame in self.frames(self._stop.is_set):
                frame = add_agents(frame, self.agents)
                for q in list(self._subscribers):
                    q.put(frame)
                if self._stop.is_set():
                    break
        except Exception as e:  # reported by the viewer, never a crash of it
            self.error = e
        finally:
            self.finished.set()

    def subscribe(self) -> queue.Queue:
        """A queue that receives every frame from now on."""
        q: queue.Queue = queue.Queue()
        self._subscribers.append(q)
        return q

    def start(self) -> "LiveSource":
        self._thread = threading.Thread(target=self._run, daemon=True, name=f"{self.name}-source")
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)

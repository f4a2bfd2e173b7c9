"""Where live frames come from: a background thread per stream, every frame queued for each reader.

A dataset (or a replayed recording) is indexed and seekable: it is a Dataset. A live source runs in a
background thread; `latest()` gives the most recent frame without blocking, and `subscribe()` a queue
that receives every frame (a recorder must not miss any). `open_source` builds a source from its
command-line name with one set of defaults for the viewer and `dante record` alike.
"""

from __future__ import annotations

import math
import queue
import time
from collections.abc import Sequence

import numpy as np

from dante.data.synthetic import SceneSimulator, SyntheticConfig
from dante.errors import InputError
from dante.live.agents import Agent
from dante.live.source import LiveSource

# A simulated room for live viewing: a camera's rate, a crowd like SALSA's, groups changing often enough
# to watch. Any of them can be given in the source's name (synthetic:people=40,fps=30).
LIVE_DEFAULTS = {"people": 18, "fps": 15.0, "change_rate": 0.03}


def _simulate(config: SyntheticConfig, frames) -> None:
    """A child process: simulate frame after frame into a bounded queue (which paces it to its reader)."""
    sim = SceneSimulator(config)
    while True:
        frames.put(sim.step())


class SyntheticLive(LiveSource):
    """The synthetic scene simulator in real time (or as fast as it goes): people move, groups form and
    dissolve. As fast as it goes, it simulates in a process of its own, a bounded queue ahead of the
    reader, so that it never competes with drawing for the interpreter."""

    name = "synthetic"
    AHEAD = 64  # frames simulated ahead of the reader

    def __init__(self, config: SyntheticConfig, agents: Sequence[Agent] = (), realtime: bool = True):
        super().__init__(agents)
        self.config = config
        self.realtime = realtime

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        side = math.sqrt(max(self.config.people, 1) / self.config.density)
        return np.zeros(2), np.full(2, side)

    def frames(self, stop):
        if not self.realtime:
            yield from self._from_process(stop)
            return
        sim = SceneSimulator(self.config)
        start = time.perf_counter()
        while not stop():
            frame = sim.step()
            delay = start + frame.time - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            yield frame

    def _from_process(self, stop):
        import multiprocessing

        context = multiprocessing.get_context("spawn")  # not fork: the parent runs threads (a server)
        frames = context.Queue(maxsize=self.AHEAD)
        child = context.Process(target=_simulate, args=(self.config, frames), daemon=True, name="simulator")
        child.start()
        try:
            while not stop():
                try:
                    yield frames.get(timeout=0.2)
                except queue.Empty:
                    if not child.is_alive():
                        raise RuntimeError(f"the simulator process ended (exit code {child.exitcode})") from None
        finally:
            child.terminate()
            child.join(timeout=5)


def open_source(spec: str, agents: Sequence[Agent] = (), *, realtime: bool = True, floor=None,
                camera_height: float | None = None) -> LiveSource:
    """The live source named `spec`: synthetic[:key=value,...] (LIVE_DEFAULTS unless given) or kinect
    (connected at once, so a missing SDK or device fails before anything starts). For the Kinect, the
    floor is `floor` (a dante.data.kinect_body.FloorFrame) or, without one, 'up' from the IMU and `camera_height`."""
    if spec == "kinect":
        from dante.live.kinect import KinectLive

        if camera_height is None:
            raise InputError("live Kinect input: give --camera-height (metres from the floor up to the camera)")
        source = KinectLive(floor, agents, height=camera_height)
        source.connect()
        return source
    if spec.split(":", 1)[0] == "synthetic":
        return SyntheticLive(SyntheticConfig.parse(spec, LIVE_DEFAULTS), agents, realtime=realtime)
    raise InputError(f"expected a live source synthetic[:key=value,...] or kinect, found {spec!r}")

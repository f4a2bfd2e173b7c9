"""Where live frames come from: the newest frame of a stream, with its time stamp.

A dataset (or a replayed recording) is indexed and seekable: it is a Dataset. A live source runs in a
background thread and offers `latest()`, the most recent frame, never blocking the caller.
"""

from __future__ import annotations

import threading
import time
from abc import ABC, abstractmethod
from typing import Callable, Sequence

import numpy as np

from .agents import Agent, add_agents
from .frames import Frame
from .kinect import FloorFrame, KinectUnavailableError, SkeletonTracker, up_from_imu
from .synthetic import SceneSimulator, SyntheticConfig


class LiveSource(ABC):
    name = "live"
    angle_names: tuple[str, ...] = ("head", "body")

    def __init__(self, agents: Sequence[Agent] = ()):
        self.agents = list(agents)
        self._latest: Frame | None = None
        self._count = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.error: Exception | None = None  # why the stream ended, if it failed

    @abstractmethod
    def frames(self, stop: Callable[[], bool]):
        """Yield frames as they arrive until stop() is true (runs in the background thread)."""

    def _run(self) -> None:
        try:
            for frame in self.frames(self._stop.is_set):
                self._latest = add_agents(frame, self.agents)
                self._count += 1
                if self._stop.is_set():
                    break
        except Exception as e:  # reported by the viewer, never a crash of it
            self.error = e

    def start(self) -> "LiveSource":
        self._thread = threading.Thread(target=self._run, daemon=True, name=f"{self.name}-source")
        self._thread.start()
        return self

    def latest(self) -> Frame | None:
        return self._latest

    @property
    def count(self) -> int:
        """Frames produced so far."""
        return self._count

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)


class SyntheticLive(LiveSource):
    """The synthetic scene simulator in real time: people move, groups form and dissolve."""

    name = "synthetic"

    def __init__(self, config: SyntheticConfig, agents: Sequence[Agent] = (), realtime: bool = True):
        super().__init__(agents)
        self.config = config
        self.realtime = realtime

    def frames(self, stop):
        sim = SceneSimulator(self.config)
        start = time.perf_counter()
        while not stop():
            frame = sim.step()
            if self.realtime:
                delay = start + frame.time - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
            yield frame


def floor_from_imu(device, height: float, samples: int = 100) -> FloorFrame:
    """The floor from a resting device's accelerometer (mean of `samples` readings) and a known height."""
    if not hasattr(device, "update_imu"):
        raise KinectUnavailableError("this pykinect-azure cannot read the IMU (no Device.update_imu): upgrade it "
                                     "(pip install -U pykinect-azure) or give the floor with --floor config")
    readings = np.array([sdk_call(device.update_imu).get_acc() for _ in range(samples)], dtype=np.float64)
    return FloorFrame.from_up(up_from_imu(readings.mean(axis=0)), height)


def sdk_call(fn, *args, **kwargs):
    """Call into pykinect-azure, turning its sys.exit() on failure into KinectUnavailableError."""
    try:
        return fn(*args, **kwargs)
    except SystemExit as e:
        raise KinectUnavailableError(
            f"the Azure Kinect SDK failed ({e.code!r}): is a device connected, and are libk4a 1.4 and "
            "libk4abt 1.1 installed (https://learn.microsoft.com/azure/kinect-dk/body-sdk-setup)?") from None


class KinectLive(LiveSource):
    """Azure Kinect body tracking through pykinect-azure (the optional `kinect` extra).

    The floor comes from configuration (`floor`), or, with `floor=None`, 'up' comes from the IMU's
    gravity (the mean of `imu_samples` accelerometer readings at start) and the height from `height`.
    """

    name = "kinect"

    def __init__(self, floor: FloorFrame | None, agents: Sequence[Agent] = (), height: float = 1.0,
                 imu_samples: int = 100):
        super().__init__(agents)
        self.height, self.imu_samples = height, imu_samples
        self.tracker = SkeletonTracker(floor) if floor is not None else None
        self.handles = None  # (device, body tracker) once connected

    def connect(self):
        """Open the device and the body tracker once; fails early with what to install or connect."""
        if self.handles is None:
            self.handles = self.open()
        return self.handles

    @staticmethod
    def open():
        """(device, body tracker), or KinectUnavailableError saying what to install or connect."""
        try:
            import pykinect_azure as pykinect
        except ImportError:
            raise KinectUnavailableError(
                "live Kinect input needs the Azure Kinect Body Tracking SDK (libk4a 1.4, libk4abt 1.1) and "
                "its Python wrapper: pip install 'dante-viewer[kinect]'") from None
        try:
            sdk_call(pykinect.initialize_libraries, track_body=True)
            config = pykinect.default_configuration
            config.depth_mode = pykinect.K4A_DEPTH_MODE_NFOV_UNBINNED
            device = sdk_call(pykinect.start_device, config=config)
            tracker = sdk_call(pykinect.start_body_tracker)
        except OSError as e:
            raise KinectUnavailableError(f"the Azure Kinect libraries could not be loaded: {e}") from None
        return device, tracker

    def start_tracker(self, device) -> SkeletonTracker:
        if self.tracker is None:
            self.tracker = SkeletonTracker(floor_from_imu(device, self.height, self.imu_samples))
        return self.tracker

    def frames(self, stop):
        device, body_tracker = self.connect()
        tracker = self.start_tracker(device)
        start = time.time()
        while not stop():
            sdk_call(device.update)
            body_frame = sdk_call(body_tracker.update)
            bodies = []
            for i in range(body_frame.get_num_bodies()):
                joints = body_frame.get_body(i).numpy()  # (32, 8): x y z (mm), w x y z, confidence
                bodies.append((int(body_frame.get_body_id(i)), joints[:, :3], joints[:, 7]))
            t = time.time() - start
            yield tracker.frame(f"{t:.3f}", t, bodies)

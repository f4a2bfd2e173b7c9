"""The Azure Kinect device as a live source, through pykinect-azure (the optional `kinect` extra); the
skeletons become people by dante/data/kinect_body.py."""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from dante.data.kinect_body import FloorFrame, SkeletonTracker, up_from_imu
from dante.errors import UserError
from dante.live.agents import Agent
from dante.live.source import LiveSource


class KinectUnavailableError(UserError, RuntimeError):
    """The Azure Kinect SDK, its Python wrapper or a device is missing; the message says what to install."""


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

"""Azure Kinect skeletons -> people on the floor plane (id, x, y, head yaw, body yaw).

Joints follow the Body Tracking SDK >= 1.0 numbering (32 joints), positions in millimetres in the
depth camera frame (+X right, +Y down, +Z forward). The floor plane comes from configuration (camera
height and downward tilt), from the IMU's gravity direction, or is fitted to the feet. Yaws come from
joint positions, never from the undocumented joint-orientation axes: the head from the ears (or eyes),
disambiguated by the nose, the body from the shoulders (or hips). World frame: origin on the floor
below the camera, x to the camera's right, y forward along the floor, z up; metres and radians.
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dante.data.fileio import read_text, sha256_file
from dante.errors import DataFormatError, DataWarning, InputError
from dante.frames import Dataset, Frame

PELVIS, SPINE_CHEST, NECK = 0, 2, 3
SHOULDER_LEFT, SHOULDER_RIGHT = 5, 12
HIP_LEFT, HIP_RIGHT = 18, 22
ANKLE_LEFT, FOOT_LEFT, ANKLE_RIGHT, FOOT_RIGHT = 20, 21, 24, 25
HEAD, NOSE, EYE_LEFT, EAR_LEFT, EYE_RIGHT, EAR_RIGHT = 26, 27, 28, 29, 30, 31
N_JOINTS = 32
CONFIDENT = 1  # K4ABT_JOINT_CONFIDENCE_LOW: tracked, maybe occluded; NONE (0) means out of range


@dataclass(frozen=True)
class FloorFrame:
    """The floor plane in depth-camera coordinates: rotation to world axes and the camera height."""

    rotation: np.ndarray  # (3, 3) rows: world x, y, z axes expressed in camera coordinates
    height: float  # metres from the floor up to the camera

    @classmethod
    def from_up(cls, up: Sequence[float] | np.ndarray, height: float) -> "FloorFrame":
        """From the 'up' direction in camera coordinates (e.g. the IMU's gravity reaction)."""
        z = np.asarray(up, dtype=np.float64)
        z = z / np.linalg.norm(z)
        x = np.array([1.0, 0.0, 0.0]) - z[0] * z  # the camera's right, along the floor
        if np.linalg.norm(x) < 1e-6:
            raise InputError("the camera's x axis points straight up or down; cannot orient the floor")
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        return cls(np.stack([x, y, z]), float(height))

    @classmethod
    def from_tilt(cls, height: float, tilt_deg: float = 0.0) -> "FloorFrame":
        """A camera `height` metres above the floor, pitched down by `tilt_deg` degrees, no roll."""
        t = math.radians(tilt_deg)
        return cls.from_up((0.0, -math.cos(t), -math.sin(t)), height)

    def to_world(self, points_mm: np.ndarray) -> np.ndarray:
        """(..., 3) camera-frame millimetres -> (..., 3) world metres (z = height above the floor)."""
        world = (np.asarray(points_mm, dtype=np.float64) / 1000.0) @ self.rotation.T
        world[..., 2] += self.height
        return world

    def to_world_direction(self, vectors: np.ndarray) -> np.ndarray:
        return np.asarray(vectors, dtype=np.float64) @ self.rotation.T


DEPTH_TILT_DEG = 6.0  # the depth camera looks this much further down than the IMU's level reference


def up_from_imu(accelerometer: Sequence[float]) -> np.ndarray:
    """'Up' in depth-camera coordinates from a resting accelerometer reading (IMU frame: +X backward,
    +Y left, +Z down; the reading points away from the ground). Uses the nominal mounting of the
    Azure Kinect (IMU axes aligned with the colour camera, depth camera 6 degrees further down);
    calibration extrinsics, where available, are more exact."""
    a, b, c = (float(v) for v in accelerometer)
    v = np.array([-b, c, -a])  # IMU axes -> camera axes (+X right, +Y down, +Z forward)
    if np.linalg.norm(v) < 1e-6:
        raise InputError("the accelerometer reads zero; cannot find 'up'")
    v /= np.linalg.norm(v)
    t = math.radians(DEPTH_TILT_DEG)
    return np.array([v[0], v[1] * math.cos(t) - v[2] * math.sin(t), v[1] * math.sin(t) + v[2] * math.cos(t)])


FEET = [ANKLE_LEFT, FOOT_LEFT, ANKLE_RIGHT, FOOT_RIGHT]
POOR_FIT_MM = 50.0  # feet further than this from their fitted plane (RMS): the floor is not flat, or joints are off


def floor_plane_from_feet(skeletons_mm: Sequence[np.ndarray]) -> FloorFrame:
    """The floor plane, tilt and height both, fitted to the lowest foot joint of each body in each frame
    (least squares), for a camera whose tilt nobody gave. Warns when the feet fit no plane well or lie
    too close to one line to show a tilt (then the camera is taken as level)."""
    lows = [s[FEET][np.argmax(s[FEET][:, 1])] for s in skeletons_mm]  # camera +Y points down: the lowest
    if len(lows) < 3:
        raise InputError("too few bodies to find the floor from; give --camera-height and --camera-tilt")
    points = np.array(lows, dtype=np.float64)
    centre = points.mean(axis=0)
    _, spread, axes = np.linalg.svd(points - centre, full_matrices=False)
    if spread[1] < 0.15 * spread[0] or spread[1] / np.sqrt(len(points)) < 100:  # along one line, or a spot
        warnings.warn("the feet cover too little of the floor to show the camera's tilt; it is taken as level "
                      "(give --camera-tilt)", DataWarning, stacklevel=2)
        return floor_from_feet((0.0, -1.0, 0.0), skeletons_mm)
    up = axes[2] if axes[2][1] < 0 else -axes[2]  # the normal that points away from the floor, towards -Y
    rms = float(np.sqrt(np.mean(((points - centre) @ up) ** 2)))
    if rms > POOR_FIT_MM:
        warnings.warn(f"the feet lie {rms / 10:.0f} cm (RMS) off the floor plane fitted to them; give "
                      "--camera-height and --camera-tilt for a reliable floor", DataWarning, stacklevel=2)
    return FloorFrame.from_up(up, -float(centre @ up) / 1000.0)


def floor_from_feet(up: Sequence[float], skeletons_mm: Iterable[np.ndarray]) -> FloorFrame:
    """The floor at the median height of the lowest foot joint of each body (no configured height)."""
    frame = FloorFrame.from_up(up, 0.0)
    lows = [frame.to_world(s[[ANKLE_LEFT, FOOT_LEFT, ANKLE_RIGHT, FOOT_RIGHT]])[:, 2].min() for s in skeletons_mm]
    if not lows:
        raise InputError("no bodies to find the floor from; give the camera height")
    return FloorFrame(frame.rotation, -float(np.median(lows)))


def _yaw(left_to_right_pairs, joints, ok, floor: FloorFrame, towards: tuple[int, int] | None = None) -> float | None:
    """Yaw of the facing direction F = L x up from the first usable (right, left) joint pair."""
    for right, left in left_to_right_pairs:
        if not (ok[right] and ok[left]):
            continue
        lateral = floor.to_world_direction(joints[left] - joints[right])
        lateral[2] = 0.0
        if np.linalg.norm(lateral) < 1e-6:
            continue
        facing = np.cross(lateral, [0.0, 0.0, 1.0])
        if towards is not None and ok[towards[0]] and ok[towards[1]]:
            hint = floor.to_world_direction(joints[towards[1]] - joints[towards[0]])
            if facing[:2] @ hint[:2] < 0:
                facing = -facing
        return math.atan2(facing[1], facing[0])
    return None


def body_to_person(joints_mm: np.ndarray, floor: FloorFrame,
                   confidence: np.ndarray | None = None) -> tuple[float, float, float | None, float | None] | None:
    """(x, y, head yaw, body yaw) of one skeleton (32 x 3 mm); None when its position is not tracked.

    Yaws are None when the joints they need are not tracked.
    """
    joints = np.asarray(joints_mm, dtype=np.float64).reshape(N_JOINTS, 3)
    ok = np.ones(N_JOINTS, bool) if confidence is None else np.asarray(confidence) >= CONFIDENT
    if ok[PELVIS]:
        centre = joints[PELVIS]
    elif ok[HIP_LEFT] and ok[HIP_RIGHT]:
        centre = (joints[HIP_LEFT] + joints[HIP_RIGHT]) / 2
    else:
        return None
    x, y, _ = floor.to_world(centre)
    # right -> left vectors; facing = lateral x up points forward for a person seen from anywhere
    head = _yaw([(EAR_RIGHT, EAR_LEFT), (EYE_RIGHT, EYE_LEFT)], joints, ok, floor, towards=(HEAD, NOSE))
    body = _yaw([(SHOULDER_RIGHT, SHOULDER_LEFT), (HIP_RIGHT, HIP_LEFT)], joints, ok, floor)
    return float(x), float(y), head, body


class SkeletonTracker:
    """Turns body-tracking frames into Frames, keeping each body's last yaws for joints lost a while."""

    def __init__(self, floor: FloorFrame):
        self.floor = floor
        self.last: dict[str, tuple[float, float]] = {}

    def frame(self, key: str, time: float, bodies: Sequence[tuple[int, np.ndarray, np.ndarray | None]]) -> Frame:
        """bodies: (body_id, joints (32, 3) mm, confidences (32,) or None)."""
        ids, positions, angles = [], [], []
        for body_id, joints, confidence in bodies:
            person = body_to_person(joints, self.floor, confidence)
            if person is None:
                continue
            x, y, head, body = person
            pid = f"body_{body_id}"
            last_head, last_body = self.last.get(pid, (None, None))
            body = body if body is not None else (head if head is not None else last_body)
            head = head if head is not None else (body if body is not None else last_head)
            if head is None or body is None:
                continue  # never seen facing anywhere yet
            self.last[pid] = (head, body)
            ids.append(pid)
            positions.append((x, y))
            angles.append((head, body))
        return Frame(key, time, tuple(ids), np.array(positions).reshape(-1, 2), np.array(angles).reshape(-1, 2))


def load_offline_json(path: str | Path, floor: FloorFrame | None = None, up=None) -> Dataset:
    """A Dataset from the SDK's offline_processor JSON (positions in mm, no confidences).

    Without `floor`, the floor is fitted to the feet: its height with `up` (camera coordinates) as the
    vertical, or without `up` the whole plane, tilt included.
    """
    path = Path(path)
    try:
        data = json.loads(read_text(path))
    except json.JSONDecodeError as e:
        raise DataFormatError(path, e.lineno, f"expected offline_processor JSON ({e.msg})") from None
    if not isinstance(data, dict) or not isinstance(data.get("frames"), list):
        raise DataFormatError(path, 0, "expected an object with a 'frames' list (offline_processor JSON)")
    raw = []
    for k, fr in enumerate(data["frames"]):
        try:
            bodies = [(int(b["body_id"]), np.asarray(b["joint_positions"], dtype=np.float64).reshape(N_JOINTS, 3))
                      for b in fr.get("bodies", [])]
            raw.append((int(fr["timestamp_usec"]), int(fr.get("frame_id", k)), bodies))
        except (KeyError, TypeError, ValueError) as e:
            raise DataFormatError(path, 0, f"frame {k}: expected timestamp_usec and bodies with body_id and "
                                           f"32 joint_positions ({e.__class__.__name__}: {e})") from None
    if floor is None:
        skeletons = [j for _, _, bodies in raw for _, j in bodies]
        floor = floor_plane_from_feet(skeletons) if up is None else floor_from_feet(up, skeletons)
    tracker = SkeletonTracker(floor)
    frames = [tracker.frame(f"{t / 1e6:.6f}", t / 1e6, [(bid, j, None) for bid, j in bodies]) for t, _, bodies in raw]
    return Dataset(name=path.stem, frames=[f for f in frames if f.n], angle_names=("head", "body"), units="m",
                   source=str(path), sha256={path.name: sha256_file(path)}, notes=[])

"""Azure Kinect skeletons -> (x, y, head yaw, body yaw) on the floor, and offline_processor JSON."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from dante.data.kinect_body import (
    ANKLE_LEFT,
    ANKLE_RIGHT,
    EAR_LEFT,
    EAR_RIGHT,
    EYE_LEFT,
    EYE_RIGHT,
    FOOT_LEFT,
    FOOT_RIGHT,
    HEAD,
    HIP_LEFT,
    HIP_RIGHT,
    N_JOINTS,
    NECK,
    NOSE,
    PELVIS,
    SHOULDER_LEFT,
    SHOULDER_RIGHT,
    SPINE_CHEST,
    FloorFrame,
    SkeletonTracker,
    body_to_person,
    floor_from_feet,
    load_offline_json,
    up_from_imu,
)
from dante.live.kinect import KinectUnavailableError, floor_from_imu, sdk_call


def skeleton_world(x, y, head_yaw, body_yaw) -> np.ndarray:
    """(32, 3) world metres of a standing person facing body_yaw, head turned to head_yaw."""
    def offset(yaw, forward, left, z):
        f = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        side = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
        return np.array([x, y, z]) + forward * f + left * side

    j = np.tile(offset(body_yaw, 0, 0, 1.1), (N_JOINTS, 1))
    j[PELVIS] = offset(body_yaw, 0, 0, 0.95)
    j[HIP_LEFT], j[HIP_RIGHT] = offset(body_yaw, 0, 0.11, 0.92), offset(body_yaw, 0, -0.11, 0.92)
    j[SPINE_CHEST], j[NECK] = offset(body_yaw, 0, 0, 1.3), offset(body_yaw, 0, 0, 1.5)
    j[SHOULDER_LEFT], j[SHOULDER_RIGHT] = offset(body_yaw, 0, 0.2, 1.45), offset(body_yaw, 0, -0.2, 1.45)
    j[HEAD] = offset(head_yaw, 0, 0, 1.65)
    j[NOSE] = offset(head_yaw, 0.1, 0, 1.62)
    j[EAR_LEFT], j[EAR_RIGHT] = offset(head_yaw, -0.01, 0.08, 1.65), offset(head_yaw, -0.01, -0.08, 1.65)
    j[EYE_LEFT], j[EYE_RIGHT] = offset(head_yaw, 0.08, 0.03, 1.68), offset(head_yaw, 0.08, -0.03, 1.68)
    for k, left in ((ANKLE_LEFT, 0.1), (FOOT_LEFT, 0.1), (ANKLE_RIGHT, -0.1), (FOOT_RIGHT, -0.1)):
        forward = 0.05 if k in (FOOT_LEFT, FOOT_RIGHT) else 0
        j[k] = offset(body_yaw, forward, left, 0.05 if k in (ANKLE_LEFT, ANKLE_RIGHT) else 0.02)
    return j


def to_camera_mm(world: np.ndarray, floor: FloorFrame) -> np.ndarray:
    shifted = world - [0, 0, floor.height]
    return shifted @ floor.rotation * 1000.0


PEOPLE = [(0.3, 2.0, 0.4, 0.1), (-1.2, 3.5, -2.5, -2.0), (1.5, 4.2, 3.0, 2.6), (0.0, 1.5, -1.4, -1.57)]


def angle_error(a, b):
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


@pytest.mark.parametrize("height,tilt", [(1.0, 0.0), (1.8, 25.0), (0.7, -8.0)])
def test_skeletons_give_floor_positions_and_yaws(height, tilt):
    """Known floor positions and yaws come back within 2 cm and 2 degrees, level or tilted camera."""
    floor = FloorFrame.from_tilt(height, tilt)
    rng = np.random.default_rng(0)
    for x, y, head, body in PEOPLE:
        joints = to_camera_mm(skeleton_world(x, y, head, body), floor) + rng.normal(0, 2.0, (N_JOINTS, 3))
        person = body_to_person(joints, floor)
        assert person is not None
        px, py, ph, pb = person
        assert math.hypot(px - x, py - y) < 0.02
        assert math.degrees(angle_error(ph, head)) < 2 and math.degrees(angle_error(pb, body)) < 2


def test_low_confidence_joints_fall_back():
    """Pelvis lost -> hips; ears lost -> eyes; whole head lost -> body yaw; hips and pelvis lost -> dropped."""
    floor = FloorFrame.from_tilt(1.5, 15)
    joints = to_camera_mm(skeleton_world(0.5, 2.5, 1.0, 0.6), floor)
    conf = np.full(N_JOINTS, 2)
    conf[[PELVIS, EAR_LEFT, EAR_RIGHT]] = 0
    person = body_to_person(joints, floor, conf)
    assert person is not None
    x, y, head, body = person
    assert math.hypot(x - 0.5, y - 2.5) < 0.02 and math.degrees(angle_error(head, 1.0)) < 2
    conf[[EYE_LEFT, EYE_RIGHT]] = 0
    person = body_to_person(joints, floor, conf)
    assert person is not None and person[2] is None
    tracker = SkeletonTracker(floor)
    frame = tracker.frame("0", 0.0, [(7, joints, conf)])
    assert frame.ids == ("body_7",) and math.degrees(angle_error(frame.angles[0, 0], 0.6)) < 2
    conf[[HIP_LEFT, HIP_RIGHT]] = 0
    assert body_to_person(joints, floor, conf) is None


def test_floor_from_the_imu_and_from_the_feet():
    """A level IMU gives the depth camera's 6 degree tilt; the feet give the camera height."""
    assert np.allclose(up_from_imu((0.0, 0.0, -9.81)), FloorFrame.from_tilt(1, 6).rotation[2])
    truth = FloorFrame.from_tilt(1.6, 12)
    bodies = [to_camera_mm(skeleton_world(x, y, h, b), truth) for x, y, h, b in PEOPLE]
    fitted = floor_from_feet(truth.rotation[2], bodies)
    assert abs(fitted.height - 1.6) < 0.03  # foot joints sit 2 cm above the floor


def write_offline_json(path, floor: FloorFrame):
    """Three frames (frame_id 0, 1, 3) of the first three PEOPLE seen by a camera placed at `floor`."""
    frames = []
    for k, t in enumerate([0, 33333, 99999]):
        bodies = [{"body_id": n + 1, "joint_positions": to_camera_mm(skeleton_world(*p), floor).tolist(),
                   "joint_orientations": [[1, 0, 0, 0]] * N_JOINTS} for n, p in enumerate(PEOPLE[:3])]
        frames.append({"timestamp_usec": t, "frame_id": [0, 1, 3][k], "num_bodies": 3, "bodies": bodies})
    path.write_text(json.dumps({"k4abt_sdk_version": "1.1.2", "source_file": "session.mkv",
                                "joint_names": [f"J{k}" for k in range(N_JOINTS)], "bone_list": [], "frames": frames}))
    return path


def test_offline_processor_json_loads(tmp_path):
    """An offline_processor file (mm, camera frame, frame_id gaps) loads as frames on the floor."""
    floor = FloorFrame.from_tilt(1.2, 10)
    path = write_offline_json(tmp_path / "session.json", floor)
    ds = load_offline_json(path, floor)
    assert len(ds) == 3 and ds.frames[1].time == pytest.approx(0.033333)
    assert ds.frames[0].ids == ("body_1", "body_2", "body_3")
    assert np.allclose(ds.frames[2].positions, [p[:2] for p in PEOPLE[:3]], atol=0.02)
    fitted = load_offline_json(path, up=floor.rotation[2])  # no floor given: fitted to the feet
    assert np.allclose(fitted.frames[0].positions, ds.frames[0].positions, atol=0.03)


def test_sdk_exit_becomes_a_clear_error():
    """pykinect-azure's sys.exit() on failure turns into KinectUnavailableError saying what to check."""
    def exits():
        raise SystemExit(1)
    with pytest.raises(KinectUnavailableError, match="libk4abt"):
        sdk_call(exits)


class RestingDevice:
    """Stands in for pykinect-azure's Device: noisy accelerometer readings of a camera at rest."""

    def __init__(self, reading, noise=0.05, seed=0):
        self.reading, self.noise, self.rng = np.asarray(reading), noise, np.random.default_rng(seed)

    def update_imu(self):
        sample = self.reading + self.rng.normal(0, self.noise, 3)
        return type("ImuSample", (), {"get_acc": lambda self: sample})()


def test_live_floor_from_a_tilted_cameras_imu():
    """A camera pitched 10 degrees down reads gravity that way; the floor is the depth camera's 16 degrees."""
    g, tilt = 9.81, math.radians(10)
    device = RestingDevice((g * math.sin(tilt), 0.0, -g * math.cos(tilt)))
    floor = floor_from_imu(device, 1.3, samples=200)
    assert np.allclose(floor.rotation, FloorFrame.from_tilt(1.3, 16).rotation, atol=2e-3) and floor.height == 1.3
    person = to_camera_mm(skeleton_world(0.5, 3.0, 0.3, 0.2), FloorFrame.from_tilt(1.3, 16))
    assert np.allclose(floor.to_world(person[PELVIS])[:2], [0.5, 3.0], atol=0.02)


def test_an_old_wrapper_without_imu_reading_is_a_clear_error():
    """A pykinect-azure Device with no update_imu gives an error that says what to do."""
    with pytest.raises(KinectUnavailableError, match="--floor config"):
        floor_from_imu(object(), 1.3)

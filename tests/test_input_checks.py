"""Input that is well formed but wrong is refused, naming what it looks like and the option to pass:
lengths in centimetres, angles in degrees, absurd values, times out of order; and a tilted Kinect's
floor is found without being told the tilt."""

from __future__ import annotations

import json
import math
import subprocess
import warnings

import numpy as np
import pytest

from dante import DataWarning, load_dataset
from dante.data.kinect_body import N_JOINTS, FloorFrame, load_offline_json
from dante.errors import DataFormatError, InputError

from conftest import script
from helpers import scene

DATA = scene(8, 20, seed=6)


def csv_of(tmp_path, frames, scale=1.0, turn=1.0, name="mine.csv"):
    """The frames as CSV, lengths times `scale`, angles times `turn` (written as they are, not wrapped)."""
    rows = ["frame,time,id,x,y,theta,theta_body"]
    for f in frames:
        rows += [f"{f.key},{f.time!r},{p},{float(x * scale)!r},{float(y * scale)!r},{float(a * turn)!r},"
                 f"{float(b * turn)!r}" for p, (x, y), (a, b) in zip(f.ids, f.positions, f.angles)]
    (tmp_path / name).write_text("\n".join(rows) + "\n")
    return tmp_path / name


def test_centimetres_are_refused_unless_said(tmp_path):
    """Positions written in cm stop with a message naming --units cm; with it they load as metres."""
    path = csv_of(tmp_path, DATA.frames, scale=100)
    with pytest.raises(InputError, match=r"look like centimetres \(--units cm\)"):
        load_dataset(path)
    back = load_dataset(path, units="cm")
    assert np.allclose(back.frames[3].positions, DATA.frames[3].positions)


def test_degrees_are_refused_unless_said(tmp_path):
    """Angles written in degrees stop with a message naming --angle-units deg; with it they load."""
    path = csv_of(tmp_path, DATA.frames, turn=180 / math.pi)
    with pytest.raises(InputError, match="look like degrees.*--angle-units deg"):
        load_dataset(path)
    back = load_dataset(path, angle_units="deg")
    assert np.allclose(back.frames[3].angles, DATA.frames[3].angles)


def test_absurd_coordinates_and_digit_separators_are_refused(tmp_path):
    """1e300 metres is refused as absurd; '1_000' is not a plain number."""
    (tmp_path / "far.csv").write_text("frame,id,x,y,theta\n1,a,1e300,0,0\n1,b,1,0,3\n")
    with pytest.raises(InputError, match="from the origin"):
        load_dataset(tmp_path / "far.csv")
    (tmp_path / "sep.csv").write_text("frame,id,x,y,theta\n1,a,1_000,0,0\n")
    with pytest.raises(DataFormatError, match="line 2: expected a number in column 'x', found '1_000'"):
        load_dataset(tmp_path / "sep.csv")


def test_times_out_of_order_are_refused_and_no_checks_overrides(tmp_path):
    """Shuffled frames stop the load; --no-checks loads them with a warning instead."""
    frames = list(DATA.frames)
    rng = np.random.default_rng(0)
    path = csv_of(tmp_path, [frames[k] for k in rng.permutation(len(frames))])
    with pytest.raises(InputError, match="time goes back"):
        load_dataset(path)
    with pytest.warns(DataWarning, match="time goes back"):
        assert len(load_dataset(path, checks=False)) == len(frames)


def test_frames_at_the_same_time_are_refused(tmp_path):
    (tmp_path / "same.csv").write_text("frame,id,x,y,theta,time\n1,a,0,0,0,5\n1,b,1,0,3,5\n2,a,0,0,0,5\n2,b,1,0,3,5\n")
    with pytest.raises(InputError, match="the same time"):
        load_dataset(tmp_path / "same.csv")


def test_an_empty_label_file_is_said_loudly(tmp_path):
    """A 0-byte group_names.txt: every frame is unlabelled, and the warning says the file is empty."""
    (tmp_path / "features.txt").write_text("1 ID_1 0 0 0 ID_2 1 0 3\n2 ID_1 0 0 0 ID_2 1 0 3\n")
    (tmp_path / "group_names.txt").write_text("")
    with pytest.warns(DataWarning, match="holds no labels"):
        ds = load_dataset(tmp_path)
    assert not ds.labelled_frames


def test_the_public_datasets_pass_the_checks(cocktail, salsa):
    """Cocktail Party and SALSA, unwrapped angles and SALSA's two sessions included, are not refused."""
    assert len(cocktail) == 320 and len(salsa) == 1145


def camera_view(points_world: np.ndarray, floor: FloorFrame) -> np.ndarray:
    """World metres (z up) to camera millimetres."""
    p = np.array(points_world, float)
    p[..., 2] -= floor.height
    return (p @ floor.rotation) * 1000.0


def test_a_tilted_kinect_is_found_from_the_feet(tmp_path):
    """A 30 degree camera given neither tilt nor height: the floor plane fitted to the feet puts pair
    distances within 3 cm of the truth (a level camera assumed would be off by decimetres)."""
    from test_kinect import skeleton_world

    camera = FloorFrame.from_tilt(1.5, 30)
    rng = np.random.default_rng(3)
    people = np.c_[rng.uniform(-2, 2, 8), rng.uniform(1.5, 5, 8)]
    frames = []
    for t in range(6):
        at = people + rng.normal(0, 0.3, people.shape) * t / 5
        bodies = [{"body_id": k + 1, "joint_positions": camera_view(skeleton_world(x, y, 0.3, 0.2), camera).tolist()}
                  for k, (x, y) in enumerate(at)]
        frames.append({"timestamp_usec": 100000 * t, "bodies": bodies})
    path = tmp_path / "tilted.json"
    path.write_text(json.dumps({"frames": frames}))
    with warnings.catch_warnings():
        warnings.simplefilter("error", DataWarning)  # a good fit: no warning
        fitted = load_offline_json(path)
    level = load_offline_json(path, up=(0.0, -1.0, 0.0))

    def pair_distances(frame):
        d = np.linalg.norm(frame.positions[:, None] - frame.positions[None], axis=-1)
        return d[np.triu_indices(frame.n, 1)]

    truth = np.linalg.norm(people[:, None] - people[None], axis=-1)[np.triu_indices(8, 1)]
    assert np.abs(pair_distances(fitted.frames[0]) - truth).max() < 0.03
    assert np.abs(pair_distances(level.frames[0]) - truth).max() > 0.2
    assert N_JOINTS == 32


@pytest.mark.parametrize("command", [
    ["export", "--dataset", "synthetic:people=4,frames=3", "--format", "csv"],
    pytest.param(["predict", "synthetic:people=4,frames=3"], marks=pytest.mark.slow),  # the same check, in CI
    pytest.param(["render", "--dataset", "synthetic:people=4,frames=3", "--frames", "1"], marks=pytest.mark.slow),
])
@pytest.mark.parametrize("where", ["folder", "under a file", "unwritable"])
def test_an_output_that_cannot_be_written_is_one_line_naming_it(tmp_path, command, where):
    """--out at a folder, under a file, or in a read-only folder: one line naming the path, no traceback."""
    import os

    if where == "folder":
        out, expected = tmp_path, "is a folder"
    elif where == "under a file":
        (tmp_path / "plain").write_text("x")
        out, expected = tmp_path / "plain" / "x.png", "is a file, not a folder"
    else:
        locked = tmp_path / "locked"
        locked.mkdir()
        os.chmod(locked, 0o500)
        if os.access(locked, os.W_OK):
            pytest.skip("running as a user who may write anywhere")
        out, expected = locked / "x.png", "is not writable"
    run = subprocess.run([script("dante"), *command, "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and expected in run.stderr and "Traceback" not in run.stderr, run.stderr


@pytest.mark.slow
def test_special_outputs_are_written_into_or_refused_in_one_line(tmp_path):
    """--out in /proc is refused before any work; /dev/full (a full disk) is one line; a FIFO is written
    into and stays a FIFO; /dev/null takes the export."""
    import os
    import stat
    import threading

    export = [script("dante"), "export", "--dataset", "synthetic:people=4,frames=3", "--format", "csv", "--out"]
    for out, expected in (("/proc/version", "proc file system"), ("/dev/full", "No space left on device")):
        run = subprocess.run([*export, out], capture_output=True, text=True, timeout=120)
        assert run.returncode == 2 and expected in run.stderr and "Traceback" not in run.stderr, run.stderr
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)  # still the device, not a file put in its place
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    received: list[bytes] = []
    reader = threading.Thread(target=lambda: received.append(fifo.read_bytes()))
    reader.start()
    run = subprocess.run([*export, str(fifo)], capture_output=True, text=True, timeout=120)
    reader.join(30)
    assert run.returncode == 0, run.stderr
    assert stat.S_ISFIFO(os.stat(fifo).st_mode) and received[0].startswith(b"frame,time,id")
    assert subprocess.run([*export, "/dev/null"], capture_output=True, timeout=120).returncode == 0


def test_degrees_unwrapped_past_360_are_still_taken_for_degrees(tmp_path):
    """Angles in degrees that were unwrapped (most beyond 2 pi, some past 360) are refused as degrees, not
    loaded as radians (a copy of Cocktail Party's angles in degrees reaches 442)."""
    frames = scene(6, 40, seed=2).frames
    rows = ["frame,id,x,y,theta"]
    for k, f in enumerate(frames):
        for pid, (x, y), a in zip(f.ids, f.positions, f.angles[:, 0]):
            degrees = math.degrees(a) % 360 + 30 + (360 if k % 5 == 0 else 0)  # unwrapped now and then
            rows.append(f"{f.key},{pid},{x:.3f},{y:.3f},{degrees:.2f}")
    (tmp_path / "deg.csv").write_text("\n".join(rows) + "\n")
    with pytest.raises(InputError, match="look like degrees.*--angle-units deg"):
        load_dataset(str(tmp_path / "deg.csv"))


def test_duplicate_frame_keys_are_refused(tmp_path):
    """A recording holding one frame key twice would put labels on the wrong frame: refused by name."""
    from dante.data.recording import Recorder

    frames = scene(4, 3, seed=1).frames
    with Recorder(tmp_path / "r.jsonl", ("head", "body")) as recorder:
        for f in (frames[0], frames[1], frames[1], frames[2]):
            recorder.write(f)
    with pytest.raises(InputError, match="frame key\\(s\\) appear more than once \\(first '1.000', 2 times\\)"):
        load_dataset(str(tmp_path / "r.jsonl"))


def test_a_few_frames_out_of_time_order_load_with_a_warning(tmp_path):
    """Two frames swapped in a long CSV load (in the file's order) with one warning naming the first."""
    from dante.data.csv_format import write_csv

    frames = scene(4, 300, seed=1).frames
    frames[100], frames[101] = frames[101], frames[100]
    frames[200], frames[201] = frames[201], frames[200]
    write_csv(tmp_path / "swapped.csv", frames)
    with pytest.warns(DataWarning, match="time goes back 2 times, first at frame"):
        data = load_dataset(str(tmp_path / "swapped.csv"))
    assert [f.key for f in data.frames] == [f.key for f in frames]


@pytest.mark.parametrize("token,field", [("1_000", "x"), ("2,5", "y"), ("0_5", "angle 1")])
def test_a_number_with_separators_in_features_txt_names_its_field(tmp_path, token, field):
    """'1_000' where x is due is reported as x of that person, not as a person named '1_000'."""
    values = ["1.0", "2.0", "0.5"]
    values[["x", "y", "angle 1"].index(field)] = token
    (tmp_path / "features.txt").write_text(f"0.0 ID_1 {' '.join(values)} ID_2 3.0 4.0 0.1\n")
    with pytest.raises(DataFormatError, match=f"expected a plain number for {field} of 'ID_1', found '{token}'"):
        load_dataset(str(tmp_path))


def test_the_fast_and_the_checking_csv_readers_agree(tmp_path):
    """A clean CSV goes through pandas' C reader; the same rows with one quoted cell go row by row: the two
    give the same frames (ids, positions, angles, groups, times)."""
    from dante.data.csv_format import load_csv, write_csv

    frames = scene(7, 30, seed=5).frames
    write_csv(tmp_path / "clean.csv", frames, ("head", "body"))
    lines = (tmp_path / "clean.csv").read_text().splitlines()
    cells = lines[1].split(",")
    lines[1] = ",".join(cells[:2] + [f'"{cells[2]}"'] + cells[3:])  # one quoted id
    (tmp_path / "quoted.csv").write_text("\n".join(lines) + "\n")
    fast, slow = load_csv(tmp_path / "clean.csv"), load_csv(tmp_path / "quoted.csv")
    for a, b in zip(fast.frames, slow.frames, strict=True):
        assert (a.key, a.ids, a.groups, a.time) == (b.key, b.ids, b.groups, b.time)
        assert np.array_equal(a.positions, b.positions) and np.array_equal(a.angles, b.angles)

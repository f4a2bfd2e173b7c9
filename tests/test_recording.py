"""Recordings, agents, and the simulated live stream."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest

from dante import DataFormatError, DataWarning, SceneSimulator, SyntheticConfig, load_dataset
from dante.data.kinect_body import FloorFrame
from dante.data.recording import Recorder, load_recording
from dante.live.agents import Agent, add_agents, load_agents
from dante.live.sources import SyntheticLive

from conftest import script


def test_record_then_replay_is_exact(tmp_path):
    """Every number, id, time and group comes back bit for bit."""
    sim = SceneSimulator(SyntheticConfig(people=9, seed=4, fps=15))
    frames = [sim.step() for _ in range(40)]
    recorder = Recorder(tmp_path / "r.jsonl", ("head", "body"), source="test")
    for f in frames:
        recorder.write(f)
    recorder.close()
    back = load_dataset(tmp_path / "r.jsonl")
    assert back.angle_names == ("head", "body") and len(back) == 40
    for a, b in zip(frames, back.frames):
        assert (a.key, a.time, a.ids, a.groups) == (b.key, b.time, b.ids, b.groups)
        assert np.array_equal(a.positions, b.positions) and np.array_equal(a.angles, b.angles)


def record_three_frames(path) -> None:
    """A recording of three simulated frames of three people, head and body angles."""
    sim = SceneSimulator(SyntheticConfig(people=3, seed=1))
    with Recorder(path, ("head", "body")) as recorder:
        for _ in range(3):
            recorder.write(sim.step())


def test_a_torn_last_line_is_skipped_with_a_warning(tmp_path):
    """A recording cut off mid-line still loads, minus that frame."""
    record_three_frames(tmp_path / "r.jsonl")
    text = (tmp_path / "r.jsonl").read_text()
    (tmp_path / "r.jsonl").write_text(text[:-30])
    with pytest.warns(DataWarning, match="torn last line"):
        assert len(load_recording(tmp_path / "r.jsonl")) == 2
    (tmp_path / "bad.jsonl").write_text('{"format": "other"}\n')
    with pytest.raises(DataFormatError, match="line 1: expected a header"):
        load_recording(tmp_path / "bad.jsonl")


def test_a_frame_with_another_number_of_angles_is_refused_at_its_line(tmp_path):
    """One frame with a head angle only among head-and-body frames: one line naming the file and line."""
    record_three_frames(tmp_path / "r.jsonl")
    lines = (tmp_path / "r.jsonl").read_text().splitlines()
    record = json.loads(lines[2])
    record["angles"] = [a[:1] for a in record["angles"]]
    lines[2] = json.dumps(record)
    (tmp_path / "r.jsonl").write_text("\n".join(lines) + "\n")
    with pytest.raises(DataFormatError, match=r"line 3: expected 2 angle\(s\) per person \(head, body"):
        load_recording(tmp_path / "r.jsonl")


def test_agents_join_every_frame_alone():
    """A robot given as 'x,y,degrees,id' is appended to each frame, alone in its labels."""
    robot = Agent.parse("1.5,-2,90,pepper")
    assert (robot.id, robot.x, robot.y) == ("pepper", 1.5, -2.0) and robot.theta == pytest.approx(np.pi / 2)
    frame = SceneSimulator(SyntheticConfig(people=4, seed=0)).step()
    with_robot = add_agents(frame, [robot])
    assert with_robot.ids[-1] == "pepper" and ("pepper",) in with_robot.truth
    assert np.allclose(with_robot.angles[-1], np.pi / 2) and with_robot.n == 5
    with pytest.raises(ValueError, match="x,y,theta_degrees"):
        Agent.parse("1,2")


def test_agent_files_are_checked(tmp_path):
    """An agents file with a missing field names the file and what was expected."""
    (tmp_path / "a.json").write_text(json.dumps([{"id": "r", "x": 0, "y": 1, "theta_degrees": 180}]))
    assert load_agents(tmp_path / "a.json")[0].theta == pytest.approx(np.pi)
    (tmp_path / "b.json").write_text(json.dumps([{"id": "r", "x": 0}]))
    with pytest.raises(DataFormatError, match="b.json.*theta_degrees"):
        load_agents(tmp_path / "b.json")


def test_simulated_live_stream_moves_and_regroups():
    """The synthetic live source runs in the background: people move and groups change over time."""
    source = SyntheticLive(SyntheticConfig(people=18, fps=15, change_rate=0.2, seed=2), realtime=False)
    frames = source.subscribe()
    source.start()
    try:
        seen = [frames.get(timeout=20) for _ in range(600)]
    finally:
        source.stop()
    first, last = seen[299], seen[-1]
    assert last.n == 18 and last.time > first.time
    assert not np.allclose(first.positions, last.positions)
    assert first.groups != last.groups


@pytest.mark.parametrize("placement", [["--camera-height", "1.2", "--camera-tilt", "10"], ["--camera-tilt", "10"]])
def test_record_converts_offline_json_with_the_floor_given_or_fitted(tmp_path, placement):
    """`dante record --source offline.json` puts people on the floor: camera placed, or floor fitted to the feet."""
    from test_kinect import PEOPLE, write_offline_json

    source = write_offline_json(tmp_path / "session.json", FloorFrame.from_tilt(1.2, 10))
    out = subprocess.run([script("dante"), "record", "--source", str(source), "--out", str(tmp_path / "s.jsonl"),
                          *placement], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    frames = load_recording(tmp_path / "s.jsonl").frames
    assert len(frames) == 3 and np.allclose(frames[0].positions, [p[:2] for p in PEOPLE[:3]], atol=0.03)


def test_offline_json_has_no_imu(tmp_path):
    """Asking for the IMU's floor with an offline file says why it cannot be."""
    from test_kinect import write_offline_json

    source = write_offline_json(tmp_path / "session.json", FloorFrame.from_tilt(1.2, 10))
    out = subprocess.run([script("dante"), "record", "--source", str(source), "--out", str(tmp_path / "s.jsonl"),
                          "--floor", "imu"], capture_output=True, text=True, timeout=120)
    assert out.returncode != 0 and "holds no IMU data" in out.stderr and "Traceback" not in out.stderr


def test_a_subscriber_receives_every_frame_of_a_fast_source():
    """A queue from subscribe() gets every simulated frame in order, however fast the source runs."""
    source = SyntheticLive(SyntheticConfig(people=6, fps=15, seed=1), realtime=False)
    frames = source.subscribe()
    source.start()
    try:
        got = [frames.get(timeout=10) for _ in range(200)]
    finally:
        source.stop()
    steps = [round(f.time * 15) for f in got]
    assert steps == list(range(200))


@pytest.mark.slow
def test_record_fast_writes_every_simulated_frame(tmp_path):
    """`dante record --fast --frames 44` writes 44 consecutive frames of the simulation, none dropped."""
    out = tmp_path / "r.jsonl"
    run = subprocess.run([script("dante"), "record", "--source", "synthetic:people=6", "--fast", "--frames", "44",
                          "--out", str(out), "--json"], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    frames = load_recording(out).frames
    assert json.loads(run.stdout)["frames"] == len(frames) == 44
    assert [round(f.time * 15) for f in frames] == list(range(44))  # the live defaults: 15 frames a second

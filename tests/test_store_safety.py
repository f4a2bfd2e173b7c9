"""Corrections are never lost or silently overwritten: one writer, no blind overwrite, failed saves that
change nothing, crashes that lose nothing acknowledged, files of other data refused."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

import annotators.human.store as corrections
from annotators.human.store import CorrectionStore
from dante.errors import DataFormatError, InputError, UserError

from helpers import scene

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture
def data():
    return scene(5, 30, seed=3)


def alone(frame):
    return tuple((p,) for p in frame.ids)


def test_a_second_writer_is_refused_naming_the_first(tmp_path, data):
    """Two stores on one file: the second cannot claim it and is told who holds it."""
    first = CorrectionStore(tmp_path / "c.json", data, user="ann")
    first.claim()
    second = CorrectionStore(tmp_path / "c.json", data, user="bob")
    with pytest.raises(UserError, match=r"open for writing by process \d+ of ann"):
        second.set(data.frames[0], alone(data.frames[0]))
    first.release()
    assert second.set(data.frames[0], alone(data.frames[0]))


def test_a_second_writing_process_is_refused_and_a_killed_one_releases(tmp_path, data):
    """Another process holding the file stops this one; once it is killed, the file is free again."""
    path = tmp_path / "c.json"
    holder = subprocess.Popen([sys.executable, "-c", HOLD.format(repo=REPO, path=str(path))], stdout=subprocess.PIPE,
                              text=True)
    assert holder.stdout.readline().strip() == "holding"
    store = CorrectionStore(path, data)
    with pytest.raises(UserError, match=f"process {holder.pid} "):
        store.claim()
    holder.send_signal(signal.SIGKILL)
    holder.wait(10)
    store.claim()


HOLD = """
import sys, time
sys.path.insert(0, {repo!r}); sys.path.insert(0, {repo!r} + "/tests")
from annotators.human.store import CorrectionStore
from helpers import scene
CorrectionStore({path!r}, scene(5, 30, seed=3)).claim()
print("holding", flush=True)
time.sleep(60)
"""


def test_a_hand_edit_while_open_is_never_overwritten(tmp_path, data):
    """Changing the file behind the store's back makes its next save fail, with nothing changed."""
    store = CorrectionStore(tmp_path / "c.json", data)
    store.set(data.frames[0], alone(data.frames[0]))
    text = (tmp_path / "c.json").read_text().replace('"tester"', '"tester"')
    time.sleep(0.01)
    (tmp_path / "c.json").write_text(text + " ")
    with pytest.raises(UserError, match="changed outside this viewer"):
        store.set(data.frames[1], alone(data.frames[1]))
    assert store.entry(data.frames[1].key) is None and (tmp_path / "c.json").read_text() == text + " "


def disk_full(*_args, **_kwargs):
    raise OSError(28, "No space left on device")


def test_a_failed_save_changes_nothing(tmp_path, data, monkeypatch):
    """A full disk at the moment of saving: the action raises, the store is as it was, and undo still works."""
    store = CorrectionStore(tmp_path / "c.json", data)
    store.set(data.frames[0], alone(data.frames[0]))
    monkeypatch.setattr(corrections, "append_lines", disk_full)
    with pytest.raises(OSError, match="No space"):
        store.set(data.frames[1], alone(data.frames[1]))
    assert store.entry(data.frames[1].key) is None and store.actions == 1
    with pytest.raises(OSError):
        store.undo()
    assert store.correction(data.frames[0].key) is not None and len(store.undo_stack) == 1
    monkeypatch.undo()
    assert store.undo() == data.frames[0].key and store.correction(data.frames[0].key) is None


def test_a_failed_snapshot_loses_nothing(tmp_path, data, monkeypatch):
    """When only the snapshot cannot be written, the action still counts: the log holds it."""
    store = CorrectionStore(tmp_path / "c.json", data)
    store.set(data.frames[0], alone(data.frames[0]))
    monkeypatch.setattr(corrections, "atomic_write_text", disk_full)
    monkeypatch.setattr(corrections, "SNAPSHOT_ACTIONS", 1)
    assert store.set(data.frames[1], alone(data.frames[1]))
    assert CorrectionStore(tmp_path / "c.json", data).correction(data.frames[1].key) == alone(data.frames[1])


def test_a_read_only_folder_fails_the_save_and_changes_nothing(tmp_path, data):
    """With the folder read-only the action raises, the store is as before, and undo still works."""
    folder = tmp_path / "ro"
    folder.mkdir()
    store = CorrectionStore(folder / "c.json", data)
    store.set(data.frames[0], alone(data.frames[0]))
    os.chmod(folder, 0o500)
    try:
        if os.access(folder, os.W_OK):
            pytest.skip("running as a user who may write anywhere")
        with pytest.raises(OSError):
            store.set(data.frames[1], alone(data.frames[1]))
        assert store.entry(data.frames[1].key) is None and store.actions == 1
        with pytest.raises(OSError):
            store.undo()
        assert store.correction(data.frames[0].key) is not None and len(store.undo_stack) == 1
    finally:
        os.chmod(folder, 0o700)
    assert store.undo() == data.frames[0].key


def test_read_only_files_are_refused(tmp_path, data):
    """A read-only corrections file is refused up front."""
    ro = tmp_path / "ro.json"
    CorrectionStore(ro, data).set(data.frames[0], alone(data.frames[0]))
    os.chmod(ro, 0o444)
    if os.access(ro, os.W_OK):
        pytest.skip("running as a user who may write a read-only file")
    with pytest.raises(UserError, match="read-only"):
        CorrectionStore(ro, data).claim()


def test_links_are_followed(tmp_path, data):
    """A symbolic link keeps pointing at the saved file."""
    target = tmp_path / "real.json"
    link = tmp_path / "link.json"
    link.symlink_to(target)
    CorrectionStore(link, data).set(data.frames[2], alone(data.frames[2]))
    assert link.is_symlink() and data.frames[2].key in json.loads(target.read_text())["frames"]


def test_files_of_other_data_are_refused_unless_retargeted(tmp_path, data):
    """Corrections made for another dataset (another digest) do not load silently."""
    store = CorrectionStore(tmp_path / "c.json", data)
    store.set(data.frames[0], alone(data.frames[0]))
    raw = json.loads((tmp_path / "c.json").read_text())
    raw["dataset"]["digest"] = "0" * 64
    (tmp_path / "c.json").write_text(json.dumps(raw))
    with pytest.raises(DataFormatError, match="made for other data.*--retarget-annotations"):
        CorrectionStore(tmp_path / "c.json", data)
    assert CorrectionStore(tmp_path / "c.json", data, retarget=True).correction(data.frames[0].key) is not None


def test_unknown_fields_survive_a_rewrite_and_stale_temporary_files_go(tmp_path, data):
    """Fields this version does not know are written back; a crash's .tmp files are removed."""
    store = CorrectionStore(tmp_path / "c.json", data)
    store.set(data.frames[0], alone(data.frames[0]))
    raw = json.loads((tmp_path / "c.json").read_text())
    raw["reviewer_notes"] = {"0.000": "checked twice"}
    (tmp_path / "c.json").write_text(json.dumps(raw))
    (tmp_path / ".c.json.abc123.tmp").write_text("half")
    store.release()
    again = CorrectionStore(tmp_path / "c.json", data)
    again.set(data.frames[1], alone(data.frames[1]))
    assert json.loads((tmp_path / "c.json").read_text())["reviewer_notes"] == {"0.000": "checked twice"}
    assert not (tmp_path / ".c.json.abc123.tmp").exists()


@pytest.mark.parametrize("frames,field", [([], "'frames'"), (None, "'frames'"), ({"0.000": "x"}, "frame '0.000'"),
                                          ({"0.000": {"groups": [["P001", 3]]}}, "lists of person ids")])
def test_malformed_files_name_the_field(tmp_path, data, frames, field):
    """A corrections file whose frames are not what they should be stops with one line naming them."""
    (tmp_path / "c.json").write_text(json.dumps({"format": "dante-corrections/2", "frames": frames}))
    with pytest.raises(DataFormatError, match=field):
        CorrectionStore(tmp_path / "c.json", data)


def test_a_log_that_is_not_a_list_is_refused(tmp_path, data):
    (tmp_path / "c.json").write_text(json.dumps({"format": "dante-corrections/1", "frames": {}, "log": "not a list"}))
    with pytest.raises(DataFormatError, match="'log' to be a list"):
        CorrectionStore(tmp_path / "c.json", data)


def test_a_folder_is_not_a_corrections_file(tmp_path, data):
    with pytest.raises(InputError, match="is a folder"):
        CorrectionStore(tmp_path, data)


def test_saving_costs_the_same_late_in_the_history(tmp_path, data):
    """The state holds frames, not history: a save after 600 actions costs about what one after 10 does."""
    store = CorrectionStore(tmp_path / "c.json", data)
    frames = data.frames

    def burst(n):
        start = time.perf_counter()
        for k in range(n):
            f = frames[k % len(frames)]
            store.set(f, alone(f) if (k // 30) % 2 else (tuple(f.ids),))
        return (time.perf_counter() - start) / n

    early = burst(10)
    burst(580)
    late = burst(10)
    assert late < 3 * early + 0.005, (early, late)
    assert len((tmp_path / "c.json.log").read_text().splitlines()) == store.actions > 500


BURST = """
import sys
sys.path.insert(0, {repo!r}); sys.path.insert(0, {repo!r} + "/tests")
from annotators.human.store import CorrectionStore
from helpers import scene
data = scene(5, 30, seed=3)
store = CorrectionStore({path!r}, data)
k = 0
while True:
    f = data.frames[k % 30]
    store.set(f, tuple((p,) for p in f.ids) if (k // 30) % 2 == 0 else (tuple(f.ids),))
    print("saved", k, flush=True)
    k += 1
"""


def test_kill_9_during_a_burst_of_saves_loses_nothing_acknowledged(tmp_path, data):
    """Killed at random moments, the writer leaves a file that loads and holds every save it reported."""
    path = tmp_path / "c.json"
    for attempt in range(4):
        proc = subprocess.Popen([sys.executable, "-c", BURST.format(repo=REPO, path=str(path))],
                                stdout=subprocess.PIPE, text=True)
        acknowledged = -1
        deadline = time.time() + 0.4 + 0.3 * attempt
        while time.time() < deadline:
            line = proc.stdout.readline()
            if line.startswith("saved"):
                acknowledged = int(line.split()[1])
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        assert acknowledged >= 0
        back = CorrectionStore(path, data)
        f = data.frames[acknowledged % 30]
        wanted = alone(f) if (acknowledged // 30) % 2 == 0 else (tuple(f.ids),)
        assert back.entry(f.key) is not None and back.entry(f.key).groups == wanted
        path.unlink()
        (tmp_path / "c.json.log").unlink(missing_ok=True)

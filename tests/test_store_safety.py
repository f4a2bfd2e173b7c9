"""Labels are never lost or silently overwritten: writers share one project, failed commits change
nothing, crashes lose nothing acknowledged, projects of other data and orphaned journals are refused."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import warnings

import pytest

from annotators.human.labels import ProjectLabels
from annotators.human.sqlite_file import INDEPENDENT, check_local, history, label_sets, saved_frames
from dante.errors import DataFormatError, DataWarning, InputError, UserError

from helpers import alone, scene, together

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture
def data():
    return scene(5, 30, seed=3)


def fill_disk(store):
    """The project may not grow by a page more: SQLite's own 'database or disk is full'."""
    pages = store.conn.execute("PRAGMA page_count").fetchone()[0]
    store.conn.execute(f"PRAGMA max_page_count = {pages}")


def until_full(store, frames):
    """Act on frame after frame until a commit fails; the index of the frame that failed."""
    for k, f in enumerate(frames):
        try:
            store.set(f, alone(f) if store.entry(f.key) is None else together(f))
        except UserError as e:
            assert "disk is full" in str(e) and "nothing changed" in str(e)
            return k
    raise AssertionError("the disk never filled")


def test_two_stores_on_one_project_both_save_and_see_each_other(tmp_path, data):
    """Two writers of one project: both actions are kept, and each sees the other's once it polls."""
    first = ProjectLabels(tmp_path / "c.sqlite", data, user="ann")
    second = ProjectLabels(tmp_path / "c.sqlite", data, user="bob")
    assert first.set(data.frames[0], alone(data.frames[0]))
    assert second.set(data.frames[1], alone(data.frames[1]))  # it caught up with ann's before writing
    assert getattr(second.entry(data.frames[0].key), "by", None) == "ann"
    assert first.poll() == {data.frames[1].key} and getattr(first.entry(data.frames[1].key), "by", None) == "bob"
    assert [(a["number"], a["by"]) for a in history(tmp_path / "c.sqlite")] == [(1, "ann"), (2, "bob")]


def test_a_failed_commit_changes_nothing_and_says_why(tmp_path, data):
    """A full disk at the moment of saving: the action raises naming it, the store is as it was, undo still works."""
    store = ProjectLabels(tmp_path / "c.sqlite", data)
    store.set(data.frames[0], alone(data.frames[0]))
    fill_disk(store)
    failed = until_full(store, data.frames[1:]) + 1
    saved = store.actions
    assert store.entry(data.frames[failed].key) is None
    assert ProjectLabels(tmp_path / "c.sqlite", data).actions == saved
    store.conn.execute("PRAGMA max_page_count = 1000000")
    assert store.undo() is not None and store.actions == saved + 1


def test_a_first_action_on_a_full_disk_then_a_crash_leaves_no_half_history(tmp_path, data):
    """(a) The first action fails on a full disk and the process dies: the project reloads empty and the next
    run's first action is action 1, once."""
    path = tmp_path / "c.sqlite"
    store = ProjectLabels(path, data)
    store.claim()
    fill_disk(store)
    with pytest.raises(UserError, match="disk is full"):  # every frame at once: more than the pages have room for
        store.act_span([(f, alone(f)) for f in data.frames], "accept range")
    assert store.entries == {}
    del store  # as good as a crash: nothing is closed
    again = ProjectLabels(path, data)
    assert again.entries == {} and again.actions == 0
    again.set(data.frames[0], alone(data.frames[0]))
    assert [a["number"] for a in history(path)] == [1]


def test_a_project_deleted_while_its_journal_stays_is_refused(tmp_path, data):
    """(b) Deleting only the database to start over would bring its journal's actions back: refused, naming both."""
    path = tmp_path / "c.sqlite"
    store = ProjectLabels(path, data)
    store.set(data.frames[0], alone(data.frames[0]))
    wal = tmp_path / "c.sqlite-wal"
    assert wal.exists() and wal.stat().st_size > 0
    kept = wal.read_bytes()
    store.release()
    path.unlink()
    wal.write_bytes(kept)
    with pytest.raises(UserError, match="c.sqlite-wal is left from a project whose database c.sqlite is gone"):
        ProjectLabels(path, data)


def test_restoring_a_backup_gives_the_backup(tmp_path, data):
    """(c) A copy of the project put back is what loads: nothing replays later actions over it."""
    path = tmp_path / "c.sqlite"
    store = ProjectLabels(path, data)
    store.set(data.frames[0], alone(data.frames[0]))
    store.release()
    shutil.copy(path, tmp_path / "backup.sqlite")
    store = ProjectLabels(path, data)
    store.set(data.frames[1], alone(data.frames[1]))
    store.set(data.frames[0], together(data.frames[0]))
    store.release()
    shutil.copy(tmp_path / "backup.sqlite", path)
    back = ProjectLabels(path, data)
    assert back.actions == 1 and back.correction(data.frames[0].key) == alone(data.frames[0])
    assert back.entry(data.frames[1].key) is None


def test_a_read_only_folder_fails_the_save_and_changes_nothing(tmp_path, data):
    """With the folder read-only the action raises a clear error and the project keeps what it had."""
    folder = tmp_path / "ro"
    folder.mkdir()
    store = ProjectLabels(folder / "c.sqlite", data)
    store.set(data.frames[0], alone(data.frames[0]))
    store.release()
    os.chmod(folder, 0o500)
    try:
        if os.access(folder, os.W_OK):
            pytest.skip("running as a user who may write anywhere")
        with pytest.raises(UserError, match="not writable"):
            ProjectLabels(folder / "c.sqlite", data).claim()
    finally:
        os.chmod(folder, 0o700)
    assert ProjectLabels(folder / "c.sqlite", data).correction(data.frames[0].key) == alone(data.frames[0])


def test_read_only_files_are_refused(tmp_path, data):
    """A read-only project is refused up front."""
    ro = tmp_path / "ro.sqlite"
    store = ProjectLabels(ro, data)
    store.set(data.frames[0], alone(data.frames[0]))
    store.release()
    os.chmod(ro, 0o444)
    if os.access(ro, os.W_OK):
        pytest.skip("running as a user who may write a read-only file")
    with pytest.raises(UserError, match="read-only"):
        ProjectLabels(ro, data).claim()


def test_links_are_followed(tmp_path, data):
    """A symbolic link keeps pointing at the saved project."""
    target = tmp_path / "real.sqlite"
    link = tmp_path / "link.sqlite"
    ProjectLabels(target, data).claim()
    link.symlink_to(target)
    ProjectLabels(link, data).set(data.frames[2], alone(data.frames[2]))
    assert link.is_symlink() and data.frames[2].key in saved_frames(target)


def test_projects_of_other_data_are_refused_unless_retargeted(tmp_path, data):
    """A project made for another dataset (another digest) does not load silently."""
    path = tmp_path / "c.sqlite"
    ProjectLabels(path, data).set(data.frames[0], alone(data.frames[0]))
    other = scene(5, 30, seed=4)  # the same frame keys and ids, other positions
    assert [f.key for f in other.frames] == [f.key for f in data.frames] and other.digest() != data.digest()
    with pytest.raises(DataFormatError, match="made for other data.*--retarget-annotations"):
        ProjectLabels(path, other)
    assert ProjectLabels(path, other, retarget=True).correction(data.frames[0].key) is not None


def test_a_file_that_is_not_a_project_is_refused(tmp_path, data):
    (tmp_path / "c.sqlite").write_text("frames, groups\n")
    with pytest.raises(DataFormatError, match="not an SQLite database"):
        ProjectLabels(tmp_path / "c.sqlite", data)


def test_a_folder_is_not_a_project(tmp_path, data):
    with pytest.raises(InputError, match="is a folder"):
        ProjectLabels(tmp_path, data)


def test_a_network_file_system_is_warned_about(tmp_path):
    """SQLite cannot lock safely on NFS: a project there gets a warning naming the file system."""
    mounts = f"/dev/sda1 / ext4 rw 0 0\nserver:/home {tmp_path} nfs4 rw 0 0\n"
    with pytest.warns(DataWarning, match="network file system \\(nfs4\\)"):
        check_local(tmp_path, mounts)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_local(tmp_path, "/dev/sda1 / ext4 rw 0 0\n")


def test_saving_costs_the_same_late_in_the_history(tmp_path, data):
    """A save after 600 actions makes SQLite do about the work one after 10 does (its virtual machine's
    instructions, counted: no scan grows with the history; benchmarks/save_cost.py times it)."""
    store = ProjectLabels(tmp_path / "c.sqlite", data)
    frames = data.frames
    steps = [0]

    def count() -> int:
        steps[0] += 1
        return 0

    def burst(n):
        store.set(frames[0], alone(frames[0]))  # the file exists before counting
        steps[0] = 0
        store.conn.set_progress_handler(count, 10)
        for k in range(n):
            f = frames[k % len(frames)]
            store.set(f, alone(f) if (k // 30) % 2 else together(f))
        store.conn.set_progress_handler(None, 0)
        return steps[0] / n

    early = burst(10)
    burst(580)
    late = burst(10)
    assert early > 0 and late < 1.5 * early, (early, late)
    assert len(history(tmp_path / "c.sqlite")) == store.actions > 500


BURST = """
import sys
sys.path.insert(0, {repo!r}); sys.path.insert(0, {repo!r} + "/tests")
from annotators.human.labels import ProjectLabels
from helpers import alone, scene, together
data = scene(5, 30, seed=3)
store = ProjectLabels({path!r}, data)
k = 0
while True:
    f = data.frames[k % 30]
    store.set(f, tuple((p,) for p in f.ids) if (k // 30) % 2 == 0 else (tuple(f.ids),))
    print("saved", k, flush=True)
    k += 1
"""


@pytest.mark.slow
def test_kill_9_during_a_burst_of_saves_loses_nothing_acknowledged(tmp_path, data):
    """Killed at random moments, the writer leaves a project that loads and holds every save it reported."""
    path = tmp_path / "c.sqlite"
    for attempt in range(4):
        proc = subprocess.Popen([sys.executable, "-c", BURST.format(repo=REPO, path=str(path))],
                                stdout=subprocess.PIPE, text=True)
        acknowledged = -1
        deadline = time.time() + 0.8 + 0.3 * attempt
        while time.time() < deadline:
            assert proc.stdout is not None
            line = proc.stdout.readline()
            if line.startswith("saved"):
                acknowledged = int(line.split()[1])
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        assert acknowledged >= 0
        back = ProjectLabels(path, data)
        f = data.frames[acknowledged % 30]
        wanted = alone(f) if (acknowledged // 30) % 2 == 0 else together(f)
        assert getattr(back.entry(f.key), "groups", None) == wanted
        assert back.actions >= acknowledged + 1
        back.release()
        for leftover in tmp_path.glob("c.sqlite*"):
            leftover.unlink()


EDITOR = """
import sys, time
sys.path.insert(0, {repo!r}); sys.path.insert(0, {repo!r} + "/tests")
from annotators.human.labels import ProjectLabels
from app.logic.session import Session
from app.logic.workspace import Workspace
from helpers import alone, scene, together
data = scene(24, 3, seed=1)
ws = Workspace(data, {{}}, ProjectLabels({path!r}, data, user={user!r}), carry=False)
s = Session(ws)
while time.time() < {start}:
    pass
for pid in {people!r}:
    s.select([pid])
    s.alone()  # the last one out of the group is alone already: no action
print("done", flush=True)
"""


@pytest.mark.slow
def test_two_processes_editing_one_frame_at_once_lose_nothing(tmp_path):
    """Two annotators' pages in two processes each take people out of one group of one frame at the same
    moment: every edit is kept in order, so everyone ends alone."""
    data = scene(24, 3, seed=1)
    path = tmp_path / "c.sqlite"
    f = data.frames[0]
    ProjectLabels(path, data).set(f, together(f))
    start = time.time() + 3.0
    halves = {"ann": list(f.ids[0::2]), "bob": list(f.ids[1::2])}
    procs = [subprocess.Popen([sys.executable, "-c", EDITOR.format(repo=REPO, path=str(path), user=user, start=start,
                                                                    people=people)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for user, people in halves.items()]
    for proc in procs:
        out, err = proc.communicate(timeout=120)
        assert proc.returncode == 0 and "done" in out, err
    final = ProjectLabels(path, data).correction(f.key)
    assert final == alone(f), final
    edits = [a for a in history(path) if a["number"] > 1]
    assert len(edits) == len(f.ids) - 1 and {a["by"] for a in edits} == {"ann", "bob"}


def test_independent_projects_keep_each_annotators_labels_their_own(tmp_path, data):
    """In an independent project an annotator never sees another's labels; both sets are in the project."""
    path = tmp_path / "c.sqlite"
    ann = ProjectLabels(path, data, user="ann", mode=INDEPENDENT)
    ann.claim()  # the project is made, independent
    bob = ProjectLabels(path, data, user="bob")
    assert bob.mode == INDEPENDENT and bob.label_set == "bob"
    ann.set(data.frames[0], alone(data.frames[0]))
    bob.set(data.frames[1], together(data.frames[1]))
    assert bob.poll() == set() and bob.entry(data.frames[0].key) is None
    assert ann.poll() == set() and ann.entry(data.frames[1].key) is None
    assert {k: sorted(v) for k, v in label_sets(path).items()} == {"ann": [data.frames[0].key],
                                                                    "bob": [data.frames[1].key]}


def test_a_project_keeps_its_mode(tmp_path, data):
    ProjectLabels(tmp_path / "c.sqlite", data, mode="shared").claim()
    with pytest.raises(UserError, match="is a shared project; it cannot be opened as independent"):
        ProjectLabels(tmp_path / "c.sqlite", data, mode="independent")


def test_each_origin_undoes_its_own_actions(tmp_path, data):
    """Tab A's undo takes back A's last action, not tab B's later one."""
    store = ProjectLabels(tmp_path / "c.sqlite", data)
    store.act(data.frames[0], alone(data.frames[0]), origin="A")
    store.act(data.frames[1], alone(data.frames[1]), origin="B")
    assert store.undo("A") == data.frames[0].key
    assert store.entry(data.frames[0].key) is None and store.correction(data.frames[1].key) == alone(data.frames[1])
    assert store.undo("A") is None


def test_undo_never_overwrites_someone_elses_later_change(tmp_path, data):
    """Undoing an action on a frame another writer has changed since is refused, naming who changed it."""
    ann = ProjectLabels(tmp_path / "c.sqlite", data, user="ann")
    bob = ProjectLabels(tmp_path / "c.sqlite", data, user="bob")
    f = data.frames[0]
    ann.set(f, alone(f))
    bob.set(f, together(f))
    with pytest.raises(UserError, match="changed by bob"):
        ann.undo()
    assert ProjectLabels(tmp_path / "c.sqlite", data).correction(f.key) == together(f)


def old_file(tmp_path, data):
    """A version-3 JSON corrections file whose log holds one action beyond its snapshot."""
    f0, f1 = data.frames[0], data.frames[1]
    entry = {"groups": [list(g) for g in alone(f0)], "state": "reviewed", "by": "ann", "at": "2026-01-01T00:00:00",
             "action": 1}
    path = tmp_path / "old.json"
    path.write_text(json.dumps({"format": "dante-corrections/3", "dataset": {"digest": data.digest()}, "actions": 1,
                                "frames": {f0.key: entry}}))
    later = {**entry, "groups": [list(f1.ids)], "action": 2}
    (tmp_path / "old.json.log").write_text(json.dumps({"action": 1, "entries": {f0.key: entry}}) + "\n"
                                           + json.dumps({"action": 2, "entries": {f1.key: later}}) + "\n")
    return path


def test_an_old_json_file_is_imported_and_never_modified(tmp_path, data):
    """--annotations OLD.json: its snapshot and log become OLD.sqlite; the old files keep their bytes."""
    path = old_file(tmp_path, data)
    before = path.read_bytes(), (tmp_path / "old.json.log").read_bytes()
    store = ProjectLabels(path, data)
    assert store.path == tmp_path / "old.sqlite"
    assert store.correction(data.frames[0].key) == alone(data.frames[0])
    assert store.correction(data.frames[1].key) == together(data.frames[1])
    store.set(data.frames[2], alone(data.frames[2]))
    again = ProjectLabels(path, data)  # opened again: the project, not a second import
    assert again.actions == 2 and again.correction(data.frames[2].key) == alone(data.frames[2])
    assert (path.read_bytes(), (tmp_path / "old.json.log").read_bytes()) == before


@pytest.mark.parametrize("frames,field", [([], "'frames'"), (None, "'frames'"), ({"0.000": "x"}, "frame '0.000'"),
                                          ({"0.000": {"groups": [["P001", 3]]}}, "lists of person ids")])
def test_malformed_old_files_name_the_field_and_leave_no_project(tmp_path, data, frames, field):
    """An old file whose frames are not what they should be stops with one line naming them."""
    (tmp_path / "c.json").write_text(json.dumps({"format": "dante-corrections/2", "frames": frames}))
    with pytest.raises(DataFormatError, match=field):
        ProjectLabels(tmp_path / "c.json", data)
    assert not (tmp_path / "c.sqlite").exists()


@pytest.mark.parametrize("raw,field", [({"actions": "abc"}, "'actions' to be a whole number"),
                                       ({"log": "not a list"}, "'log' to be a list"),
                                       ({"frames": {"0.000": {"groups": [[f"P00{k}" for k in range(1, 6)]],
                                                              "action": None, "state": "x"}}},
                                        "expected state reviewed or carried")])
def test_old_files_with_bad_fields_are_refused(tmp_path, data, raw, field):
    (tmp_path / "c.json").write_text(json.dumps({"format": "dante-corrections/1", "frames": {}, **raw}))
    with pytest.raises(DataFormatError, match=field):
        ProjectLabels(tmp_path / "c.json", data)


def test_an_error_in_an_old_log_names_the_log_and_its_line(tmp_path, data):
    """A bad entry in OLD.json.log is reported against the log, at its line, not against OLD.json."""
    path = old_file(tmp_path, data)
    log = tmp_path / "old.json.log"
    bad = {"action": 3, "entries": {data.frames[2].key: {"groups": [["nobody"]], "state": "reviewed"}}}
    log.write_text(log.read_text() + json.dumps(bad) + "\n" + json.dumps({"action": 4, "entries": {}}) + "\n")
    with pytest.raises(DataFormatError) as raised:
        ProjectLabels(path, data)
    assert raised.value.path == str(log) and raised.value.line == 3


def test_an_old_file_nested_too_deeply_and_a_log_that_is_a_folder_are_one_line(tmp_path, data):
    """JSON nested 100,000 deep, and a .json.log that is a folder: DataFormatErrors naming the file."""
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100000 + "]" * 100000)
    with pytest.raises(DataFormatError, match="nested too deeply"):
        ProjectLabels(deep, data)
    path = old_file(tmp_path, data)
    (tmp_path / "old.json.log").unlink()
    (tmp_path / "old.json.log").mkdir()
    with pytest.raises(DataFormatError, match="found a folder") as raised:
        ProjectLabels(path, data)
    assert raised.value.path.endswith("old.json.log")

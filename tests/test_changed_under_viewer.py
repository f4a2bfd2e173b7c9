"""A project changed under a running viewer (issue 43 item 2): an old copy put over it in place, its
-wal or -shm truncated or deleted, another program's write. The next action sees it before it is
acknowledged, saves nothing more to that file, and goes with every label the viewer held into a
project beside it that the notice names; teammates' actions and folds are never taken for a change."""

from __future__ import annotations

import shutil
import sqlite3
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from annotators.human.labels import ProjectLabels
from annotators.human.sqlite_file import journal_of

from helpers import alone, burst, scene, together

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def data():
    return scene(5, 30, seed=3)


def shm_of(path: Path) -> Path:
    return path.with_name(path.name + "-shm")


def put_old_copy_over(store, data, tmp_path, folded: bool) -> None:
    """`cp OLD project.sqlite` (same inode) after 5 more actions folded into the file, and 2 more in its
    journal unless `folded`."""
    assert store.fold_now()
    shutil.copyfile(store.path, tmp_path / "old.sqlite")
    burst(store, data, 5, start=3)
    assert store.fold_now()
    if not folded:
        burst(store, data, 2, start=8)
    shutil.copyfile(tmp_path / "old.sqlite", store.path)


def foreign_write(store, *_):
    with sqlite3.connect(store.path) as other:
        other.execute("UPDATE labels SET state = 'carried'")
    other.close()


FAULTS: dict[str, Callable[[Any, Any, Any], object]] = {
    "old copy over it, journal holding actions": lambda s, d, t: put_old_copy_over(s, d, t, folded=False),
    "old copy over it, journal folded": lambda s, d, t: put_old_copy_over(s, d, t, folded=True),
    "file deleted": lambda s, *_: s.path.unlink(),
    "file replaced": lambda s, d, t: (shutil.copyfile(s.path, t / "x.sqlite"), shutil.move(t / "x.sqlite", s.path)),
    "file truncated": lambda s, *_: open(s.path, "r+b").truncate(0),
    "wal truncated": lambda s, *_: open(journal_of(s.path), "r+b").truncate(0),
    "wal deleted": lambda s, *_: journal_of(s.path).unlink(),
    "shm deleted": lambda s, *_: shm_of(s.path).unlink(),
    "another program's write": foreign_write,
}


def files_of(path: Path) -> dict[str, bytes | None]:
    return {p.name: p.read_bytes() if p.exists() else None for p in (path, journal_of(path))}


@pytest.mark.parametrize("fault", list(FAULTS))
def test_a_change_under_the_viewer_is_caught_and_nothing_more_is_saved_to_that_file(tmp_path, data, fault):
    """The next action is saved (and acknowledged) only in the rescue project beside it, which holds every
    label the viewer had; the changed file's bytes stay as the change left them, also after release."""
    store = ProjectLabels(tmp_path / "c.sqlite", data)
    burst(store, data, 3)
    FAULTS[fault](store, data, tmp_path)
    original = store.path
    left = files_of(original)
    assert store.set(data.frames[20], alone(data.frames[20]))
    rescue = tmp_path / "c.rescued-1.sqlite"
    assert store.path == rescue and store.rescued_from == original
    assert str(rescue) in store.notice and str(original) in store.notice and store.lost
    assert store.set(data.frames[21], together(data.frames[21]))
    held = {k: e.groups for k, e in store.entries.items()}
    store.release()
    assert files_of(original) == left
    reopened = ProjectLabels(rescue, data)
    assert {k: e.groups for k, e in reopened.entries.items()} == held
    assert {data.frames[20].key, data.frames[21].key} <= set(held)


def test_a_second_rescue_takes_the_next_free_name(tmp_path, data):
    """A rescue never writes over an earlier one: c.rescued-2.sqlite when c.rescued-1.sqlite exists."""
    (tmp_path / "c.rescued-1.sqlite").write_bytes(b"earlier")
    store = ProjectLabels(tmp_path / "c.sqlite", data)
    burst(store, data, 2)
    journal_of(store.path).unlink()
    burst(store, data, 1, start=2)
    assert store.path.name == "c.rescued-2.sqlite"
    assert (tmp_path / "c.rescued-1.sqlite").read_bytes() == b"earlier"


def test_teammates_actions_and_folds_are_not_taken_for_a_change(tmp_path, data):
    """Two viewers of one project acting in turn, each folding the journal between bursts: neither rescues."""
    a = ProjectLabels(tmp_path / "c.sqlite", data, user="ann")
    b = ProjectLabels(tmp_path / "c.sqlite", data, user="bob")
    for k in range(12):
        burst(a if k % 2 else b, data, 3, start=3 * k)
        (b if k % 3 else a).fold_now()
    b.poll()
    assert a.lost is None and b.lost is None and a.path == b.path == tmp_path / "c.sqlite"
    assert a.entries == b.entries


WRITER = """
import sys, time
sys.path.insert(0, {repo!r}); sys.path.insert(0, {repo!r} + "/tests")
from annotators.human.labels import ProjectLabels
from helpers import alone, burst, scene, together
data = scene(5, 30, seed=3)
store = ProjectLabels({path!r}, data, user="bob")
for k in range(100000):
    f = data.frames[k % 15]
    store.set(f, tuple((p,) for p in f.ids) if (k // 15) % 2 == 0 else (tuple(f.ids),))
    if k == 0:
        print("writing", flush=True)
    if k % 7 == 0:
        store.fold_now()
    mine = store.actions
    while store.actions == mine:  # the other's turn
        store.poll()
        time.sleep(0.002)
"""


def wait_for_another_action(store, seen: int) -> None:
    """Poll until another writer saved an action after the `seen`-th (a wait for a condition, bounded)."""
    for _ in range(5000):
        store.poll()
        if store.actions > seen:
            return
        time.sleep(0.002)
    raise AssertionError("the other process saved nothing for 10 s")


def test_another_process_writing_and_folding_is_not_taken_for_a_change(tmp_path, data):
    """Another process and this viewer saving in turn (each waits for the other's action) and folding now
    and then: no rescue on either side."""
    path = tmp_path / "c.sqlite"
    writer = subprocess.Popen([sys.executable, "-c", WRITER.format(repo=str(REPO), path=str(path))],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert writer.stdout is not None and writer.stdout.readline().startswith("writing")
        store = ProjectLabels(path, data)
        for k in range(40):
            burst(store, data, 1, start=15 + k % 15 + 30 * (k // 15))
            if k % 5 == 0:
                store.fold_now()
            wait_for_another_action(store, store.actions)
        assert writer.poll() is None and store.lost is None and store.path == path
        assert ProjectLabels(path, data).actions == store.actions  # the writer saved to this file, not a rescue
    finally:
        writer.kill()
        writer.wait(10)


def test_another_connections_checkpoint_while_the_marks_are_read_is_not_taken_for_a_change(tmp_path, data,
                                                                                           monkeypatch):
    """A checkpoint takes no write lock: another process may copy journal frames into the file while this
    store, holding the write lock, reads its marks. Run one just then: no rescue, the action is saved there."""
    import annotators.human.file_marks as file_marks

    path = tmp_path / "c.sqlite"
    store = ProjectLabels(path, data)
    other = ProjectLabels(path, data, user="bob")
    burst(store, data, 3)
    burst(other, data, 3, start=3)  # frames in the journal that nobody copied into the file yet
    digest = file_marks._digest_held
    ran: list[tuple] = []

    def checkpoint_first(key):  # between the store's first read of the -shm and its digest of the file
        if not ran:
            with sqlite3.connect(path) as conn:
                ran.append(conn.execute("PRAGMA wal_checkpoint(PASSIVE)").fetchone())
            conn.close()
        return digest(key)

    monkeypatch.setattr(file_marks, "_digest_held", checkpoint_first)
    burst(store, data, 1, start=6)
    assert ran and ran[0][0] == 0 and ran[0][2] > 0, ran  # it ran, and copied frames into the file
    assert store.lost is None and store.path == path
    assert ProjectLabels(path, data).actions == store.actions == 7

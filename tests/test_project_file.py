"""The project is one sound file a user can copy: the journal folded in once a burst of actions ends and
at exit, a consistent copy while viewers write, damaged files refused in one line (files changed under
a running viewer: tests/test_changed_under_viewer.py)."""

from __future__ import annotations

import json
import random
import shutil
import subprocess
import sys

import pytest

from annotators.human.labels import ProjectLabels
from annotators.human.sqlite_file import backup, history, journal_of
from dante.errors import InputError, UserError

from conftest import script
from helpers import alone, burst, scene

BURST = """
import sys
sys.path.insert(0, {repo!r}); sys.path.insert(0, {repo!r} + "/tests")
from annotators.human.labels import ProjectLabels
from helpers import alone, burst, scene, together
data = scene(5, 30, seed=3)
store = ProjectLabels({path!r}, data)
for k in range(100000):
    f = data.frames[k % 30]
    store.set(f, tuple((p,) for p in f.ids) if (k // 30) % 2 == 0 else (tuple(f.ids),))
    if k == 20:
        print("writing", flush=True)
"""


@pytest.fixture
def data():
    return scene(5, 30, seed=3)


def test_a_burst_of_actions_is_folded_into_the_file_once_it_ends(tmp_path, data, monkeypatch):
    """While actions come they sit in the journal; once none came for FOLD_AFTER seconds the .sqlite alone,
    copied without its journal, holds every one."""
    store = ProjectLabels(tmp_path / "c.sqlite", data)
    burst(store, data, 40)
    assert not store.fold_when_idle()  # the burst has just ended
    monkeypatch.setattr(store.file, "FOLD_AFTER", 0.0)
    assert store.fold_when_idle() and journal_of(store.path).stat().st_size == 0
    (tmp_path / "copy").mkdir()
    shutil.copy(store.path, tmp_path / "copy" / "c.sqlite")
    assert ProjectLabels(tmp_path / "copy" / "c.sqlite", data).actions == 40


def test_closing_folds_the_journal_into_the_file(tmp_path, data):
    """release() at exit leaves every action in the .sqlite, even where another viewer keeps its journal."""
    other = ProjectLabels(tmp_path / "c.sqlite", data, user="bob")
    other.set(data.frames[0], alone(data.frames[0]))  # keeps the project (and so its journal) open
    store = ProjectLabels(tmp_path / "c.sqlite", data)
    burst(store, data, 25)
    store.release()
    (tmp_path / "copy").mkdir()
    shutil.copy(store.path, tmp_path / "copy" / "c.sqlite")
    assert ProjectLabels(tmp_path / "copy" / "c.sqlite", data).actions == 26


def test_backup_copies_a_project_consistently_while_another_process_writes(tmp_path):
    """`backup` while a process saves hundreds of actions a second: one file (no journal), sound, holding
    a whole prefix of the history; an existing file is never written over."""
    path = tmp_path / "c.sqlite"
    repo = str(__import__("pathlib").Path(__file__).resolve().parents[1])
    writer = subprocess.Popen([sys.executable, "-c", BURST.format(repo=repo, path=str(path))], stdout=subprocess.PIPE,
                              text=True)
    try:
        assert writer.stdout is not None and writer.stdout.readline().startswith("writing")
        report = backup(path, tmp_path / "copy.sqlite")
    finally:
        writer.kill()
        writer.wait(10)
    assert report["actions"] > 20 and not journal_of(tmp_path / "copy.sqlite").exists()
    numbers = [a["number"] for a in history(tmp_path / "copy.sqlite")]
    assert numbers == list(range(1, report["actions"] + 1))
    with pytest.raises(InputError, match="never written over"):
        backup(path, tmp_path / "copy.sqlite")


def test_dante_backup_prints_what_it_copied(tmp_path, data):
    """`dante backup PROJECT OUT --json`: the project, the copy, its actions and bytes."""
    store = ProjectLabels(tmp_path / "c.sqlite", data)
    burst(store, data, 5)
    run = subprocess.run([script("dante"), "backup", str(store.path), str(tmp_path / "b.sqlite"), "--json"],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    report = json.loads(run.stdout)
    assert report["actions"] == 5 and report["copy"] == str(tmp_path / "b.sqlite") and report["bytes"] > 0


def test_flipped_bits_in_a_closed_project_load_or_are_refused_in_one_line(tmp_path, data):
    """A hundred and fifty single-bit flips of a closed project: each opens with exactly its labels, or is
    refused with a UserError (damaged, or not a project); no other exception escapes
    (benchmarks/bit_flips.py runs a thousand)."""
    store = ProjectLabels(tmp_path / "c.sqlite", data)
    burst(store, data, 30)
    labels = {k: (e.groups, e.state) for k, e in store.entries.items()}
    store.release()
    clean = store.path.read_bytes()
    rng = random.Random(0)
    outcomes = {"opened": 0, "refused": 0}
    for k in range(150):
        position = rng.randrange(len(clean))
        damaged = bytearray(clean)
        damaged[position] ^= 1 << rng.randrange(8)
        path = tmp_path / f"flip{k}.sqlite"
        path.write_bytes(bytes(damaged))
        try:
            opened = ProjectLabels(path, data)
            opened.release()
            assert {k: (e.groups, e.state) for k, e in opened.entries.items()} == labels, position
            outcomes["opened"] += 1
        except UserError as e:
            assert "\n" not in str(e) and str(path) in str(e), e
            outcomes["refused"] += 1
        path.unlink()
    assert outcomes["opened"] > 0 and outcomes["refused"] > 0, outcomes


@pytest.fixture
def read_only_folder(tmp_path):
    """A folder bind-mounted read-only over tmp_path/'src' (skipped where mounting is not allowed)."""
    src, mnt = tmp_path / "src", tmp_path / "ro"
    src.mkdir()
    mnt.mkdir()
    made = subprocess.run(f"mount --bind {src} {mnt} && mount -o remount,ro,bind {mnt}", shell=True,
                          capture_output=True)
    if made.returncode:
        pytest.skip("cannot mount a read-only folder here (needs root and mount rights)")
    try:
        yield src, mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def test_a_project_on_a_read_only_file_system_is_read_and_refuses_saving_in_one_line(read_only_folder, data):
    """Reports read its label sets and history; a viewer's store says it cannot save there, not 'damaged'."""
    from annotators.human.sqlite_file import label_sets

    src, mnt = read_only_folder
    store = ProjectLabels(src / "c.sqlite", data)
    burst(store, data, 3)
    store.release()
    assert len(history(mnt / "c.sqlite")) == 3 and len(label_sets(mnt / "c.sqlite")["shared"]) == 3
    with pytest.raises(UserError, match="read-only file system") as raised:
        ProjectLabels(mnt / "c.sqlite", data)
    assert "damaged" not in str(raised.value)


def test_an_action_after_the_project_closed_is_one_line(tmp_path, data):
    """An action caught by a stop (the store released under it) says so in one line, not sqlite3's error."""
    store = ProjectLabels(tmp_path / "c.sqlite", data)
    burst(store, data, 1)
    store.release()
    with pytest.raises(UserError, match="the viewer is stopping"):
        store.set(data.frames[3], alone(data.frames[3]))


def test_a_project_whose_labels_differ_from_its_actions_is_refused_in_one_line(tmp_path, data):
    """A label row changed while the project was closed (a flipped bit, another program) no longer matches
    the actions that wrote it: opening refuses it as damaged, naming the file, and writes nothing."""
    import sqlite3

    store = ProjectLabels(tmp_path / "c.sqlite", data)
    burst(store, data, 4)
    store.release()
    with sqlite3.connect(store.path) as other:
        other.execute("UPDATE labels SET state = 'carried' WHERE frame = ?", (data.frames[2].key,))
    other.close()
    before = store.path.read_bytes()
    with pytest.raises(UserError, match="damaged.*changed without an action") as raised:
        ProjectLabels(tmp_path / "c.sqlite", data)
    assert str(store.path) in str(raised.value) and "\n" not in str(raised.value)
    assert store.path.read_bytes() == before


def test_a_label_set_holds_its_project_file_and_is_not_one(tmp_path, data):
    """ProjectLabels (the labels and actions) writes through the ProjectFile it holds (the open file)."""
    from annotators.human.project_file import ProjectFile

    store = ProjectLabels(tmp_path / "c.sqlite", data)
    burst(store, data, 3)
    assert not isinstance(store, ProjectFile) and isinstance(store.file, ProjectFile)
    assert store.path == store.file.path and history(store.path)[-1]["number"] == store.actions == 3

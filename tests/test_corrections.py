"""Human corrections: edits, undo/redo, atomic saving, restoring, and export."""

from __future__ import annotations

import json
import subprocess

import pytest

from annotators.human.edits import join_group, make_alone, new_group
from annotators.human.export import export_text
from annotators.human.labels import ProjectLabels
from annotators.human.sqlite_file import history, saved_frames
from dante import DataFormatError, SyntheticConfig, generate, load_csv, load_dante_folder

from conftest import needs_data, script

IDS = ("a", "b", "c", "d", "e")
GROUPS = (("a", "b", "c"), ("d",), ("e",))


def test_new_group_join_and_alone_keep_a_partition():
    """The three edits move exactly the selected people."""
    assert new_group(IDS, GROUPS, ["c", "d"]) == (("a", "b"), ("c", "d"), ("e",))
    assert join_group(IDS, GROUPS, ["d", "e"], "a") == (("a", "b", "c", "d", "e"),)
    assert make_alone(IDS, GROUPS, ["b"]) == (("a", "c"), ("b",), ("d",), ("e",))


@pytest.fixture
def scene():
    return generate(SyntheticConfig(people=5, frames=4, seed=3))


def test_every_edit_is_on_disk_and_undo_redo_replay(tmp_path, scene):
    """set() saves before returning; undo removes the correction; redo puts it back; the history has all three."""
    path = tmp_path / "c.sqlite"
    store = ProjectLabels(path, scene, user="ann")
    f = scene.frames[1]
    everyone_alone = tuple((p,) for p in f.ids)
    target = everyone_alone if f.groups != everyone_alone else (tuple(f.ids),)
    def on_disk():  # what a reader starting now finds
        return ProjectLabels(path, scene).entries

    assert store.set(f, target, "alone")
    assert on_disk()[f.key].by == "ann" and saved_frames(path)[f.key]["by"] == "ann"
    assert store.undo() == f.key and f.key not in on_disk()
    assert store.redo() == f.key and f.key in on_disk()
    assert [(a["number"], a["kind"], a["by"]) for a in history(path)] == [(1, "alone", "ann"), (2, "undo", "ann"),
                                                                           (3, "redo", "ann")]


def test_a_restart_restores_every_correction(tmp_path, scene):
    """A new store on the same file sees the same reference labels."""
    path = tmp_path / "c.sqlite"
    store = ProjectLabels(path, scene)
    for f in scene.frames[:3]:
        store.set(f, tuple((p,) for p in f.ids))
    again = ProjectLabels(path, scene)
    assert again.edited_keys() == [f.key for f in scene.frames[:3]]
    assert all(again.reference(f) == tuple((p,) for p in f.ids) for f in scene.frames[:3])


def test_editing_back_to_the_original_removes_the_correction(tmp_path, scene):
    """A frame edited back to its original label no longer counts as changed."""
    store = ProjectLabels(tmp_path / "c.sqlite", scene)
    f = scene.frames[0]
    store.set(f, tuple((p,) for p in f.ids))
    store.set(f, f.groups)
    assert store.edited_keys() == []


def test_bad_corrections_file_names_the_problem(tmp_path, scene):
    """An old corrections file of another dataset or with a broken partition is refused clearly on import."""
    path = tmp_path / "c.json"
    path.write_text(json.dumps({"format": "dante-corrections/1", "frames": {"nope": {"groups": []}}}))
    with pytest.raises(DataFormatError, match="frame 'nope' is not in dataset"):
        ProjectLabels(path, scene)
    key = scene.frames[0].key
    path.write_text(json.dumps({"format": "dante-corrections/1", "frames": {key: {"groups": [["P001"]]}}}))
    with pytest.raises(DataFormatError, match="expected a partition"):
        ProjectLabels(path, scene)
    path.write_text("{not json")
    with pytest.raises(DataFormatError, match="expected a JSON corrections file"):
        ProjectLabels(path, scene)


def test_exports_load_back_with_the_corrections(tmp_path, scene):
    """DANTE-layout and CSV exports load through the project's loaders with the corrected groups."""
    store = ProjectLabels(tmp_path / "c.sqlite", scene)
    f = scene.frames[2]
    alone = tuple((p,) for p in f.ids)
    store.set(f, alone)
    folder = tmp_path / "export"
    folder.mkdir()
    from dante.data.dante_format import write_features

    write_features(folder / "features.txt", scene.frames)
    (folder / "group_names.txt").write_text(export_text(scene, store, "dante"))
    assert load_dante_folder(folder).frames[2].groups == alone
    (tmp_path / "a.csv").write_text(export_text(scene, store, "csv"))
    assert load_csv(tmp_path / "a.csv").frames[2].groups == alone
    provenance = json.loads(export_text(scene, store, "json"))
    assert provenance["changed_frames"] == [f.key] and provenance["dataset"]["digest"] == scene.digest()
    assert provenance["frames"][2]["edited"] and provenance["frames"][2]["edited_by"]
    assert "edited_by" not in provenance["frames"][0] and "edited_at" not in provenance["frames"][0]


def test_dante_export_command(tmp_path):
    """`dante export` writes the corrected labels of every frame."""
    name = "synthetic:people=5,frames=4,seed=3"
    scene = generate(SyntheticConfig.parse(name))
    ann = tmp_path / "c.sqlite"
    store = ProjectLabels(ann, scene)
    store.set(scene.frames[0], tuple((p,) for p in scene.frames[0].ids))
    out = tmp_path / "groups.txt"
    run = subprocess.run([script("dante"), "export", "--dataset", name, "--annotations", str(ann), "--format", "dante",
                          "--out", str(out), "--json"], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert json.loads(run.stdout)["corrected_frames"] == 1
    assert out.read_text().splitlines()[0] == scene.frames[0].key + " " + " ".join(
        f"< {p} >" for p in scene.frames[0].ids)


@needs_data
def test_csv_export_of_head_only_data(cocktail, tmp_path):
    """Cocktail Party has head angles only: its CSV export has no body column and reads back whole."""
    store = ProjectLabels(tmp_path / "c.sqlite", cocktail)
    (tmp_path / "out.csv").write_text(export_text(cocktail, store, "csv"))
    back = load_csv(tmp_path / "out.csv")
    assert back.angle_names == ("head",) and len(back) == len(cocktail)
    assert back.frames[5].groups == cocktail.frames[5].groups


USERS_CSV = """frame,id,x,y,theta,group
1,anna,0.50,0.00,3.1416,talk
1,ben,1.50,0.00,0.0000,talk
1,cleo,4.00,4.00,1.2,alone-c
2,anna,0.50,0.00,3.1416,talk
2,ben,1.50,0.00,0.0000,talk
2,cleo,4.00,4.00,1.2,alone-c
"""


def test_csv_export_of_the_users_own_file_changes_only_the_corrected_groups(tmp_path):
    """An untouched file exports byte for byte; a corrected frame keeps the names of the groups it kept,
    a new group takes a name the file does not use, and every other line stays as written."""
    path = tmp_path / "mine.csv"
    path.write_text(USERS_CSV)
    data = load_csv(path)
    store = ProjectLabels(tmp_path / "c.sqlite", data)
    assert export_text(data, store, "csv") == USERS_CSV
    store.set(data.frames[1], (("anna",), ("ben", "cleo")))
    lines = export_text(data, store, "csv").splitlines()
    assert lines[:4] == USERS_CSV.splitlines()[:4]
    assert lines[4:] == ["2,anna,0.50,0.00,3.1416,g1", "2,ben,1.50,0.00,0.0000,g2", "2,cleo,4.00,4.00,1.2,g2"]
    store.set(data.frames[1], (("anna", "ben"), ("cleo",)))
    assert export_text(data, store, "csv") == USERS_CSV  # corrected back: the written names again


def test_csv_export_adds_a_group_column_to_a_file_without_one(tmp_path):
    path = tmp_path / "nolabels.csv"
    path.write_text("frame,id,x,y,theta\n1,a,0,0,0\n1,b,1,0,3.14\n2,a,0,0,0\n2,b,1,0,3.14\n")
    data = load_csv(path)
    store = ProjectLabels(tmp_path / "c.sqlite", data)
    store.set(data.frames[0], (("a", "b"),))
    assert export_text(data, store, "csv") == ("frame,id,x,y,theta,group\n1,a,0,0,0,g1\n1,b,1,0,3.14,g1\n"
                                               "2,a,0,0,0,\n2,b,1,0,3.14,\n")


def test_undo_history_survives_a_restart(tmp_path, scene):
    """After a restart, Undo takes back the last run's actions in order (redo too), never another
    annotator's."""
    path = tmp_path / "c.sqlite"
    store = ProjectLabels(path, scene, user="ann")
    a, b = scene.frames[0], scene.frames[1]
    store.set(a, tuple((p,) for p in a.ids))
    store.set(b, (tuple(b.ids),))
    ProjectLabels(path, scene, user="bob").set(scene.frames[2], tuple((p,) for p in scene.frames[2].ids))
    store.undo()
    store.release()
    again = ProjectLabels(path, scene, user="ann")
    assert again.correction(b.key) is None and again.correction(a.key) is not None
    assert again.redo("tab 7") == b.key and again.correction(b.key) == (tuple(b.ids),)
    assert again.undo("tab 7") == b.key and again.undo("tab 7") == a.key and again.correction(a.key) is None
    assert again.undo("tab 7") is None and again.correction(scene.frames[2].key) is not None


def test_after_a_restart_undo_takes_back_the_last_action_not_taken_back_with_two_tabs(tmp_path, scene):
    """Two tabs of one annotator interleave actions and one undo (tab A undoes its own first action after tab B
    acted); after a restart Undo takes back B's action, then nothing A undid, and is never refused."""
    path = tmp_path / "c.sqlite"
    store = ProjectLabels(path, scene, user="ann")
    a, b = scene.frames[0], scene.frames[1]
    store.act(a, tuple((p,) for p in a.ids), origin="A")
    store.act(b, (tuple(b.ids),), origin="B")
    assert store.undo("A") == a.key
    store.release()
    again = ProjectLabels(path, scene, user="ann")
    assert again.undo("tab 9") == b.key and again.correction(b.key) is None
    assert again.undo("tab 9") is None


def test_a_json_file_beside_a_new_project_is_not_imported(tmp_path, scene):
    """X.sqlite named with an unrelated X.json beside it: a new, empty project; the JSON is left alone."""
    data = scene
    (tmp_path / "X.json").write_text('{"not": "a corrections file"}')
    store = ProjectLabels(tmp_path / "X.sqlite", data)
    assert store.imported is None and store.actions == 0 and store.entry(data.frames[0].key) is None


def test_a_streamed_export_is_the_whole_text_in_pieces(monkeypatch, tmp_path):
    """CSV pieces of two frames, JSON row by row: the file holds what one piece would, and reads back."""
    from annotators.human.export import export_chunks, export_file
    from dante.data import csv_format

    scene = generate(SyntheticConfig(people=5, frames=7, seed=2))
    store = ProjectLabels(tmp_path / "p.sqlite", scene)
    store.set(scene.frames[3], (tuple(scene.frames[3].ids),), "corrected")
    whole = export_text(scene, store, "csv")
    monkeypatch.setattr(csv_format, "CSV_CHUNK", 2)
    pieces = list(export_chunks(scene, store, "csv"))
    assert len(pieces) == 4 and [done for _, done in pieces] == [2, 4, 6, 7]
    assert "".join(text for text, _ in pieces) == whole
    seen: list[int] = []
    export_file(tmp_path / "a.json", scene, store, "json", progress=seen.append)
    rows = json.loads((tmp_path / "a.json").read_text())["frames"]
    assert len(rows) == 7 and rows[3]["edited"] and rows[3]["groups"] == [list(scene.frames[3].ids)]
    assert seen[-1] == 7 and seen == sorted(seen)

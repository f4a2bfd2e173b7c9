"""GCFF's MATLAB layout: folders written here as MATLAB writes them load with the right frames, groups
and breaks; groundtruth.mat exports and reads back losslessly; pixel units; bad files name the file,
the variable and the frame."""

from __future__ import annotations

import json
import subprocess
from typing import Any, cast

import numpy as np
import pytest
from scipy.io import loadmat, savemat

from annotators.baselines import HeldOutBaseline, held_out_layer
from annotators.human.labels import ProjectLabels
from dante import DataWarning, load_dataset
from dante.data.gcff_format import read_groundtruth
from dante.errors import DataFormatError, InputError

from conftest import needs_data, script

PX_PER_M = 100.0


def cells(items) -> np.ndarray:
    out = np.empty((1, len(items)), dtype=object)
    for k, item in enumerate(items):
        out[0, k] = item
    return out


def write_segment(folder, frames, groups, stamps=None, px=False, settings=None, timestamps=None):
    """features.mat (rows [id x y orientation]) and groundtruth.mat (GTgroups, GTtimestamp) as MATLAB."""
    folder.mkdir(parents=True, exist_ok=True)
    scale = PX_PER_M if px else 1.0
    feats = [np.array([[pid, x * scale, y * scale, a] for pid, x, y, a in rows], dtype=np.float64) for rows in frames]
    savemat(folder / "features.mat", {"features": cells(feats)})
    gt = cells([cells([np.array([g], dtype=np.float64) for g in frame]) for frame in groups])
    savemat(folder / "groundtruth.mat", {"GTgroups": gt, "GTtimestamp": np.array([stamps or range(1, len(groups) + 1)],
                                                                               dtype=np.float64)})
    if settings:
        savemat(folder / "settings.mat", {"params": settings})
    if timestamps is not None:
        savemat(folder / "timestamps.mat", {"timestamps": np.array([timestamps], dtype=np.float64)})


# three people: 1 and 2 face each other, 3 stands away
FRAME = [(1, 0.0, 0.0, 0.0), (2, 1.0, 0.0, np.pi), (3, 5.0, 5.0, 1.0)]


def test_a_segment_loads_with_its_frames_groups_and_unlabelled_frames(tmp_path):
    """Three features frames, ground truth for frames 1 and 3: frame 2 is unlabelled."""
    write_segment(tmp_path / "seg", [FRAME] * 3, [[[1, 2], [3]], [[1, 2, 3]]], stamps=[1, 3],
                  timestamps=[10.0, 10.5, 11.0])
    ds = load_dataset(str(tmp_path / "seg"))
    assert [f.key for f in ds.frames] == ["1", "2", "3"] and [f.time for f in ds.frames] == [0.0, 0.5, 1.0]
    assert ds.frames[0].ids == ("1", "2", "3") and ds.frames[0].groups == (("1", "2"), ("3",))
    assert ds.frames[1].groups is None and ds.frames[2].groups == (("1", "2", "3"),)
    assert np.allclose(ds.frames[0].positions[1], [1.0, 0.0]) and np.isclose(ds.frames[0].angles[1, 0], -np.pi)


def test_a_folder_of_segments_is_one_dataset_with_a_break_between(tmp_path):
    write_segment(tmp_path / "all" / "a", [FRAME] * 2, [[[1, 2], [3]]] * 2)
    write_segment(tmp_path / "all" / "b", [FRAME] * 2, [[[1], [2], [3]]] * 2)
    ds = load_dataset(str(tmp_path / "all"))
    assert [f.key for f in ds.frames] == ["a/1", "a/2", "b/1", "b/2"]
    assert ds.frames[2].time - ds.frames[1].time >= 60 and ds.frames[3].groups == (("1",), ("2",), ("3",))


def test_people_in_groups_but_not_tracked_are_dropped_with_one_warning(tmp_path):
    """Person 9 is annotated in two frames but not in their features: dropped, one warning saying where."""
    write_segment(tmp_path / "seg", [FRAME] * 3, [[[1, 2, 9], [3]], [[1, 2], [3]], [[9, 3], [1, 2]]])
    with pytest.warns(DataWarning, match="2 person entries .* in 2 frame\\(s\\) \\(1, 3\\)"):
        ds = load_dataset(str(tmp_path / "seg"))
    assert ds.frames[0].groups == (("1", "2"), ("3",)) and ds.frames[2].groups == (("1", "2"), ("3",))


def test_pixel_units_are_converted_and_gcffs_own_settings_too(tmp_path):
    """Image coordinates at 100 px/m load in metres with --units px --px-per-m; settings.mat's stride (a
    length) and mdl (an area) come to metres for the GCFF layer."""
    write_segment(tmp_path / "seg", [FRAME] * 2, [[[1, 2], [3]]] * 2, px=True,
                  settings={"stride": 70.0, "mdl": 30000.0, "radius": 50.0})
    with pytest.raises(InputError, match="--units px --px-per-m F"):
        load_dataset(str(tmp_path / "seg"))  # 100 m apart: looks like another unit, and says which option
    ds = load_dataset(str(tmp_path / "seg"), units="px", px_per_m=PX_PER_M)
    assert np.allclose(ds.frames[0].positions[1], [1.0, 0.0])
    assert ds.params["gcff"] == {"stride": pytest.approx(0.7), "mdl": pytest.approx(3.0)}
    gcff = held_out_layer(ds, "gcff")
    assert isinstance(gcff, HeldOutBaseline)
    params = cast(Any, gcff.fallback).params  # a GCFF annotator
    assert params.stride == pytest.approx(0.7) and params.mdl == pytest.approx(3.0)
    with pytest.raises(InputError, match="--px-per-m"):
        load_dataset(str(tmp_path / "seg"), units="px")


@pytest.mark.slow
def test_groundtruth_exports_and_reads_back_losslessly(tmp_path):
    """`dante export --format gcff`: groundtruth.mat in MATLAB's layout (cells as object arrays) whose groups
    read back as exported, corrections included."""
    write_segment(tmp_path / "seg", [FRAME] * 3, [[[1, 2], [3]], [[1, 2], [3]], [[1, 2, 3]]])
    ds = load_dataset(str(tmp_path / "seg"))
    project = tmp_path / "p.sqlite"
    ProjectLabels(project, ds).set(ds.frames[1], (("1",), ("2",), ("3",)))
    out = tmp_path / "groundtruth.mat"
    run = subprocess.run([script("dante"), "export", "--dataset", str(tmp_path / "seg"), "--annotations", str(project),
                          "--format", "gcff", "--out", str(out), "--json"], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert json.loads(run.stdout)["corrected_frames"] == 1
    raw = loadmat(out)
    assert raw["GTgroups"].dtype == object and raw["GTgroups"].shape == (1, 3)
    back = read_groundtruth(out, 3)
    assert back == {0: [["1", "2"], ["3"]], 1: [["1"], ["2"], ["3"]], 2: [["1", "2", "3"]]}


def test_ids_that_are_not_numbers_are_numbered_and_read_back(tmp_path):
    """`dante export --format gcff` of data whose ids are words: the segment's .mat files hold 1, 2, ...,
    ids.csv names them, and the folder loads back with the same people, places and groups."""
    from dante import SyntheticConfig, generate
    from dante.data.gcff_format import segment_files

    scene = generate(SyntheticConfig(people=5, frames=4, seed=1))
    files = segment_files(ProjectLabels(None, scene).corrected_dataset(with_carried=True).frames)
    assert files["ids.csv"].decode().splitlines()[:2] == ["number,id", "1,P001"]
    (tmp_path / "seg").mkdir()
    for name, data in files.items():
        (tmp_path / "seg" / name).write_bytes(data)
    back = load_dataset(str(tmp_path / "seg"))
    assert [f.ids for f in back.frames] == [f.ids for f in scene.frames]
    assert [f.groups for f in back.frames] == [f.groups for f in scene.frames]
    assert np.allclose(back.frames[2].positions, scene.frames[2].positions)


@needs_data
@pytest.mark.parametrize("name", ["cocktail", "salsa"])
def test_gcff_export_of_the_bundled_datasets_loads_back_with_their_labels(tmp_path, name):
    """Both bundled datasets (ids such as ID_001) export as a GCFF segment and load back label for label."""
    out = tmp_path / name / "groundtruth.mat"
    out.parent.mkdir()
    run = subprocess.run([script("dante"), "export", "--dataset", name, "--format", "gcff", "--out", str(out),
                          "--json"], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    original, back = load_dataset(name), load_dataset(str(out.parent))
    assert len(back) == len(original) and (out.parent / "ids.csv").is_file()
    assert [f.groups for f in back.frames] == [f.groups for f in original.frames]


def test_a_broken_id_map_names_its_line(tmp_path):
    """ids.csv with a row that is not 'number,id' is refused naming the file and the line."""
    write_segment(tmp_path / "seg", [FRAME], [[[1, 2], [3]]])
    (tmp_path / "seg" / "ids.csv").write_text("number,id\n1,ann\ntwo,bob\n")
    with pytest.raises(DataFormatError, match=r"ids.csv.*line 3.*expected 'number,id'"):
        load_dataset(str(tmp_path / "seg"))


ONE_GROUP = {"GTgroups": cells([cells([np.array([[1.0, 2.0]])])]), "GTtimestamp": np.array([[1.0]])}
BROKEN = {  # what a user's damaged or foreign file may hold: (the file of a good segment, its new content)
    "no variable": ("features.mat", {"feats": np.zeros((1, 1))}),
    "narrow": ("features.mat", {"features": cells([np.array(FRAME, float), np.zeros((3, 2))])}),
    "stamp": ("groundtruth.mat", {**ONE_GROUP, "GTtimestamp": np.array([[7.0]])}),
    "text features": ("features.mat", {"features": cells(["1 0 0 0", np.array(FRAME, float)])}),
    "struct features": ("features.mat", {"features": cells([{"id": 1.0}, np.array(FRAME, float)])}),
    "text stamps": ("groundtruth.mat", {**ONE_GROUP, "GTtimestamp": np.array(["1"])}),
    "text group": ("groundtruth.mat", {**ONE_GROUP, "GTgroups": cells([cells(["one"])])}),
    "not mat": ("features.mat", b"PK\x03\x04 this is a zip file, not MATLAB" * 20),
    "empty": ("groundtruth.mat", b""),
    "repeated stamp": ("groundtruth.mat", {"GTgroups": cells([cells([np.array([[1.0, 2.0]])])] * 2),
                                           "GTtimestamp": np.array([[1.0, 1.0]])}),
    "two groups": ("groundtruth.mat", {**ONE_GROUP,
                                       "GTgroups": cells([cells([np.array([[1.0, 2.0]]), np.array([[2.0, 3.0]])])])}),
    "nan stamp": ("groundtruth.mat", {**ONE_GROUP, "GTtimestamp": np.array([[np.nan]])}),
    "nan seconds": ("timestamps.mat", {"timestamps": np.array([[0.0, np.nan]])}),
}


@pytest.mark.parametrize("broken,message", [
    ("no variable", "expected the variable 'features'"),
    ("narrow", "variable 'features', frame 2: expected an n x 4"),
    ("stamp", "GTtimestamp 1: frame 7 is not among the 2 features frames"),
    ("text features", "variable 'features', frame 1: expected numbers, found text"),
    ("struct features", "variable 'features', frame 1: expected numbers, found a cell or struct"),
    ("text stamps", "variable 'GTtimestamp': expected numbers, found text"),
    ("text group", "GTgroups 1: expected numbers, found text"),
    ("not mat", "expected a MATLAB .mat file"),
    ("empty", "expected a MATLAB .mat file"),
    ("repeated stamp", "GTtimestamp 2: frame 1 is labelled again"),
    ("two groups", "person 2 is in two groups"),
    ("nan stamp", "'GTtimestamp': expected frame numbers, found nan"),
    ("nan seconds", "'timestamps': expected seconds, found nan"),
])
def test_bad_files_name_the_file_variable_and_frame(tmp_path, broken, message):
    """Each damaged or foreign file is one DataFormatError naming the file and what was expected."""
    folder = tmp_path / "seg"
    write_segment(folder, [FRAME] * 2, [[[1, 2], [3]]] * 2)
    name, content = BROKEN[broken]
    if isinstance(content, bytes):
        (folder / name).write_bytes(content)
    else:
        savemat(folder / name, content)
    with pytest.raises(DataFormatError, match=message) as raised:
        load_dataset(str(folder))
    assert str(folder) in str(raised.value)

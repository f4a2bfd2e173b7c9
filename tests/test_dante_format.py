"""The DANTE text layout: the real public files, their known defects, and every kind of bad input."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from dante import DataFormatError, DataWarning, load_dante_folder, write_features, write_group_names

from conftest import data_dir, needs_data


def write_folder(tmp_path, features: str, groups: str | None = None):
    (tmp_path / "features.txt").write_text(features)
    if groups is not None:
        (tmp_path / "group_names.txt").write_text(groups)
    return tmp_path


FEATURES = "1.0 ID_1 0 0 0.5 ID_2 1 0 3.0 ID_3 5 5 1.0\n2.0 ID_1 0 0 0.5 ID_2 1 0 3.0 ID_3 5 5 1.0\n"


def test_cocktail_counts(cocktail):
    """Cocktail Party: 320 frames of 6 people, all labelled, one head angle."""
    assert len(cocktail) == 320
    assert all(f.n == 6 and f.labelled for f in cocktail.frames)
    assert cocktail.angle_names == ("head",)
    assert cocktail.frames[0].groups == (("ID_001", "ID_006"), ("ID_002", "ID_003", "ID_004", "ID_005"))


def test_salsa_counts(salsa):
    """SALSA: 1145 frames of 18 people with head and body angles, 1143 labelled."""
    assert len(salsa) == 1145
    assert len(salsa.labelled_frames) == 1143
    assert {f.n for f in salsa.frames} == {18}
    assert salsa.angle_names == ("head", "body")
    assert [f.key for f in salsa.frames if not f.labelled] == ["1932.2", "1497.20002"]


def test_salsa_angles_are_normalised(salsa):
    """Unwrapped source angles (e.g. -4.76 rad) come out in [-pi, pi)."""
    angles = np.concatenate([f.angles for f in salsa.frames])
    assert angles.min() >= -np.pi and angles.max() < np.pi
    first = salsa.frames[0]
    k = first.ids.index("ID_009")
    assert first.angles[k, 0] == pytest.approx(-4.76 + 2 * np.pi)


@needs_data
def test_salsa_defects_repaired_with_one_warning_each():
    """The 127 left-out and 3 doubly-listed frames load, with one summary warning per defect."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ds = load_dante_folder(Path(str(data_dir())) / "salsa")
    messages = [str(w.message) for w in caught if issubclass(w.category, DataWarning)]
    assert len(messages) == 3
    assert any("in 127 frame(s) someone" in m for m in messages)
    assert any("in 3 frame(s) someone is listed both alone and in a group" in m for m in messages)
    assert any("2 frame(s)" in m and "unlabelled" in m for m in messages)
    frame = ds.frames[ds.index_of("972.2")]
    group = next(g for g in frame.truth if "ID_008" in g)
    assert len(group) == 7


def test_fake_padding_is_ignored(tmp_path):
    """'fake' tokens pad missing people and are dropped."""
    folder = write_folder(tmp_path, "1 ID_1 0 0 0 fake fake fake fake ID_3 1 1 1\n", "1 < ID_1 ID_3 >\n")
    ds = load_dante_folder(folder)
    assert ds.frames[0].ids == ("ID_1", "ID_3")
    assert ds.frames[0].groups == (("ID_1", "ID_3"),)


def test_units_are_converted_to_metres(tmp_path):
    """Files in centimetres load in metres."""
    ds = load_dante_folder(write_folder(tmp_path, "1 ID_1 150 -20 0\n"), units="cm")
    assert ds.frames[0].positions.tolist() == [[1.5, -0.2]]


BAD_FEATURES = [
    ("1 ID_1 0 0 0.5 ID_2 1 0\n", 1, "expected 3 numbers after 'ID_2'"),
    ("1 ID_1 0 0 0.5\n2 ID_1 0 x 0.5\n", 2, "expected 3 numbers after 'ID_1'"),
    ("1 ID_1 0 nan 0.5\n", 1, "finite"),
    ("1 ID_1 0 inf 0.5\n", 1, "finite"),
    ("1 ID_1 0 0 0.5 ID_1 1 1 1\n", 1, "appears twice"),
    ("1 ID_1 0 0 0.5\n2\n", 2, "at least one person"),
    ("abc ID_1 0 0 0.5\n", 1, "time stamp"),
    ("1 ID_1 0 0 0.5\n1 ID_1 0 0 0.5\n", 2, "each time stamp once"),
]


@pytest.mark.parametrize("text,line,expected", BAD_FEATURES)
def test_bad_features_name_file_line_and_expectation(tmp_path, text, line, expected):
    """Every malformed features line raises DataFormatError naming file, line and what was expected."""
    with pytest.raises(DataFormatError) as info:
        load_dante_folder(write_folder(tmp_path, text))
    assert info.value.line == line
    assert f"features.txt, line {line}:" in str(info.value)
    assert expected in str(info.value)


BAD_GROUPS = [
    ("1.0 < ID_1 ID_9 >\n", 1, "'ID_9' is not a person of this frame"),
    ("1.0 < ID_1 ID_2 > < ID_2 ID_3 >\n", 1, "in two groups"),
    ("1.0 < ID_1 ID_2\n", 1, "close the last group"),
    ("1.0 < ID_1 < ID_2 >\n", 1, "before the next '<'"),
    ("1.0 ID_1 ID_2\n", 1, "'<' to open a group"),
    ("1.0 < ID_1 >\n3.0 < ID_1 >\n", 2, "not one"),
]


@pytest.mark.parametrize("text,line,expected", BAD_GROUPS)
def test_bad_group_names_name_file_line_and_expectation(tmp_path, text, line, expected):
    """Every malformed group_names line raises DataFormatError naming file, line and what was expected."""
    with pytest.raises(DataFormatError) as info:
        load_dante_folder(write_folder(tmp_path, FEATURES, text))
    assert f"group_names.txt, line {line}:" in str(info.value)
    assert expected in str(info.value)


def test_empty_features_file_is_an_error(tmp_path):
    """A features.txt without frames is reported as such."""
    with pytest.raises(DataFormatError, match="found no frames"):
        load_dante_folder(write_folder(tmp_path, "\n\n"))


def test_skip_bad_lines_warns_once(tmp_path):
    """With skip_bad_lines, bad lines are dropped and summarised in one warning."""
    text = FEATURES + "3.0 ID_1 0 0\n4.0 ID_1 x 0 0\n"
    with pytest.warns(DataWarning, match="skipped 2 bad line"):
        ds = load_dante_folder(write_folder(tmp_path, text), skip_bad_lines=True)
    assert [f.key for f in ds.frames] == ["1.0", "2.0"]


def test_written_files_load_back(tmp_path, cocktail):
    """write_features + write_group_names give a folder that loads to the same frames."""
    write_features(tmp_path / "features.txt", cocktail.frames)
    write_group_names(tmp_path / "group_names.txt", [(f.key, f.groups) for f in cocktail.frames])
    back = load_dante_folder(tmp_path)
    assert [f.key for f in back.frames] == [f.key for f in cocktail.frames]
    assert [f.groups for f in back.frames] == [f.groups for f in cocktail.frames]
    assert np.allclose(back.frames[7].positions, cocktail.frames[7].positions)
    assert np.allclose(back.frames[7].angles, cocktail.frames[7].angles)


def test_ids_that_the_text_layout_cannot_hold_are_refused_by_name(tmp_path):
    """A person id with a space or a < > (possible in a CSV) is refused, naming it, not written as text
    that reads back as other people; plain ids write as they are."""
    import numpy as np

    from dante.data.dante_format import format_group_line, write_features
    from dante.errors import InputError
    from dante.frames import Frame

    assert format_group_line("1.0", (("a", "b"), ("c",))) == "1.0 < a b > < c >"
    for bad in ("A B", "x<y", ">"):
        with pytest.raises(InputError, match=repr(bad).replace("[", r"\[")):
            format_group_line("1.0", ((bad, "b"),))
        frame = Frame("1.0", 1.0, (bad, "b"), np.zeros((2, 2)), np.zeros((2, 1)))
        with pytest.raises(InputError, match="person id"):
            write_features(tmp_path / "features.txt", [frame])

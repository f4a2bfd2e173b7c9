"""The CSV layout for users' own data."""

from __future__ import annotations

import numpy as np
import pytest

from dante import DataFormatError, DataWarning, generate, load_csv, load_dataset, write_csv
from dante.data.synthetic import SyntheticConfig


def test_round_trip_keeps_frames_angles_velocity_and_groups(tmp_path):
    """write_csv then load_csv gives back exactly the same frames."""
    ds = generate(SyntheticConfig(people=9, frames=5, seed=2))
    write_csv(tmp_path / "scene.csv", ds.frames, ds.angle_names)
    back = load_csv(tmp_path / "scene.csv")
    assert back.angle_names == ("head", "body")
    for a, b in zip(ds.frames, back.frames):
        assert (a.key, a.time, a.ids, a.groups) == (b.key, b.time, b.ids, b.groups)
        assert np.array_equal(a.positions, b.positions)
        assert np.array_equal(a.angles, b.angles)
        assert a.velocity is not None and b.velocity is not None and np.array_equal(a.velocity, b.velocity)


def test_minimal_columns_and_unlabelled_frames(tmp_path):
    """Only frame,id,x,y,theta are required; empty group cells mean an unlabelled frame."""
    path = tmp_path / "mine.csv"
    path.write_text("frame,id,x,y,theta,group\nA,p1,0,0,0,\nA,p2,1,0,3,\nB,p1,0,0,0,g\nB,p2,1,0,3,g\n")
    ds = load_dataset(path)
    assert [f.labelled for f in ds.frames] == [False, True]
    assert ds.frames[1].groups == (("p1", "p2"),)
    assert [f.time for f in ds.frames] == [0.0, 1.0]


BAD_CSV = [
    ("frame,id,x,y\n1,a,0,0\n", 1, "missing theta"),
    ("frame,id,x,y,theta\n1,a,0,0\n", 2, "expected 5 fields"),
    ("frame,id,x,y,theta\n1,a,0,zero,0\n", 2, "expected a number in column 'y'"),
    ("frame,id,x,y,theta\n1,a,0,nan,0\n", 2, "finite"),
    ("frame,id,x,y,theta\n1,a,0,0,0\n1,a,1,1,1\n", 3, "'a' is already in frame"),
    ("frame,id,x,y,theta,group\n1,a,0,0,0,g\n1,b,1,1,1,\n", 2, "group value for every person"),
    ("frame,id,x,y,theta\n", 0, "at least one row"),
    ("frame,id,x,x,y,theta\n1,a,0,0,0,0\n", 1, "'x' appears twice"),
    ('frame,id,x,y,theta\n1,a,0,0,0\n1,"b,1,0,3\n2,a,0,0,0\n2,b,1,0,3\n', 3, "expected a closing quote"),
    ('frame,id,x,y,theta\n1,"a\nb",0,0,0\n', 2, "a quoted field runs from line 2 to 3"),
    ("frame,id,x,y,theta,time\n1,a,0,0,0,5\n1,b,1,1,1,6\n", 2, "expected one time per frame"),
    ("1,a,0,0,0\n2,a,1,1,1\n", 1, "expected a header row naming the columns"),
]


@pytest.mark.parametrize("text,line,expected", BAD_CSV)
def test_bad_csv_names_file_line_and_expectation(tmp_path, text, line, expected):
    """Malformed CSV raises DataFormatError naming file, line and what was expected."""
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(DataFormatError) as info:
        load_csv(path)
    assert info.value.line == line and "bad.csv" in str(info.value)
    assert expected in str(info.value)


def test_skip_bad_csv_rows(tmp_path):
    """skip_bad_lines drops bad rows with one warning."""
    path = tmp_path / "some_bad.csv"
    path.write_text("frame,id,x,y,theta\n1,a,0,0,0\n1,b,oops,0,0\n1,c,1,1,1\n")
    with pytest.warns(DataWarning, match="skipped 1 bad line"):
        ds = load_csv(path, skip_bad_lines=True)
    assert ds.frames[0].ids == ("a", "c")


def test_a_byte_order_mark_is_not_part_of_the_first_column(tmp_path):
    """A UTF-8 file saved with a BOM (as spreadsheet programs do) reads like one without."""
    path = tmp_path / "bom.csv"
    path.write_bytes("\ufeffframe,id,x,y,theta\n1,a,0,0,0\n1,b,1,0,3\n".encode())
    assert load_csv(path).frames[0].ids == ("a", "b")


def test_text_that_is_not_utf8_names_the_line_and_byte(tmp_path):
    """A Latin-1 é (or a binary file) stops with the line and the byte offset, not a codec message."""
    path = tmp_path / "latin1.csv"
    path.write_bytes("frame,id,x,y,theta\n1,a,0,0,0\n1,bé,1,0,3\n".encode("latin-1"))
    with pytest.raises(DataFormatError, match=r"latin1.csv, line 3: expected UTF-8 text; byte 32 \(0xe9\)"):
        load_csv(path)


def test_one_swapped_pair_of_frames_loads_with_a_warning_and_a_new_session_without(tmp_path):
    """Frames 2 and 3 written in each other's place: a warning naming the frame; time starting again at
    the first frame's time (a second session) is no disorder."""
    import warnings

    rows = "frame,id,x,y,theta,time\n" + "".join(f"{k},a,0,0,0,{t}\n" for k, t in enumerate([0, 1, 3, 2, 4, 5]))
    (tmp_path / "swapped.csv").write_text(rows)
    with pytest.warns(DataWarning, match="time goes back 1 times"):
        load_dataset(str(tmp_path / "swapped.csv"))
    rows = "frame,id,x,y,theta,time\n" + "".join(f"{k},a,0,0,0,{t}\n" for k, t in enumerate([0, 1, 2, 0, 1, 2]))
    (tmp_path / "sessions.csv").write_text(rows)
    with warnings.catch_warnings():
        warnings.simplefilter("error", DataWarning)
        load_dataset(str(tmp_path / "sessions.csv"))

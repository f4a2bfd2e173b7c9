"""No command writes over its own inputs, and a file that is not a sound project is refused in one
line: the same path, a link to it, its journal, two outputs on one file; folders, pipes, empty files,
other programs' databases and a read-only command that never changes the file it reads."""

from __future__ import annotations

import os
import sqlite3

import pytest

from annotators.human.labels import ProjectLabels
from app.cli.dante import main as dante
from app.cli.viewer import main as viewer
from dante import load_dataset

CSV = "frame,id,x,y,theta\n0,1,0,0,0\n0,2,1,0,3.14\n1,1,0,0,0\n1,2,1,0,3.14\n"


@pytest.fixture
def data(tmp_path, monkeypatch):
    """A two-frame CSV and a project of it with one saved action, in the working folder."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "d.csv").write_text(CSV)
    ds = load_dataset("d.csv")
    store = ProjectLabels("p.sqlite", ds)
    store.set(ds.frames[0], (tuple(ds.frames[0].ids),))
    store.release()
    return tmp_path


def bytes_of(path):
    return path.read_bytes() if path.exists() else None


def test_export_over_its_project_is_refused(data, capsys):
    """--out naming the project read exits 2 and leaves the project as it was."""
    before = bytes_of(data / "p.sqlite")
    assert dante(["export", "--dataset", "d.csv", "--annotations", "p.sqlite", "--out", "p.sqlite"]) == 2
    assert "is --annotations p.sqlite, an input" in capsys.readouterr().err
    assert bytes_of(data / "p.sqlite") == before


def test_export_over_its_data_file_through_a_link_is_refused(data, capsys):
    """A symbolic link and a relative detour to the data file are the data file."""
    os.symlink("d.csv", data / "link.csv")
    for out in ("link.csv", "../" + data.name + "/./d.csv"):
        assert dante(["export", "--dataset", "d.csv", "--format", "dante", "--out", out]) == 2
        assert "an input of this command" in capsys.readouterr().err
    assert (data / "d.csv").read_text() == CSV


def test_the_journal_of_the_project_is_part_of_it(data, capsys):
    """--out PROJECT-wal is refused like the project."""
    assert (data / "p.sqlite").exists()
    assert dante(["export", "--dataset", "d.csv", "--annotations", "p.sqlite", "--out", "p.sqlite-wal"]) == 2
    assert "p.sqlite-wal" in capsys.readouterr().err


def test_two_outputs_on_one_file_are_refused(data, capsys):
    """predict --out and --affinities naming one file exit 2 before torch runs."""
    assert dante(["predict", "d.csv", "--out", "x.txt", "--affinities", "x.txt"]) == 2
    assert "is also --out x.txt" in capsys.readouterr().err
    assert not (data / "x.txt").exists()


def test_backup_onto_the_project_is_refused(data, capsys):
    """dante backup P P exits 2 and P stays."""
    before = bytes_of(data / "p.sqlite")
    assert dante(["backup", "p.sqlite", "p.sqlite"]) == 2
    assert bytes_of(data / "p.sqlite") == before
    capsys.readouterr()


def test_the_viewer_never_writes_its_project_over_the_data(data, capsys):
    """dante-viewer --annotations DATA.csv exits 2 before the page starts."""
    assert viewer(["--dataset", "d.csv", "--annotations", "d.csv"]) == 2
    assert "--annotations d.csv: is --dataset d.csv" in capsys.readouterr().err
    assert (data / "d.csv").read_text() == CSV


def test_a_folder_given_as_project_is_one_line(data, capsys):
    """dante backup DIR.sqlite: one line, exit 2, no traceback."""
    (data / "D.sqlite").mkdir()
    assert dante(["backup", "D.sqlite", "c.sqlite"]) == 2
    err = capsys.readouterr().err
    assert "D.sqlite is a folder" in err and "Traceback" not in err


def test_a_fifo_given_as_project_is_refused_at_once(data, capsys):
    """A named pipe is refused without opening it (opening would wait for a writer forever)."""
    os.mkfifo(data / "f.sqlite")
    assert dante(["export", "--dataset", "d.csv", "--annotations", "f.sqlite", "--out", "e.txt"]) == 2
    assert "not a regular file" in capsys.readouterr().err


def test_an_empty_file_is_not_a_project(data, capsys):
    """A 0-byte .sqlite is refused (it may be a project truncated), not taken as a new one."""
    (data / "empty.sqlite").write_bytes(b"")
    assert dante(["export", "--dataset", "d.csv", "--annotations", "empty.sqlite", "--out", "e.txt"]) == 2
    assert "empty (0 bytes)" in capsys.readouterr().err
    assert (data / "empty.sqlite").stat().st_size == 0


def test_another_programs_database_is_neither_read_nor_written(data, capsys):
    """export of a foreign SQLite file refuses it and adds no table to it."""
    conn = sqlite3.connect(data / "other.sqlite")
    conn.execute("CREATE TABLE t (x)")
    conn.commit()
    conn.close()
    assert dante(["export", "--dataset", "d.csv", "--annotations", "other.sqlite", "--out", "e.txt"]) == 2
    assert "another program's (tables t)" in capsys.readouterr().err
    names = sqlite3.connect(data / "other.sqlite").execute("SELECT name FROM sqlite_master").fetchall()
    assert names == [("t",)]


def test_export_opens_the_project_read_only(data, capsys):
    """Export leaves the project's bytes as they were (SQLite may open an empty journal to read)."""
    before = bytes_of(data / "p.sqlite")
    assert dante(["export", "--dataset", "d.csv", "--annotations", "p.sqlite", "--out", "e.txt"]) == 0
    assert bytes_of(data / "p.sqlite") == before
    assert bytes_of(data / "p.sqlite-wal") in (None, b"")
    capsys.readouterr()


def test_an_out_on_a_loop_of_links_is_one_line(data, capsys):
    """--out on a symlink loop: one line naming the loop."""
    os.symlink("loop2", data / "loop1")
    os.symlink("loop1", data / "loop2")
    assert dante(["export", "--dataset", "d.csv", "--out", "loop1"]) == 2
    assert "loop of symbolic links" in capsys.readouterr().err


def test_a_port_out_of_range_is_one_line(capsys):
    """dante-viewer --port 70000 is refused by the argument parser."""
    with pytest.raises(SystemExit) as stop:
        viewer(["--dataset", "synthetic", "--port", "70000"])
    assert stop.value.code == 2
    assert "expected a port number from 0 (any free one) to 65535" in capsys.readouterr().err


def test_a_group_export_of_unlabelled_data_is_refused(data, capsys):
    """--format dante of data with no groups and no reviewed frame writes nothing and says so."""
    assert dante(["export", "--dataset", "d.csv", "--format", "dante", "--out", "x.txt"]) == 2
    assert "nothing to write" in capsys.readouterr().err
    assert not (data / "x.txt").exists()


def test_a_group_export_counts_the_frames_it_holds(data, capsys):
    """The line names the frames the group file holds (the labelled ones), not all the data's."""
    assert dante(["export", "--dataset", "d.csv", "--annotations", "p.sqlite", "--format", "dante",
                  "--out", "x.txt"]) == 0
    assert capsys.readouterr().out.startswith("1 frame with groups of 2 ")
    assert len((data / "x.txt").read_text().splitlines()) == 1

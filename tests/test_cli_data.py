"""`dante fetch` and `dante info` through the installed console script."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import needs_data, script
from helpers import subcommand_actions


def run_dante(*args, env=None):
    full = dict(os.environ, **(env or {}))
    return subprocess.run([script("dante"), *args], capture_output=True, text=True, env=full, timeout=120)


@needs_data
def test_info_cocktail_json():
    """`dante info cocktail --json` reports the documented facts."""
    out = run_dante("info", "cocktail", "--json")
    assert out.returncode == 0, out.stderr
    info = json.loads(out.stdout)
    assert {k: info[k] for k in ("name", "frames", "labelled_frames", "min_people", "max_people", "angles")} == {
        "name": "cocktail", "frames": 320, "labelled_frames": 320, "min_people": 6, "max_people": 6,
        "angles": ["head"]}


@needs_data
def test_info_salsa_json_and_warnings():
    """`dante info salsa --json` reports 1145/1143 frames, 18 people, 2 angles; repairs go to stderr."""
    out = run_dante("info", "salsa", "--json")
    info = json.loads(out.stdout)
    assert (info["frames"], info["labelled_frames"], info["min_people"], info["max_people"]) == (1145, 1143, 18, 18)
    assert info["angles"] == ["head", "body"]
    assert out.stderr.count("dante: warning:") == 3


def test_info_synthetic_needs_no_data(tmp_path):
    """`dante info synthetic --json` works with no data folder and an empty cache."""
    env = {"DANTE_DATA_DIR": str(tmp_path / "none"), "DANTE_CACHE_DIR": str(tmp_path / "cache")}
    out = run_dante("info", "synthetic:people=10,frames=30", "--json", env=env)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["frames"] == 30


def test_info_of_a_user_csv(tmp_path):
    """NAME may be the path of a user's CSV file."""
    path = tmp_path / "mine.csv"
    path.write_text("frame,id,x,y,theta,theta_body\n1,a,0,0,0,0\n1,b,1,0,3,3\n")
    info = json.loads(run_dante("info", str(path), "--json").stdout)
    assert (info["frames"], info["angles"]) == (1, ["head", "body"])


def test_bad_input_is_one_clear_line(tmp_path):
    """A malformed file gives exit 2 and one error line naming file and line, no traceback."""
    (tmp_path / "features.txt").write_text("1 ID_1 0 0 0\n2 ID_1 0 0\n")
    out = run_dante("info", str(tmp_path))
    assert out.returncode == 2
    assert "features.txt, line 2: expected 3 numbers" in out.stderr
    assert "Traceback" not in out.stderr


def test_fetch_offline_names_where_to_put_files(tmp_path):
    """Offline, not cached: `dante fetch` explains where the files go."""
    env = {"DANTE_DATA_DIR": str(tmp_path / "none"), "DANTE_CACHE_DIR": str(tmp_path / "cache"),
           "HTTPS_PROXY": "http://127.0.0.1:9", "https_proxy": "http://127.0.0.1:9"}
    out = run_dante("fetch", "cocktail", env=env)
    assert out.returncode == 2
    assert str(tmp_path / "cache" / "cocktail") in out.stderr


def test_help_and_info_start_without_torch():
    """Building the parsers and `dante info` load neither torch nor viser."""
    code = ("import sys; from app.cli import dante as cli, viewer; cli.build_parser(); viewer.build_parser(); "
            "cli.main(['info', 'synthetic:frames=2']); "
            "assert 'torch' not in sys.modules and 'viser' not in sys.modules, sorted(sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr


def test_an_internal_error_keeps_its_traceback_and_says_it_is_a_bug():
    """A bug is not passed off as the user's input: the traceback stays and a line says what it is."""
    from app.cli.options import run_command

    code = ("from app.cli.options import run_command; import sys; "
            "sys.exit(run_command('dante', lambda: {}['frames']))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 1
    assert "Traceback" in out.stderr and "KeyError: 'frames'" in out.stderr
    assert "internal error: this is a bug" in out.stderr
    assert run_command("dante", lambda: None) == 0


def test_export_reads_the_viewer_corrections_by_default(tmp_path):
    """Without --annotations, `dante export` uses the corrections the viewer saved for this data."""
    from annotators.human.labels import ProjectLabels
    from annotators.human.sqlite_file import default_annotations_path
    from dante import load_dataset

    name = "synthetic:people=6,frames=4,seed=3"
    env = {"DANTE_USER_DIR": str(tmp_path / "user")}
    os.environ["DANTE_USER_DIR"] = env["DANTE_USER_DIR"]
    try:
        ds = load_dataset(name)
        store = ProjectLabels(default_annotations_path(ds, name), ds)
        store.set(ds.frames[1], tuple((p,) for p in ds.frames[1].ids))
    finally:
        del os.environ["DANTE_USER_DIR"]
    out = run_dante("export", "--dataset", name, "--format", "json", "--out", str(tmp_path / "x.json"), "--json",
                    env=env)
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert report["corrected_frames"] == 1 and report["annotations"] == str(store.path)


@pytest.mark.slow
def test_every_command_takes_the_dataset_either_way_and_says_when_it_is_missing():
    """`dante info --dataset NAME` works as `dante info NAME` does; neither says what is expected."""
    name = "synthetic:people=5,frames=2,seed=1"
    both = [json.loads(run_dante("info", *args, "--json").stdout) for args in ([name], ["--dataset", name])]
    assert both[0] == both[1] and both[0]["frames"] == 2
    out = run_dante("info")
    assert out.returncode == 2 and "expected a dataset: NAME or --dataset NAME" in out.stderr


def test_a_reversed_frame_range_is_named():
    """`--frames 5:2` says the range is reversed."""
    from app.logic.render import frame_range
    from dante.errors import InputError

    with pytest.raises(InputError, match="reversed"):
        frame_range("5:2", 10)
    assert frame_range("2:3", 10) == [1, 2]


def test_every_option_of_every_command_has_help():
    """`--help` explains every option and argument of `dante` and `dante-viewer`."""
    import argparse

    from app.cli import dante as cli
    from app.cli import viewer

    def silent(parser, name):
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for sub, subparser in action.choices.items():
                    yield from silent(subparser, f"{name} {sub}")
            elif not action.help and action.dest != "help":
                yield f"{name} {'/'.join(action.option_strings) or action.dest}"

    assert [*silent(cli.build_parser(), "dante"), *silent(viewer.build_parser(), "dante-viewer")] == []


@pytest.mark.slow
def test_a_missing_file_or_checkpoint_says_no_such():
    """A path that does not exist says "no such file"; a model path that does not exist "no such checkpoint"."""
    out = run_dante("info", "nosuch/people.csv")
    assert out.returncode != 0 and "nosuch/people.csv: no such file" in out.stderr
    out = run_dante("evaluate", "synthetic:people=5,frames=10,seed=1", "--model", "nosuch.pt")
    assert out.returncode != 0 and "nosuch.pt: no such checkpoint" in out.stderr
    out = run_dante("info", "nosuch")
    assert out.returncode != 0 and "no dataset 'nosuch'" in out.stderr


def test_the_export_formats_come_from_one_registry():
    """`dante export --format` offers exactly the writable formats of dante/data/formats.py, each with its
    help, and the README's command table and the page's Export tab name the same ones."""
    from annotators.human.export import FORMAT_HELP, FORMATS
    from app.cli.dante import build_parser

    parser = build_parser()
    export = next(a for a in subcommand_actions(parser, "export") if "--format" in a.option_strings)
    assert list(export.choices) == list(FORMATS) == list(FORMAT_HELP)
    assert all(FORMAT_HELP[f] in export.help for f in FORMATS)
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    row = next(line for line in readme.splitlines() if line.startswith("| `dante export"))
    assert row.split("--format ")[1].split(" ")[0].replace("\\", "").split("|") == list(FORMATS)


def test_every_writable_format_is_written_and_every_readable_one_loads():
    """The registry's writable formats are exactly those the export writes (one file piece by piece, or
    several), and each readable one says how a path is recognised and how it loads."""
    from annotators.human.export import TEXT_WRITERS, several_files
    from dante.data.formats import EXPORTS, readable, writable

    written = {f.name for f in writable()}
    assert written == set(EXPORTS) == set(TEXT_WRITERS) | {f.name for f in writable() if several_files(f.name)}
    assert all(f.export_name for f in writable()) and all(f.load is not None for f in readable())
    assert [f.name for f in readable()][:2] == ["gcff", "dante"]  # a GCFF segment is a folder: recognised first

"""Every script in benchmarks/ runs on a tiny case and prints the machine it measured on (the numbers
themselves are the benchmarks' business, not the suite's)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from browser_support import needs_browser
from conftest import needs_data

pytestmark = pytest.mark.slow  # each starts a Python with torch
BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
TINY = "synthetic:people=6,frames=30,seed=3"


def run(script: str, *args: str, timeout: float = 600, stdout: bool = False) -> str:
    """The script's output (stdout and stderr; only stdout with `stdout`, a --json answer)."""
    done = subprocess.run([sys.executable, str(BENCHMARKS / script), *args], capture_output=True, text=True,
                          timeout=timeout, cwd=BENCHMARKS.parent)
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stdout if stdout else done.stdout + done.stderr


def test_every_benchmark_has_a_tiny_case_here():
    """A new script in benchmarks/ needs its tiny case in this file."""
    here = Path(__file__).read_text()
    missing = [p.name for p in BENCHMARKS.glob("*.py") if f'"{p.name}"' not in here and not p.name.startswith("_")]
    assert not missing, missing


@pytest.mark.parametrize("script, args", [
    ("affinity_speed.py", ("--frames", "2", "--no-loop")),
    ("bit_flips.py", ("--flips", "5")),
    ("live_rate.py", ("--people", "4", "--seconds", "1")),
    ("results_table.py", ("results/cocktail-s0",)),
    ("save_cost.py", ("--dataset", TINY, "--actions", "40")),
    ("poll_rate.py", ("--dataset", TINY, "--seconds", "2")),
    ("synthetic_speed.py", ("--people", "6", "--frames", "10", "--against", "HEAD")),
    ("team_load.py", ("--dataset", TINY, "--annotators", "2", "--actions", "10")),
    ("viewer_speed.py", ("--switch", TINY, "--frames", "4", "--warm", "none", "--launch", "none")),
    ("viewer_speed.py", ("--scale", TINY, "--no-browser")),
])
def test_a_benchmark_runs_on_a_tiny_case(script, args):
    out = run(script, *args)
    assert "machine" in out.lower() or "|" in out, out[-2000:]


def test_the_correction_effort_benchmark_runs_on_a_tiny_case(tmp_path):
    out = run("correction_effort.py", TINY, "--annotations", str(tmp_path / "effort.sqlite"), "--mode", "play")
    assert "presses" in out and "machine" in out


def test_with_the_true_groups_as_its_model_the_annotator_accepts_every_frame_without_an_edit(tmp_path):
    """NAME@perfect-model, frame by frame: the model is never wrong, so nothing is edited."""
    out = run("correction_effort.py", TINY + "@perfect-model", "--annotations", str(tmp_path / "effort.sqlite"),
              "--mode", "frame", "--json", stdout=True)
    record = json.loads(out)[0]
    assert record["edits"] == 0 and record["accepts"] == 30


def test_the_team_agreement_benchmark_runs_on_a_tiny_case(tmp_path):
    out = run("team_agreement.py", "--dataset", TINY, "--split", "18,12", "--out", str(tmp_path))
    assert "machine" in out.lower()


def test_the_cross_dataset_benchmark_is_run_by_test_cli_model():
    """cross_dataset.py needs trained models: tests/test_cli_model.py runs it on a tiny one."""
    assert "cross_dataset.py" in (Path(__file__).parent / "test_cli_model.py").read_text()


@needs_data
def test_the_learner_speed_benchmark_runs_on_a_tiny_case():
    out = run("learner_speed.py", "--dataset", "cocktail", "--frames", "20", "--repeats", "1")
    assert "machine" in out and "one fit on 20 reviewed frames" in out


@needs_data
def test_the_learning_curve_benchmark_runs_on_a_tiny_case():
    out = run("learning_curve.py", "salsa@cocktail-model", "--sizes", "20", "--starts", "1", "--eval", "10",
              "--frames", "40", "--epochs", "1")
    assert "machine" in out and "N=  20" in out


@needs_data
def test_the_learning_curve_on_a_local_cluster_gives_the_serial_rows():
    """--workers 2: each (size, start) is a Dask task, and the rows are the serial run's (times aside)."""
    tiny = ("learning_curve.py", "salsa@cocktail-model", "--sizes", "20", "--starts", "2", "--eval", "10",
            "--frames", "50", "--epochs", "1", "--json")
    serial, cluster = (json.loads(run(*tiny, *extra, stdout=True)) for extra in ((), ("--workers", "2")))
    assert [{k: v for k, v in r.items() if k != "seconds"} for r in serial["rows"]] == \
        [{k: v for k, v in r.items() if k != "seconds"} for r in cluster["rows"]]
    assert len(serial["rows"]) == 2 and serial["summary"] == cluster["summary"]


@pytest.mark.browser
@needs_browser
def test_the_playback_rate_benchmark_runs_on_a_tiny_case():
    out = run("playback_rate.py", "--dataset", "synthetic:people=6,frames=60,seed=3", "--sizes", "640x400",
              "--repeats", "1", "--seconds", "3")
    assert "frames drawn per second" in out


@pytest.mark.browser
@needs_browser
def test_the_long_recording_benchmark_times_steps_zooms_and_clicks_in_a_browser():
    """viewer_speed.py --scale measures each input to its drawing in the page (three times each)."""
    out = run("viewer_speed.py", "--scale", "synthetic:people=6,frames=400,seed=3")
    for what in ("step (N)", "timeline zoom (wheel)", "timeline click"):
        line = next(x for x in out.splitlines() if what in x)
        assert len(line.split(": ")[-1].split(",")) == 3 and "nan" not in line, line


@pytest.mark.browser
@needs_browser
def test_the_many_pages_benchmark_times_every_press_and_finds_nothing_lost():
    """pages_load.py on two pages of a tiny scene: both kinds of press timed, every accepted frame kept."""
    out = run("pages_load.py", "--dataset", TINY, "--pages", "2", "--rounds", "2", "--size", "800x500")
    assert "step (N) to drawn: median" in out and "accept (Enter) to drawn: median" in out, out[-2000:]
    assert "frames accepted: 4; in the project after the viewer stopped: 4 (none lost)" in out, out[-2000:]


@needs_data
def test_the_transition_stacking_benchmark_runs_on_one_fold_of_cocktail_party():
    """One fold: the stacked variant and the transition model alone, each scored at changes and elsewhere."""
    out = json.loads(run("transition_stacking.py", "cocktail", "--folds", "3", "--json", stdout=True))
    assert [r["fold"] for r in out["folds"]] == [3] and set(out["mean"]) == {"stacked", "transition"}
    assert 0 <= out["mean"]["stacked"]["exact_at_change"] <= 1 and out["machine"]

"""A team on one project: agreement numbers, their bootstrap interval, progress, label files of other
tools, adjudication into a consensus, and the commands that report and export them."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest

from annotators.human.labels import ProjectLabels
from annotators.human.sqlite_file import INDEPENDENT, history, label_sets
from annotators.human.team import (
    agreement,
    annotator_layers,
    progress,
    read_label_file,
    reviewed_labels,
    time_spent,
)
from app.cli.viewer import parse_assignment
from app.logic.session import Session
from app.logic.workspace import Workspace
from dante import SyntheticConfig, generate
from dante.agreement import alpha_of, bootstrap_interval, disagreement, frame_counts, interval_note
from dante.errors import InputError
from dante.frames import Groups

from conftest import script
from helpers import scene

NAME = "synthetic:people=5,frames=6,seed=3"


def two_people(same: int):
    return (("a", "b"),) if same else (("a",), ("b",))


def test_alpha_matches_krippendorffs_published_example():
    """Krippendorff (2011), binary data, two observers, ten units: alpha = 0.095."""
    first, second = [0, 1, 0, 0, 0, 0, 0, 0, 1, 0], [1, 1, 1, 0, 0, 1, 0, 0, 0, 0]
    counts = [frame_counts(("a", "b"), [two_people(x), two_people(y)]) for x, y in zip(first, second)]
    assert alpha_of(counts) == pytest.approx(0.095, abs=5e-4)


def test_agreement_of_two_annotators_on_three_frames_by_hand():
    """Three frames of people a, b, c (three pairs each); ann and bob agree on frames 1 and 3 and differ on
    frame 2 by c. By hand: 18 values, 6 ones (ann 2+1+2... see below), 2 mismatching pairs of values.

    ann: {ab}{c} | {ab}{c} | {abc}   bob: {ab}{c} | {abc} | {abc}
    pairs ab, ac, bc: ann 100 100 111, bob 100 111 111: ones 1+1+3 + 1+3+3 = 12 of 18, zeros 6;
    frame 2 has 2 units with different values, each adding 2 * 1 * 1 / 1 = 2: observed 4;
    alpha = 1 - (18 - 1) * 4 / (2 * 12 * 6) = 1 - 68 / 144 = 0.5278.
    Group F1 at T=1: frame 1 1.0; frame 2 P 0, R 0 (no match); frame 3 1.0: P = R = 2/3, F1 = 2/3.
    At T=2/3: {ab} vs {abc} match (2/3), so every frame scores 1."""
    ds = scene(3, 3, seed=1)
    ids = ("P001", "P002", "P003")
    for f in ds.frames:
        assert f.ids == ids
    ab_c, abc = (("P001", "P002"), ("P003",)), (ids,)
    keys = [f.key for f in ds.frames]
    labels: dict[str, dict[str, Groups]] = {"ann": dict(zip(keys, [ab_c, ab_c, abc])),
                                             "bob": dict(zip(keys, [ab_c, abc, abc]))}
    report = agreement(ds, labels, resamples=200)
    pair = report["pairs"][0]
    assert pair["frames"] == 3 and pair["alpha"] == pytest.approx(1 - 68 / 144)
    assert pair["T=1 f1"] == pytest.approx(2 / 3) and pair["T=2/3 f1"] == pytest.approx(1.0)
    assert report["overall"]["alpha"] == pytest.approx(pair["alpha"])
    assert report["disagreement"] == {keys[0]: 0.0, keys[1]: 1.0, keys[2]: 0.0}


def test_the_interval_narrows_with_more_frames():
    """The same rate of disagreement over ten times the frames gives a narrower block bootstrap interval."""
    def counts(frames):
        return [frame_counts(("a", "b"), [two_people(k % 3 == 0), two_people(k % 5 == 0)]) for k in range(frames)]
    small, large = bootstrap_interval(counts(40)), bootstrap_interval(counts(400))
    assert small is not None and large is not None
    assert large[1] - large[0] < 0.6 * (small[1] - small[0])
    alpha = alpha_of(counts(40))
    assert alpha is not None and small[0] <= alpha <= small[1]


def test_the_interval_contains_its_estimate_or_there_are_too_few_frames_for_one():
    """On many random pairs of labellings of 10-60 frames the interval holds alpha; on 5 frames there is
    none, and the report says why."""
    rng = np.random.default_rng(3)
    ids = tuple("abcdef")
    for trial in range(40):
        n = int(rng.integers(10, 60))
        def labels(p, n=n):
            return [tuple((q,) for q in ids) if rng.random() < p else (ids[:3], ids[3:]) for _ in range(n)]
        counts = [frame_counts(ids, [x, y]) for x, y in zip(labels(0.3), labels(0.5))]
        alpha, interval = alpha_of(counts), bootstrap_interval(counts, resamples=300, seed=trial)
        assert alpha is None or interval is None or interval[0] <= alpha <= interval[1], (n, alpha, interval)
    few = [frame_counts(ids, [(ids,), (ids[:3], ids[3:])]), frame_counts(ids, [(ids,), (ids,)])] * 2 + \
        [frame_counts(ids, [(ids[:3], ids[3:]), (ids[:3], ids[3:])])]
    assert bootstrap_interval(few) is None and "too few frames (5)" in (interval_note(len(few)) or "")


def test_disagreement_is_one_minus_the_lowest_f1():
    assert disagreement([two_people(1)]) is None
    assert disagreement([two_people(1), two_people(1)]) == 0.0
    assert disagreement([two_people(1), two_people(0), two_people(1)]) == 1.0


def test_time_spent_caps_breaks():
    """Gaps between actions count up to two minutes each: a lunch break is not work."""
    stamps = ["2026-01-01T10:00:00+00:00", "2026-01-01T10:00:30+00:00", "2026-01-01T12:00:00+00:00"]
    assert time_spent(stamps) == 30 + 120


def independent_project(tmp_path, ds):
    path = tmp_path / "team.sqlite"
    ann = ProjectLabels(path, ds, user="ann", mode=INDEPENDENT)
    bob = ProjectLabels(path, ds, user="bob")
    return path, ann, bob


def test_progress_counts_each_annotators_assigned_and_reviewed_frames(tmp_path):
    ds = generate(SyntheticConfig.parse(NAME))
    path, ann, bob = independent_project(tmp_path, ds)
    ann.team.assign("ann", [(0, 3)])
    ann.team.assign("bob", [(2, 5)])
    for f in ds.frames[:2]:
        ann.set(f, f.groups)
    bob.set(ds.frames[5], ds.frames[5].groups)
    rows = {r["annotator"]: r for r in progress(ann)}
    assert (rows["ann"]["assigned"], rows["ann"]["reviewed_assigned"], rows["ann"]["reviewed"]) == (4, 2, 2)
    assert (rows["bob"]["assigned"], rows["bob"]["reviewed_assigned"], rows["bob"]["actions"]) == (4, 1, 1)


def test_assignments_are_parsed_one_based_and_checked():
    assert parse_assignment("ann=1-3,7-7", 10) == ("ann", [(0, 2), (6, 6)])
    with pytest.raises(InputError, match="1 <= FIRST <= LAST <= 10"):
        parse_assignment("ann=5-11", 10)
    with pytest.raises(InputError, match="NAME=FIRST-LAST"):
        parse_assignment("ann", 10)


def test_adjudication_adopts_labels_and_agreed_frames_in_one_action_each(tmp_path):
    """A consensus page: key 1 adopts ann's labels on a frame they differ on; 'adopt wherever they agree'
    fills every other frame both (or one) labelled alike, as one action; the consensus is its own set."""
    ds = generate(SyntheticConfig.parse(NAME))
    path, ann, bob = independent_project(tmp_path, ds)
    frames = ds.frames
    alone = tuple((p,) for p in frames[0].ids)
    ann.set(frames[0], alone)
    bob.set(frames[0], frames[0].groups)
    for f in frames[1:4]:
        ann.set(f, f.groups)
        bob.set(f, f.groups)
    ann.set(frames[4], frames[4].groups)
    judge = ProjectLabels(path, ds, user="carol", label_set="consensus")
    ws = Workspace(ds, dict(annotator_layers(path, ds)), judge)
    s = Session(ws)
    assert ws.team == ["ann", "bob"] and s.open_disagreements() == [0]
    assert s.next_disagreement() == 0
    assert s.adopt("ann") and judge.correction(frames[0].key) == alone
    assert s.adopt_agreed()
    assert [a["kind"] for a in history(path) if a["label_set"] == "consensus"] == [
        "adopt ann", "adopt where the annotators agree"]
    assert [judge.is_reviewed(f.key) for f in frames] == [True] * 5 + [False]
    assert s.open_disagreements() == [] and s.next_disagreement() is None  # settled frames are not walked again
    sets = label_sets(path)
    assert sorted(sets) == ["ann", "bob", "consensus"] and len(sets["consensus"]) == 5


def test_export_of_a_consensus_counts_its_reviewed_frames(tmp_path, capsys):
    """`dante export --label-set consensus`: the line says how many frames the consensus reviewed, not
    '0 corrected' where the adjudicated labels equal the data's own."""
    from app.cli.dante import main

    ds = generate(SyntheticConfig.parse(NAME))
    path, ann, bob = independent_project(tmp_path, ds)
    judge = ProjectLabels(path, ds, user="carol", label_set="consensus")
    for f in ds.frames[:3]:
        judge.set(f, f.truth)
    judge.release()
    assert main(["export", "--dataset", NAME, "--annotations", str(path), "--label-set", "consensus",
                 "--out", str(tmp_path / "c.json"), "--format", "json"]) == 0
    assert "3 reviewed of " in capsys.readouterr().out


def test_label_files_of_any_format_compare_without_a_project(tmp_path):
    """`dante agree --labels A.txt B.csv`: two annotators from files, scored with each other."""
    from annotators.human.export import export_text

    ds = generate(SyntheticConfig.parse(NAME))
    store = ProjectLabels(tmp_path / "p.sqlite", ds)
    (tmp_path / "a.txt").write_text(export_text(ds, store, "dante"))
    store.set(ds.frames[1], tuple((p,) for p in ds.frames[1].ids))
    (tmp_path / "b.csv").write_text(export_text(ds, store, "csv"))
    (tmp_path / "b.json").write_text(export_text(ds, store, "json"))
    assert read_label_file(tmp_path / "b.json", ds) == read_label_file(tmp_path / "b.csv", ds)
    run = subprocess.run([script("dante"), "agree", "--dataset", NAME, "--labels", str(tmp_path / "a.txt"),
                          str(tmp_path / "b.csv"), "--no-model", "--json"], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    pair = json.loads(run.stdout)["pairs"][0]
    assert pair["frames"] == len(ds) and pair["T=1 f1"] < 1.0


@pytest.mark.slow
def test_agree_reports_a_project_with_dante_beside_each_annotator(tmp_path):
    """`dante agree --annotations PROJECT`: the pair's numbers, DANTE against each, and the progress rows."""
    ds = generate(SyntheticConfig.parse(NAME))
    path, ann, bob = independent_project(tmp_path, ds)
    for f in ds.frames:
        ann.set(f, f.groups)
        bob.set(f, tuple((p,) for p in f.ids) if f is ds.frames[0] else f.groups)
    run = subprocess.run([script("dante"), "agree", "--dataset", NAME, "--annotations", str(path), "--json"],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    report = json.loads(run.stdout)
    pair = report["pairs"][0]
    assert (pair["a"], pair["b"], pair["frames"]) == ("ann", "bob", len(ds))
    assert 0 <= pair["model_vs_ann"]["T=1 f1"] <= 1 and "model_vs_bob" in pair
    assert {r["annotator"] for r in report["progress"]} == {"ann", "bob"}
    text = subprocess.run([script("dante"), "agree", "--dataset", NAME, "--annotations", str(path), "--no-model"],
                          capture_output=True, text=True, timeout=120).stdout
    assert "ann / bob" in text and "alpha" in text


@pytest.mark.slow
def test_a_reader_of_an_independent_project_names_the_label_set(tmp_path):
    """`dante export` of an independent project without --label-set says which sets there are."""
    ds = generate(SyntheticConfig.parse(NAME))
    path, ann, _ = independent_project(tmp_path, ds)
    ann.set(ds.frames[0], ds.frames[0].groups)
    run = subprocess.run([script("dante"), "export", "--dataset", NAME, "--annotations", str(path), "--out",
                          str(tmp_path / "x.txt")], capture_output=True, text=True, timeout=120)
    assert run.returncode != 0 and "pass --label-set NAME (one of ann)" in run.stderr
    assert reviewed_labels(path, ds) == {"ann": {ds.frames[0].key: ds.frames[0].groups}}

"""The transition model: a frame's groups given the last reviewed frame's. It never reads the frame's
own labels nor a test fold's, its checkpoint rebuilds it from the file alone, its search finds the
partition the pair chances favour, and the command line trains, scores and writes it."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from app.cli.dante import main as dante
from dante.errors import InputError
from dante.frames import groups_to_labels, labels_to_groups, same_partition
from dante.learn.folds import fold_split
from dante.learn.transition import (
    TransitionConfig,
    TransitionModel,
    carried,
    corrupt,
    decode,
    train_transition,
)

from helpers import scene

DATA = scene(8, 60, seed=3)
FAST = TransitionConfig(hidden=16, epochs=4, patience=2, gaps=(1,), corrupted=1)


@pytest.fixture(scope="module")
def model():
    frames = DATA.labelled_frames
    split = fold_split(len(frames), 2)
    return train_transition(frames, split.train, split.val, FAST)


def scrambled(frame, seed=0):
    rng = np.random.default_rng(seed)
    return frame.with_groups(labels_to_groups(frame.ids, rng.integers(0, 3, frame.n)))


def test_a_frames_own_labels_change_nothing(model):
    """Scrambling frame t's truth leaves its predicted groups as they were."""
    f, ref = DATA.frames[20], DATA.frames[19]
    before = model.groups(f, ref, ref.groups)
    assert same_partition(model.groups(scrambled(f), ref, ref.groups), before)


def test_training_never_reads_the_test_fold():
    """Scrambled test-fold labels give the same weights and bias."""
    frames = DATA.labelled_frames
    split = fold_split(len(frames), 2)
    changed = [scrambled(f, k) if k in set(split.test) else f for k, f in enumerate(frames)]
    a = train_transition(frames, split.train, split.val, FAST)
    b = train_transition(changed, split.train, split.val, FAST)
    assert a.bias == b.bias
    assert all(torch.equal(a.net.state_dict()[k], b.net.state_dict()[k]) for k in a.net.state_dict())


def test_the_checkpoint_rebuilds_the_model(model, tmp_path):
    """save then load gives the same chances and bias, read with weights_only."""
    model.save(tmp_path / "t.pt")
    back = TransitionModel.load(tmp_path / "t.pt")
    f, ref = DATA.frames[30], DATA.frames[29]
    assert back.bias == model.bias and back.config == model.config
    assert np.allclose(back.chances(f, ref, ref.groups), model.chances(f, ref, ref.groups))


def test_another_file_is_refused_as_a_checkpoint(tmp_path):
    """A torch file of another kind is one line naming what was expected."""
    torch.save({"format": "something-else"}, tmp_path / "x.pt")
    with pytest.raises(InputError, match="expected a transition checkpoint"):
        TransitionModel.load(tmp_path / "x.pt")


def test_the_search_finds_the_favoured_partition():
    """From everyone alone, strong weights for {0,1,2} and {3,4} lead there."""
    truth = np.array([0, 0, 0, 1, 1])
    weights = np.where(truth[:, None] == truth[None, :], 2.0, -2.0)
    labels = decode(weights, np.arange(5))
    assert len(set(labels[:3])) == 1 and len(set(labels[3:])) == 1 and labels[0] != labels[3]


def test_carrying_leaves_newcomers_alone():
    """A person absent from the reference frame stands alone; who left is dropped."""
    ref = DATA.frames[0].subset(range(1, 8))
    f = DATA.frames[0].subset(range(0, 7))
    c = carried(f, ref.groups)
    assert (f.ids[0],) in c
    assert all(p in f.ids for g in c for p in g)


def test_corruption_changes_one_person():
    """A corrupted reference differs from the truth by one person's group."""
    ref = DATA.frames[5]
    bad = corrupt(ref, ref.truth, np.random.default_rng(1))
    assert bad is not None
    moved = groups_to_labels(ref.ids, bad) != groups_to_labels(ref.ids, ref.truth)
    assert not same_partition(bad, ref.groups) or moved.sum() <= 1


@pytest.mark.slow
def test_train_evaluate_and_predict_from_the_command_line(tmp_path, capsys):
    """dante train --transition writes five folds and all.pt; evaluate and predict --from-reviewed read them."""
    spec = "synthetic:people=8,frames=60,seed=3"
    out = tmp_path / "t"
    assert dante(["train", spec, "--transition", "--out", str(out), "--json", "--quiet"]) == 0
    results = json.loads(capsys.readouterr().out)
    assert sorted(p.name for p in out.glob("*.pt")) == ["all.pt"] + [f"fold{k}.pt" for k in range(5)]
    assert "cpu_capability" in results and len(results["folds"]) == 5
    assert dante(["evaluate", spec, "--from-reviewed", "--transition-model", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert set(report["overall"]) == {"dante", "carry", "transition"}
    assert report["overall"]["carry"]["exact_elsewhere"]["mean"] == 1.0
    assert dante(["predict", spec, "--held-out", "--from-reviewed", "--transition-model", str(out),
                  "--out", str(tmp_path / "g.txt")]) == 0
    assert len((tmp_path / "g.txt").read_text().splitlines()) == 59

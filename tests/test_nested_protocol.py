"""The nested protocol: every choice from validation frames, none from a test frame's label."""


import pytest
import torch

from dante.learn.config import CVConfig, TrainConfig
from dante.learn.crossval import FoldTrainer
from dante.learn.folds import fold_split
from dante.learn.model import DanteConfig

from helpers import scene

pytestmark = pytest.mark.slow  # trains networks

FOLD = 2


@pytest.fixture(scope="module")
def frames():
    return scene(7, 60, seed=5).labelled_frames


def poisoned(frames, fold):
    """The frames with the test fold's labels scrambled: everyone alone, then pairs in id order."""
    test = set(fold_split(len(frames), fold).test)
    out = []
    for k, f in enumerate(frames):
        if k in test:
            ids = list(f.ids)
            f = f.with_groups([ids[i:i + 2] for i in range(0, len(ids), 2)] if k % 2 else [[p] for p in ids])
        out.append(f)
    return out


def trained(frames):
    cv = CVConfig(members=2, search="small", train=TrainConfig(epochs=3, patience=2))
    torch.set_num_threads(1)
    return FoldTrainer(frames, FOLD, DanteConfig(angles=(0, 1)), cv).run()


def test_scrambled_test_labels_change_no_choice_and_no_weight(frames):
    """Training a fold with its test labels scrambled makes every choice, and every weight, the same."""
    clean, dirty = trained(frames), trained(poisoned(frames, FOLD))
    assert clean.meta.choices == dirty.meta.choices
    assert (clean.method, clean.threshold, clean.sequence) == (dirty.method, dirty.threshold, dirty.sequence)
    assert len(clean.members) == len(dirty.members)
    for a, b in zip(clean.members, dirty.members):
        for (name, x), (_, y) in zip(a.state_dict().items(), b.state_dict().items()):
            assert torch.equal(x, y), name
    assert clean.meta.scores["test"] != dirty.meta.scores["test"]  # the scrambled labels were scored


def test_every_meta_choice_is_recorded_with_its_evidence(frames):
    """The architecture, ensemble and refit choices each carry the cross-fitted F1 of every option."""
    model = trained(frames)
    choices = model.meta.choices
    assert set(choices) == {"architecture", "ensemble", "refit", "selection"}
    assert len(choices["architecture"]["cross_fit_f1"]) == 4  # 2 architecture rules x 2 clusterer rules
    assert len(choices["ensemble"]["cross_fit_f1"]) == 4  # 1 or 2 members x 2 clusterer rules
    assert set(choices["refit"]["cross_fit_f1"]) == {"no refit", "refit on train + validation"}
    assert choices["ensemble"]["members"] == len(model.members)
    assert all(0 <= v <= 1 for c in ("architecture", "ensemble", "refit") for v in choices[c]["cross_fit_f1"].values())

"""Corrections feed back into retraining: honest splits, measurable gains, cancel, versions."""

from __future__ import annotations

import dataclasses
import json
import subprocess

import pytest

from annotators.human.labels import ProjectLabels
from annotators.human.retraining import REPLAY, SCRATCH, RetrainSplit, Versions, retrain
from dante import SyntheticConfig, generate
from dante.errors import InputError
from dante.frames import Frame
from dante.learn.checkpoint import DanteModel
from dante.learn.config import TrainConfig
from dante.learn.model import Dante, DanteConfig
from dante.learn.training import PairSet, train_model
from dante.provenance import FrameSplit, ModelMeta

from conftest import script

SCENE = "synthetic:people=8,frames=100,seed=11,max_group=3,alone_fraction=0.1,walker_fraction=0"


def corrupt(frame: Frame) -> Frame:
    """The known corruption: the annotator missed every pair, labelling both people alone."""
    groups = [g for g in frame.truth if len(g) != 2] + [(p,) for g in frame.truth if len(g) == 2 for p in g]
    return frame.with_groups(groups)


@pytest.fixture(scope="module")
def setting(tmp_path_factory):
    truth = generate(SyntheticConfig.parse(SCENE))
    corrupted = dataclasses.replace(truth, frames=[corrupt(f) for f in truth.frames])
    config = DanteConfig(angles=(0, 1), dyad=(16, 32), context=(32, 64), combine=(64,), dropout=0.1)
    pairs = PairSet.build(corrupted.frames[:70], config)
    val = PairSet.build(corrupted.frames[70:], config)
    net = train_model(config, pairs, val, TrainConfig(epochs=8, patience=4)).model
    current = DanteModel(config, [net], "log-odds", 0.5,
                         ModelMeta(frames=FrameSplit(train=tuple(f.key for f in corrupted.frames))))
    return truth, corrupted, current, tmp_path_factory.mktemp("retrain")


def test_split_is_contiguous_blocks_and_disjoint(setting, tmp_path):
    """Held-out, validation and training frames never overlap and come in blocks of ten."""
    truth, corrupted, _, _ = setting
    split = RetrainSplit.of(ProjectLabels(tmp_path / "c.sqlite", corrupted))
    keys = [set(f.key for f in part) for part in (split.train, split.val, split.held_out)]
    assert not (keys[0] & keys[1] or keys[0] & keys[2] or keys[1] & keys[2])
    assert sum(map(len, keys)) == 100 and len(keys[2]) == 20
    assert [f.key for f in split.held_out[:10]] == [f.key for f in corrupted.frames[20:30]]


def test_correcting_the_corruption_and_retraining_raises_agreement(setting):
    """Fixing the missed pairs, then retraining, agrees better with the corrected labels on held-out frames."""
    truth, corrupted, current, folder = setting
    store = ProjectLabels(folder / "fixed.sqlite", corrupted)
    for bad, good in zip(corrupted.frames, truth.frames):
        store.set(bad, good.groups, "fix pairs")
    outcome = retrain(corrupted, store, current, current.groups, from_scratch=True, epochs=8)
    before, after = outcome.before["T=1"]["f1"], outcome.after["T=1"]["f1"]
    assert outcome.split["held_out"]["corrected"] > 0
    assert after > before + 0.15, (before, after)


def test_cancel_leaves_nothing_behind(setting, tmp_path):
    """A cancelled retraining raises InterruptedError and saves no version."""
    truth, corrupted, current, _ = setting
    store = ProjectLabels(tmp_path / "c.sqlite", corrupted)
    with pytest.raises(InterruptedError):
        retrain(corrupted, store, current, current.groups, epochs=5, should_stop=lambda: True)
    assert Versions(store.path).names() == []


def test_versions_are_saved_beside_the_annotations_and_selectable(setting, tmp_path):
    """Kept models become v1, v2 ... with the one in use recorded; shipped models are not touched."""
    _, corrupted, current, _ = setting
    versions = Versions(tmp_path / "c.sqlite")
    current.meta = dataclasses.replace(current.meta, created="now", parent="shipped")
    assert versions.add(current) == "v1" and versions.add(current) == "v2"
    versions.use("v1")
    assert Versions(tmp_path / "c.sqlite").current() == "v1"
    assert DanteModel.load(versions.path("v2")).meta.version == "v2"
    assert versions.folder == tmp_path / "c.models"
    with pytest.raises(InputError, match="versions: v1, v2"):
        versions.use("v9")


def test_corrections_override_labels_and_label_new_frames(tmp_path):
    """The corrected dataset: corrections replace labels; a frame with no label but a correction is labelled."""
    scene = generate(SyntheticConfig(people=4, frames=3, seed=2))
    scene.frames[1] = scene.frames[1].with_groups(None)
    store = ProjectLabels(tmp_path / "c.sqlite", scene)
    alone = tuple((p,) for p in scene.frames[1].ids)
    store.set(scene.frames[1], alone)
    fixed = store.corrected_dataset()
    assert fixed.frames[1].groups == alone and len(fixed.labelled_frames) == 3
    assert fixed.digest() != scene.digest()


@pytest.mark.slow
def test_retrain_command_compares_and_keeps(tmp_path):
    """`dante retrain --annotations FILE --keep --json` reports before/after, the way validation chose, and
    records the version where it beats the current model on the held-out frames (else keeps none)."""
    name = "synthetic:people=8,frames=60,seed=5"
    scene = generate(SyntheticConfig.parse(name))
    ann = tmp_path / "c.sqlite"
    ProjectLabels(ann, scene).set(scene.frames[0], tuple((p,) for p in scene.frames[0].ids))
    out = subprocess.run([script("dante"), "retrain", "--dataset", name, "--annotations", str(ann), "--epochs", "2",
                          "--keep", "--json", "--quiet"], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    # 60 frames make six blocks of ten; the third of every five is held out: one block
    assert report["split"]["held_out"]["frames"] == 10 and set(report["after"]) == {"T=1", "T=2/3"}
    assert report["better"] == (report["after"]["T=1"]["f1"] > report["before"]["T=1"]["f1"])
    assert report["kept"] == ("v1" if report["better"] else None) and Versions(ann).current() == report["kept"]
    assert report["way"] in report["ways_val_f1"] and max(report["ways_val_f1"].values()) == \
        report["ways_val_f1"][report["way"]]


@pytest.mark.parametrize("text", ["{not json", '{"current": null, "versions": "v1"}'])
def test_a_corrupt_versions_index_is_one_line_naming_it(tmp_path, text):
    """A damaged NAME.models/index.json stops with the file and what was expected, not a traceback."""
    from dante.errors import DataFormatError

    versions = Versions(tmp_path / "c.sqlite")
    versions.folder.mkdir()
    versions.index_path.write_text(text)
    with pytest.raises(DataFormatError, match="index.json.*expected"):
        versions.names()


def test_a_retrained_model_records_the_labels_it_trained_on(tmp_path):
    """An action made while the model trains changes the labels, not the digest the model records: that is
    of the labels as they were split for training."""
    from annotators.human.retraining import retrain
    from dante.learn.checkpoint import DanteModel
    from dante.learn.config import TrainConfig
    from dante.learn.model import DanteConfig
    from dante.learn.training import PairSet, train_model

    scene = generate(SyntheticConfig(people=5, frames=40, seed=2))
    store = ProjectLabels(tmp_path / "c.sqlite", scene)
    store.set(scene.frames[0], tuple((p,) for p in scene.frames[0].ids))
    before = store.labels_digest()
    config = DanteConfig()
    net = train_model(config, PairSet.build(scene.frames[:5], config), None, TrainConfig(epochs=1)).model
    current = DanteModel(config, [net])
    late = scene.frames[30]

    def meanwhile(_record):
        store.set(late, tuple((p,) for p in late.ids))  # the person goes on annotating

    outcome = retrain(scene, store, current, current.groups, epochs=1, progress=meanwhile)
    assert store.labels_digest() != before
    assert (outcome.model.meta.annotations or {})["labels_sha256"] == before


def test_last_layers_leave_the_encoders_as_they_were():
    """train_model(trainable='last') changes the combining layers and output only."""
    import torch

    scene = generate(SyntheticConfig.parse("synthetic:people=6,frames=20,seed=3"))
    config = DanteConfig()
    pairs = PairSet.build(scene.frames, config)
    start = Dante(config)
    tuned = train_model(config, pairs, None, TrainConfig(epochs=2), init=start, trainable="last").model
    before, after = start.state_dict(), tuned.state_dict()
    assert all(torch.equal(before[k], after[k]) for k in before if k.startswith(("dyad", "context")))
    assert any(not torch.equal(before[k], after[k]) for k in before if k.startswith(("combine", "out")))
    assert all(q.requires_grad for q in tuned.parameters())


def test_an_unknown_way_of_retraining_is_refused_and_missing_old_data_is_said(tmp_path):
    """A way not in CHOICES stops with the ones expected; replay and joint without the model's training
    data are left out with the reason, the others tried."""
    scene = generate(SyntheticConfig.parse("synthetic:people=6,frames=40,seed=4"))
    store = ProjectLabels(tmp_path / "c.sqlite", scene)
    current = DanteModel(DanteConfig(), [Dante(DanteConfig())])
    with pytest.raises(InputError, match="expected some of"):
        retrain(scene, store, current, current.groups, choices=["warm start"])
    outcome = retrain(scene, store, current, current.groups, epochs=1, choices=[REPLAY, SCRATCH])
    assert outcome.chosen == SCRATCH and set(outcome.tried) == {SCRATCH}
    assert "does not say what it was trained on" in outcome.left_out[REPLAY]


def test_carried_labels_are_left_out_of_retraining_unless_asked(tmp_path):
    """On unlabelled data, 2 reviews carrying into 38 frames give 2 frames to learn from, 40 with_carried."""
    from helpers import scene

    blind = scene(6, 40, seed=9).frames
    data = dataclasses.replace(scene(6, 40, seed=9), frames=[f.with_groups(None) for f in blind])
    store = ProjectLabels(tmp_path / "c.sqlite", data)
    first = data.frames[0]
    store.act(first, blind[0].truth, carry=[(f.key, blind[0].truth) for f in data.frames[1:20]])
    store.act(data.frames[20], blind[20].truth, carry=[(f.key, blind[20].truth) for f in data.frames[21:]])
    assert sum(f.labelled for f in store.corrected_dataset().frames) == 2
    assert sum(f.labelled for f in store.corrected_dataset(with_carried=True).frames) == 40
    assert store.carried_count() == 38
    with pytest.raises(InputError, match="found 2"):
        RetrainSplit.of(store)
    assert len(RetrainSplit.of(store, with_carried=True).held_out) > 0

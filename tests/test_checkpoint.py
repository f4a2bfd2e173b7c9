"""Self-describing checkpoints that load with weights_only=True."""

import numpy as np
import pytest
import torch

import dante.learn.checkpoint as ck
from dante.learn.checkpoint import DanteModel, ModelFamily
from dante.learn.model import Dante, DanteConfig
from dante.provenance import ModelMeta

from helpers import scene


@pytest.fixture
def model():
    torch.manual_seed(0)
    config = DanteConfig(angles=(0, 1), dyad=(8,), context=(8,), combine=(8,))
    meta = ModelMeta.from_dict({"dataset": {"name": "synthetic"}, "fold": 2, "frames": {"test": ["1.000", "2.000"]},
                                "scores": {"val": {"T=1": {"f1": np.float64(0.5)}}}})
    return DanteModel(config, [Dante(config).eval(), Dante(config).eval()], "average-linkage", 0.4, meta)


def test_file_loads_with_weights_only_and_rebuilds_the_model(model, tmp_path):
    """torch.load(weights_only=True) reads it; the rebuilt ensemble gives the same affinities."""
    model.save(tmp_path / "m.pt")
    state = torch.load(tmp_path / "m.pt", weights_only=True)
    assert state["format"] == "dante-checkpoint/1" and len(state["members"]) == 2
    back = DanteModel.load(tmp_path / "m.pt")
    frame = scene(7, 1).frames[0]
    assert np.allclose(back.affinity_matrix(frame), model.round_trip().affinity_matrix(frame))
    assert (back.method, back.threshold, back.meta.fold) == ("average-linkage", 0.4, 2)
    assert back.meta.scores["val"]["T=1"]["f1"] == 0.5 and back.meta.frames.test == ("1.000", "2.000")


def test_not_a_checkpoint_is_a_clear_error(tmp_path):
    """A file that is not a checkpoint raises ValueError naming it."""
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="bad.pt: not a readable DANTE checkpoint"):
        DanteModel.load(bad)
    torch.save({"format": "other"}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="expected a dante-checkpoint/1 file"):
        DanteModel.load(tmp_path / "other.pt")
    torch.save({"format": "dante-checkpoint/1", "members": []}, tmp_path / "short.pt")
    with pytest.raises(ValueError, match="lacks config, clusterer"):
        DanteModel.load(tmp_path / "short.pt")


def test_held_out_model_is_the_fold_that_tested_the_frame(model):
    """A frame in a fold's test set goes to that fold model; others, and every frame when not held out,
    to all.pt."""
    everything = DanteModel(model.config, model.members)
    family = ModelFamily({"fold2": model, "all": everything})
    assert family.model_for("2.000") is model
    assert family.model_for("9.000") is everything
    assert family.model_for("2.000", held_out=False) is everything


def test_old_metadata_loads_and_unknown_fields_survive_a_rewrite(model, tmp_path):
    """A checkpoint written with plain metadata dicts (and fields this version does not know) loads into
    the typed record, and saving it again keeps those fields."""
    state = model.to_state()
    state["meta"] = {"dataset": {"name": "cocktail", "digest": "abc", "sha256": {}, "future": 1},
                     "frames": {"train": ["1"], "val": [], "test": ["2"]}, "training": {"seconds": 3.5, "winner": 1},
                     "fold": 0, "someday": {"x": 1}}
    torch.save(state, tmp_path / "old.pt")
    old = DanteModel.load(tmp_path / "old.pt")
    assert old.meta.dataset.digest == "abc" and old.meta.frames.test == ("2",) and old.meta.training.seconds == 3.5
    old.save(tmp_path / "again.pt")
    again = torch.load(tmp_path / "again.pt", weights_only=True)["meta"]
    assert again["someday"] == {"x": 1} and again["dataset"]["future"] == 1 and again["training"]["winner"] == 1


def test_frames_with_too_few_angles_are_refused(model):
    """A two-angle model refuses frames with only a head angle."""
    frame = scene(3, 1).frames[0]
    one_angle = type(frame)(frame.key, frame.time, frame.ids, frame.positions, frame.angles[:, :1])
    with pytest.raises(ValueError, match="uses 2 angle"):
        model.check_frame(one_angle)


def test_up_to_eighteen_people_the_nearest_context_is_everyone():
    """The crowd path (each pair's 16 nearest others as context) equals the exact pass when a frame has at
    most 18 people, as Cocktail Party and SALSA do: so their predictions are unchanged."""
    torch.manual_seed(0)
    config = DanteConfig(angles=(0, 1))
    model = DanteModel(config, [Dante(config).eval()])
    frame = scene(ck.CONTEXT + 2, 1, seed=2).frames[0]
    assert np.allclose(model.crowd_affinities(frame), model.affinity_matrix(frame, crowd=False), atol=1e-6)


def test_crowds_score_near_pairs_with_their_nearest_context():
    """Above CROWD people, pairs further than PAIR_RADIUS get 0; a near pair's affinity is what the
    network gives it with the CONTEXT people nearest its midpoint as context."""
    torch.manual_seed(0)
    config = DanteConfig()
    model = DanteModel(config, [Dante(config).eval()])
    frame = scene(ck.CROWD + 10, 1, seed=2).frames[0]
    crowd = model.affinity_matrix(frame)
    d = np.linalg.norm(frame.positions[:, None] - frame.positions[None], axis=-1)
    near = d < ck.PAIR_RADIUS
    np.fill_diagonal(near, False)
    assert near.any() and (~near).any() and np.all(crowd[~near] == 0)
    i, j = map(int, np.argwhere(near)[0])
    mid = (frame.positions[i] + frame.positions[j]) / 2
    others = [k for k in np.argsort(np.linalg.norm(frame.positions - mid, axis=1)) if k not in (i, j)][:ck.CONTEXT]
    sub = frame.subset([i, j, *others])
    one_way = model.pair_probabilities(torch.from_numpy(config.pair_features(sub, (np.array([0]), np.array([1])))))
    other_way = model.pair_probabilities(torch.from_numpy(config.pair_features(sub, (np.array([1]), np.array([0])))))
    assert crowd[i, j] == pytest.approx((one_way[0] + other_way[0]) / 2, abs=1e-6)


def test_a_checkpoint_holding_python_objects_is_refused_in_one_line(tmp_path):
    """A pickle with a class in it is never loaded; the message names it and says why, in one line (not
    PyTorch's advice to pass weights_only=False)."""
    import tempfile

    from dante.errors import InputError

    torch.save({"f": tempfile.TemporaryDirectory}, tmp_path / "evil.pt")
    with pytest.raises(InputError) as raised:
        DanteModel.load(tmp_path / "evil.pt")
    text = str(raised.value)
    assert "tempfile.TemporaryDirectory" in text and "\n" not in text and "weights_only=False" not in text

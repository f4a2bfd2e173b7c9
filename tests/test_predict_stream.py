"""Predictions stream in chunks (dante/learn/predict.py) and give what the whole sequence gives."""

import numpy as np

from app.cli.dante import main as dante
from dante.data.loading import load_dataset
from dante.learn import predict
from dante.learn.checkpoint import ModelFamily
from dante.resources import shipped_models

from conftest import needs_data


@needs_data
def test_chunked_temporal_groups_equal_the_whole_sequences(monkeypatch):
    """SALSA's vote ±5 model in chunks of 7 frames gives each frame the groups of the sequence at once."""
    ds = load_dataset("salsa")
    frames = ds.frames[:40]
    model = ModelFamily.load(shipped_models("salsa")).models["all"]
    whole = model.sequence_groups(frames, order=list(range(40)))
    monkeypatch.setattr(predict, "CHUNK", 7)
    streamed = list(predict.stream_predictions(ds, frames, ModelFamily.load(shipped_models("salsa")), False))
    assert [f.key for f, _, _ in streamed] == [f.key for f in frames]
    assert [g for _, g, _ in streamed] == whole
    causal = list(predict.stream_predictions(ds, frames, ModelFamily.load(shipped_models("salsa")), False,
                                             causal=True))
    assert [g for _, g, _ in causal] == model.sequence_groups(frames, order=list(range(40)), causal=True)


def test_predict_writes_npz_affinities_one_frame_after_another(tmp_path):
    """`dante predict --affinities X.npz`: three arrays per frame that numpy reads, the groups file beside it."""
    out, aff = tmp_path / "groups.txt", tmp_path / "aff.npz"
    assert dante(["predict", "synthetic:people=5,frames=12,seed=3", "--out", str(out), "--affinities", str(aff),
                  "--json"]) == 0
    arrays = np.load(aff)
    assert len(arrays.files) == 36 and len(out.read_text().splitlines()) == 12
    assert str(arrays["f0_key"]) == out.read_text().split()[0]
    assert arrays["f11_affinity"].shape == (5, 5) and list(arrays["f11_ids"]) == [f"P00{k}" for k in range(1, 6)]


def test_a_failed_prediction_leaves_no_file(tmp_path, capsys):
    """A model that cannot read the data stops before a line is written: neither output exists."""
    out, aff = tmp_path / "groups.txt", tmp_path / "aff.json"
    assert dante(["predict", "cocktail", "--model", str(shipped_models("salsa")), "--out", str(out),
                  "--affinities", str(aff)]) != 0
    assert "Traceback" not in capsys.readouterr().err
    assert not out.exists() and not aff.exists() and not list(tmp_path.iterdir())

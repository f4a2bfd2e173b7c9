"""DANTE's fold checkpoints scored on their own test folds, recomputed from the data (`dante evaluate`,
the comparison table: annotators/comparison.py), and the warning that checkpoints were trained on other
data. Loads torch: the methods registry (annotators/methods.py) imports it only when it scores."""

from __future__ import annotations

import warnings
from pathlib import Path

from dante.errors import DataWarning, MissingFileError
from dante.frames import Dataset
from dante.learn.checkpoint import ModelFamily
from dante.resources import shipped_models


def check_dataset(ds: Dataset, family: ModelFamily) -> None:
    """Warn when the checkpoints were trained on other data than this."""
    if not family.trained_on(ds.digest()):
        warnings.warn(f"these checkpoints were trained on other data than {ds.name} as loaded now "
                      f"(dataset digest differs); scores may not be comparable", DataWarning, stacklevel=2)


def score_family(ds: Dataset, family: ModelFamily) -> dict:
    """Test scores of each fold checkpoint on its own test frames, recomputed from the data: frame by
    frame, and in sequence with the temporal variant the fold's validation chose (which reads later
    frames too), and that variant causally (past frames only, as live mode runs it)."""
    from dante.learn.cv_report import summarise
    from dante.metrics import evaluate_groups

    if not family.folds:
        raise MissingFileError("expected fold checkpoints (fold0.pt ...) in the model folder; found none")
    for m in family.folds:
        order = [ds.index_of(k) for k in m.meta.frames.test]
        frames = [ds.frames[i] for i in order]
        matrices = [m.affinity_matrix(f) for f in frames]
        m.meta.scores["test"] = evaluate_groups(frames, [m.groups(f, A) for f, A in zip(frames, matrices)])
        m.meta.scores["test_sequence"] = evaluate_groups(frames, m.sequence_groups(frames, matrices, order))
        m.meta.scores["test_causal"] = evaluate_groups(frames, m.sequence_groups(frames, matrices, order, causal=True))
    return summarise(family.folds)


def model_scores(ds: Dataset, no_context: bool, model: str | Path | None = None) -> dict:
    """A DANTE variant's fold checkpoints (the shipped ones, or `model`) scored on their test folds."""
    folder = Path(model) if model else shipped_models(ds.name, no_context, fallback=False)
    if not model and not folder.is_dir():  # a path given that is not there: ModelFamily.load says so
        flag = " --no-context" if no_context else ""
        raise MissingFileError(f"no trained models in {folder}: train them with `dante train {ds.name}{flag} "
                               "--out DIR` and pass --model DIR")
    family = ModelFamily.load(folder)
    check_dataset(ds, family)
    return {"model": str(folder), **score_family(ds, family)}

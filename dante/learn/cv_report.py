"""What a cross-validated DANTE run (dante/learn/crossval.py) reports: the line printed as each fold is
trained, and the per-fold and overall table of a family of fold checkpoints (`dante evaluate`,
annotators/comparison.py)."""

from __future__ import annotations

from collections.abc import Sequence

from dante.learn.checkpoint import DanteModel
from dante.learn.clustering import CLUSTERERS
from dante.learn.pretraining import NONE as NO_PRETRAINING
from dante.metrics import fold_row, fold_table
from dante.provenance import plain


def pretrain_of(model: DanteModel) -> str:
    """Which pretrained weights a fold model started from (none for models of earlier versions)."""
    return str(model.meta.training.extra.get("pretrain", NO_PRETRAINING))


def fold_line(model: DanteModel) -> str:
    """What a run prints when a fold is trained: its test scores and its choices."""
    test, sequence = model.meta.scores["test"], model.meta.scores["test_sequence"]
    return (f"fold {model.meta.fold}: test T=1 F1 {test['T=1']['f1']:.3f} frame by frame ({model.method} @ "
            f"{model.threshold:.2f}, pretrained: {pretrain_of(model)}), {sequence['T=1']['f1']:.3f} with "
            f"{model.sequence_selection.label} in {model.meta.training.seconds:.0f} s")


def summarise(fold_models: Sequence[DanteModel]) -> dict:
    """Per-fold and overall (mean over folds) test scores of fold checkpoints: frame by frame, and with
    the temporal variant that validation chose ("sequence"); with each fold's choices and their evidence."""
    rows = []
    for m in fold_models:
        scores = m.meta.scores
        sequence = scores.get("test_sequence", scores["test"])
        causal = {f"causal {k}": v for k, v in fold_row(0, scores["test_causal"]).items() if k.startswith("T=")} \
            if "test_causal" in scores else {}
        rows.append(fold_row(m.meta.fold, scores["test"], clusterer=m.method, threshold=m.threshold,
                             temporal=m.sequence_selection.temporal.label,
                             network=m.config.to_dict(), members=len(m.members), refit=bool(m.meta.refit),
                             pretrain=pretrain_of(m),
                             choices=plain(m.meta.choices),
                             **{f"sequence {k}": v for k, v in fold_row(0, sequence).items() if k.startswith("T=")},
                             **causal,
                             **{f"T=1 f1 {c}": scores["test_by_clusterer"][c]["test_f1"] for c in CLUSTERERS}))
    return fold_table(rows)

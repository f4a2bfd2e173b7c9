"""What the page would suggest just after a review, measured: each labelled frame's groups given that
the frame before it was reviewed with its true labels, for DANTE (the frame alone, held out), carrying
(the same groups, newcomers alone) and the transition model (dante/learn/transition.py), on each fold's
test frames. Beside T=1 F1: the share of frames exactly right where the true groups change from the
frame before and where they do not, and the page edits per frame (annotators/human/edits.py) it would
take to turn the suggestion into the truth. `dante evaluate NAME --from-reviewed` prints the table,
`dante predict NAME --held-out --from-reviewed` writes the transition model's groups.
"""

from __future__ import annotations

import statistics
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from annotators.human.edits import fewest_edits
from dante.frames import Dataset, Frame, Groups
from dante.learn.folds import fold_split
from dante.learn.transition import carried
from dante.learn.transition_cv import TransitionFamily, exact_rates, flat_scores, scored_indices

METHODS = ("dante", "carry", "transition")
FIGURES = ("T=1 f1", "exact_at_change", "exact_elsewhere", "edits_per_frame")


def transition_family(ds: Dataset, folder: str | Path | None) -> TransitionFamily:
    from dante.data import registry
    from dante.resources import shipped_transition

    return TransitionFamily(Path(folder) if folder else
                            shipped_transition(ds.name if ds.name in registry.registered() else None))


def predictions(ds: Dataset, family: TransitionFamily, held_out: bool = True) -> Iterator[tuple[Frame, Groups]]:
    """The transition model's groups of each labelled frame after the first, given the frame before it
    reviewed with its true labels (each by the fold model that held it out, where `held_out`)."""
    frames = ds.labelled_frames
    held = held_out and family.trained_on(ds.digest())
    for t in range(1, len(frames)):
        model = family.model_for(frames[t].key, held)
        yield frames[t], model.groups(frames[t], frames[t - 1], frames[t - 1].groups, 1)


def from_reviewed_table(ds: Dataset, dante_folder: str | Path | None = None,
                        transition_folder: str | Path | None = None) -> dict:
    """Per fold and overall (mean and standard deviation over folds) figures of each method."""
    from annotators.model_scores import check_dataset
    from dante.learn.checkpoint import ModelFamily
    from dante.learn.predict import stream_predictions
    from dante.resources import shipped_models

    frames = ds.labelled_frames
    dante = ModelFamily.load(Path(dante_folder) if dante_folder else shipped_models(ds.name))
    check_dataset(ds, dante)
    held = dante.trained_on(ds.digest())
    alone = {f.key: g for f, g, _ in stream_predictions(ds, frames, dante, held, temporal=False)}
    family = transition_family(ds, transition_folder)
    after = dict((f.key, g) for f, g in predictions(ds, family))
    rows: list[dict] = []
    for fold in range(5):
        indices = scored_indices(fold_split(len(frames), fold).test)
        shown = {"dante": [alone[frames[t].key] for t in indices],
                 "carry": [carried(frames[t], frames[t - 1].groups) for t in indices],
                 "transition": [after[frames[t].key] for t in indices]}
        rows.append({"fold": fold, **{m: figures(frames, indices, shown[m]) for m in METHODS}})
    overall = {m: {k: spread([r[m][k] for r in rows]) for k in FIGURES} for m in METHODS}
    return {"dataset": ds.name, "dante_model": str(dante_folder or shipped_models(ds.name)),
            "transition_model": str(family.folder), "held_out": {"dante": held, "transition":
                                                                  family.trained_on(ds.digest())},
            "folds": rows, "overall": overall}


def transition_scores(ds: Dataset, model_path: str | None, _log=None) -> dict:
    """The registry's scores of the transition model: per fold, each test frame given the frame before
    it reviewed with its true labels (the fold model that held it out)."""
    from dante.metrics import evaluate_groups, fold_row, fold_table

    frames = ds.labelled_frames
    family = transition_family(ds, model_path)
    after = dict((f.key, g) for f, g in predictions(ds, family))
    rows = []
    for fold in range(5):
        scored = [frames[t] for t in scored_indices(fold_split(len(frames), fold).test)]
        rows.append(fold_row(fold, evaluate_groups(scored, [after[f.key] for f in scored])))
    return {"model": str(family.folder), **fold_table(rows)}


def figures(frames, indices, shown) -> dict:
    edits = [len(fewest_edits(frames[t].ids, g, frames[t].groups)) for t, g in zip(indices, shown)]
    return {**flat_scores([frames[t] for t in indices], shown), **exact_rates(frames, indices, shown),
            "edits_per_frame": float(np.mean(edits)) if edits else None}


def spread(values) -> dict:
    values = [v for v in values if v is not None]
    return {"mean": statistics.fmean(values) if values else None,
            "sd": statistics.stdev(values) if len(values) > 1 else 0.0}


def _cell(figure: dict) -> str:
    return "n/a" if figure["mean"] is None else f"{figure['mean']:.3f} +- {figure['sd']:.3f}"


def text_table(report: dict) -> str:
    held = report["held_out"]
    lines = [f"{report['dataset']}: each frame given the frame before reviewed with its true labels "
             "(test folds; mean +- sd over folds)",
             f"DANTE: {report['dante_model']} (held out: {str(held['dante']).lower()}); transition: "
             f"{report['transition_model']} (held out: {str(held['transition']).lower()})",
             f"{'method':<11} {'T=1 F1':>14} {'exact at changes':>17} {'exact elsewhere':>16} {'edits/frame':>14}"]
    for m in METHODS:
        o = report["overall"][m]
        cells = [_cell(o[k]).rjust(w) for k, w in zip(FIGURES, (14, 17, 16, 14))]
        lines.append(f"{m:<11} " + " ".join(cells))
    r = report["folds"]
    lines.append(f"change frames per fold: {', '.join(str(x['carry']['change_frames']) for x in r)}; "
                 f"others: {', '.join(str(x['carry']['still_frames']) for x in r)}")
    return "\n".join(lines)

"""Group detection scores exactly as the DANTE paper's tables compute them.

Per frame, groups of one are dropped on both sides; a detected group g matches a true group t when
|g ∩ t| / max(|g|, |t|) >= T; TP counts matching (t, g) pairs, FP = detected - TP, FN = true - TP.
Precision and recall are averaged over frames (macro) and F1 comes from those averages; micro F1 sums
TP, FP and FN over frames. GDSR is the averaged recall at T = 0.6.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from dante.frames import real_groups

EXACT = 1.0
LENIENT = 2 / 3


def _real_groups(groups: Iterable[Iterable[str]]) -> list[frozenset]:
    return [frozenset(g) for g in real_groups(tuple(map(tuple, groups)))]


def frame_counts(truth: Iterable[Iterable[str]], detected: Iterable[Iterable[str]],
                 T: float = EXACT) -> tuple[int, int, int]:
    """(TP, FP, FN) of one frame."""
    t_groups, d_groups = _real_groups(truth), _real_groups(detected)
    assert T > 0, "a match needs a shared member"
    where = {p: k for k, g in enumerate(d_groups) for p in g}  # only groups sharing someone can match
    tp = 0
    for t in t_groups:
        for k in {where[p] for p in t if p in where}:
            tp += len(t & d_groups[k]) / max(len(t), len(d_groups[k])) >= T - 1e-9
    return tp, len(d_groups) - tp, len(t_groups) - tp


def precision_recall(tp: int, fp: int, fn: int) -> tuple[float, float]:
    """Frame precision and recall with the protocol's edge cases."""
    if tp + fn == 0:  # no true groups
        return (1.0, 1.0) if fp == 0 else (0.0, 1.0)
    if tp + fp == 0:  # true groups, none detected
        return 1.0, 0.0
    return tp / (tp + fp), tp / (tp + fn)


def _f1(p: float, r: float) -> float:
    return 2 * p * r / (p + r) if p * r > 0 else 0.0


def frame_f1(truth: Iterable[Iterable[str]], detected: Iterable[Iterable[str]], T: float = EXACT) -> float:
    """F1 of one frame's precision and recall."""
    return _f1(*precision_recall(*frame_counts(truth, detected, T)))


@dataclass
class Scores:
    f1: float  # macro: F1 of the frame-averaged precision and recall
    precision: float
    recall: float
    micro_f1: float
    tp: int
    fp: int
    fn: int
    frames: int

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def frame_precision_recall(truths: Sequence[Iterable[Iterable[str]]], detections: Sequence[Iterable[Iterable[str]]],
                           T: float = EXACT) -> np.ndarray:
    """(F, 5) per frame: precision, recall, TP, FP, FN."""
    if len(truths) != len(detections):
        raise ValueError(f"expected as many detections as truths, found {len(detections)} and {len(truths)}")
    rows = []
    for truth, detected in zip(truths, detections):
        tp, fp, fn = frame_counts(truth, detected, T)
        rows.append((*precision_recall(tp, fp, fn), tp, fp, fn))
    return np.array(rows, dtype=np.float64).reshape(-1, 5)


def macro_f1(per_frame: np.ndarray) -> float:
    """F1 of the frame-averaged precision and recall of frame_precision_recall rows."""
    if not len(per_frame):
        return 0.0
    p, r = per_frame[:, 0].mean(), per_frame[:, 1].mean()
    return _f1(p, r)


def score(truths: Sequence[Iterable[Iterable[str]]], detections: Sequence[Iterable[Iterable[str]]],
          T: float = EXACT) -> Scores:
    """Scores of detections against truths, frame by frame."""
    rows = frame_precision_recall(truths, detections, T)
    n = len(rows)
    p, r = (float(rows[:, 0].mean()), float(rows[:, 1].mean())) if n else (0.0, 0.0)
    TP, FP, FN = (int(v) for v in rows[:, 2:].sum(0)) if n else (0, 0, 0)
    micro_p = TP / (TP + FP) if TP + FP else 0.0
    micro_r = TP / (TP + FN) if TP + FN else 0.0
    return Scores(_f1(p, r), p, r, _f1(micro_p, micro_r), TP, FP, FN, n)


def gdsr(truths, detections) -> float:
    """Group detection success rate: the averaged recall at T = 0.6."""
    return score(truths, detections, T=0.6).recall


def evaluate_groups(frames: Sequence, detections: Sequence[Iterable[Iterable[str]]]) -> dict:
    """T=1 and T=2/3 scores (as dicts) of detections against the frames' own groups."""
    truths = [f.groups for f in frames]
    return {"T=1": score(truths, detections, EXACT).to_dict(), "T=2/3": score(truths, detections, LENIENT).to_dict()}


SCORE_KEYS = ("f1", "precision", "recall", "micro_f1")


def fold_row(fold: int | None, scores: dict, **extra) -> dict:
    """One row of a results table: T=1 and T=2/3 F1, precision, recall and micro F1 of a test fold."""
    return {"fold": fold, **extra, **{f"{T} {k}": scores[T][k] for T in ("T=1", "T=2/3") for k in SCORE_KEYS}}


def fold_table(rows: list[dict]) -> dict:
    """Rows and their overall: the mean over folds of every score."""
    keys = [k for k in rows[0] if "T=" in k]
    return {"folds": rows, "overall": {k: float(np.mean([r[k] for r in rows])) for k in keys}}

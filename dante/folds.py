"""Five contiguous folds with validation beside the test fold (../shared/spec/evaluation.md).

Frames are strongly auto-correlated, so each fold is a contiguous block in time order. Validation is
taken from the training side next to the test fold: half a fold on each side of it; for the first
fold the whole next fold, for the last fold the whole fold before it. Training is the rest.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Split:
    train: np.ndarray  # indices into the labelled frames, in time order
    val: np.ndarray
    test: np.ndarray


def contiguous_folds(n: int, k: int = 5) -> list[np.ndarray]:
    """k blocks of consecutive indices covering 0..n-1, sizes differing by at most one."""
    if n < 2 * k:
        raise ValueError(f"expected at least {2 * k} labelled frames for {k} folds, found {n}")
    return np.array_split(np.arange(n), k)


def fold_split(n: int, fold: int, k: int = 5) -> Split:
    """Train, validation and test indices of one fold."""
    folds = contiguous_folds(n, k)
    if not 0 <= fold < k:
        raise ValueError(f"fold must be in 0..{k - 1}, not {fold}")
    if fold == 0:
        val = folds[1]
    elif fold == k - 1:
        val = folds[k - 2]
    else:
        before, after = folds[fold - 1], folds[fold + 1]
        val = np.concatenate([before[len(before) // 2:], after[: (len(after) + 1) // 2]])
    test = folds[fold]
    train = np.setdiff1d(np.arange(n), np.concatenate([val, test]))
    return Split(train, val, test)

"""Splits of frames in time order into train, validation and test, in contiguous blocks.

Frames are strongly auto-correlated, so test frames come in contiguous blocks. `fold_split` gives the
five folds of the evaluation protocol (the paper's): validation is taken from the training side next to
the test fold, half a fold on each side of it; for the first fold the whole next fold, for the last fold
the whole fold before it. `block_split` gives the split for retraining on corrections: blocks of ten
frames, the third of every five held out as test, every fifth of the others for validation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dante.errors import InputError


@dataclass(frozen=True)
class Split:
    train: np.ndarray  # indices into the labelled frames, in time order
    val: np.ndarray
    test: np.ndarray  # scored once (held out)


def contiguous_folds(n: int, k: int = 5) -> list[np.ndarray]:
    """k blocks of consecutive indices covering 0..n-1, sizes differing by at most one."""
    if n < 2 * k:
        raise InputError(f"expected at least {2 * k} labelled frames for {k} folds, found {n}")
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


def block_split(n: int, block: int = 10, cycle: int = 5) -> Split:
    """Blocks of `block` consecutive frames: of every `cycle` blocks the third is test; of the rest,
    every `cycle`-th block is validation, the others train."""
    if n < 3 * block:
        raise InputError(f"expected at least {3 * block} labelled frames to split, found {n}")
    blocks = [np.arange(k, min(k + block, n)) for k in range(0, n, block)]
    test = [b for k, b in enumerate(blocks) if k % cycle == 2]
    rest = [b for k, b in enumerate(blocks) if k % cycle != 2]
    val = [b for k, b in enumerate(rest) if k % cycle == cycle - 1]
    train = [b for k, b in enumerate(rest) if k % cycle != cycle - 1]
    return Split(*(np.concatenate(bs) if bs else np.zeros(0, np.int64) for bs in (train, val, test)))

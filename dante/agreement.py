"""How much annotators of conversational groups agree, on the frames both labelled.

Group F1 between two annotators (dante/metrics.py's score, which is symmetric: swapping the two swaps
precision and recall) at T=1 and T=2/3, and the pair-level agreement on "same group": every unordered
pair of people in a frame is one unit, each annotator says same group (1) or not (0), and
Krippendorff's alpha for nominal data is computed over all units (any number of annotators, missing
ones allowed). Its confidence interval comes from a moving block bootstrap over frames: neighbouring
frames of one scene are nearly copies, so frames are resampled in contiguous blocks, not one by one.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from dante.frames import Groups
from dante.metrics import EXACT, LENIENT, frame_f1, score

BOOTSTRAP_RESAMPLES = 1000
CONFIDENCE = 0.95


def same_group(ids: Sequence[str], groups: Groups) -> np.ndarray:
    """(P,) 1 where the people of each pair (i < j, in `ids` order) share a group, else 0."""
    label = {p: k for k, g in enumerate(groups) for p in g}
    return np.array([a in label and label.get(a) == label.get(b) for a, b in itertools.combinations(ids, 2)],
                    dtype=np.int8)


@dataclass
class FrameCounts:
    """What one frame adds to alpha: pairable values, ones among them, and the disagreement."""

    values: float  # n_u: values of units with at least two annotators
    ones: float  # of those, the 'same group' ones
    disagreement: float  # sum over units of 2 a (m - a) / (m - 1): mismatching ordered value pairs


def frame_counts(ids: Sequence[str], labels: Sequence[Groups]) -> FrameCounts:
    """The counts of one frame labelled by len(labels) annotators (at least two)."""
    m = len(labels)
    a = np.sum([same_group(ids, g) for g in labels], axis=0, dtype=np.float64) if m else np.zeros(0)
    return FrameCounts(float(m * a.size), float(a.sum()), float(np.sum(2 * a * (m - a) / (m - 1))) if m > 1 else 0.0)


def alpha_of(counts: Sequence[FrameCounts]) -> float | None:
    """Krippendorff's alpha (nominal, two values) over these frames; None where it is undefined (every
    value the same, or fewer than two values)."""
    n = sum(c.values for c in counts)
    ones = sum(c.ones for c in counts)
    zeros = n - ones
    if n < 2 or ones * zeros == 0:
        return None
    observed = sum(c.disagreement for c in counts)
    return 1.0 - (n - 1) * observed / (2 * ones * zeros)


def block_length(frames: int) -> int:
    """Frames per bootstrap block: the cube root of the number of frames (at least one)."""
    return max(1, math.ceil(frames ** (1 / 3)))


MIN_INTERVAL_FRAMES = 10  # fewer frames than this give no interval: a handful of blocks cannot show the spread


def bootstrap_interval(counts: Sequence[FrameCounts], resamples: int = BOOTSTRAP_RESAMPLES,
                       confidence: float = CONFIDENCE, seed: int = 0) -> tuple[float, float] | None:
    """A percentile interval for alpha from a moving block bootstrap over frames in time order: each
    resample strings random blocks together up to exactly as many frames as there are. None with fewer
    than MIN_INTERVAL_FRAMES frames, or where alpha is undefined on every resample."""
    n = len(counts)
    if n < MIN_INTERVAL_FRAMES:
        return None
    length = block_length(n)
    starts = n - length + 1
    rng = np.random.default_rng(seed)
    table = np.array([(c.values, c.ones, c.disagreement) for c in counts])
    blocks = math.ceil(n / length)
    alphas = []
    for _ in range(resamples):
        picked = (rng.integers(0, starts, blocks)[:, None] + np.arange(length)).ravel()[:n]
        values, ones, observed = table[picked].sum(axis=0)
        zeros = values - ones
        if values >= 2 and ones * zeros > 0:
            alphas.append(1.0 - (values - 1) * observed / (2 * ones * zeros))
    if not alphas:
        return None
    tail = (1 - confidence) / 2 * 100
    lo, hi = np.percentile(alphas, [tail, 100 - tail])
    return float(lo), float(hi)


def interval_note(frames: int) -> str | None:
    """Why there is no interval on this many frames (None: there can be one)."""
    return (f"too few frames ({frames}) for an interval; it needs at least {MIN_INTERVAL_FRAMES}"
            if frames < MIN_INTERVAL_FRAMES else None)


def pair_report(ids_of: Mapping[str, Sequence[str]], a: Mapping[str, Groups], b: Mapping[str, Groups],
                order: Sequence[str], resamples: int = BOOTSTRAP_RESAMPLES) -> dict:
    """Agreement of two annotators' labels (frame key -> groups) on the frames both labelled, in `order`
    (time order): group F1 at T=1 and T=2/3, alpha with its block bootstrap interval."""
    keys = [k for k in order if k in a and k in b]
    counts = [frame_counts(ids_of[k], [a[k], b[k]]) for k in keys]
    truths, other = [a[k] for k in keys], [b[k] for k in keys]
    interval = bootstrap_interval(counts, resamples)
    return {"frames": len(keys), "T=1 f1": score(truths, other, EXACT).f1 if keys else None,
            "T=2/3 f1": score(truths, other, LENIENT).f1 if keys else None,
            "alpha": alpha_of(counts), "alpha_ci": list(interval) if interval else None,
            "alpha_ci_note": interval_note(len(keys)), "block_frames": block_length(len(keys))}


def overall_report(ids_of: Mapping[str, Sequence[str]], labels: Mapping[str, Mapping[str, Groups]],
                   order: Sequence[str], resamples: int = BOOTSTRAP_RESAMPLES) -> dict:
    """Alpha over every frame at least two annotators labelled (each frame with all who labelled it)."""
    counts = []
    for k in order:
        given = [sets[k] for sets in labels.values() if k in sets]
        if len(given) >= 2:
            counts.append(frame_counts(ids_of[k], given))
    interval = bootstrap_interval(counts, resamples)
    return {"frames": len(counts), "alpha": alpha_of(counts), "alpha_ci": list(interval) if interval else None,
            "alpha_ci_note": interval_note(len(counts))}


def disagreement(labels: Sequence[Groups]) -> float | None:
    """How far apart a frame's labels are, in [0, 1]: one minus the lowest T=1 F1 between two of them
    (None with fewer than two)."""
    if len(labels) < 2:
        return None
    return 1.0 - min(frame_f1(x, y) for x, y in itertools.combinations(labels, 2))

"""What the page reports about labels, without viser: whose group is wrong (one definition for the
page, `dante render` and the live page: they are ringed), the fewest edits that fix it (who must move
and where each belongs), and a layer's scores against the labels
over the dataset and frame by frame (cached until the labels or the layer change)."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from annotators.human.edits import fewest_edits
from dante.frames import Dataset, Frame, Groups, group_of, singletons
from dante.metrics import EXACT, LENIENT, frame_f1, score


def wrong_group(ids: Sequence[str], shown: Groups | None, reference: Groups | None) -> set[str]:
    """The people whose group is wrong: their shown group is not their group in `reference` (nobody
    without both labellings). The views ring them; the fewest edits that fix it are `must_move`."""
    if shown is None or reference is None:
        return set()
    shown_of, truth_of = group_of(shown), group_of(reference)
    return {p for p in ids if frozenset(shown_of.get(p, (p,))) != frozenset(truth_of.get(p, (p,)))}


def must_move(ids: Sequence[str], shown: Groups | None, reference: Groups | None) -> set[str]:
    """The people the fewest edits from `shown` to `reference` select: who must move (nobody without
    both labellings)."""
    if shown is None or reference is None:
        return set()
    return {p for edit in fewest_edits(ids, shown, reference) for p in edit.people}


def where_each_belongs(ids: Sequence[str], movers: set[str], reference: Groups | None) -> str:
    """The fewest-edits plan: where each person who must move belongs in `reference` ("" when nobody
    must)."""
    if not movers or reference is None:
        return ""
    group, order = group_of(reference), {p: k for k, p in enumerate(ids)}
    parts = []
    for p in (p for p in ids if p in movers):
        mates = [q for q in sorted(group[p], key=order.__getitem__) if q != p]
        parts.append(f"{p} → {'with ' + ', '.join(mates) if mates else 'alone'}")
    return "Fewest edits: " + "; ".join(parts)


def f1_line(truth: Groups, detected: Groups) -> str:
    """One frame's T=1 and T=2/3 F1 as the page prints them."""
    return " · ".join(f"{name} F1 {frame_f1(truth, detected, T):.2f}"
                      for name, T in (("T=1", EXACT), ("T=2/3", LENIENT)))


class LayerScores:
    """A layer's T=1 / T=2/3 scores against the reference labels on every labelled frame, and its T=1
    F1 frame by frame, each recomputed only when the labels (`version()`) or the layer change."""

    def __init__(self, dataset: Dataset, reference: Callable[[Frame], Groups | None],
                 groups: Callable[[str, Frame], Groups | None], version: Callable[[], int],
                 trained_on: Callable[[str, Frame], bool] = lambda layer, frame: False):
        self.dataset, self.reference, self.groups, self.version = dataset, reference, groups, version
        self.trained_on = trained_on
        self._text: dict[str, tuple[int, str]] = {}  # layer -> (labels version, text)
        self._curves: dict[str, tuple[int, np.ndarray]] = {}  # layer -> (labels version, per-frame F1)

    def forget(self, layer: str) -> None:
        """The layer's annotator changed: its scores are computed again."""
        self._text.pop(layer, None)
        self._curves.pop(layer, None)

    def curve(self, layer: str) -> np.ndarray:
        """(F,) T=1 F1 of the layer against the labels per frame; NaN where either is missing."""
        version = self.version()
        cached = self._curves.get(layer)
        if cached is None or cached[0] != version:
            values = []
            for f in self.dataset.frames:
                ref, shown = self.reference(f), self.groups(layer, f)
                values.append(frame_f1(ref, shown) if ref is not None and shown is not None else np.nan)
            cached = self._curves[layer] = (version, np.array(values, dtype=np.float64))
        return cached[1]

    def text(self, layer: str) -> str:
        """The layer's scores over every labelled frame, as the page prints them."""
        version = self.version()
        cached = self._text.get(layer)
        if cached is not None and cached[0] == version:
            return cached[1]
        frames = [f for f in self.dataset.frames if self.reference(f) is not None]
        if not frames:
            return "All frames: no labels yet"
        truths = [r for f in frames if (r := self.reference(f)) is not None]
        detections = [self.groups(layer, f) or singletons(f.ids) for f in frames]
        s1, s2 = score(truths, detections, EXACT), score(truths, detections, LENIENT)
        text = (f"All {len(frames)} labelled frames: T=1 F1 **{s1.f1:.3f}** (P {s1.precision:.2f}, R {s1.recall:.2f})"
                f" · T=2/3 F1 **{s2.f1:.3f}**")
        seen = sum(self.trained_on(layer, f) for f in frames)
        if seen:
            text += (f"\n\n({seen} of these frames were seen in training or validation: not a held-out "
                     "score)")
        self._text[layer] = (version, text)
        return text

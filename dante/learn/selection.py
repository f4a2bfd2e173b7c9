"""Choices made on validation frames: the clusterer, its threshold and the temporal variant (a
Selection), and the rules that make them.

`Evidence` holds what one model predicts on some labelled frames: per-frame precision and recall rows
for every clusterer setting and temporal variant, computed once and reused by every rule and subset.
`select` makes the choices on a subset of those frames under a rule:

- "best": the highest T=1 F1 (macro, as the paper's tables);
- "1se": the default (log-odds clustering at 0.5, no temporal context) unless the best choice beats it
  by more than one bootstrap standard error of the F1 difference over frames.

`cross_fit` scores a whole selection procedure honestly on validation alone: choices made on one half
of the frames are scored on the other half and vice versa, the two halves pooled. The training
protocol (dante/crossval.py) uses it for its meta-choices.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

from dante.frames import Frame, Groups, labels_to_groups, same_group_matrix
from dante.learn.clustering import CLUSTERERS, cluster_thresholds
from dante.learn.temporal import NONE, OPTIONS, Temporal, sequence_runs, vote, window_mean
from dante.metrics import frame_precision_recall, macro_f1

Option = TypeVar("Option")  # what choose_option chooses among: any hashable key

THRESHOLDS = tuple(float(t) for t in np.round(np.arange(0.05, 0.96, 0.05), 2))
DEFAULT_CLUSTERER = ("log-odds", 0.5)
RULES = ("1se", "best")
RESAMPLES = 300  # bootstrap resamples for a standard error


@dataclass(frozen=True)
class Selection:
    method: str = DEFAULT_CLUSTERER[0]
    threshold: float = DEFAULT_CLUSTERER[1]
    temporal: Temporal = NONE

    def to_dict(self) -> dict:
        return {"method": self.method, "threshold": self.threshold, "temporal": self.temporal.to_dict()}

    @classmethod
    def from_dict(cls, d: dict) -> "Selection":
        return cls(d["method"], float(d["threshold"]), Temporal.from_dict(d.get("temporal")))

    @property
    def label(self) -> str:
        return f"{self.method} @ {self.threshold:.2f}, temporal {self.temporal.label}"


def bootstrap_se(a: np.ndarray, b: np.ndarray, resamples: int = RESAMPLES) -> float:
    """Bootstrap standard error of macro_f1(a) - macro_f1(b), per-frame rows of the same frames."""
    if len(a) == 0:
        return 0.0
    rng = np.random.default_rng(0)
    draws = rng.integers(0, len(a), (resamples, len(a)))
    return float(np.std([macro_f1(a[d]) - macro_f1(b[d]) for d in draws]))


class Evidence:
    """What one model predicts on some labelled frames (in time order), scored frame by frame.

    `order` gives each frame's place in its dataset and `breaks` the indices where a new sequence starts
    (e.g. the second half of the validation frames), so temporal windows never cross them.
    """

    def __init__(self, frames: Sequence[Frame], matrices: Sequence[np.ndarray],
                 order: Sequence[int] | np.ndarray | None = None,
                 breaks: Sequence[int] = ()):
        self.frames, self.matrices = list(frames), list(matrices)
        runs = sequence_runs(self.frames, order)
        for b in breaks:
            runs[b:] += 1
        self.runs = runs
        self.truths = [f.groups for f in self.frames]
        self._smoothed: dict[int, list[np.ndarray]] = {0: self.matrices}
        self._groups: dict[tuple, list[Groups]] = {}
        self._rows: dict[Selection, np.ndarray] = {}

    def __len__(self) -> int:
        return len(self.frames)

    def _clustered(self, window: int, method: str, threshold: float) -> list[Groups]:
        key = (window, method, threshold)
        if key not in self._groups:
            if window not in self._smoothed:
                self._smoothed[window] = window_mean(self.frames, self.matrices, self.runs, window)
            thresholds = THRESHOLDS if threshold in THRESHOLDS else (threshold,)
            per_frame = [cluster_thresholds(A, method, thresholds) for A in self._smoothed[window]]
            for k, t in enumerate(thresholds):  # every threshold at once: most of the work is shared
                self._groups[(window, method, t)] = [labels_to_groups(f.ids, labels[k])
                                                     for f, labels in zip(self.frames, per_frame)]
        return self._groups[key]

    def groups(self, s: Selection) -> list[Groups]:
        """Each frame's groups under a selection."""
        if s.temporal.kind == "none":
            return self._clustered(0, s.method, s.threshold)
        if s.temporal.kind == "mean":
            return self._clustered(s.temporal.window, s.method, s.threshold)
        together = [same_group_matrix(f.ids, g).astype(np.float64)
                    for f, g in zip(self.frames, self._clustered(0, s.method, s.threshold))]
        return vote(self.frames, window_mean(self.frames, together, self.runs, s.temporal.window))

    def rows(self, s: Selection) -> np.ndarray:
        """(F, 5) frame_precision_recall rows of the selection's groups."""
        if s not in self._rows:
            self._rows[s] = frame_precision_recall([t or () for t in self.truths], self.groups(s))
        return self._rows[s]


def _by_rule(evidence: Evidence, candidates: Sequence[Selection], default: Selection, subset: np.ndarray,
             rule: str) -> tuple[Selection, float]:
    """The candidate with the best F1 on `subset` ("best"), or the default unless that best beats it by
    more than one bootstrap standard error ("1se")."""
    if rule not in RULES:
        raise ValueError(f"unknown rule {rule!r}; expected one of {', '.join(RULES)}")
    f1 = {c: macro_f1(evidence.rows(c)[subset]) for c in candidates}
    best = max(candidates, key=lambda c: (f1[c], c == default))
    if rule == "best" or default not in f1 or best == default:
        return best, f1[best]
    se = bootstrap_se(evidence.rows(best)[subset], evidence.rows(default)[subset])
    chosen = best if f1[best] - f1[default] > se else default
    return chosen, f1[chosen]


def select(evidence: Evidence, subset: np.ndarray | None = None, rule: str = "1se",
           temporal: Sequence[Temporal] = OPTIONS) -> tuple[Selection, float]:
    """(the selection, its T=1 F1 on the subset) made on `subset` (default: every frame) under `rule`.

    First the clusterer on each frame's own affinities; then, for each averaging window, the clusterer
    on the averaged affinities; each vote window votes over the first clusterer's groups; last, the
    temporal variant, "none" being the default.
    """
    subset = np.arange(len(evidence)) if subset is None else np.asarray(subset)
    grid = [(m, t) for m in CLUSTERERS for t in THRESHOLDS]

    def clusterer(t: Temporal) -> Selection:
        return _by_rule(evidence, [Selection(m, th, t) for m, th in grid], Selection(*DEFAULT_CLUSTERER, t),
                        subset, rule)[0]

    plain = clusterer(NONE)
    variants = [plain]
    for t in temporal:
        if t.kind == "mean":
            variants.append(clusterer(t))
        elif t.kind == "vote":
            variants.append(Selection(plain.method, plain.threshold, t))
    return _by_rule(evidence, variants, plain, subset, rule)


def halves(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The first and second half of n frames in time order."""
    return np.arange(n // 2), np.arange(n // 2, n)


Procedure = Callable[[np.ndarray], tuple[Evidence, Selection]]  # frames to choose on -> (evidence, choice)


def cross_fit(n: int, procedure: Procedure) -> tuple[float, np.ndarray]:
    """(T=1 F1, rows) of a procedure on n validation frames: choices made on each half are scored on the
    other half, and the rows of both halves pooled."""
    first, second = halves(n)
    pooled = []
    for choose_on, score_on in ((first, second), (second, first)):
        evidence, choice = procedure(choose_on)
        pooled.append(evidence.rows(choice)[score_on])
    rows = np.concatenate(pooled)
    return macro_f1(rows), rows


def choose_option(options: dict[Option, str], n: int, procedures: Callable[[Option], Procedure]) -> tuple[Option, dict]:
    """The option whose procedure cross-fits best (ties: the earlier option), and every option's score."""
    scores = {option: cross_fit(n, procedures(option))[0] for option in options}
    best = max(options, key=lambda o: (scores[o], -list(options).index(o)))
    return best, {options[o]: scores[o] for o in options}

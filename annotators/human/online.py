"""The model learns while a person annotates: after every few new reviews (or when the person pauses),
the model layer is recalibrated on the reviewed frames in the background and adopted only when it needs
no more edits on reviewed frames it was not fitted on.

What is learnt is cheap and cannot forget what the network knows: a rescaling of the network's
affinities, a' = sigmoid(scale * logit(a) + shift), fitted by penalised logistic regression on the
reviewed frames' pairs (together or not), and the clusterer and threshold that need the fewest edits on
them (edits as the page counts them: annotators/human/edits.py). Each of the annotator's models (the
fold models of held-out predictions, each on its own frames) learns from the frames it annotates only.
Reviewed frames come in contiguous blocks of BLOCK; every HOLD_OUT-th block is held out. A candidate is
adopted when it needs fewer edits than the current model on the frames it was fitted on, and at least
MARGIN edits and MARGIN_SHARE fewer on the held-out blocks (a smaller gain is within what a change of
scene undoes); else it is refused and the current model stays. Fitting reads the reviewed labels only,
never a frame's own labels.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from annotators.base import Annotation, Annotator
from annotators.human.edits import fewest_edits
from annotators.human.store import ProjectLabels
from dante.frames import Dataset, Frame, Groups, same_group_matrix
from dante.learn.clustering import CLUSTERERS, cluster_groups, logit

EVERY = 20  # new reviews between two fits
BLOCK = 5  # reviewed frames per contiguous block
HOLD_OUT = 3  # every third block is held out for the gate
MOST_FRAMES = 200  # the most recent reviewed frames a fit uses (the scene moves on)
THRESHOLDS = (0.3, 0.4, 0.5, 0.6, 0.7)
L2 = 5.0  # pull of the rescaling towards the network's own affinities (scale 1, shift 0)
MARGIN, MARGIN_SHARE = 2, 0.1  # a candidate must save at least 2 edits and a tenth on the held-out blocks


@dataclass(frozen=True)
class Calibration:
    scale: float = 1.0
    shift: float = 0.0
    method: str = "log-odds"
    threshold: float = 0.5

    def affinities(self, A: np.ndarray) -> np.ndarray:
        out = 1 / (1 + np.exp(-(self.scale * logit(A) + self.shift)))
        np.fill_diagonal(out, 0.0)
        return out

    def groups(self, ids: Sequence[str], A: np.ndarray) -> Groups:
        return cluster_groups(ids, self.affinities(A), self.method, self.threshold)


class Calibrated(Annotator):
    """A model annotator whose models' affinities are rescaled and clustered anew (networks untouched);
    a model without a calibration annotates as it did."""

    has_affinities = True

    def __init__(self, base: Annotator, base_annotation: Callable[[Frame], Annotation | None],
                 calibrations: dict[str, Calibration], version: int):
        self.base, self.base_annotation, self.calibrations, self.version = base, base_annotation, calibrations, version
        self.name = base.name

    def annotate(self, frame: Frame) -> Annotation | None:
        a = self.base_annotation(frame)
        c = self.calibrations.get(self.base.model_key(frame))
        if c is None or a is None or a.affinities is None or frame.n < 2:
            return a
        A = c.affinities(a.affinities)
        return Annotation(cluster_groups(frame.ids, A, c.method, c.threshold), A)

    def model_key(self, frame: Frame) -> str:
        return self.base.model_key(frame)

    def trained_on(self, frame: Frame) -> bool:
        return self.base.trained_on(frame)

    def digest(self) -> str | None:
        base = self.base.digest()
        if base is None:
            return None
        return hashlib.sha256(f"{base}|{sorted(self.calibrations.items())}".encode()).hexdigest()


@dataclass
class Fit:
    """One fit and the gate's evidence: edits of the current model and of the candidate."""

    candidate: Calibration
    model: str  # which of the annotator's models it calibrates
    train_frames: int
    held_out_frames: int
    edits_before: tuple[int, int]  # (fitted on, held out)
    edits_after: tuple[int, int]

    @property
    def adopted(self) -> bool:
        (fit, held), (fit_now, held_now) = self.edits_after, self.edits_before
        return fit < fit_now and held <= held_now - max(MARGIN, MARGIN_SHARE * held_now)


class OnlineLearner:
    """Recalibrates a dataset's model layer from the frames a person reviews."""

    def __init__(self, dataset: Dataset, store: ProjectLabels, base: Annotator,
                 base_annotation: Callable[[Frame], Annotation | None], every: int = EVERY):
        self.dataset, self.store, self.base, self.base_annotation = dataset, store, base, base_annotation
        self.every = every
        self.fitted_at = 0  # reviewed frames at the last fit
        self.history: list[Fit] = []
        self.current: dict[str, Calibration] = {}  # model key -> its adopted calibration (none: as it came)

    def due(self, pausing: bool = False) -> bool:
        """Enough new reviews for a fit (when the person pauses: any new ones)."""
        new = len(self.store.reviewed_keys()) - self.fitted_at
        return new >= (1 if pausing else self.every) and len(self.store.reviewed_keys()) >= BLOCK * HOLD_OUT

    def _reviewed(self) -> list[Row]:
        out = []
        for key in self.store.reviewed_keys():
            frame = self.dataset.frames[self.dataset.index_of(key)]
            a = self.base_annotation(frame)
            labels = self.store.correction(key)
            if a is not None and a.affinities is not None and frame.n >= 2 and labels is not None:
                out.append(Row(frame, labels, a.affinities, a.groups))
        return out

    def fit(self) -> Fit | None:
        """Fit a candidate for the model of the latest reviewed frame on the frames that model annotates,
        and judge it; the caller adopts the learner's annotator when `adopted`."""
        self.fitted_at = len(self.store.reviewed_keys())
        rows = self._reviewed()
        if not rows:
            return None
        model = self.base.model_key(rows[-1].frame)
        rows = [r for r in rows if self.base.model_key(r.frame) == model][-MOST_FRAMES:]
        if len(rows) < BLOCK * HOLD_OUT:
            return None
        held = [r for k, r in enumerate(rows) if (k // BLOCK) % HOLD_OUT == HOLD_OUT - 1]
        train = [r for k, r in enumerate(rows) if (k // BLOCK) % HOLD_OUT != HOLD_OUT - 1]
        scale, shift = rescaling(train)
        candidates = [Calibration(scale, shift, m, t) for m in CLUSTERERS for t in THRESHOLDS]
        current = self.current.get(model)
        chosen = min(candidates, key=lambda c: (edits(train, c), c != current))
        fit = Fit(chosen, model, len(train), len(held), (edits(train, current), edits(held, current)),
                  (edits(train, chosen), edits(held, chosen)))
        self.history.append(fit)
        if fit.adopted:
            self.current = {**self.current, model: chosen}
        return fit

    def annotator(self) -> Annotator:
        """The model layer with the adopted calibration (the network as it came until one is adopted)."""
        if not self.current:
            return self.base
        return Calibrated(self.base, self.base_annotation, dict(self.current), len(self.history))


@dataclass(frozen=True)
class Row:
    """A reviewed frame: its labels, the network's affinities and its own groups."""

    frame: Frame
    labels: Groups
    affinities: np.ndarray
    base_groups: Groups


def edits(rows: Sequence[Row], c: Calibration | None) -> int:
    """Edits the model's groups need to reach the reviewed labels: calibrated by `c`, or as the network's
    own clusterer makes them (None)."""
    return sum(len(fewest_edits(r.frame.ids, r.base_groups if c is None else c.groups(r.frame.ids, r.affinities),
                                r.labels)) for r in rows)


def rescaling(rows: Sequence[Row]) -> tuple[float, float]:
    """(scale, shift) of logit(a) that best predict "together" on the rows' pairs, pulled towards (1, 0)."""
    xs, ys = [], []
    for r in rows:
        i, j = np.triu_indices(r.frame.n, 1)
        xs.append(logit(r.affinities[i, j]))
        ys.append(same_group_matrix(r.frame.ids, r.labels)[i, j].astype(float))
    x, y = np.concatenate(xs), np.concatenate(ys)
    X = np.c_[x, np.ones_like(x)]
    prior = np.array([1.0, 0.0])
    w = prior.copy()
    for _ in range(25):  # Newton steps on the penalised log-likelihood
        p = 1 / (1 + np.exp(-np.clip(X @ w, -30, 30)))
        gradient = X.T @ (p - y) + L2 * (w - prior)
        hessian = (X * (p * (1 - p))[:, None]).T @ X + L2 * np.eye(2)
        step = np.linalg.solve(hessian, gradient)
        w = w - step
        if np.abs(step).max() < 1e-6:
            break
    return float(w[0]), float(w[1])

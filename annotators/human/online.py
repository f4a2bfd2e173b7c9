"""The model learns while a person annotates: after every few new reviews (or when the person pauses), new
candidates for the model layer are fitted on the reviewed frames in the background, and each is judged
prequentially: on every frame the person reviews after it was fitted, the edits its suggestion would have
needed are counted beside the edits of the suggestion of the model in use, both with weights fixed before
that review. Where the frame directly follows a reviewed one and labels are carried (a Suggester given),
the suggestion is what the carrying rule makes of the frame before's labels with that model (so a model
that only differs where carrying is right saves nothing), or the model's own groups taken with one key
(D) where those need fewer edits; elsewhere it is the model's groups from the frame alone. After
PREQUENTIAL such frames a candidate that needed fewer edits is adopted, else it is refused; the model it
replaced is then judged against it the same way, and takes its place back where it needs fewer edits (the
adopted one is dropped). Unreviewed frames are annotated by the adopted model.

Two kinds of candidate, for the model of the latest reviewed frame (each of the annotator's models, the
fold models of held-out predictions, learns from the frames it annotates only):
- a calibration, cheap and unable to forget what the network knows: a rescaling of the network's
  affinities, a' = sigmoid(scale * logit(a) + shift), fitted by penalised logistic regression on the
  reviewed frames' pairs (together or not), with the clusterer and threshold that need the fewest edits
  on them (edits as the page counts them: annotators/human/edits.py);
- a network: the model's networks retrained on the reviewed frames in the ways of NETWORK_WAYS, the
  validation blocks of those frames choosing (annotators/human/retraining.py's train_ways, at most
  NETWORK_EPOCHS epochs), where the layer is a DANTE model and at least 18 frames were reviewed.
Fitting reads the reviewed labels only, never a frame's own labels.
"""

from __future__ import annotations

import hashlib
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from annotators.base import Annotation, Annotator
from annotators.human.edits import fewest_edits
from annotators.human.labels import ProjectLabels
from dante.frames import Dataset, Frame, Groups, same_group_matrix
from dante.learn.clustering import CLUSTERERS, cluster_groups, logit

if TYPE_CHECKING:
    from annotators.human.suggestions import Suggester

EVERY = 20  # new reviews between two fits
PREQUENTIAL = 10  # reviewed frames a candidate is judged on before it is adopted or refused
MOST_FRAMES = 200  # the most recent reviewed frames a fit uses (the scene moves on)
LEAST_FRAMES = 10  # reviewed frames of a model before it is calibrated
THRESHOLDS = (0.3, 0.4, 0.5, 0.6, 0.7)
L2 = 5.0  # pull of the rescaling towards the network's own affinities (scale 1, shift 0)
NETWORK_EPOCHS = 5  # the most epochs of a network candidate (a retrain takes seconds, not minutes)
CALIBRATION = "calibration"
NETWORK_WAYS = ("fine-tune", "last layers", "from scratch")  # retraining.py's ways without old data to load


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


class Learnt(Annotator):
    """A model annotator whose models are replaced where the learner adopted something: a calibration
    (the network's affinities rescaled and clustered anew) or a retrained network; a model without either
    annotates as it did."""

    has_affinities = True

    def __init__(self, base: Annotator, base_annotation: Callable[[Frame], Annotation | None],
                 adopted: dict[str, object], version: int):
        self.base, self.base_annotation, self.adopted, self.version = base, base_annotation, adopted, version
        self.name = base.name

    def annotate(self, frame: Frame) -> Annotation | None:
        return annotate_with(self.adopted.get(self.base.model_key(frame)), frame, self.base_annotation)

    def model_key(self, frame: Frame) -> str:
        return self.base.model_key(frame)

    def trained_on(self, frame: Frame) -> bool:
        return self.base.trained_on(frame)

    def digest(self) -> str | None:
        base = self.base.digest()
        if base is None:
            return None
        parts = sorted(f"{k}:{v if isinstance(v, Calibration) else v.digest()}"  # type: ignore[attr-defined]
                       for k, v in self.adopted.items())
        return hashlib.sha256(f"{base}|{parts}".encode()).hexdigest()


def annotate_with(learnt, frame: Frame, base_annotation: Callable[[Frame], Annotation | None]) -> Annotation | None:
    """A frame's annotation under what was learnt for its model (None: the model as it came)."""
    if learnt is None or frame.n < 2:
        return base_annotation(frame)
    if isinstance(learnt, Calibration):
        a = base_annotation(frame)
        if a is None or a.affinities is None:
            return a
        A = learnt.affinities(a.affinities)
        return Annotation(cluster_groups(frame.ids, A, learnt.method, learnt.threshold), A)
    A = learnt.affinity_matrix(frame)  # a retrained DanteModel
    return Annotation(learnt.groups(frame, A), A)


@dataclass
class Candidate:
    """One fit and its prequential evidence: edits of the model in use and of the candidate on the frames
    reviewed after the fit."""

    kind: str  # CALIBRATION, or the way a network was retrained (retraining.py's CHOICES)
    model: str  # which of the annotator's models it would replace
    learnt: object  # a Calibration or a DanteModel; None: the model as it came (judged to take its place back)
    fitted_on: frozenset[str]  # the reviewed frames it learnt from
    edits_current: int = 0
    edits_candidate: int = 0
    judged: int = 0
    verdict: str = "pending"  # pending, adopted, refused, dropped (adopted, then replaced back)
    reverts: bool = False  # the model an adopted candidate replaced, judged to take its place back

    @property
    def adopted(self) -> bool:
        return self.verdict in ("adopted", "dropped")

    def line(self) -> str:
        return (f"{self.kind} of {self.model}: {self.verdict} ({self.edits_current} → {self.edits_candidate} edits on "
                f"{self.judged} frames reviewed after it)")


class OnlineLearner:
    """Learns a dataset's model layer from the frames a person reviews: fits candidates, judges them on the
    reviews that follow, adopts and drops them."""

    def __init__(self, dataset: Dataset, store: ProjectLabels, base: Annotator,
                 base_annotation: Callable[[Frame], Annotation | None], every: int = EVERY,
                 networks: bool = True, suggester: Suggester | None = None):
        self.dataset, self.store, self.base, self.base_annotation = dataset, store, base, base_annotation
        self.suggester = suggester  # the page's carrying rules (None: nothing is carried, the model is shown)
        self.every, self.networks = every, networks and base.family is not None
        self.fitted_at = 0  # reviewed frames at the last fit
        self.history: list[Candidate] = []
        self.pending: list[Candidate] = []
        self.current: dict[str, object] = {}  # model key -> what is adopted for it (none: as it came)
        self.judged: set[str] = set()  # reviewed frames already counted for the pending candidates
        self.version = 0
        self.lock = threading.RLock()

    def due(self, pausing: bool = False) -> bool:
        """Enough new reviews for a fit (when the person pauses: any new ones)."""
        new = len(self.store.reviewed_keys()) - self.fitted_at
        return new >= (1 if pausing else self.every) and len(self.store.reviewed_keys()) >= LEAST_FRAMES

    def _reviewed(self, keys: Sequence[str]) -> list[Row]:
        out = []
        for key in keys:
            k = self.dataset.index_of(key)
            frame = self.dataset.frames[k]
            a = self.base_annotation(frame)
            labels = self.store.correction(key)
            if a is not None and a.affinities is not None and frame.n >= 2 and labels is not None:
                out.append(Row(frame, labels, a.affinities, a.groups, self._before(k)))
        return out

    def _before(self, k: int) -> tuple[Frame, Groups] | None:
        """The frame before frame k and its reviewed labels, where labels carry into k from them."""
        if self.suggester is None or not self.suggester.follows(k):
            return None
        previous = self.dataset.frames[k - 1]
        labels = self.store.correction(previous.key)
        return (previous, labels) if labels is not None else None

    def fit(self, should_stop: Callable[[], bool] | None = None) -> list[Candidate]:
        """New candidates for the model of the latest reviewed frame, from the frames that model annotates;
        they wait for the reviews that follow (`observe`)."""
        reviewed = self.store.reviewed_keys()
        self.fitted_at = len(reviewed)
        rows = self._reviewed(reviewed)
        if not rows:
            return []
        model = self.base.model_key(rows[-1].frame)
        rows = [r for r in rows if self.base.model_key(r.frame) == model][-MOST_FRAMES:]
        if len(rows) < LEAST_FRAMES:
            return []
        seen = frozenset(r.frame.key for r in rows)
        scale, shift = rescaling(rows)
        options = [Calibration(scale, shift, m, t) for m in CLUSTERERS for t in THRESHOLDS]
        chosen = min(options, key=lambda c: edits(rows, c))
        made = [Candidate(CALIBRATION, model, chosen, seen)]
        network = self._network(rows, model, should_stop) if self.networks else None
        if network is not None:
            made.append(Candidate(network[0], model, network[1], seen))
        with self.lock:
            self.pending = [c for c in self.pending if c.model != model] + made  # the newer evidence wins
            self.history.extend(made)
        return made

    def _network(self, rows: Sequence[Row], model: str, should_stop) -> tuple[str, object] | None:
        """The model's networks retrained on the rows (validation blocks of them choosing the way)."""
        from annotators.human.retraining import LEARNING_RATE, RetrainSplit, train_ways
        from dante.errors import InputError
        from dante.learn.config import TrainConfig

        family = self.base.family
        assert family is not None
        start = self.current.get(model)
        if not hasattr(start, "members"):  # a calibration or nothing adopted: from the network as it came
            start = family.models.get(model) or family.all
        frames = [r.frame.with_groups(r.labels) for r in rows]
        try:
            split = RetrainSplit.of_frames(frames, {f.key for f in frames})
        except InputError:
            return None
        cfg = TrainConfig(epochs=NETWORK_EPOCHS, patience=3, lr=LEARNING_RATE)
        trained = train_ways(split, start, NETWORK_WAYS, cfg, should_stop=should_stop)  # type: ignore[arg-type]
        return trained.chosen, trained.model

    def observe(self) -> bool:
        """Count the frames reviewed since the last call for every pending candidate; adopt, refuse or drop
        those judged on PREQUENTIAL frames. True when what annotates changed."""
        with self.lock:
            new = [k for k in self.store.reviewed_keys() if k not in self.judged]
            self.judged.update(new)
            changed = False
            for row in self._reviewed(new):
                key = self.base.model_key(row.frame)
                judging = [c for c in self.pending if c.model == key and row.frame.key not in c.fitted_on]
                if not judging:
                    continue
                current = self._edits(self.current.get(key), row)  # an adoption below settles the rest
                for c in judging:
                    if c not in self.pending:  # settled by another's verdict on this very frame
                        continue
                    c.edits_current += current
                    c.edits_candidate += self._edits(c.learnt, row)
                    c.judged += 1
                    if c.judged >= PREQUENTIAL:
                        changed |= self._decide(c)
            return changed

    def _edits(self, learnt, row: Row) -> int:
        """Edits from what `learnt` (None: the model as it came) would have suggested on a reviewed frame."""
        a = annotate_with(learnt, row.frame, lambda _f: Annotation(row.base_groups, row.affinities))

        def model(frame: Frame) -> Annotation | None:  # the rule asks for this frame again: not run twice
            return a if frame.key == row.frame.key else annotate_with(learnt, frame, self.base_annotation)

        alone = len(fewest_edits(row.frame.ids, a.groups if a is not None else row.base_groups, row.labels))
        if row.before is None or self.suggester is None:
            return alone
        previous, labels = row.before
        shown = self.suggester.propose(self.suggester.rule_for(row.frame), previous, labels, row.frame, model)
        return min(len(fewest_edits(row.frame.ids, shown, row.labels)), 1 + alone)  # 1: the D key

    def _decide(self, c: Candidate) -> bool:
        self.pending.remove(c)
        if c.edits_candidate >= c.edits_current:
            if c.verdict == "pending":
                c.verdict = "refused"
            return False
        if c.reverts:  # the model replaced earlier takes its place back
            for old in self.history:
                if old.model == c.model and old.verdict == "adopted" and old.learnt is self.current.get(c.model):
                    old.verdict = "dropped"
        c.verdict = "adopted"
        replaced = self.current.get(c.model)
        self.current = {**{k: v for k, v in self.current.items() if k != c.model},
                        **({c.model: c.learnt} if c.learnt is not None else {})}
        self.version += 1
        for p in self.pending:
            if p.model == c.model and p.verdict == "pending":
                p.verdict = "refused"  # judged against a model no longer in use
        self.pending = [p for p in self.pending if p.model != c.model]
        if not c.reverts:
            self.pending.append(Candidate("the model before", c.model, replaced, c.fitted_on, reverts=True))
        return True

    def annotator(self) -> Annotator:
        """The model layer with what is adopted (the models as they came until something is)."""
        with self.lock:
            if not self.current:
                return self.base
            return Learnt(self.base, self.base_annotation, dict(self.current), self.version)


@dataclass(frozen=True)
class Row:
    """A reviewed frame: its labels, the network's affinities and its own groups."""

    frame: Frame
    labels: Groups
    affinities: np.ndarray
    base_groups: Groups
    before: tuple[Frame, Groups] | None = None  # the frame before and its reviewed labels, where they carry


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

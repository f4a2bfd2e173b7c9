"""Suggested labels: what an annotator starts from on each frame.

A frame's suggestion is its reviewed labels; else the labels carried forward to it from the last frame
reviewed before it; else the labels the frame came with; else the model's prediction. Rules carry labels
from one frame to the next:

- ``labels``: on a frame that came with labels, those labels, nothing carried (only such frames have it);
- ``carry``: the same groups (people who left dropped, newcomers alone);
- ``model``: the model's prediction, nothing carried;
- ``combiner``: for each pair of people, the chance they are together given whether they were together
  in the previous frame, the model's affinity and groups now and then (and whether the model was right
  then), and how far they and their distance moved: a logistic regression refit from the user's own
  reviewed frames. It carries the labels where the scene holds still and follows the model where it
  changes, as far as the model has earned it;
- ``transition``: the transition model's groups given the frame before's labels (where the page has
  one: annotators/transition_suggestions.py), trained offline on consecutive frames to carry where
  nothing changed and to make the change where something did.

Which rule carries is learnt from the user as they go: after each review, every rule's suggestion for
that frame (from the frame before it, when that was reviewed too) is scored by the fewest edits it
would have needed; the rule with the fewest edits over the last `window` such frames carries (ties in
the order above). Frames that came with labels have a rule of their own, learnt on such frames only, and
`labels` starts first there: a correction carries into them only once carrying has needed fewer edits
than their own labels. A reviewed frame's labels are carried forward up to `MAX_CARRY` frames, until the
next reviewed frame, a frame whose rule does not carry, or a break in the sequence.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from annotators.base import Annotation
from annotators.human.edits import fewest_edits
from annotators.human.labels import ProjectLabels
from dante.frames import Dataset, Frame, Groups, canonical_groups, same_group_matrix
from dante.learn.clustering import cluster_groups, logit
from dante.learn.temporal import sequence_runs

if TYPE_CHECKING:
    from annotators.transition_suggestions import TransitionSuggestions

RULES = ("carry", "model", "combiner")  # on frames without labels of their own
LABELLED_RULES = ("labels", *RULES)  # on frames that came with labels: theirs first
TRANSITION = "transition"  # the rule after those, where the page has a transition model
WINDOW = 20  # reviewed frames over which the rules are compared
MAX_CARRY = 60  # frames a review carries forward at most
REFIT_EVERY = 10  # reviewed frames between two fits of the combiner
PRIOR_CARRY = 6.0  # the combiner's weight on "together before" until the user's frames say otherwise
L2 = 10.0  # its pull towards that prior


def carried(labels: Groups, frame: Frame) -> Groups:
    """The same groups in the next frame: people who left dropped, newcomers alone."""
    here = set(frame.ids)
    kept = [[p for p in g if p in here] for g in labels]
    known = {p for g in labels for p in g}
    return canonical_groups(frame.ids, [g for g in kept if g] + [[p] for p in frame.ids if p not in known])


def pair_features(previous: Frame, labels: Groups, before: Annotation, frame: Frame,
                  now: Annotation) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]] | None:
    """(P, 12) features of the pairs present in both frames, and their indices in `frame`."""
    place = {p: k for k, p in enumerate(previous.ids)}
    pairs = [(i, j, place[p], place[q]) for i, p in enumerate(frame.ids) for j, q in enumerate(frame.ids)
             if i < j and p in place and q in place]
    if not pairs:
        return None
    i, j, a, b = map(np.array, zip(*pairs))
    together = same_group_matrix(previous.ids, labels)[a, b] * 2.0 - 1
    model_now = same_group_matrix(frame.ids, now.groups)[i, j] * 2.0 - 1
    model_then = same_group_matrix(previous.ids, before.groups)[a, b] * 2.0 - 1
    affinity = now.affinities[i, j] if now.affinities is not None else (model_now + 1) / 2
    right = (model_then == together).astype(float)
    changed = (model_now != model_then) * model_now
    distance_now = np.linalg.norm(frame.positions[i] - frame.positions[j], axis=1)
    distance_then = np.linalg.norm(previous.positions[a] - previous.positions[b], axis=1)
    moved = np.maximum(np.linalg.norm(frame.positions[i] - previous.positions[a], axis=1),
                       np.linalg.norm(frame.positions[j] - previous.positions[b], axis=1))
    spread = distance_now - distance_then
    confidence = logit(affinity, clip=1e-4)  # the combiner's prior weights were set at this clipping
    X = np.c_[np.ones(len(i)), together, confidence, model_now, model_now * right, changed, changed * right,
              spread, together * spread, moved, together * moved, np.minimum(distance_now, 4.0)]
    return X, (i, j)


class Combiner:
    """Logistic regression of "together now" on pair_features, with a prior that carries the labels."""

    def __init__(self):
        self.prior = np.zeros(12)
        self.prior[1] = PRIOR_CARRY
        self.weights = self.prior.copy()

    def groups(self, previous: Frame, labels: Groups, before: Annotation, frame: Frame, now: Annotation) -> Groups:
        found = pair_features(previous, labels, before, frame, now)
        A = now.affinities.copy() if now.affinities is not None else np.full((frame.n, frame.n), 0.5)
        if found is not None:
            X, (i, j) = found
            A[i, j] = A[j, i] = 1 / (1 + np.exp(-np.clip(X @ self.weights, -30, 30)))
        return cluster_groups(frame.ids, A, "log-odds", 0.5)

    def _loss(self, X, y, w) -> float:
        z = X @ w
        return float(np.sum(np.logaddexp(0, z) - y * z) + 0.5 * L2 * np.sum((w - self.prior) ** 2))

    def fit(self, X: np.ndarray, y: np.ndarray) -> None:
        """Damped Newton steps on the penalised log-likelihood."""
        w = self.weights.copy()
        loss = self._loss(X, y, w)
        for _ in range(30):
            p = 1 / (1 + np.exp(-np.clip(X @ w, -30, 30)))
            gradient = X.T @ (p - y) + L2 * (w - self.prior)
            hessian = (X * (p * (1 - p))[:, None]).T @ X + L2 * np.eye(len(w))
            step, t = np.linalg.solve(hessian, gradient), 1.0
            while t > 1e-4 and self._loss(X, y, w - t * step) > loss:
                t /= 2
            new = self._loss(X, y, w - t * step)
            w = w - t * step
            if loss - new < 1e-6:
                break
            loss = new
        self.weights = w


class Suggester:
    """Suggestions for the frames of a dataset from a model (frame -> Annotation) and the user's labels."""

    def __init__(self, dataset: Dataset, store: ProjectLabels, model: Callable[[Frame], Annotation | None],
                 window: int = WINDOW, transition: TransitionSuggestions | None = None):
        self.dataset, self.store, self.model, self.window = dataset, store, model, window
        self.transition = transition
        extra = (TRANSITION,) if transition is not None else ()
        self.rules, self.labelled_rules = RULES + extra, LABELLED_RULES + extra
        self.runs = sequence_runs(dataset.frames)
        self.combiner = Combiner()
        self.lock = threading.RLock()  # a leaf: nothing else (the store's lock above all) is taken under it
        self.evidence: dict[str, tuple[int, dict[str, int]]] = {}  # frame key -> (action, edits of each rule)
        self.labelled = {f.key for f in dataset.frames if f.groups is not None}  # frames with labels of their own
        self.examples: dict[str, tuple[np.ndarray, np.ndarray]] = {}  # frame key -> the combiner's (X, y)
        self._fitted = 0

    # -- what is shown ----------------------------------------------------------------------------

    def suggestion(self, frame: Frame) -> Groups | None:
        entry = self.store.entry(frame.key)
        if entry is not None:
            return entry.groups
        predicted = self.model(frame)
        return predicted.groups if predicted is not None else None

    def rule(self, labelled: bool = False) -> str:
        """The rule with the fewest edits over the last `window` reviewed frames that had a reviewed
        frame before them: among frames that came with labels (`labelled`), else among all."""
        rules = self.labelled_rules if labelled else self.rules
        with self.lock:
            seen = [e for key, e in self.evidence.items() if not labelled or key in self.labelled]
        recent = sorted(seen, key=lambda e: e[0])[-self.window:]
        return min(rules, key=lambda r: (sum(e[1][r] for e in recent), rules.index(r)))

    def rule_for(self, frame: Frame) -> str:
        return self.rule(frame.groups is not None)

    def follow(self, previous: Frame, labels: Groups, frame: Frame) -> Groups:
        """What `frame` suggests when the frame before it has `labels` (reviewed, or accepted while they
        play): its reviewed labels, else what its rule makes of them."""
        reviewed = self.store.correction(frame.key)
        return reviewed if reviewed is not None else self.propose(self.rule_for(frame), previous, labels, frame)

    def propose(self, rule: str, previous: Frame, labels: Groups, frame: Frame,
                model: Callable[[Frame], Annotation | None] | None = None) -> Groups:
        """The labels `rule` carries from `labels` at the frame before to `frame` (with `model`'s
        annotations in place of the model layer's: a candidate the learner judges)."""
        model = model or self.model
        if rule == "labels" and frame.groups is not None:
            return frame.groups
        if rule in ("carry", "labels"):  # no model needed (on a crowd of thousands it takes seconds)
            return carried(labels, frame)
        if rule == TRANSITION and self.transition is not None:
            return self.transition.annotate(previous, labels, frame).groups
        now = model(frame)
        if now is None:
            return carried(labels, frame)
        if rule == "model":
            return now.groups
        before = model(previous)
        return self.combiner.groups(previous, labels, before, frame, now) if before is not None else now.groups

    # -- learning from reviews --------------------------------------------------------------------

    def follows(self, index: int) -> bool:
        """True when frame `index` directly follows a frame of the same run."""
        return index > 0 and self.runs[index] == self.runs[index - 1]

    def learn(self, index: int) -> None:
        """Score the rules on the transitions into and out of frame `index` where both ends are reviewed
        (or forget them where one no longer is)."""
        for k in (index, index + 1):
            if 0 <= k < len(self.dataset) and self.follows(k):
                self._transition(k)
        with self.lock:
            if len(self.examples) - self._fitted >= REFIT_EVERY:
                X = np.concatenate([x for x, _ in self.examples.values()])
                y = np.concatenate([y for _, y in self.examples.values()])
                self.combiner.fit(X, y)
                self._fitted = len(self.examples)

    def _transition(self, k: int) -> None:
        previous, frame = self.dataset.frames[k - 1], self.dataset.frames[k]
        before, after = self.store.correction(previous.key), self.store.correction(frame.key)
        with self.lock:
            self.evidence.pop(frame.key, None)
            self.examples.pop(frame.key, None)
        if before is None or after is None:
            return
        rules = self.labelled_rules if frame.groups is not None else self.rules
        edits = {r: len(fewest_edits(frame.ids, self.propose(r, previous, before, frame), after)) for r in rules}
        if self.transition is not None:
            self.transition.observe(previous, before, frame, after)  # it learns from the reviews too
        then, now = self.model(previous), self.model(frame)
        found = pair_features(previous, before, then, frame, now) if then is not None and now is not None else None
        action = self.store.action_of(frame.key)  # read before taking this lock: never the store's under it
        with self.lock:
            self.evidence[frame.key] = (action, edits)
            if found is not None:
                X, (i, j) = found
                self.examples[frame.key] = (X, same_group_matrix(frame.ids, after)[i, j].astype(float))

    # -- carrying forward -------------------------------------------------------------------------

    def carried_from(self, index: int, groups: Groups) -> tuple[list[tuple[str, Groups]], list[str]]:
        """What labels `groups`, reviewed at frame `index`, carry to the frames after it: (key, labels)
        of each frame reached, and the keys of the frames after those, up to the next reviewed one,
        whose carried labels (from earlier actions) no longer hold."""
        frames, rules = self.dataset.frames, {False: self.rule(False), True: self.rule(True)}
        labels = groups
        carry: list[tuple[str, Groups]] = []
        stale: list[str] = []
        for k in range(index + 1, len(frames)):
            if self.runs[k] != self.runs[index] or self.store.is_reviewed(frames[k].key):
                break
            rule = rules[frames[k].groups is not None]
            if rule not in ("model", "labels") and len(carry) < MAX_CARRY and not stale:
                labels = self.propose(rule, frames[k - 1], labels, frames[k])
                carry.append((frames[k].key, labels))
            else:
                stale.append(frames[k].key)
        return carry, stale

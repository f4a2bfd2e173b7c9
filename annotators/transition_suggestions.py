"""The transition model (dante/learn/transition.py) as the page uses it: a frame's groups, and each
pair's chance of being together, given the labels of the frame before it (reviewed, or accepted while
playback plays). For data a family was trained on, each frame is read by the fold model that held it
out (as the DANTE layer does); for other data, by the family's all.pt. Used by the suggestion rules
(annotators/human/suggestions.py: the ``transition`` rule), the automatic pause of accept and play
(app/logic/playback.py) and the page's edges.

It learns while the person annotates, as the DANTE layer's calibration does (annotators/human/online.py):
every reviewed frame that follows a reviewed one is an example (the frame, the labels before it, the
labels given); after every EVERY new examples a candidate decision bias (the one lever validation set
offline: the log-odds a change must beat) is chosen among the current one's neighbours by the edits it
would have needed on the last MOST examples, then judged prequentially on the next PREQUENTIAL examples
against the bias in use and adopted only where it needed fewer edits.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from pathlib import Path

from annotators.base import Annotation
from annotators.human.edits import fewest_edits
from dante.errors import MissingFileError
from dante.frames import Dataset, Frame, Groups
from dante.learn.transition_cv import TransitionFamily

KEEP = 4096  # (frame, labels before) answers kept: playback asks for each frame again as it passes
EVERY, PREQUENTIAL, MOST = 20, 10, 100  # examples between fits; a candidate is judged on; a fit reads
STEPS = (-1.0, -0.5, -0.25, 0.25, 0.5, 1.0)  # a candidate bias is the one in use moved by one of these

Example = tuple[Frame, Groups, Frame, Groups]  # (frame before, its labels, the frame, the labels given)


class TransitionSuggestions:
    def __init__(self, dataset: Dataset, family: TransitionFamily):
        self.family, self._dataset = family, dataset
        self.held_out = family.trained_on(dataset.digest())
        self._answers: OrderedDict[tuple, Annotation] = OrderedDict()
        self._lock = threading.Lock()
        self.bias: float | None = None  # the decision bias in use where learnt (None: each model's own)
        self.examples: OrderedDict[str, Example] = OrderedDict()  # frame key -> its latest review, oldest first
        self.observed = 0  # reviews observed (a frame reviewed again counts again)
        self.candidate: float | None = None  # a bias being judged, and its edits and the one in use's since
        self.judged = [0, 0, 0]  # examples judged, edits of the candidate, edits of the bias in use
        self.history: list[tuple[float, bool]] = []  # each candidate judged: its bias, adopted

    @classmethod
    def for_dataset(cls, dataset: Dataset, folder: str | Path | None = None) -> TransitionSuggestions | None:
        """The shipped family for this data (the demo's for data it has none for), or `folder`'s; None
        where there is none."""
        from dante.data import registry
        from dante.resources import shipped_transition

        path = Path(folder) if folder else shipped_transition(
            dataset.name if dataset.name in registry.registered() else None)
        try:
            return cls(dataset, TransitionFamily(path))
        except MissingFileError:
            return None

    def fresh(self) -> TransitionSuggestions:
        """The same models with nothing learnt yet (a new annotation session's)."""
        return TransitionSuggestions(self._dataset, self.family)

    def annotate(self, previous: Frame, labels: Groups, frame: Frame) -> Annotation:
        """`frame`'s groups and (N, N) pair chances given that `previous` holds `labels`."""
        key = (frame.key, previous.key, labels)
        with self._lock:
            if key in self._answers:
                self._answers.move_to_end(key)
                return self._answers[key]
        model = self.family.model_for(frame.key, self.held_out)
        chances = model.chances(frame, previous, labels, 1)
        answer = Annotation(model.decoded(frame, labels, chances, self.bias), chances)
        with self._lock:
            self._answers[key] = answer
            while len(self._answers) > KEEP:
                self._answers.popitem(last=False)
        return answer

    # -- learning while annotating ----------------------------------------------------------------

    def _edits(self, example: Example, bias: float | None) -> int:
        previous, labels, frame, given = example
        model = self.family.model_for(frame.key, self.held_out)
        chances = self.annotate(previous, labels, frame).affinities
        assert chances is not None
        return len(fewest_edits(frame.ids, model.decoded(frame, labels, chances, bias), given))

    def _bias_of(self, frame: Frame) -> float:
        return self.bias if self.bias is not None else self.family.model_for(frame.key, self.held_out).bias

    def observe(self, previous: Frame, labels: Groups, frame: Frame, given: Groups) -> None:
        """A reviewed frame after a reviewed one: judge the candidate on it, and fit a new one when due."""
        example = (previous, labels, frame, given)
        if self.candidate is not None:
            self.judged[0] += 1
            self.judged[1] += self._edits(example, self.candidate)
            self.judged[2] += self._edits(example, self.bias)
            if self.judged[0] >= PREQUENTIAL:
                adopted = self.judged[1] < self.judged[2]
                self.history.append((self.candidate, adopted))
                if adopted:
                    self.bias = self.candidate
                    with self._lock:
                        self._answers.clear()
                self.candidate, self.judged = None, [0, 0, 0]
        self.examples.pop(frame.key, None)
        self.examples[frame.key] = example
        self.observed += 1
        if self.candidate is None and self.observed % EVERY == 0:
            self.candidate = self._fit()

    def _fit(self) -> float | None:
        """The neighbour of the bias in use that needs the fewest edits on the last MOST examples (None:
        none needs fewer than the bias in use)."""
        recent = list(self.examples.values())[-MOST:]
        now = self._bias_of(recent[-1][2])
        cost = {b: sum(self._edits(e, b) for e in recent) for b in (now + d for d in STEPS)}
        best = min(cost, key=lambda b: (cost[b], abs(b - now)))
        return best if cost[best] < sum(self._edits(e, self.bias) for e in recent) else None

    def describe(self) -> str:
        return f"{self.family.folder} ({'held-out fold models' if self.held_out else 'all.pt'})"

"""The transition model (dante/learn/transition.py) as the page uses it: a frame's groups, and each
pair's chance of being together, given the labels of the frame before it (reviewed, or accepted while
playback plays). For data a family was trained on, each frame is read by the fold model that held it
out (as the DANTE layer does); for other data, by the family's all.pt. Used by the suggestion rules
(annotators/human/suggestions.py: the ``transition`` rule), the automatic pause of accept and play
(app/logic/playback.py) and the page's edges.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from pathlib import Path

from annotators.base import Annotation
from dante.errors import MissingFileError
from dante.frames import Dataset, Frame, Groups
from dante.learn.transition_cv import TransitionFamily

KEEP = 4096  # (frame, labels before) answers kept: playback asks for each frame again as it passes


class TransitionSuggestions:
    def __init__(self, dataset: Dataset, family: TransitionFamily):
        self.family = family
        self.held_out = family.trained_on(dataset.digest())
        self._answers: OrderedDict[tuple, Annotation] = OrderedDict()
        self._lock = threading.Lock()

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

    def annotate(self, previous: Frame, labels: Groups, frame: Frame) -> Annotation:
        """`frame`'s groups and (N, N) pair chances given that `previous` holds `labels`."""
        key = (frame.key, previous.key, labels)
        with self._lock:
            if key in self._answers:
                self._answers.move_to_end(key)
                return self._answers[key]
        model = self.family.model_for(frame.key, self.held_out)
        chances = model.chances(frame, previous, labels, 1)
        answer = Annotation(model.decoded(frame, labels, chances), chances)
        with self._lock:
            self._answers[key] = answer
            while len(self._answers) > KEEP:
                self._answers.popitem(last=False)
        return answer

    def describe(self) -> str:
        return f"{self.family.folder} ({'held-out fold models' if self.held_out else 'all.pt'})"

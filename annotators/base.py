"""The one small interface every source of group labels implements."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from dante.frames import Dataset, Frame, Groups

if TYPE_CHECKING:  # no torch or SQLite just to name them
    from annotators.human.labels import ProjectLabels
    from dante.learn.checkpoint import ModelFamily


@dataclass(frozen=True, eq=False)
class Annotation:
    groups: Groups  # a partition of the frame's ids
    affinities: np.ndarray | None = None  # (N, N) in [0, 1], where the annotator has them


class Annotator(ABC):
    """frame -> groups (and affinities where available); None when it has nothing for the frame.

    What the page and the learners ask of every annotator is declared here: `live` (its answers change
    while the page runs, so they are never cached), `whole_sequence` (its answers over the whole sequence
    differ from frame-by-frame ones, so the warm-up recomputes every frame), `family` (the DANTE models
    behind it, for the learners and the checks; None for other methods) and `store` (the labels it
    reads, for an annotator's layer; None otherwise)."""

    name: str = "annotator"  # shown in the page
    has_affinities: bool = False
    live: bool = False
    whole_sequence: bool = False
    family: ModelFamily | None = None
    store: ProjectLabels | None = None

    @abstractmethod
    def annotate(self, frame: Frame) -> Annotation | None:
        ...

    def annotate_frames(self, dataset: Dataset, frames: Sequence[Frame],  # noqa: ARG002 (the interface)
                        each: Callable[[str, Annotation | None], None]) -> None:
        """Annotate these frames of `dataset` (a method may batch them), telling `each` every frame's
        annotation as soon as it has it."""
        for f in frames:
            each(f.key, self.annotate(f))

    def groups_of(self, frame: Frame) -> Groups:
        """Its groups of a frame, everyone alone where it has nothing for it."""
        a = self.annotate(frame)
        return a.groups if a is not None else tuple((p,) for p in frame.ids)

    def model_key(self, frame: Frame) -> str:  # noqa: ARG002 (the interface; most have one model)
        """Which of its models annotates the frame (a learner calibrates each one on its own frames)."""
        return "all"

    def trained_on(self, frame: Frame) -> bool:  # noqa: ARG002 (the interface; most learn nothing)
        """True when this annotator learnt or was tuned on the frame's labels (its score there is not
        held out)."""
        return False

    def digest(self) -> str | None:
        """What its annotations depend on besides the frame, as a hash, for caching them on disk (None:
        not worth caching)."""
        return None

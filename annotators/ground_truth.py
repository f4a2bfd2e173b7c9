"""The labels that came with the data."""

from __future__ import annotations

from annotators.base import Annotation, Annotator
from dante.frames import Frame


class GroundTruth(Annotator):
    name = "Ground truth"

    def annotate(self, frame: Frame) -> Annotation | None:
        return Annotation(frame.groups) if frame.groups is not None else None

"""The labels that came with the data."""

from __future__ import annotations

from dante.frames import Frame

from .base import Annotation, Annotator


class GroundTruth(Annotator):
    name = "Ground truth"

    def annotate(self, frame: Frame) -> Annotation | None:
        return Annotation(frame.groups) if frame.labelled else None

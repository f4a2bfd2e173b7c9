"""DANTE as an annotator: held-out fold predictions for dataset frames, else one model for all."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from annotators.base import Annotation, Annotator
from annotators.names import MODEL
from dante.frames import Dataset, Frame
from dante.learn.checkpoint import DanteModel, ModelFamily
from dante.learn.predict import stream_predictions
from dante.resources import shipped_models


class DanteAnnotator(Annotator):
    """Groups and affinities from DANTE checkpoints.

    With a family of fold checkpoints trained on this very dataset (same digest), each labelled frame
    is annotated by the fold model that never saw it; every other frame by all.pt.
    """

    has_affinities = True

    family: ModelFamily  # always: this is the annotator the models are behind

    def __init__(self, family: ModelFamily, dataset_digest: str | None = None, name: str = MODEL,
                 temporal: bool = True):
        self.name = name
        self.temporal = temporal  # a whole dataset's groups with the temporal context validation chose
        self.whole_sequence = temporal  # annotate_frames answers differ from annotate(): the page recomputes
        self.family = family
        self.same_data = dataset_digest is not None and family.trained_on(dataset_digest)
        self._seen: dict[int, set[str]] = {}

    @property
    def fallback(self) -> DanteModel:
        return self.family.all

    @property
    def held_out(self) -> bool:
        return self.same_data and bool(self.family.by_key)

    def model_for(self, frame: Frame) -> DanteModel:
        return self.family.model_for(frame.key, held_out=self.same_data)

    def model_key(self, frame: Frame) -> str:
        fold = self.model_for(frame).meta.fold
        return "all" if fold is None else f"fold{fold}"

    def trained_on(self, frame: Frame) -> bool:
        """True when the model that annotates this frame trained or was chosen on it."""
        if not self.same_data:
            return False
        model = self.model_for(frame)
        if id(model) not in self._seen:
            self._seen[id(model)] = model.meta.frames.seen()
        return frame.key in self._seen[id(model)]

    def digest(self) -> str:
        held = "held-out" if self.same_data else "all"
        return f"{self.family.digest()}-{held}{'-temporal' if self.temporal else ''}"

    def annotate(self, frame: Frame) -> Annotation:
        model = self.model_for(frame)
        model.check_frame(frame)
        A = model.affinity_matrix(frame)
        return Annotation(model.groups(frame, A), A)

    def annotate_frames(self, dataset: Dataset, frames: Sequence[Frame],
                        each: Callable[[str, Annotation | None], None]) -> None:
        """These frames through the one prediction path (dante/learn/predict.py): with the temporal context
        each model's validation chose (what RESULTS.md reports; a frame's groups read its neighbours'
        affinities), else frame by frame. A single frame (`annotate`) is always frame by frame."""
        for frame, groups, A in stream_predictions(dataset, frames, self.family, held_out=self.same_data,
                                                   temporal=self.temporal):
            each(frame.key, Annotation(groups, A))


def dante_annotator(dataset: Dataset | None, model_path: str | Path | None = None,
                    name: str = MODEL, temporal: bool = True) -> DanteAnnotator:
    """DANTE for this dataset (None: a live stream): --model (a .pt file or a folder of them), else the
    shipped models trained on this dataset, else the demo models."""
    path = Path(model_path) if model_path else shipped_models(dataset.name if dataset else None)
    return DanteAnnotator(ModelFamily.load(path), dataset.digest() if dataset else None, name, temporal)

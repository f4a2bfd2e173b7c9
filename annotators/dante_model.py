"""DANTE as an annotator: held-out fold predictions for dataset frames, else one model for all."""

from __future__ import annotations

from pathlib import Path

from dante.checkpoint import DanteModel, load_family
from dante.frames import Dataset, Frame
from dante.resources import checkpoint_dir

from .base import Annotation, Annotator

DEMO_FAMILY = "cocktail"  # the paper's live demo used the model trained on all Cocktail Party frames


class DanteAnnotator(Annotator):
    """Groups and affinities from DANTE checkpoints.

    With a family of fold checkpoints trained on this very dataset (same digest), each labelled frame
    is annotated by the fold model that never saw it; every other frame by all.pt.
    """

    has_affinities = True

    def __init__(self, models: dict[str, DanteModel], dataset_digest: str | None = None, name: str = "DANTE"):
        if not models:
            raise ValueError("expected at least one DANTE checkpoint")
        self.name = name
        self.fallback = models.get("all") or next(iter(models.values()))
        self.by_key: dict[str, DanteModel] = {}
        self.same_data = bool(dataset_digest) and any(
            m.meta.get("dataset", {}).get("digest") == dataset_digest for m in models.values())
        for model in models.values():
            if dataset_digest and model.meta.get("dataset", {}).get("digest") == dataset_digest:
                for key in model.meta.get("frames", {}).get("test", ()):
                    self.by_key[key] = model
        self._trained: dict[int, set[str]] = {}

    @property
    def held_out(self) -> bool:
        return bool(self.by_key)

    def model_for(self, frame: Frame) -> DanteModel:
        return self.by_key.get(frame.key, self.fallback)

    def trained_on(self, frame: Frame) -> bool:
        """True when the model that annotates this frame trained or validated on it."""
        if not self.same_data:
            return False
        model = self.model_for(frame)
        if id(model) not in self._trained:
            frames = model.meta.get("frames", {})
            self._trained[id(model)] = set(frames.get("train", ())) | set(frames.get("val", ()))
        return frame.key in self._trained[id(model)]

    def annotate(self, frame: Frame) -> Annotation:
        model = self.model_for(frame)
        model.check_frame(frame)
        A = model.affinity_matrix(frame)
        return Annotation(model.groups(frame, A), A)


def shipped_family_for(dataset_name: str) -> Path:
    """The shipped checkpoints trained on this dataset, else the demo family (Cocktail Party)."""
    folder = checkpoint_dir() / dataset_name
    return folder if (folder / "all.pt").exists() else checkpoint_dir() / DEMO_FAMILY


def dante_annotator(dataset: Dataset | None, model_path: str | Path | None = None,
                    name: str = "DANTE") -> DanteAnnotator:
    """DANTE for this dataset (None: a live stream): --model (a .pt file or a folder of them), else the
    shipped models trained on this dataset, else the demo models."""
    path = Path(model_path) if model_path else shipped_family_for(dataset.name if dataset else DEMO_FAMILY)
    models = {"all": DanteModel.load(path)} if path.is_file() else load_family(path)
    return DanteAnnotator(models, dataset.digest() if dataset else None, name)

"""Where a result came from: the data, the frames it saw, how it was trained, the machine and the time.

These records are written into checkpoints, results, corrections and exports as plain JSON values and
read back from them; fields a file lacks take their defaults (older files still load) and fields this
version does not know are kept in `extra`, so nothing is lost on a rewrite.
"""

from __future__ import annotations

import dataclasses
import os
import platform
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, ClassVar

import numpy as np


def now() -> str:
    """The current time, UTC, to the second, ISO 8601."""
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def machine() -> str:
    """The CPU, its cores and, where torch is loaded, its threads and version."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next((line.split(":", 1)[1].strip() for line in f if line.startswith("model name")), cpu)
    except OSError:
        pass
    text = f"{cpu}, {os.cpu_count()} cores"
    import sys

    torch = sys.modules.get("torch")  # never imported for this
    if torch is not None:
        text += f", {torch.get_num_threads()} torch threads, torch {torch.__version__}"
        device = sys.modules.get("dante.learn.device")
        if device is not None and device.current().type != "cpu":
            gpu = device.current()
            name = torch.cuda.get_device_name(gpu) if gpu.type == "cuda" else gpu.type
            text += f", device {gpu.type} ({name})"
    return text


def cpu_capability() -> str:
    """The CPU kernels torch runs here (e.g. AVX512): the same training gives other weights on another."""
    import torch

    return torch.backends.cpu.get_cpu_capability()


def plain(value):
    """`value` with numpy scalars and arrays, tuples, Paths and records turned into plain JSON values."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return plain(value.to_dict() if hasattr(value, "to_dict") else dataclasses.asdict(value))
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    return value


class Record:
    """A dataclass that reads itself from a dict tolerantly and writes plain JSON values."""

    __dataclass_fields__: ClassVar[dict[str, Any]]  # every subclass is a dataclass

    @classmethod
    def from_dict(cls, d: dict | None):
        d = dict(d or {})
        known = {f.name: f for f in dataclasses.fields(cls)}
        kwargs, extra = {}, {}
        for key, value in d.items():
            if key in known and key != "extra":
                kwargs[key] = cls._read(key, value)
            else:
                extra[key] = value
        if "extra" in known:
            kwargs["extra"] = {**d.get("extra", {}), **extra} if isinstance(d.get("extra"), dict) else extra
        return cls(**kwargs)

    @classmethod
    def _read(cls, key: str, value):  # noqa: ARG003 (a hook: subclasses read some keys their own way)
        return value

    def to_dict(self) -> dict:
        out = {f.name: plain(getattr(self, f.name)) for f in dataclasses.fields(self) if f.name != "extra"}
        return {**plain(getattr(self, "extra", {})), **out}


@dataclass
class DatasetRef(Record):
    """Which data: a name, one digest of its content, the sha256 of each file, where it came from."""

    name: str = ""
    digest: str = ""
    sha256: dict[str, str] = field(default_factory=dict)
    source: str = ""
    angle_names: tuple[str, ...] = ()
    extra: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def of(cls, dataset) -> "DatasetRef":
        return cls(dataset.name, dataset.digest(), dict(dataset.sha256), dataset.source, tuple(dataset.angle_names))

    @classmethod
    def _read(cls, key, value):
        return tuple(value) if key == "angle_names" else value


@dataclass
class FrameSplit(Record):
    """The frame keys a model trained on, validated on, and was scored on (test, or held out when
    retrained from corrections)."""

    train: tuple[str, ...] = ()
    val: tuple[str, ...] = ()
    test: tuple[str, ...] = ()
    held_out: tuple[str, ...] = ()
    extra: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def _read(cls, key, value):  # noqa: ARG003 (every field of a split is a tuple of keys)
        return tuple(value)

    def seen(self) -> set[str]:
        """Frames whose labels the model learned from or was chosen on."""
        return set(self.train) | set(self.val)


@dataclass
class TrainingRecord(Record):
    """How a model was trained."""

    train_config: dict[str, Any] = field(default_factory=dict)  # dante.learn.training.TrainConfig as a dict
    members: int = 0  # networks in the ensemble
    best_epochs: tuple[int, ...] = ()  # early-stopping epoch of each member (trained with validation)
    epochs: int | None = None  # fixed epochs (trained without validation)
    seconds: float = 0.0
    machine: str = ""
    extra: dict[str, Any] = field(default_factory=dict)  # the protocol's details (cv, candidates, ...)

    @classmethod
    def _read(cls, key, value):
        return tuple(value) if key == "best_epochs" else value


@dataclass
class ModelMeta(Record):
    """Everything a checkpoint says about itself besides its weights and clusterer."""

    dataset: DatasetRef = field(default_factory=DatasetRef)
    frames: FrameSplit = field(default_factory=FrameSplit)
    training: TrainingRecord = field(default_factory=TrainingRecord)
    created: str = ""
    fold: int | None = None  # the cross-validation fold; None for a model of all frames
    folds: int | None = None
    parent: str | None = None  # the model it was fine-tuned from
    version: str | None = None  # its name among retrained versions
    refit: bool = False  # the weights also trained on the validation frames, after every choice was made
    clusterer: dict[str, Any] = field(default_factory=dict)  # how the clusterer was chosen
    choices: dict[str, Any] = field(default_factory=dict)  # the protocol's meta-choices with their evidence
    scores: dict[str, Any] = field(default_factory=dict)  # name -> {"T=1": ..., "T=2/3": ...}
    annotations: dict[str, Any] | None = None  # the corrections a retrained model learned from
    extra: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def _read(cls, key, value):
        kinds: dict[str, Any] = {"dataset": DatasetRef, "frames": FrameSplit, "training": TrainingRecord}
        return kinds[key].from_dict(value) if key in kinds else value

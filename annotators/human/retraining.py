"""Corrections feed back into DANTE: retrain on the corrected labels, compare honestly, keep or discard.

The labelled frames (corrections override the original labels; frames labelled only by a correction
count too) are split into contiguous blocks of ten (a sixth of the frames where fewer than 60, at least
three): every fifth block is held out for the before/after
comparison, every fifth of the others is validation for early stopping, the clusterer and the way of
retraining; the rest trains. The ways (CHOICES): fine-tune the current networks on the corrections;
fine-tune them with the data they were trained on replayed beside the corrections (as many of its
frames as corrections, taken evenly; where that data can be loaded here); fine-tune only their last
layers (the combining MLP and the output); train new networks on the corrections; train new networks on
the corrections and that data together. The one with the best T=1 F1 on the validation blocks is the new
model; both it and the current model are scored on the held-out frames only, and it is worth keeping
only where it scores higher there (`Outcome.better`).

Each new model is a self-describing checkpoint in a versions folder beside the annotations file, with
an index naming the version in use; shipped checkpoints are never written.
"""

from __future__ import annotations

import dataclasses
import json
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from annotators.human.labels import ProjectLabels
from dante.data.fileio import atomic_write_text, read_text
from dante.errors import DataFormatError, InputError
from dante.frames import Dataset, Frame
from dante.learn.checkpoint import DanteModel
from dante.learn.config import TrainConfig
from dante.learn.folds import block_split
from dante.learn.selection import Evidence, select
from dante.learn.temporal import NONE
from dante.learn.training import PairSet, affinities, train_model
from dante.metrics import evaluate_groups
from dante.provenance import DatasetRef, FrameSplit, ModelMeta, TrainingRecord, machine, now

LEARNING_RATE = 1e-3  # for every way: a fine-tune at 3e-4 was still improving on validation after 20 epochs
# (100 corrected SALSA frames: validation loss 0.117, against 0.105 at 1e-3)
BLOCK = 10  # frames per contiguous block of the split (fewer where fewer than BLOCKS_AT_LEAST blocks of ten)
BLOCKS_AT_LEAST = 6  # the split needs six blocks for one of validation and one held out
SMALLEST_BLOCK = 3
FINE_TUNE, REPLAY, LAST_LAYERS, SCRATCH, JOINT = "fine-tune", "replay", "last layers", "from scratch", "joint"
CHOICES = (FINE_TUNE, REPLAY, LAST_LAYERS, SCRATCH, JOINT)  # ties on validation: the first listed
NEEDS_OLD_DATA = (REPLAY, JOINT)
FROM_CURRENT = (FINE_TUNE, REPLAY, LAST_LAYERS)  # start from the current networks' weights


def keys(frames: Sequence[Frame]) -> tuple[str, ...]:
    return tuple(f.key for f in frames)


@dataclass
class RetrainSplit:
    """The corrected labelled frames split by dante.learn.folds.block_split."""

    train: list[Frame]
    val: list[Frame]
    held_out: list[Frame]
    corrected: set[str]  # keys of the frames with a correction
    labels_digest: str = ""  # the label set as it was when split (what the model trains on)

    @classmethod
    def of(cls, store: ProjectLabels, with_carried: bool = False) -> "RetrainSplit":
        """Reviewed frames and those that came with labels; carried ones too only `with_carried`."""
        frames = [f for f in store.corrected_dataset(with_carried).frames if f.labelled]
        return cls.of_frames(frames, set(store.edited_keys()), store.labels_digest())

    @classmethod
    def of_frames(cls, frames: Sequence[Frame], corrected: set[str], labels_digest: str = "") -> "RetrainSplit":
        block = min(BLOCK, len(frames) // BLOCKS_AT_LEAST)
        if block < SMALLEST_BLOCK:
            raise InputError(f"expected at least {SMALLEST_BLOCK * BLOCKS_AT_LEAST} labelled or corrected frames "
                             f"to retrain, found {len(frames)}")
        split = block_split(len(frames), block)
        train, val, held_out = ([frames[i] for i in idx] for idx in (split.train, split.val, split.test))
        return cls(train, val, held_out, corrected, labels_digest)

    def counts(self) -> dict:
        def c(frames):
            return {"frames": len(frames), "corrected": sum(f.key in self.corrected for f in frames)}
        return {"train": c(self.train), "val": c(self.val), "held_out": c(self.held_out)}


@dataclass
class Outcome:
    model: DanteModel
    before: dict  # T=1 / T=2/3 scores of the current model on the held-out frames
    after: dict
    split: dict
    history: list[dict] = field(default_factory=list)
    path: Path | None = None
    chosen: str = FINE_TUNE  # the way of retraining validation chose
    tried: dict[str, float] = field(default_factory=dict)  # each way tried -> its validation T=1 F1
    left_out: dict[str, str] = field(default_factory=dict)  # ways not tried -> why

    @property
    def better(self) -> bool:
        """The new model scores a higher T=1 F1 than the current one on the held-out frames."""
        return self.after["T=1"]["f1"] > self.before["T=1"]["f1"]

    def why(self) -> str:
        """Which way validation chose, against the others, in one line."""
        others = ", ".join(f"{k} {v:.3f}" for k, v in self.tried.items() if k != self.chosen)
        skipped = "; ".join(f"{k}: {v}" for k, v in self.left_out.items())
        return (f"{self.chosen} (validation T=1 F1 {self.tried[self.chosen]:.3f}"
                + (f"; {others}" if others else "") + ")" + (f"; not tried: {skipped}" if skipped else ""))


class Versions:
    """Retrained checkpoints v1.pt, v2.pt ... beside the annotations, and which one is in use."""

    def __init__(self, annotations: Path):
        self.folder = annotations.with_name(annotations.stem + ".models")
        self.index_path = self.folder / "index.json"

    def _index(self) -> dict:
        if not self.index_path.exists():
            return {"current": None, "versions": []}
        try:
            index = json.loads(read_text(self.index_path))
        except json.JSONDecodeError as e:
            raise DataFormatError(self.index_path, e.lineno, f"expected the JSON index of retrained models ({e.msg}); "
                                  "restore it, or delete it to start the versions afresh") from None
        versions = index.get("versions") if isinstance(index, dict) else None
        if not isinstance(versions, list) or not all(isinstance(v, dict) and isinstance(v.get("name"), str)
                                                     for v in versions):
            raise DataFormatError(self.index_path, 0, "expected {\"current\": name or null, \"versions\": "
                                  "[{\"name\": ...}, ...]}; restore it, or delete it to start the versions afresh")
        return index

    def names(self) -> list[str]:
        return [v["name"] for v in self._index()["versions"]]

    def current(self) -> str | None:
        return self._index()["current"]

    def path(self, name: str) -> Path:
        if name not in self.names():
            raise InputError(f"no model version {name!r}; versions: {', '.join(self.names()) or 'none'}")
        return self.folder / f"{name}.pt"

    def add(self, model: DanteModel) -> str:
        index = self._index()
        name = f"v{len(index['versions']) + 1}"
        model.meta.version = name
        model.save(self.folder / f"{name}.pt")
        index["versions"].append({"name": name, "created": model.meta.created,
                                  "after": model.meta.scores.get("held_out_after", {})})
        atomic_write_text(self.index_path, json.dumps(index, indent=1) + "\n")
        return name

    def use(self, name: str | None) -> None:
        """Make `name` the version in use (None: the shipped models)."""
        if name is not None:
            self.path(name)
        index = self._index()
        index["current"] = name
        atomic_write_text(self.index_path, json.dumps(index, indent=1) + "\n")


def score_on(frames: Sequence[Frame], annotate: Callable[[Frame], tuple]) -> dict:
    return evaluate_groups(frames, [annotate(f) for f in frames])


def old_training_frames(model: DanteModel) -> tuple[list[Frame] | None, str]:
    """The labelled frames the model was trained on, where its dataset loads here (None, and why not)."""
    from dante.data.loading import load_dataset  # the registry and its downloads only when asked

    name, wanted = model.meta.dataset.name, set(model.meta.frames.train)
    if not name or not wanted:
        return None, "the model does not say what it was trained on"
    try:
        data = load_dataset(name, progress=False)
    except (InputError, OSError) as e:
        return None, f"its training data ({name}) does not load here: {e}"
    if data.digest() != model.meta.dataset.digest:
        return None, f"the {name} here is not the data it was trained on (another digest)"
    frames = [f for f in data.frames if f.key in wanted and f.labelled]
    return (frames, "") if frames else (None, f"none of its training frames are in {name}")


def evenly(frames: Sequence[Frame], n: int) -> list[Frame]:
    step = max(1, -(-len(frames) // max(n, 1)))
    return list(frames[::step])[:n]


def retrain(dataset: Dataset, store: ProjectLabels, current: DanteModel,
            current_groups: Callable[[Frame], tuple], *, from_scratch: bool = False, epochs: int = 10,
            progress: Callable[[dict], None] | None = None, should_stop: Callable[[], bool] | None = None,
            parent: str = "", choices: Sequence[str] | None = None,
            old_frames: Sequence[Frame] | None = None, with_carried: bool = False) -> Outcome:
    """Retrain in each way of `choices` (default CHOICES; `from_scratch`: only from scratch), choose one
    on the validation blocks, and score it and the current model on the held-out frames.

    `current_groups(frame)` gives the groups the current DANTE layer shows (the held-out fold
    prediction where there is one). `old_frames`: the data the current model trained on (default: found
    from its checkpoint, `old_training_frames`). Raises InterruptedError when `should_stop` turns true.
    """
    start = time.perf_counter()
    split = RetrainSplit.of(store, with_carried)
    wanted = tuple(choices or ((SCRATCH,) if from_scratch else CHOICES))
    cfg = TrainConfig(epochs=epochs, patience=max(3, epochs // 3), lr=LEARNING_RATE)
    trained = train_ways(split, current, wanted, cfg, progress, should_stop, old_frames)
    model, choice, val_f1 = trained.model, trained.clusterer, trained.tried[trained.chosen]
    before = score_on(split.held_out, current_groups)
    after = score_on(split.held_out, model.groups)
    model.meta = ModelMeta(
        dataset=DatasetRef.of(dataset), parent=parent, created=now(),
        annotations={"path": str(store.path), "label_set": store.label_set, "labels_sha256": split.labels_digest,
                     "corrected_frames": len(split.corrected)},
        frames=FrameSplit(train=keys(split.train), val=keys(split.val), held_out=keys(split.held_out)),
        clusterer={**choice.to_dict(), "rule": "1se", "val_f1": val_f1},
        scores={"held_out_before": before, "held_out_after": after, "split": split.counts()},
        training=TrainingRecord(train_config=dataclasses.asdict(cfg), members=len(model.members),
                                best_epochs=trained.best_epochs, seconds=time.perf_counter() - start,
                                machine=machine(), extra={"from_scratch": trained.chosen in (SCRATCH, JOINT),
                                                          "way": trained.chosen, "ways_val_f1": trained.tried,
                                                          "not_tried": trained.left_out}))
    return Outcome(model, before, after, split.counts(), trained.history, chosen=trained.chosen, tried=trained.tried,
                   left_out=trained.left_out)


@dataclass
class Trained:
    """The way validation chose, its model (clusterer set), and the evidence."""

    model: DanteModel
    clusterer: Any  # dante.learn.selection's choice for the model
    chosen: str
    tried: dict[str, float]  # way -> validation T=1 F1
    left_out: dict[str, str]  # way -> why it was not tried
    best_epochs: tuple[int, ...]
    history: list[dict]


def train_ways(split: RetrainSplit, current: DanteModel, wanted: Sequence[str], cfg: TrainConfig,
               progress: Callable[[dict], None] | None = None, should_stop: Callable[[], bool] | None = None,
               old_frames: Sequence[Frame] | None = None) -> Trained:
    """Train in each way of `wanted` on the split's train frames (early stopping and the clusterer on its
    validation frames) and keep the way with the best validation T=1 F1 (ties: the first in CHOICES)."""
    unknown = [c for c in wanted if c not in CHOICES]
    if unknown:
        raise InputError(f"unknown way of retraining {unknown[0]!r}; expected some of {', '.join(CHOICES)}")
    left_out: dict[str, str] = {}
    if old_frames is None and any(c in NEEDS_OLD_DATA for c in wanted):
        old, why = old_training_frames(current)
    else:
        old, why = (list(old_frames) if old_frames else None), "no training data given"
    if old is None:
        left_out = {c: why for c in wanted if c in NEEDS_OLD_DATA}
    ways = [c for c in CHOICES if c in wanted and c not in left_out]
    config = current.config
    val = PairSet.build(split.val, config)
    history: list[dict] = []
    results: dict[str, tuple] = {}
    for n_way, way in enumerate(ways):
        frames = split.train + (evenly(old or [], len(split.train)) if way == REPLAY else
                                list(old or []) if way == JOINT else [])
        train = PairSet.build(frames, config)
        members, best_epochs = [], []
        for k, member in enumerate(current.members):
            def report(record, k=k, way=way, n_way=n_way):
                record = {**record, "member": k, "members": len(current.members), "way": way,
                          "ways": len(ways), "way_index": n_way}
                history.append(record)
                if progress:
                    progress(record)
            result = train_model(config, train, val, dataclasses.replace(cfg, seed=k), progress=report,
                                 should_stop=should_stop, init=member if way in FROM_CURRENT else None,
                                 trainable="last" if way == LAST_LAYERS else "all")
            members.append(result.model)
            best_epochs.append(result.best_epoch)
        model = DanteModel(config, members).round_trip()
        choice, val_f1 = select(Evidence(split.val, affinities(model, val)), rule="1se", temporal=(NONE,))
        model.method, model.threshold = choice.method, choice.threshold
        results[way] = (model, choice, val_f1, tuple(best_epochs))
    tried = {way: r[2] for way, r in results.items()}
    chosen = max(ways, key=lambda w: (tried[w], -ways.index(w)))
    model, choice, _, best_epochs = results[chosen]
    return Trained(model, choice, chosen, tried, left_out, best_epochs, history)


class RetrainJob:
    """One retraining at a time, in a background thread, cancellable."""

    def __init__(self):
        self.lock = threading.Lock()
        self.thread: threading.Thread | None = None
        self.cancel_requested = threading.Event()
        self._running = False

    @property
    def running(self) -> bool:
        """True from start until the work has returned (before `ended` is called)."""
        return self._running

    def start(self, work: Callable[[Callable[[], bool]], None], ended: Callable[[], None] = lambda: None) -> bool:
        """Run work(should_stop) in the background, then ended() once it no longer counts as running
        (however it finished); False if a retraining is already running."""
        with self.lock:
            if self._running:
                return False
            self._running = True
            self.cancel_requested.clear()

        def run():
            try:
                work(self.cancel_requested.is_set)
            finally:
                with self.lock:
                    self._running = False
                ended()

        self.thread = threading.Thread(target=run, daemon=True, name="retrain")
        self.thread.start()
        return True

    def cancel(self) -> None:
        self.cancel_requested.set()

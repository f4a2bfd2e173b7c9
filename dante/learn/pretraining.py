"""More to learn from than a dataset's few hundred frames: DANTE pretrained on synthetic scenes (the
generator is unlimited) or on another dataset, then trained on each fold from those weights; or trained
on each fold's frames and another dataset's together (joint).

Pretraining never sees the dataset being trained: its early stopping uses frames of its own source
(the last synthetic sequences, or the other dataset's last tenth), so whether to pretrain, and on what,
can be one more choice made on each fold's validation frames (dante/learn/crossval.py). Joint training
stops early on the fold's own validation frames, as training without other data does.
"""

from __future__ import annotations

import dataclasses
import statistics
from collections.abc import Sequence

import numpy as np

from dante.data.synthetic import SyntheticConfig, generate
from dante.errors import InputError
from dante.frames import Dataset, Frame
from dante.learn.config import JOINT, OTHER, SOURCES, SYNTHETIC, PretrainConfig, TrainConfig
from dante.learn.config import NO_PRETRAINING as NONE
from dante.learn.model import Dante, DanteConfig
from dante.learn.training import PairSet, train_model

SYNTHETIC_SEED = 7000  # scene k has seed SYNTHETIC_SEED + k, whatever the training run's seed
VALIDATION_SHARE = 0.1  # of the other dataset's labelled frames (its last ones) for early stopping


def synthetic_frames(people: int, sequences: int = PretrainConfig.scenes,
                     frames: int = PretrainConfig.scene_frames) -> list[Frame]:
    """Frames of `sequences` synthetic scenes of `people` people (head and body angles)."""
    out: list[Frame] = []
    for k in range(sequences):
        scene = generate(SyntheticConfig(people=people, frames=frames, fps=0.5, seed=SYNTHETIC_SEED + k))
        out.extend(scene.frames)
    return out


def typical_people(frames: Sequence[Frame]) -> int:
    return max(int(round(statistics.median(f.n for f in frames))), 2)


def source_frames(source: str, dataset: Dataset, base: DanteConfig, other: Dataset | None = None,
                  budget: PretrainConfig = PretrainConfig()) -> list[Frame]:
    """The frames pretraining on `source` learns from, for a network of `base`'s inputs on `dataset`."""
    if source == SYNTHETIC:
        return synthetic_frames(typical_people(dataset.labelled_frames), budget.scenes, budget.scene_frames)
    if source in (OTHER, JOINT):
        if other is None:
            raise InputError("pretraining on another dataset needs that dataset (--pretrain-on NAME)")
        needed = max(base.angles) + 1
        has = other.frames[0].angles.shape[1] if other.frames else needed
        if has < needed and not budget.body_as_head:
            raise InputError(f"pretraining on {other.name}: this network reads {needed} angle(s) per person, "
                             f"{other.name} has {has}; pretrain a head-only network (--angles head) on it, or "
                             "take its people's body angles to be their head angles (--pretrain-body-as-head)")
        frames = other.labelled_frames
        step = max(1, -(-len(frames) // budget.other_frames)) if budget.other_frames else 1
        return [with_angles(f, needed) for f in frames[::step]]
    raise InputError(f"unknown pretraining source {source!r}; expected one of {', '.join(SOURCES)}")


def with_angles(frame: Frame, needed: int) -> Frame:
    """A frame with at least `needed` angles per person, each missing one (the body's) its head angle."""
    missing = needed - frame.angles.shape[1]
    if missing <= 0:
        return frame
    body = np.repeat(frame.angles[:, :1], missing, axis=1)
    return dataclasses.replace(frame, angles=np.concatenate([frame.angles, body], axis=1))


def split_source(source: str, frames: Sequence[Frame],
                 scene_frames: int = PretrainConfig.scene_frames) -> tuple[list[Frame], list[Frame]]:
    """(train, validation) of a source's frames: the last synthetic scene, or the last tenth."""
    cut = len(frames) - (scene_frames if source == SYNTHETIC else max(1, int(len(frames) * VALIDATION_SHARE)))
    return list(frames[:cut]), list(frames[cut:])


def pretrain(config: DanteConfig, source: str, frames: Sequence[Frame], cfg: TrainConfig, seed: int = 0,
             progress=None, budget: PretrainConfig = PretrainConfig()) -> Dante:
    """A network of `config` trained on a source's frames with the run's settings, within the
    pretraining budget (early stopping on the source's own validation part)."""
    train, val = split_source(source, frames, budget.scene_frames)
    fixed = dataclasses.replace(cfg, seed=seed, epochs=min(cfg.epochs, budget.epochs),
                                patience=min(cfg.patience, budget.patience))
    return train_model(config, PairSet.build(train, config), PairSet.build(val, config), fixed,
                       progress=progress).model


class Pretrained:
    """What each source gives a run's networks to start from: pretrained networks (trained once per
    (architecture, source) and shared by the folds), or the other dataset's pairs to learn beside."""

    def __init__(self, sources: dict[str, list[Frame]], cfg: TrainConfig, seed: int, progress=None,
                 budget: PretrainConfig = PretrainConfig()):
        self.sources, self.cfg, self.seed, self.progress, self.budget = sources, cfg, seed, progress, budget
        self.networks: dict[tuple[DanteConfig, str], Dante] = {}
        self.pairs: dict[tuple, PairSet] = {}  # by the inputs a network reads (its pair features)

    def start(self, config: DanteConfig, source: str) -> dict:
        """`train_model`'s keywords for a network of `config` from `source` (none: {})."""
        if source == JOINT:
            if config.inputs not in self.pairs:  # the candidate architectures of a run share one set
                self.pairs[config.inputs] = PairSet.build(self.sources[JOINT], config)
            return {"joint": self.pairs[config.inputs]}
        init = self.init(config, source)
        return {} if init is None else {"init": init}

    def init(self, config: DanteConfig, source: str) -> Dante | None:
        """The weights a network of `config` starts from (None: no pretraining)."""
        if source in (NONE, JOINT):
            return None
        if (config, source) not in self.networks:
            report = (lambda record: self.progress(f"pretraining on {source}", record)) if self.progress else None
            self.networks[(config, source)] = pretrain(config, source, self.sources[source], self.cfg, self.seed,
                                                       report, self.budget)
        return self.networks[(config, source)]

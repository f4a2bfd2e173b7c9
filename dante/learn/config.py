"""The settings of training, in one place and without torch (so `dante train --help` shows their defaults):
how one network trains (TrainConfig), how much pretraining learns from (PretrainConfig), and the nested
cross-validation that makes every choice on validation (CVConfig, run by dante/learn/crossval.py)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from dante.errors import InputError

NO_PRETRAINING, SYNTHETIC, OTHER = "none", "synthetic", "other"  # where pretrained weights come from
JOINT = "joint"  # no pretrained weights: every batch of the fold's pairs is trained beside as many of the other
# dataset's pairs, drawn afresh each epoch (joint training, weighted half and half)
SOURCES = (NO_PRETRAINING, SYNTHETIC, OTHER, JOINT)


@dataclass
class TrainConfig:
    epochs: int = 150  # most epochs per model
    patience: int = 30  # stop after this many epochs without a lower validation loss
    lr: float = 1e-3  # Adam learning rate
    weight_decay: float = 1e-5  # L2 penalty on all weights
    batch_size: int = 256  # pairs per step
    seed: int = 0  # model initialisation, batch order and mirroring


@dataclass(frozen=True)
class PretrainConfig:
    """How much pretraining learns from (`dante train --pretrain-*`)."""
    scenes: int = 10  # independent synthetic scenes (each its own seed); the last one validates
    scene_frames: int = 60  # frames per synthetic scene, 2 s apart
    other_frames: int = 400  # the most frames of the other dataset, taken evenly (neighbouring frames are
    # alike); 0: all of them. SALSA's 1,143 frames of 18 people are 55 times the pairs of a Cocktail Party
    # fold, and took over an hour per seed
    epochs: int = 40  # at most (never more than the run's own --epochs) ...
    patience: int = 8  # ... with early stopping after this many epochs without improvement (nor more than --patience)
    body_as_head: bool = False  # a network reading body angles may learn from head-only data (Cocktail Party
    # for SALSA), each person's body taken to face where they look; else such data is refused

    def __post_init__(self):
        for name, (option, least) in BUDGET_OPTIONS.items():
            if getattr(self, name) < least:
                raise InputError(f"{option}: expected at least {least}, found {getattr(self, name)}")


BUDGET_OPTIONS = {"scenes": ("--pretrain-scenes", 2), "scene_frames": ("--pretrain-scene-frames", 1),
                  "other_frames": ("--pretrain-frames", 0), "epochs": ("--pretrain-epochs", 1),
                  "patience": ("--pretrain-patience", 1)}  # PretrainConfig's fields: the option, the least value


SMALL: dict[str, tuple[int, ...]] = {"dyad": (16, 32), "context": (32, 64), "combine": (64,)}
SEARCHES: dict[str, list[dict]] = {
    "none": [{}],
    # two sizes of network
    "small": [{**SMALL, "dropout": 0.2},
              {"dyad": (32, 64), "context": (64, 128), "combine": (128, 32), "dropout": 0.1}],
    # the smaller network with two dropouts: for crowds, where the context transform dominates the cost
    "light": [{**SMALL, "dropout": 0.2}, {**SMALL, "dropout": 0.1}],
}
SEED_STRIDE = 1000  # member k of a run with seed s trains with seed SEED_STRIDE * s + k


@dataclass
class CVConfig:
    folds: int = 5  # contiguous folds
    members: int = 3  # the most networks per ensemble; validation chooses how many of them to use
    all_members: bool = False  # a seed ensemble (`--seeds K`): always average all `members` networks
    search: str = "small"  # candidate architectures, a key of SEARCHES
    seed: int = 0  # the run's seed (member seeds follow from it)
    rules: tuple[str, ...] = ("1se", "best")  # clusterer rules validation chooses from (ties: the first)
    arch_rules: tuple[str, ...] = ("best", "1se")  # architecture rules validation chooses from
    refits: tuple[bool, ...] = (False, True)  # retrain on train + validation: validation decides
    temporal: bool = True  # offer temporal variants (dante/temporal.py) beside frame-by-frame groups
    pretrain: tuple[str, ...] = (NO_PRETRAINING,)  # start from no weights or pretrained ones: validation chooses
    pretraining: PretrainConfig = field(default_factory=PretrainConfig)  # how much the pretrained ones learn from
    train: TrainConfig = field(default_factory=TrainConfig)

    def member_seed(self, k: int) -> int:
        return SEED_STRIDE * self.seed + k

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

"""Training DANTE on labelled frames: pairs, early stopping, clusterer choice, cross-validation."""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
import torch
from torch import nn

from .clustering import CLUSTERERS, cluster_groups
from .frames import Frame, Groups
from .geometry import mirror_signs, ordered_pairs, same_group_labels, symmetric_affinities
from .metrics import EXACT, LENIENT, frame_precision_recall, macro_f1, score
from .model import Dante, DanteConfig

THRESHOLDS = tuple(np.round(np.arange(0.05, 0.96, 0.05), 2))
QUICK_THRESHOLDS = (0.3, 0.4, 0.5, 0.6, 0.7)


@dataclass
class TrainConfig:
    epochs: int = 150  # most epochs per model
    patience: int = 30  # stop after this many epochs without a better validation score
    lr: float = 1e-3  # Adam learning rate
    weight_decay: float = 1e-5  # L2 penalty on all weights
    batch_size: int = 256  # pairs per step
    seed: int = 0  # model initialisation, batch order and mirroring
    select: str = "loss"  # keep the epoch with the lowest validation "loss" or best "f1" (T=1, quick grid)
    quick_clusterer: str = "log-odds"  # clusterer for the per-epoch validation F1
    context_drop: float = 0.0  # chance that a context person is hidden from a training pair
    jitter: float = 0.0  # std of position noise (metres) added to training pairs; angles get 5x in radians


@dataclass
class PairSet:
    """Every ordered pair of some frames, padded to the largest frame."""

    frames: list[Frame]
    x: torch.Tensor  # (M, N_max, F) pair features
    mask: torch.Tensor  # (M, N_max - 2) True for real context people
    y: torch.Tensor  # (M,) 1 where i and j share a group of two or more (0 for unlabelled frames)
    offsets: np.ndarray  # (frames + 1,) the pairs of frame k are offsets[k]:offsets[k+1]

    @classmethod
    def build(cls, frames: Sequence[Frame], config: DanteConfig) -> "PairSet":
        frames = list(frames)
        n_max = max([f.n for f in frames] + [2])
        xs, masks, ys, offsets = [], [], [], [0]
        for f in frames:
            pairs = ordered_pairs(f.n)
            feats = config.pair_features(f, pairs)
            pad = n_max - f.n
            xs.append(np.pad(feats, ((0, 0), (0, pad), (0, 0))))
            m = np.zeros((len(feats), n_max - 2), bool)
            m[:, : max(f.n - 2, 0)] = True
            masks.append(m)
            ys.append(same_group_labels(f.ids, f.groups, pairs) if f.labelled else np.zeros(len(feats), np.float32))
            offsets.append(offsets[-1] + len(feats))
        empty = np.zeros((0, n_max, config.n_features), np.float32)
        return cls(frames, torch.from_numpy(np.concatenate(xs) if xs else empty),
                   torch.from_numpy(np.concatenate(masks) if masks else np.zeros((0, n_max - 2), bool)),
                   torch.from_numpy(np.concatenate(ys) if ys else np.zeros(0, np.float32)), np.array(offsets))

    def __len__(self) -> int:
        return len(self.y)

    def matrices(self, probabilities: np.ndarray) -> list[np.ndarray]:
        """Per-frame (N, N) symmetric affinities from the (M,) pair probabilities."""
        return [symmetric_affinities(f.n, probabilities[a:b])
                for f, a, b in zip(self.frames, self.offsets[:-1], self.offsets[1:])]


def affinities(model: Dante, pairs: PairSet) -> list[np.ndarray]:
    return pairs.matrices(model.pair_probabilities(pairs.x, pairs.mask))


def detect(frames: Sequence[Frame], matrices: Sequence[np.ndarray], method: str, threshold: float) -> list[Groups]:
    return [cluster_groups(f.ids, A, method, threshold) for f, A in zip(frames, matrices)]


DEFAULT_CLUSTERER = ("log-odds", 0.5)


@dataclass
class ClustererChoice:
    method: str
    threshold: float
    f1: float  # validation T=1 F1 of this choice
    rule: str = "1se"
    best: tuple = ()  # (method, threshold, F1) with the highest validation F1
    standard_error: float = 0.0  # bootstrap SE of F1(best) - F1(default) over validation frames
    table: dict = field(default_factory=dict)  # method -> {threshold: validation T=1 F1}
    rows: np.ndarray | None = field(default=None, repr=False)  # frame_precision_recall rows of this choice

    def to_dict(self) -> dict:
        return {"method": self.method, "threshold": self.threshold, "val_f1": self.f1, "rule": self.rule,
                "best": list(self.best), "standard_error": self.standard_error,
                "table": {m: {f"{t:.2f}": v for t, v in row.items()} for m, row in self.table.items()}}


def bootstrap_se(a: np.ndarray, b: np.ndarray, resamples: int = 300) -> float:
    """Bootstrap standard error of macro_f1(a) - macro_f1(b), per-frame rows of the same frames."""
    rng = np.random.default_rng(0)
    draws = rng.integers(0, len(a), (resamples, len(a)))
    return float(np.std([macro_f1(a[d]) - macro_f1(b[d]) for d in draws]))


def choose_clusterer(frames: Sequence[Frame], matrices: Sequence[np.ndarray],
                     methods: Sequence[str] = tuple(CLUSTERERS), thresholds: Sequence[float] = THRESHOLDS,
                     rule: str = "1se", resamples: int = 300) -> ClustererChoice:
    """The clusterer and threshold for these (validation) frames.

    rule "best": the highest T=1 F1. Rule "1se" (the default): log-odds clustering at 0.5, the MAP
    partition of calibrated probabilities, unless the best choice beats it by more than one bootstrap
    standard error of the F1 difference over frames. Validation folds are small and their best
    threshold transfers poorly to the test fold; the rule keeps noise from picking the threshold.
    """
    truths = [f.groups for f in frames]
    per_frame, table = {}, {}
    for method in methods:
        table[method] = {}
        for t in thresholds:
            rows = frame_precision_recall(truths, detect(frames, matrices, method, float(t)))
            per_frame[(method, float(t))] = rows
            table[method][float(t)] = macro_f1(rows)
    best = max(per_frame, key=lambda c: (macro_f1(per_frame[c]), c == DEFAULT_CLUSTERER))
    best_f1 = macro_f1(per_frame[best])
    if rule == "best" or DEFAULT_CLUSTERER not in per_frame:
        return ClustererChoice(*best, best_f1, "best", (*best, best_f1), 0.0, table, per_frame[best])
    default = per_frame[DEFAULT_CLUSTERER]
    se = bootstrap_se(per_frame[best], default, resamples)
    chosen = best if best_f1 - macro_f1(default) > se else DEFAULT_CLUSTERER
    return ClustererChoice(*chosen, macro_f1(per_frame[chosen]), "1se", (*best, best_f1), se, table,
                           per_frame[chosen])


def evaluate_groups(frames: Sequence[Frame], detections: Sequence[Groups]) -> dict:
    truths = [f.groups for f in frames]
    return {"T=1": score(truths, detections, EXACT).to_dict(), "T=2/3": score(truths, detections, LENIENT).to_dict()}


@dataclass
class TrainResult:
    model: Dante
    best_epoch: int
    epochs_run: int
    history: list[dict]  # per epoch: train_loss, val_loss, val_f1
    seconds: float


def _augment(x: torch.Tensor, mask: torch.Tensor, signs: torch.Tensor, cfg: TrainConfig,
             generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """Mirror half the pairs; optionally jitter positions and angles and hide context people."""
    flip = torch.rand(len(x), generator=generator) < 0.5
    x = torch.where(flip[:, None, None], x * signs, x)
    if cfg.jitter > 0:
        noise = torch.randn(x.shape[:2] + (2,), generator=generator) * cfg.jitter
        x = x.clone()
        x[..., :2] += noise
        n_angles = (x.shape[-1] - 2) // 2
        for k in range(n_angles):
            turn = torch.randn(x.shape[:2], generator=generator) * cfg.jitter * 5
            c, s = x[..., 2 + 2 * k].clone(), x[..., 3 + 2 * k].clone()
            x[..., 2 + 2 * k] = c * torch.cos(turn) - s * torch.sin(turn)
            x[..., 3 + 2 * k] = s * torch.cos(turn) + c * torch.sin(turn)
    if cfg.context_drop > 0:
        mask = mask & (torch.rand(mask.shape, generator=generator) >= cfg.context_drop)
    return x, mask


def _bce(model: Dante, pairs: PairSet) -> tuple[float, np.ndarray]:
    p = model.pair_probabilities(pairs.x, pairs.mask)
    y = pairs.y.numpy()
    eps = 1e-7
    loss = -np.mean(y * np.log(p + eps) + (1 - y) * np.log(1 - p + eps)) if len(y) else 0.0
    return float(loss), p


def train_model(model_config: DanteConfig, train: PairSet, val: PairSet | None, cfg: TrainConfig,
                progress: Callable[[dict], None] | None = None,
                should_stop: Callable[[], bool] | None = None, init: Dante | None = None) -> TrainResult:
    """Train with BCE and mirrored augmentation; keep the weights of the best validation epoch.

    `progress` gets a dict per epoch; `should_stop` is polled between batches (cancel);
    `init` starts from a copy of that model's weights (fine-tuning). Without `val`, all `cfg.epochs`
    run and the last weights are kept.
    """
    start = time.perf_counter()
    torch.manual_seed(cfg.seed)
    generator = torch.Generator().manual_seed(cfg.seed)
    model = copy.deepcopy(init) if init is not None else Dante(model_config)
    optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    loss_fn = nn.BCEWithLogitsLoss()
    signs = torch.from_numpy(mirror_signs(train.x.shape[-1]))
    best_key, best_state, best_epoch, history = None, copy.deepcopy(model.state_dict()), 0, []
    epoch = 0
    for epoch in range(1, cfg.epochs + 1):
        model.train()
        order = torch.randperm(len(train), generator=generator)
        total, seen = 0.0, 0
        for start_i in range(0, len(order), cfg.batch_size):
            idx = order[start_i:start_i + cfg.batch_size]
            if len(idx) < 2:  # batch norm needs two samples
                continue
            xb, mb, yb = train.x[idx], train.mask[idx], train.y[idx]
            xb, mb = _augment(xb, mb, signs, cfg, generator)
            loss = loss_fn(model(xb, mb), yb)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            total += loss.item() * len(idx)
            seen += len(idx)
            if should_stop is not None and should_stop():
                raise InterruptedError("training cancelled")
        record = {"epoch": epoch, "train_loss": total / max(seen, 1)}
        key = (epoch,)
        if val is not None:
            record["val_loss"], p = _bce(model, val)
            key = (-record["val_loss"],)
            if cfg.select == "f1":
                mats, truths = val.matrices(p), [f.groups for f in val.frames]
                record["val_f1"] = max(score(truths, detect(val.frames, mats, cfg.quick_clusterer, t)).f1
                                       for t in QUICK_THRESHOLDS)
                key = (record["val_f1"], -record["val_loss"])
        history.append(record)
        if best_key is None or key > best_key:
            best_key, best_state, best_epoch = key, copy.deepcopy(model.state_dict()), epoch
        if progress is not None:
            progress({**record, "best_epoch": best_epoch, "epochs": cfg.epochs})
        if epoch - best_epoch >= cfg.patience:
            break
    model.load_state_dict(best_state)
    model.eval()
    return TrainResult(model, best_epoch, epoch, history, time.perf_counter() - start)

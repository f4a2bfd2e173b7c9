"""Training one DANTE network on the ordered pairs of labelled frames: mirrored pairs as augmentation,
binary cross-entropy, Adam, early stopping on the validation loss. The choices around it (networks,
clusterers, temporal context, refits) are made in dante/learn/crossval.py."""

from __future__ import annotations

import copy
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import torch
from torch import nn

from dante.frames import Frame
from dante.learn.config import TrainConfig
from dante.learn.device import current
from dante.learn.geometry import mirror_signs, ordered_pairs, same_group_labels, symmetric_affinities
from dante.learn.model import Dante, DanteConfig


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


class PairScorer(Protocol):
    """One network or an ensemble of them: anything that scores batches of pair features."""

    def pair_probabilities(self, x: torch.Tensor, mask: torch.Tensor | None = None) -> np.ndarray: ...


def affinities(model: PairScorer, pairs: PairSet) -> list[np.ndarray]:
    return pairs.matrices(model.pair_probabilities(pairs.x, pairs.mask))


@dataclass
class TrainResult:
    model: Dante
    best_epoch: int
    epochs_run: int
    history: list[dict]  # per epoch: train_loss, val_loss
    seconds: float


def _mirror_half(x: torch.Tensor, signs: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """Half the pairs, drawn at random, mirrored (y -> -y, θ -> -θ): the labels do not change. The draw is
    on the CPU whatever the device, so a run draws the same halves on any device."""
    flip = (torch.rand(len(x), generator=generator) < 0.5).to(x.device)
    return torch.where(flip[:, None, None], x * signs, x)


def _batch_loss(model: Dante, loss_fn: nn.Module, pairs: PairSet, idx: torch.Tensor, signs: torch.Tensor,
                generator: torch.Generator, device: torch.device) -> torch.Tensor:
    """The training loss of the pairs `idx` of `pairs`, half of them mirrored."""
    xb, mb, yb = pairs.x[idx].to(device), pairs.mask[idx].to(device), pairs.y[idx].to(device)
    return loss_fn(model(_mirror_half(xb, signs, generator), mb), yb)


def _joint_order(joint: PairSet | None, count: int, generator: torch.Generator) -> torch.Tensor | None:
    """This epoch's draw of `count` of the joint pairs (all of them, shuffled, where there are fewer),
    repeated to `count` so that every training batch has its joint batch."""
    if joint is None or len(joint) == 0:
        return None
    draw = torch.randperm(len(joint), generator=generator)[:count]
    return draw.repeat(-(-count // len(draw)))[:count]


def _bce(model: Dante, pairs: PairSet) -> tuple[float, np.ndarray]:
    p = model.pair_probabilities(pairs.x, pairs.mask)
    y = pairs.y.numpy()
    eps = 1e-7
    loss = -np.mean(y * np.log(p + eps) + (1 - y) * np.log(1 - p + eps)) if len(y) else 0.0
    return float(loss), p


def _frozen(model: Dante, trainable: str) -> list[nn.Module]:
    """The encoders that stay as they are ("last": the dyad and context MLPs), their weights frozen."""
    if trainable not in ("all", "last"):
        raise ValueError(f"trainable: expected 'all' or 'last', got {trainable!r}")
    frozen: list[nn.Module] = [m for m in (model.dyad, model.context) if m is not None] if trainable == "last" else []
    for module in frozen:
        module.requires_grad_(False)
    return frozen


def train_model(model_config: DanteConfig, train: PairSet, val: PairSet | None, cfg: TrainConfig,
                progress: Callable[[dict], None] | None = None,
                should_stop: Callable[[], bool] | None = None, init: Dante | None = None,
                trainable: str = "all", joint: PairSet | None = None) -> TrainResult:
    """Train with BCE and mirrored augmentation; keep the weights of the best validation epoch.

    `progress` gets a dict per epoch; `should_stop` is polled between batches (cancel);
    `init` starts from a copy of that model's weights (fine-tuning); `trainable` "last": only the
    combining MLP and the output layer learn (the dyad and context encoders stay as they are, batch
    norm statistics included). `joint`: pairs of other data learnt beside the training pairs, each batch
    of `train` joined by a batch of as many of them (a fresh draw each epoch; the loss is the mean over
    both, so each side weighs half however large `joint` is). Without `val`, all `cfg.epochs` run and the
    last weights are kept.
    """
    start = time.perf_counter()
    torch.manual_seed(cfg.seed)
    generator = torch.Generator().manual_seed(cfg.seed)
    device = current()  # dante/learn/device.py: the CPU unless --device asked for a GPU
    model = copy.deepcopy(init) if init is not None else Dante(model_config)
    model.to(device)
    frozen = _frozen(model, trainable)
    learning = [q for q in model.parameters() if q.requires_grad]
    optimizer = torch.optim.Adam(learning, lr=cfg.lr, weight_decay=cfg.weight_decay)
    loss_fn = nn.BCEWithLogitsLoss()
    signs = torch.from_numpy(mirror_signs(train.x.shape[-1])).to(device)
    best_key, best_state, best_epoch, history = None, copy.deepcopy(model.state_dict()), 0, []
    epoch = 0
    for epoch in range(1, cfg.epochs + 1):
        model.train()
        for module in frozen:
            module.eval()
        order = torch.randperm(len(train), generator=generator)
        beside = _joint_order(joint, len(order), generator)
        total, seen = 0.0, 0
        for start_i in range(0, len(order), cfg.batch_size):
            idx = order[start_i:start_i + cfg.batch_size]
            if len(idx) < 2:  # batch norm needs two samples
                continue
            loss = _batch_loss(model, loss_fn, train, idx, signs, generator, device)
            drawn = beside[start_i:start_i + cfg.batch_size] if beside is not None else None
            if joint is not None and drawn is not None and len(drawn) >= 2:
                other = _batch_loss(model, loss_fn, joint, drawn, signs, generator, device)
                loss = (loss + other) / 2
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            total += loss.item() * len(idx)
            seen += len(idx)
            if should_stop is not None and should_stop():
                raise InterruptedError("training cancelled")
        record = {"epoch": epoch, "train_loss": total / max(seen, 1)}
        key: tuple[float, ...] = (epoch,)
        if val is not None:
            record["val_loss"], _ = _bce(model, val)
            key = (-record["val_loss"],)
        history.append(record)
        if best_key is None or key > best_key:
            best_key, best_state, best_epoch = key, copy.deepcopy(model.state_dict()), epoch
        if progress is not None:
            progress({**record, "best_epoch": best_epoch, "epochs": cfg.epochs})
        if epoch - best_epoch >= cfg.patience:
            break
    model.load_state_dict(best_state)
    for module in frozen:
        module.requires_grad_(True)
    model.eval()
    model.to("cpu")  # what is trained is used and saved from the CPU (a device is for the heavy loops)
    return TrainResult(model, best_epoch, epoch, history, time.perf_counter() - start)

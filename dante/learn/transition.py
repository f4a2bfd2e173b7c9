"""The transition model: a frame's groups given the groups of an earlier reviewed (or carried) frame.

DANTE answers "what are the groups in this frame alone?"; the review page asks "given the groups the
person just confirmed, what are the groups now?". For every ordered pair (i, j) at frame t this model
reads whether they were together in the reference frame r (the last reviewed one, `gap` frames back),
whether either is new since, and how the scene moved from r to t: each one's displacement and turn, the
pair's distance and facing then and now, and each one's distance and facing to the other's group of r.
A small MLP gives the chance they are together at t; `(p_ij + p_ji) / 2` weighs each pair, and the
groups are the partition nearest the reference's that the chances favour (`decode`: from the carried
partition, single people move and whole groups merge while the summed log-odds, less a `bias` chosen on
validation, grow). Everything it reads is in frames t and r: it runs causally, as live mode needs.

Training (`train_transition`) uses the training folds' labelled frames with their true reference groups
`gap` frames back, plus copies with the reference corrupted the way carried labels go wrong (a person
made alone as a carried newcomer is; a person left in a group they have left). Early stopping and the
bias are chosen on the validation frames; the test fold is never read. The checkpoint is self-describing
(`{"format", "config", "model", "bias", "meta"}`) and loads with ``torch.load(..., weights_only=True)``.
"""

from __future__ import annotations

import dataclasses
import io
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

from dante.data.fileio import atomic_write_bytes
from dante.errors import InputError, MissingFileError
from dante.frames import Frame, Groups, canonical_groups, groups_to_labels, labels_to_groups, same_partition
from dante.provenance import plain

FORMAT = "dante-transition/1"
Indices = Iterable[int]  # positions in a list of labelled frames (a list or a numpy array)
FEATURES = ("together before", "i new", "j new", "i alone before", "j alone before", "i's group size",
            "log gap", "distance", "distance before", "distance change", "i faces j", "j faces i",
            "i faced j", "j faced i", "i moved", "j moved", "i turned", "j turned", "j's rank among i's nearest",
            "i to j's group", "i faces j's group", "i to its group", "i to its group before", "i body faces j")
BIASES = tuple(np.round(np.arange(-3.0, 3.01, 0.25), 2))  # the decision offsets validation chooses among


@dataclass(frozen=True)
class TransitionConfig:
    hidden: int = 64  # width of each of the two hidden layers
    epochs: int = 40  # the most training epochs (early stopping may end sooner)
    patience: int = 5  # stop after this many epochs without a better validation loss
    lr: float = 3e-3  # Adam learning rate
    batch_size: int = 8192  # ordered pairs per batch
    gaps: tuple[int, ...] = (1, 3)  # how far back the reference frame of each training copy is
    corrupted: int = 1  # corrupted copies of each training example (besides the clean one)
    seed: int = 0  # the run's seed


class TransitionNet(nn.Module):
    """(B, F) pair features -> (B,) logits of being together."""

    def __init__(self, config: TransitionConfig):
        super().__init__()
        h = config.hidden
        self.mlp = nn.Sequential(nn.Linear(len(FEATURES), h), nn.ReLU(), nn.Linear(h, h), nn.ReLU(), nn.Linear(h, 1))
        self.mean: torch.Tensor
        self.std: torch.Tensor
        self.register_buffer("mean", torch.zeros(len(FEATURES)))  # feature standardisation, from training
        self.register_buffer("std", torch.ones(len(FEATURES)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.mlp((x - self.mean) / self.std).squeeze(-1)


# -- features ----------------------------------------------------------------------------------------


def _facing(positions: np.ndarray, heading: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """(N, M) cosine between each person's heading and the direction to each target."""
    d = targets[None, :, :] - positions[:, None, :]
    norm = np.linalg.norm(d, axis=-1)
    cos = (np.cos(heading)[:, None] * d[..., 0] + np.sin(heading)[:, None] * d[..., 1]) / np.maximum(norm, 1e-6)
    return np.where(norm > 1e-6, cos, 0.0)


def pair_features(frame: Frame, reference: Frame, groups: Groups | None, gap: int) -> np.ndarray:
    """(N, N, F) features of every ordered pair of `frame` given `reference` (gap frames back) and its
    groups `groups` (a partition of the reference's people)."""
    n = frame.n
    pos, head = frame.positions, frame.angles[:, 0]
    where = {p: k for k, p in enumerate(reference.ids)}
    seen = np.array([p in where for p in frame.ids])
    idx = np.array([where.get(p, 0) for p in frame.ids])
    pos_r = np.where(seen[:, None], reference.positions[idx], pos)
    head_r = np.where(seen, reference.angles[idx, 0], head)
    label_r = groups_to_labels(reference.ids, groups or ())[idx] if reference.n else np.zeros(n, int)
    label = np.where(seen, label_r, -1 - np.arange(n))  # newcomers: each in a group of their own
    together = (label[:, None] == label[None, :]) & ~np.eye(n, dtype=bool)
    size = together.sum(1) + 1

    dist = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
    dist_r = np.linalg.norm(pos_r[:, None] - pos_r[None], axis=-1)
    moved = np.linalg.norm(pos - pos_r, axis=-1)
    turned = np.abs((head - head_r + math.pi) % (2 * math.pi) - math.pi)
    rank = np.argsort(np.argsort(dist + np.eye(n) * 1e9, axis=1), axis=1)

    # each j's reference group without i: its centroid, and i's distance and facing to it
    mates = together.astype(float)
    centroid_of_j = np.empty((n, n, 2))
    for i in range(n):
        w = mates.copy()
        w[:, i] = 0.0  # i is not part of j's group as seen from i
        w[np.arange(n), np.arange(n)] = 1.0
        centroid_of_j[i] = (w @ pos) / w.sum(1, keepdims=True)
    to_group = np.linalg.norm(centroid_of_j - pos[:, None, :], axis=-1)
    cos_group = np.stack([_facing(pos[i:i + 1], head[i:i + 1], centroid_of_j[i])[0] for i in range(n)])
    own = np.where(size > 1, (dist * mates).sum(1) / np.maximum(size - 1, 1), 0.0)
    own_r = np.where(size > 1, (dist_r * mates).sum(1) / np.maximum(size - 1, 1), 0.0)
    body = frame.angles[:, 1] if frame.has_body else head
    faces, faced = _facing(pos, head, pos), _facing(pos_r, head_r, pos_r)

    rows = lambda v: np.broadcast_to(v[:, None], (n, n))  # noqa: E731  # a per-person value, as person i
    cols = lambda v: np.broadcast_to(v[None, :], (n, n))  # noqa: E731  # ... and as person j
    x = np.stack([
        together, rows(~seen), cols(~seen), rows(size == 1), cols(size == 1), rows(np.minimum(size, 10) / 10),
        np.full((n, n), math.log1p(gap)), dist, dist_r, dist - dist_r,
        faces, faces.T, faced, faced.T, rows(moved), cols(moved), rows(turned), cols(turned),
        np.minimum(rank, 8) / 8, to_group, cos_group, rows(own), rows(own_r), _facing(pos, body, pos),
    ], axis=-1).astype(np.float32)
    return x


def carried(frame: Frame, groups: Groups | None) -> Groups:
    """The reference's groups on this frame's people: who left is dropped, newcomers stand alone."""
    present = set(frame.ids)
    kept = [[p for p in g if p in present] for g in groups or ()]
    known = {p for g in kept for p in g}
    return canonical_groups(frame.ids, [g for g in kept if g] + [[p] for p in frame.ids if p not in known])


# -- decoding ----------------------------------------------------------------------------------------


def _score(weights: np.ndarray, labels: np.ndarray) -> float:
    same = labels[:, None] == labels[None, :]
    return float(np.triu(weights * same, 1).sum())


def decode(weights: np.ndarray, start: np.ndarray, rounds: int = 50) -> np.ndarray:
    """The partition (labels) that local search reaches from `start`, maximising the summed weights of
    pairs put together: each step takes the best single move (one person to another group or alone) or
    merge of two groups, while it gains."""
    labels = start.copy()
    n = len(labels)
    best = _score(weights, labels)
    for _ in range(rounds):
        gain, choice = 1e-9, None
        groups = sorted(set(labels.tolist()))
        fresh = max(groups) + 1
        for i in range(n):
            for target in groups + [fresh]:
                if target == labels[i] or (target == fresh and (labels == labels[i]).sum() == 1):
                    continue
                trial = labels.copy()
                trial[i] = target
                s = _score(weights, trial)
                if s - best > gain:
                    gain, choice = s - best, trial
        for a in groups:
            for b in groups:
                if a < b:
                    trial = np.where(labels == b, a, labels)
                    s = _score(weights, trial)
                    if s - best > gain:
                        gain, choice = s - best, trial
        if choice is None:
            break
        labels, best = choice, best + gain
    return labels


# -- the model ---------------------------------------------------------------------------------------


@dataclass
class TransitionModel:
    """A trained transition network and the decision bias chosen on validation."""

    config: TransitionConfig
    net: TransitionNet
    bias: float = 0.0
    meta: dict = field(default_factory=dict)  # where it came from: data, split, scores, machine

    def chances(self, frame: Frame, reference: Frame, groups: Groups | None, gap: int = 1) -> np.ndarray:
        """(N, N) symmetric chances that each pair is together at `frame`."""
        if frame.n < 2:
            return np.zeros((frame.n, frame.n))
        x = pair_features(frame, reference, groups, gap)
        with torch.no_grad():
            p = torch.sigmoid(self.net(torch.from_numpy(x.reshape(-1, x.shape[-1])))).numpy().reshape(frame.n, -1)
        p = (p + p.T) / 2
        np.fill_diagonal(p, 0.0)
        return p

    def groups(self, frame: Frame, reference: Frame, groups: Groups | None, gap: int = 1,
               bias: float | None = None) -> Groups:
        """The frame's groups given the reference frame's."""
        if frame.n < 2:
            return carried(frame, groups)
        return self.decoded(frame, groups, self.chances(frame, reference, groups, gap), bias)

    def decoded(self, frame: Frame, groups: Groups | None, chances: np.ndarray, bias: float | None = None) -> Groups:
        """The groups that the pair `chances` favour, searched from the carried partition."""
        start = carried(frame, groups)
        if frame.n < 2:
            return start
        p = np.clip(chances, 1e-6, 1 - 1e-6)
        weights = np.log(p / (1 - p)) - (self.bias if bias is None else bias)
        return labels_to_groups(frame.ids, decode(weights, groups_to_labels(frame.ids, start)))

    def save(self, path: str | Path) -> None:
        state = {k: v.detach().cpu() for k, v in self.net.state_dict().items()}
        blob = {"format": FORMAT, "config": plain(dataclasses.asdict(self.config)), "model": state,
                "bias": float(self.bias), "features": list(FEATURES), "meta": plain(self.meta)}
        buffer = io.BytesIO()
        torch.save(blob, buffer)
        atomic_write_bytes(path, buffer.getvalue())

    @classmethod
    def load(cls, path: str | Path) -> TransitionModel:
        path = Path(path)
        if not path.is_file():
            raise MissingFileError(f"{path}: no such transition checkpoint; expected a file `dante train NAME "
                                   "--transition` wrote")
        try:
            blob = torch.load(path, map_location="cpu", weights_only=True)
        except Exception as e:  # a damaged or foreign file: torch says why in many ways
            raise InputError(f"{path}: not a readable checkpoint ({str(e).splitlines()[0][:160]})") from None
        if not isinstance(blob, dict) or blob.get("format") != FORMAT:
            raise InputError(f"{path}: expected a transition checkpoint ({FORMAT}), found "
                             f"{blob.get('format') if isinstance(blob, dict) else type(blob).__name__!r}")
        if list(blob["features"]) != list(FEATURES):
            raise InputError(f"{path}: trained on other features than this version reads; train it again")
        given: dict = {k: tuple(v) if isinstance(v, list) else v for k, v in blob["config"].items()}
        config = TransitionConfig(**given)
        net = TransitionNet(config)
        net.load_state_dict(blob["model"])
        net.eval()
        return cls(config, net, float(blob["bias"]), dict(blob["meta"]))



# -- training ----------------------------------------------------------------------------------------

Step = tuple[Frame, Frame, Groups | None, int]  # (frame, reference frame, reference groups, gap)


def corrupt(reference: Frame, groups: Groups | None, rng: np.random.Generator) -> Groups | None:
    """The reference groups gone wrong as carried labels do: one person alone (a carried newcomer), or
    one person left in a group they are not in."""
    if reference.n < 2 or groups is None:
        return groups
    labels = groups_to_labels(reference.ids, groups)
    k = int(rng.integers(reference.n))
    if rng.random() < 0.5:
        labels[k] = labels.max() + 1
    else:
        others = [v for v in set(labels.tolist()) if v != labels[k]]
        if not others:
            return groups
        labels[k] = int(rng.choice(others))
    return labels_to_groups(reference.ids, labels)


def training_steps(frames: Sequence[Frame], indices: Indices, config: TransitionConfig,
                   rng: np.random.Generator) -> list[Step]:
    """Clean and corrupted steps to each of `indices` (into `frames`, labelled, in time order) from a
    reference `gap` frames back that is also among `indices`."""
    chosen = set(int(i) for i in indices)
    steps: list[Step] = []
    for t in sorted(chosen):
        for gap in config.gaps:
            r = t - gap
            if r not in chosen:
                continue
            ref = frames[r]
            steps.append((frames[t], ref, ref.groups, gap))
            steps += [(frames[t], ref, corrupt(ref, ref.groups, rng), gap) for _ in range(config.corrupted)]
    return steps


def review_steps(frames: Sequence[Frame], indices: Indices, readable: Indices | None = None) -> list[Step]:
    """Each of `indices` from the frame just before it, reviewed with its true labels (gap 1); only
    where that frame is among `readable` (default: any), so that validation never reads a test label."""
    allowed = None if readable is None else set(int(i) for i in readable)
    return [(frames[t], frames[t - 1], frames[t - 1].groups, 1) for t in indices
            if t >= 1 and (allowed is None or t - 1 in allowed)]


def _tensors(steps: Sequence[Step]) -> tuple[torch.Tensor, torch.Tensor]:
    xs, ys = [], []
    for frame, ref, groups, gap in steps:
        if frame.n < 2:
            continue
        x = pair_features(frame, ref, groups, gap)
        labels = groups_to_labels(frame.ids, frame.groups or ())
        off = ~np.eye(frame.n, dtype=bool)
        xs.append(x[off])
        ys.append((labels[:, None] == labels[None, :])[off].astype(np.float32))
    if not xs:
        raise InputError("expected labelled frames with a labelled frame before them to train a transition model")
    return torch.from_numpy(np.concatenate(xs)), torch.from_numpy(np.concatenate(ys))


def exact_shares(model: TransitionModel, steps: Sequence[Step], biases: Sequence[float]) -> dict[float, float]:
    """bias -> share of steps whose groups the model gets exactly right with it (the chances are the
    same for every bias: computed once per step)."""
    return exact_shares_of(model, steps, [model.chances(f, r, g, gap) for f, r, g, gap in steps], biases)


def exact_shares_of(model: TransitionModel, steps: Sequence[Step], chances: Sequence[np.ndarray],
                    biases: Sequence[float]) -> dict[float, float]:
    """bias -> share of steps exactly right when each step's pairs have the given `chances`."""
    return {b: float(np.mean([same_partition(model.decoded(f, g, c, b), f.groups)
                              for (f, _, g, _), c in zip(steps, chances)])) for b in biases}


def train_transition(frames: Sequence[Frame], train: Indices, val: Indices,
                     config: TransitionConfig = TransitionConfig(),
                     progress: Callable[[dict], None] | None = None) -> TransitionModel:
    """A transition model trained on steps into the `train` frames (indices into the labelled, time-ordered
    `frames`), early-stopped on the validation steps' loss, its bias chosen on their exact share."""
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    x, y = _tensors(training_steps(frames, train, config, rng))
    train, val = [int(i) for i in train], [int(i) for i in val]
    readable = train + val
    once = dataclasses.replace(config, corrupted=1)
    val_steps = review_steps(frames, val, readable) + training_steps(frames, val, once, rng)
    vx, vy = _tensors(val_steps)
    net = TransitionNet(config)
    net.mean.copy_(x.mean(0))
    net.std.copy_(x.std(0).clamp_min(1e-3))
    optimiser = torch.optim.Adam(net.parameters(), lr=config.lr)
    loss_of: Callable[[torch.Tensor, torch.Tensor], torch.Tensor] = nn.BCEWithLogitsLoss()
    best, best_state, waited = math.inf, None, 0
    for epoch in range(config.epochs):
        net.train()
        order = torch.randperm(len(x))
        for start in range(0, len(x), config.batch_size):
            batch = order[start:start + config.batch_size]
            optimiser.zero_grad()
            loss = loss_of(net(x[batch]), y[batch])
            loss.backward()
            optimiser.step()
        net.eval()
        with torch.no_grad():
            val_loss = float(loss_of(net(vx), vy))
        if progress:
            progress({"epoch": epoch + 1, "epochs": config.epochs, "val_loss": val_loss})
        if val_loss < best - 1e-5:
            best, best_state, waited = val_loss, {k: v.clone() for k, v in net.state_dict().items()}, 0
        else:
            waited += 1
            if waited >= config.patience:
                break
    assert best_state is not None
    net.load_state_dict(best_state)
    net.eval()
    model = TransitionModel(config, net)
    shares = exact_shares(model, review_steps(frames, val, readable), BIASES)
    model.bias = max(shares, key=lambda b: (shares[b], -abs(b)))
    model.meta = {"val_loss": best, "val_exact": shares[model.bias], "bias_choices": len(BIASES)}
    return model

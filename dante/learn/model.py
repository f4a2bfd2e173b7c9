"""The DANTE network: dyad MLP + max-pooled context MLP + combining MLP -> affinity of a pair."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from dante.frames import Frame
from dante.learn.geometry import feature_size, mirror_signs, pair_features


@dataclass(frozen=True)
class DanteConfig:
    angles: tuple[int, ...] = (0,)  # angle columns of a frame to use: 0 = head, 1 = body
    velocity: bool = False  # add each person's normalised velocity (for data without orientation)
    use_context: bool = True  # False gives DANTE-NoContext
    dyad: tuple[int, ...] = (32, 64)  # widths of the per-person dyad MLP (applied to i and to j)
    context: tuple[int, ...] = (64, 128)  # widths of the per-person context MLP, max-pooled over people
    combine: tuple[int, ...] = (128, 32)  # widths of the combining MLP before the sigmoid unit
    dropout: float = 0.1  # after every hidden layer
    batch_norm: bool = True  # before every ReLU
    mirror_average: bool = True  # at inference, average a pair's affinity with its mirrored copy

    @property
    def n_features(self) -> int:
        return feature_size(len(self.angles), self.velocity)

    @property
    def n_combine(self) -> int:
        """Inputs of the combining MLP: both dyad encodings and the pooled context."""
        return 2 * self.dyad[-1] + (self.context[-1] if self.use_context else 0)

    def multiply_adds(self, n_people: int) -> int:
        """Multiply-adds of one ordered pair's affinity (one network, one copy) in a frame of n_people."""
        def mlp(n_in: int, widths: tuple[int, ...]) -> int:
            return sum(a * b for a, b in zip((n_in, *widths), widths))
        context = max(n_people - 2, 0) * mlp(self.n_features, self.context) if self.use_context else 0
        sigmoid_inputs = self.combine[-1] if self.combine else self.n_combine
        return 2 * mlp(self.n_features, self.dyad) + context + mlp(self.n_combine, self.combine) + sigmoid_inputs

    @property
    def inputs(self) -> tuple:
        """What `pair_features` reads of this config: networks with the same inputs read the same features."""
        return self.angles, self.velocity

    def pair_features(self, frame: Frame, pairs=None) -> np.ndarray:
        """(P, N, F) features of a frame's ordered pairs as this model reads them."""
        return pair_features(frame.positions, frame.angles[:, list(self.angles)],
                             frame.velocity if self.velocity else None, pairs)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "DanteConfig":
        known = {f.name for f in dataclasses.fields(cls)}
        kwargs: dict = {k: tuple(v) if isinstance(v, list) else v for k, v in d.items() if k in known}
        return cls(**kwargs)


def _mlp(n_in: int, widths: tuple[int, ...], dropout: float, batch_norm: bool) -> nn.Sequential:
    layers: list[nn.Module] = []
    for width in widths:
        layers.append(nn.Linear(n_in, width))
        if batch_norm:
            layers.append(nn.BatchNorm1d(width))
        layers.append(nn.ReLU())
        if dropout:
            layers.append(nn.Dropout(dropout))
        n_in = width
    return nn.Sequential(*layers)


def _folded(mlp: nn.Sequential) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """(weight, bias) of every Linear of an _mlp with the eval-mode batch norm after it folded in."""
    layers: list[tuple[torch.Tensor, torch.Tensor]] = []
    for module in mlp:
        if isinstance(module, nn.Linear):
            layers.append((module.weight, module.bias))
        elif isinstance(module, nn.BatchNorm1d):
            assert module.running_var is not None and module.running_mean is not None  # tracked: eval mode
            w, b = layers[-1]
            scale = module.weight / torch.sqrt(module.running_var + module.eps)
            layers[-1] = (w * scale[:, None], (b - module.running_mean) * scale + module.bias)
    return layers


def _run(layers: list[tuple[torch.Tensor, torch.Tensor]], h: torch.Tensor) -> torch.Tensor:
    for w, b in layers:  # every layer of an _mlp ends in a ReLU
        h = nn.functional.linear(h, w, b).clamp_min_(0)
    return h


class Dante(nn.Module):
    def __init__(self, config: DanteConfig):
        super().__init__()
        self.config = c = config
        self.dyad = _mlp(c.n_features, c.dyad, c.dropout, c.batch_norm)
        self.context = _mlp(c.n_features, c.context, c.dropout, c.batch_norm) if c.use_context else None
        self.combine = _mlp(c.n_combine, c.combine, c.dropout, c.batch_norm)
        self.out = nn.Linear(c.combine[-1] if c.combine else c.n_combine, 1)
        self._inference: dict | None = None  # folded layers for eval mode (see _folded_layers)

    def forward(self, x: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
        """Logits (B,) of pairs x (B, N, F): person 0 is i, 1 is j, the rest their context.

        mask (B, N - 2) marks the real context people where frames of different sizes were padded.
        """
        b, n, f = x.shape
        dyad = self.dyad(x[:, :2].reshape(b * 2, f)).reshape(b, -1)  # (B, 2 * d_dyad)
        parts = [dyad]
        if self.context is not None:
            width = self.config.context[-1]
            others = x[:, 2:]  # (B, N - 2, F)
            if mask is None:
                mask = torch.ones(others.shape[:2], dtype=torch.bool, device=x.device)
            h = x.new_zeros(b, n - 2, width)
            if mask.any():
                h[mask] = self.context(others[mask])
            # ReLU outputs are >= 0, so zeros of absent people never win the max; no context -> zeros
            parts.append(h.max(dim=1).values if n > 2 else x.new_zeros(b, width))
        return self.out(self.combine(torch.cat(parts, dim=1))).squeeze(1)

    def _folded_layers(self) -> dict[str, list[tuple[torch.Tensor, torch.Tensor]]]:
        """The folded layers of every MLP. In eval mode they are kept until the weights can change: a
        switch to training mode or a state dict loaded. (Weights edited in place in eval mode need
        invalidate_inference().) In training mode they are folded afresh on every call."""
        if self._inference is None or self.training:
            mlps = {"dyad": self.dyad, "context": self.context, "combine": self.combine}
            folded = {k: _folded(m) for k, m in mlps.items() if m is not None}
            if self.training:
                return folded
            self._inference = folded
        return self._inference

    def invalidate_inference(self) -> None:
        self._inference = None

    def train(self, mode: bool = True):
        self.invalidate_inference()
        return super().train(mode)

    def load_state_dict(self, *args, **kwargs):
        self.invalidate_inference()
        return super().load_state_dict(*args, **kwargs)

    def _apply(self, *args, **kwargs):  # .to(device) and the like: the folded copies stay where they were
        self.invalidate_inference()
        return super()._apply(*args, **kwargs)

    @torch.no_grad()
    def eval_logits(self, x: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
        """What forward() gives in eval mode, computed faster: batch norm folded into the linear layers,
        the context people laid out person-major so the max-pool reduces contiguous rows."""
        b, n, f = x.shape
        layers = self._folded_layers()
        dyad = _run(layers["dyad"], x[:, :2].reshape(b * 2, f)).reshape(b, -1)  # (B, 2 * d_dyad)
        parts = [dyad]
        if self.context is not None:
            width = self.config.context[-1]
            if n > 2:
                others = x[:, 2:].transpose(0, 1).reshape((n - 2) * b, f)  # (N - 2) blocks of B rows
                h = _run(layers["context"], others).view(n - 2, b, width)
                if mask is not None:  # ReLU outputs are >= 0: zeroed absent people never win the max
                    h = h * mask.t().unsqueeze(-1).to(h.dtype)
                parts.append(h.amax(dim=0))
            else:
                parts.append(x.new_zeros(b, width))
        h = _run(layers["combine"], torch.cat(parts, dim=1))
        return torch.addmm(self.out.bias, h, self.out.weight.t()).squeeze(1)

    @torch.no_grad()
    def pair_probabilities(self, x: torch.Tensor, mask: torch.Tensor | None = None,
                           rows: int = 2 ** 14) -> np.ndarray:
        """(B,) affinities of pairs x (B, N, F) in eval mode, averaged with the mirrored copy if configured;
        in chunks of about `rows` context people (cache-sized: twice as fast as one chunk for 50 people)."""
        device = self.out.weight.device  # the inputs go where the weights are (a GPU while training there)
        signs = torch.from_numpy(mirror_signs(x.shape[-1])).to(device)
        chunk = max(1, rows // x.shape[1])
        out = []
        for start in range(0, len(x), chunk):
            xb = x[start:start + chunk].to(device)
            mb = None if mask is None else mask[start:start + chunk].to(device)
            if self.config.mirror_average:  # the pairs and their mirrored copies in one pass
                mb = None if mb is None else torch.cat([mb, mb])
                p = torch.sigmoid(self.eval_logits(torch.cat([xb, xb * signs]), mb)).view(2, -1).mean(0)
            else:
                p = torch.sigmoid(self.eval_logits(xb, mb))
            out.append(p)
        return torch.cat(out).cpu().numpy().astype(np.float64) if out else np.zeros(0)

"""Self-describing DANTE checkpoints: an ensemble of networks plus the clusterer that turns their
affinities into groups, and everything needed to tell where the model came from.

A checkpoint file holds only tensors and plain Python values, so it loads with
``torch.load(path, weights_only=True)`` and the model is rebuilt from the file alone.
"""

from __future__ import annotations

import io
import json
import pickle
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from dante.data.fileio import atomic_write_bytes
from dante.errors import InputError, MissingFileError
from dante.frames import Frame, Groups
from dante.learn.clustering import cluster_groups
from dante.learn.device import current
from dante.learn.geometry import (
    features_seen_by_pairs,
    near_pairs,
    nearest_context,
    ordered_pairs,
    symmetric_affinities,
)
from dante.learn.model import Dante, DanteConfig
from dante.learn.selection import Selection
from dante.learn.temporal import sequence_runs, smoothed_groups
from dante.provenance import ModelMeta

FORMAT = "dante-checkpoint/1"
# Crowds. Every pair of a frame has everyone else as context, cost O(N^3). The networks learnt from frames
# of 6 to 18 people; in a crowd each pair's context is its CONTEXT nearest others (nearest to the pair's
# midpoint), which holds at most 18 people as in training, and only pairs closer than PAIR_RADIUS are
# scored above CROWD people (the others 0: no conversation spans that). Up to CONTEXT + 2 people this is
# the exact pass (everyone is in every pair's context), so Cocktail Party and SALSA are unchanged. On
# synthetic crowds of 100 and 200 it is 3 to 5 times faster than everyone as context and closer to the
# truth (T=1 F1 0.87 against 0.62 with the Cocktail model; benchmarks/affinity_speed.py).
CONTEXT = 16
CROWD = 30
PAIR_RADIUS = 3.0  # metres


@dataclass
class DanteModel:
    """An ensemble of DANTE networks sharing one config, and its clusterer."""

    config: DanteConfig
    members: list[Dante]
    method: str = "log-odds"  # clusterer of a frame on its own
    threshold: float = 0.5
    meta: ModelMeta = field(default_factory=ModelMeta)  # where it came from (dante/provenance.py)
    sequence: Selection | None = None  # clusterer and temporal variant for frames in sequence (None: as above)

    @property
    def sequence_selection(self) -> Selection:
        return self.sequence or Selection(self.method, self.threshold)

    def pair_probabilities(self, x: torch.Tensor, mask: torch.Tensor | None = None) -> np.ndarray:
        """(B,) affinities of pairs averaged over the members."""
        return np.mean([m.pair_probabilities(x, mask) for m in self.members], axis=0)

    def affinity_matrix(self, frame: Frame, crowd: bool = True) -> np.ndarray:
        """(N, N) symmetric affinities of one frame: one batched pass per member; above CONTEXT + 2 people
        each pair sees its CONTEXT nearest others, and above CROWD people only near pairs are scored,
        unless `crowd` is False (every pair with everyone as context, whatever the cost)."""
        if frame.n < 2:
            return np.zeros((frame.n, frame.n))
        if crowd and frame.n > CONTEXT + 2:
            return self.crowd_affinities(frame)
        feats = self.config.pair_features(frame)
        return symmetric_affinities(frame.n, self.pair_probabilities(torch.from_numpy(feats)))

    def crowd_affinities(self, frame: Frame) -> np.ndarray:
        """(N, N) affinities with each pair's CONTEXT nearest others as its context, of every pair (up to
        CROWD people) or of the pairs closer than PAIR_RADIUS (0 for the others)."""
        pairs = near_pairs(frame.positions, PAIR_RADIUS) if frame.n > CROWD else ordered_pairs(frame.n)
        if not len(pairs[0]):
            return np.zeros((frame.n, frame.n))
        order = nearest_context(frame.positions, pairs, CONTEXT)
        angles = frame.angles[:, list(self.config.angles)]
        x = features_seen_by_pairs(frame.positions, angles, frame.velocity if self.config.velocity else None, order)
        mask = torch.from_numpy(order[:, 2:] >= 0)
        return symmetric_affinities(frame.n, self.pair_probabilities(torch.from_numpy(x), mask), pairs)

    def check_frame(self, frame: Frame) -> None:
        need = max(self.config.angles) + 1
        if frame.angles.shape[1] < need:
            raise InputError(f"this model uses {need} angle(s) per person (trained on "
                             f"{self.meta.dataset.name or '?'}); the frame has {frame.angles.shape[1]}")
        if self.config.velocity and frame.velocity is None:
            raise InputError("this model uses velocities; the frame has none")

    def groups(self, frame: Frame, affinities: np.ndarray | None = None) -> Groups:
        A = self.affinity_matrix(frame) if affinities is None else affinities
        return cluster_groups(frame.ids, A, self.method, self.threshold)

    def sequence_groups(self, frames: Sequence[Frame], matrices: Sequence[np.ndarray] | None = None,
                        order: Sequence[int] | None = None, causal: bool = False) -> list[Groups]:
        """Groups of frames in time order under the sequence selection (its temporal variant reads the
        neighbouring frames' affinities within each run, later ones too unless `causal`; `order`: the
        frames' places in their dataset)."""
        s = self.sequence_selection
        matrices = [self.affinity_matrix(f) for f in frames] if matrices is None else matrices
        return smoothed_groups(frames, matrices, s.temporal, s.method, s.threshold, sequence_runs(frames, order),
                               causal=causal)

    # -- files ------------------------------------------------------------------------------------

    def to_state(self, half: bool = True) -> dict:
        def pack(sd):
            return {k: (v.half() if half and v.is_floating_point() else v).detach().cpu().clone()  # loads anywhere
                    for k, v in sd.items()}
        return {"format": FORMAT, "config": self.config.to_dict(),
                "members": [pack(m.state_dict()) for m in self.members],
                "clusterer": {"method": self.method, "threshold": float(self.threshold),
                              **({"sequence": self.sequence.to_dict()} if self.sequence else {})},
                "meta": self.meta.to_dict()}

    def save(self, path: str | Path) -> None:
        buffer = io.BytesIO()
        torch.save(self.to_state(), buffer)
        atomic_write_bytes(path, buffer.getvalue())

    @classmethod
    def from_state(cls, state: dict, source: str = "checkpoint") -> "DanteModel":
        if not isinstance(state, dict) or state.get("format") != FORMAT:
            found = state.get("format") if isinstance(state, dict) else type(state).__name__
            raise InputError(f"{source}: expected a {FORMAT} file, found format {found!r}")
        missing = [k for k in ("config", "members", "clusterer") if k not in state]
        if missing:
            raise InputError(f"{source}: a {FORMAT} file holds config, members and clusterer; this one lacks "
                             f"{', '.join(missing)}")
        try:
            config = DanteConfig.from_dict(state["config"])
            members = []
            for sd in state["members"]:
                m = Dante(config)
                m.load_state_dict({k: v.float() if v.is_floating_point() else v for k, v in sd.items()})
                m.eval()
                members.append(m.to(current()))  # dante/learn/device.py: the CPU unless --device said otherwise
            c = state["clusterer"]
            method, threshold = c["method"], float(c["threshold"])
            sequence = Selection.from_dict(c["sequence"]) if c.get("sequence") else None
        except (KeyError, TypeError, ValueError, RuntimeError, AttributeError) as e:
            raise InputError(f"{source}: the networks or clusterer do not match its config "
                             f"({e.__class__.__name__}: {str(e)[:200]})") from None
        meta = ModelMeta.from_dict(state.get("meta"))
        return cls(config, members, method, threshold, meta, sequence)

    @classmethod
    def load(cls, path: str | Path) -> "DanteModel":
        path = Path(path)
        try:
            state = torch.load(path, map_location="cpu", weights_only=True)
        except FileNotFoundError:
            raise MissingFileError(f"{path}: no such checkpoint") from None
        except pickle.UnpicklingError as e:
            if "Unsupported global" not in str(e):  # not a checkpoint's pickle at all
                raise InputError(f"{path}: not a readable DANTE checkpoint (not a PyTorch file of tensors)") from None
            # objects beyond tensors and plain values: never loaded
            found = str(e).split("Unsupported global: GLOBAL ")[-1].split(" ")[0]
            raise InputError(f"{path}: not a DANTE checkpoint: it holds Python objects"
                             f" ({found}), which are refused because loading them could run "
                             "code; expected a file `dante train` or the viewer's Retrain wrote") from None
        except Exception as e:  # truncated files, other formats
            detail = str(e).splitlines()[0][:160] if str(e) else ""
            raise InputError(f"{path}: not a readable DANTE checkpoint ({e.__class__.__name__}: {detail})") from None
        return cls.from_state(state, str(path))

    def digest(self) -> str:
        """A hash of everything its predictions depend on: config, weights, clusterers."""
        import hashlib

        h = hashlib.sha256(json.dumps({"config": self.config.to_dict(), "method": self.method,
                                       "threshold": self.threshold,
                                       "sequence": self.sequence.to_dict() if self.sequence else None},
                                      sort_keys=True).encode())
        for member in self.members:
            for name, tensor in member.state_dict().items():
                h.update(name.encode())
                h.update(tensor.detach().cpu().contiguous().numpy().tobytes())
        return h.hexdigest()

    def round_trip(self) -> "DanteModel":
        """This model as it will be after save + load (weights stored in half precision)."""
        return DanteModel.from_state(self.to_state(), "memory")


class ModelFamily:
    """The checkpoints of one training run (fold0.pt ... and all.pt, by stem): each frame a fold held
    out goes to that fold's model, every other frame to the model of all frames."""

    def __init__(self, models: dict[str, DanteModel]):
        if not models:
            raise InputError("expected at least one DANTE checkpoint")
        self.models = models
        self.all = models.get("all") or next(iter(models.values()))
        self.by_key = {key: model for model in models.values() for key in model.meta.frames.test}

    @classmethod
    def load(cls, path: str | Path) -> "ModelFamily":
        """A folder of checkpoints, or one .pt file (a family of one model for every frame)."""
        path = Path(path)
        if not path.exists():
            raise MissingFileError(f"{path}: no such checkpoint or folder of checkpoints")
        if path.is_file():
            return cls({"all": DanteModel.load(path)})
        paths = sorted(path.glob("*.pt"))
        if not paths:
            raise MissingFileError(f"{path}: expected DANTE checkpoints (fold0.pt ... all.pt); found none")
        return cls({p.stem: DanteModel.load(p) for p in paths})

    def digest(self) -> str:
        import hashlib

        return hashlib.sha256("".join(f"{name}:{m.digest()}" for name, m in sorted(self.models.items())).encode()
                              ).hexdigest()

    @property
    def folds(self) -> list[DanteModel]:
        return [m for name, m in sorted(self.models.items()) if name.startswith("fold")]

    def trained_on(self, digest: str) -> bool:
        """True when some model of the family was trained on data with this digest."""
        return any(m.meta.dataset.digest == digest for m in self.models.values())

    def model_for(self, key: str, held_out: bool = True) -> DanteModel:
        """The fold model whose test fold holds frame `key` (held_out), else the model of all frames."""
        return self.by_key.get(key, self.all) if held_out else self.all

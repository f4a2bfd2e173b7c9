"""Which device the networks train and run on: `--device auto|cpu|cuda|mps` (auto: a GPU where torch sees
one, else the CPU). One setting per process (`use_device`), read where tensors meet the networks: the
training batches go to it, and the inputs of a forward pass go to the device of the network's weights.
Checkpoints are always written from CPU copies and read onto the CPU first, so they load anywhere.
On the CPU nothing moves: the results are the CPU's, bit for bit."""

from __future__ import annotations

import torch

from dante.errors import InputError

DEVICES = ("auto", "cpu", "cuda", "mps")

_current = torch.device("cpu")


def _mps_available() -> bool:
    backend = getattr(torch.backends, "mps", None)
    return bool(backend is not None and backend.is_available())


def resolve(name: str = "auto") -> torch.device:
    """The torch device `name` stands for; a GPU asked for that torch cannot see is one clear error."""
    if name not in DEVICES:
        raise InputError(f"--device: expected one of {', '.join(DEVICES)}, found {name!r}")
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "mps" if _mps_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise InputError(f"--device cuda: torch {torch.__version__} sees no CUDA GPU here (a CPU build, or no "
                         "driver); use --device cpu, or install a CUDA build of torch")
    if name == "mps" and not _mps_available():
        raise InputError("--device mps: torch sees no Apple GPU (MPS) here; use --device cpu")
    return torch.device(name)


def use_device(name: str = "auto") -> torch.device:
    """Train and run on `name` from now on in this process; returns the device chosen."""
    global _current
    _current = resolve(name)
    return _current


def current() -> torch.device:
    """The device set by `use_device` (the CPU until then)."""
    return _current

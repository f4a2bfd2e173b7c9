"""Affinities + clustering per frame: the batched path against a pair-by-pair Python loop.

    python benchmarks/affinity_speed.py [--model models/cocktail/all.pt] [--frames 20]

For synthetic crowds of N = 6, 18, 50, 100 people, prints milliseconds per frame (median) of
(a) one batched forward pass per ensemble member over all N(N-1) pairs, symmetrised, then clustered, and
(b) the same affinities computed pair by pair in a Python loop (one forward pass per ordered pair),
then clustered; and the ratio. The machine is printed with the numbers.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np
import torch

from dante import SyntheticConfig, generate
from dante.checkpoint import DanteModel
from dante.clustering import cluster
from dante.geometry import ordered_pairs
from dante.model import Dante, DanteConfig
from dante.resources import checkpoint_dir


def loop_affinities(model: DanteModel, frame) -> np.ndarray:
    n = frame.n
    directed = np.zeros((n, n))
    for i, j in zip(*ordered_pairs(n)):
        feats = model.config.pair_features(frame, (np.array([i]), np.array([j])))
        directed[i, j] = model.pair_probabilities(torch.from_numpy(feats))[0]
    return (directed + directed.T) / 2


def timed(fn, frames, repeat=1):
    times = []
    for f in frames:
        start = time.perf_counter()
        for _ in range(repeat):
            fn(f)
        times.append((time.perf_counter() - start) / repeat * 1000)
    return float(np.median(times))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--model", default=str(checkpoint_dir() / "cocktail" / "all.pt"))
    p.add_argument("--frames", type=int, default=20)
    p.add_argument("--threads", type=int, default=0)
    args = p.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    try:
        model = DanteModel.load(args.model)
    except FileNotFoundError:
        config = DanteConfig()
        model = DanteModel(config, [Dante(config).eval()])
    print(f"machine: {platform.machine()}, {torch.get_num_threads()} torch threads, torch {torch.__version__}, "
          f"python {platform.python_version()}")
    print(f"model: {args.model} ({len(model.members)} member(s), clusterer {model.method} @ {model.threshold})")
    print(f"{'N':>4} {'pairs':>6} {'batched ms':>11} {'of which cluster':>17} {'loop ms':>9} {'ratio':>7}")
    for n in (6, 18, 50, 100):
        frames = generate(SyntheticConfig(people=n, frames=args.frames, seed=1)).frames
        model.affinity_matrix(frames[0])  # warm-up
        batched = timed(lambda f: cluster(model.affinity_matrix(f), model.method, model.threshold), frames, 3)
        mats = [model.affinity_matrix(f) for f in frames]
        clustering = float(np.median([timed(lambda A: cluster(A, model.method, model.threshold), [A], 3) for A in mats]))
        loop_frames = frames[: max(1, min(len(frames), 400 // n))]
        loop = timed(lambda f: cluster(loop_affinities(model, f), model.method, model.threshold), loop_frames)
        print(f"{n:>4} {n * (n - 1):>6} {batched:>11.2f} {clustering:>17.2f} {loop:>9.1f} {loop / batched:>6.0f}x")


if __name__ == "__main__":
    main()

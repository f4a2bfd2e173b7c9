"""Affinities + clustering per frame: the batched path against a pair-by-pair Python loop.

    python benchmarks/affinity_speed.py [--model CKPT ...] [--frames 20] [--threads 1]

For synthetic crowds of N = 6, 18, 50, 100 (and 200) people, prints milliseconds per frame (median) of
(a) one batched forward pass per ensemble member over all N(N-1) pairs, symmetrised, then clustered, and
(b) the same affinities computed pair by pair in a Python loop (one forward pass per ordered pair),
then clustered; and the ratio. "crowd" is what the viewer does above CROWD people: only pairs closer
than PAIR_RADIUS are scored (N = 50, 100, 200). The machine is printed with the numbers.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np
import torch

from dante import SyntheticConfig, generate
from dante.checkpoint import CROWD, PAIR_RADIUS, DanteModel
from dante.clustering import cluster
from dante.geometry import ordered_pairs, symmetric_affinities
from dante.provenance import machine
from dante.resources import checkpoint_dir


def loop_affinities(model: DanteModel, frame) -> np.ndarray:
    def one_pair(i, j):
        return torch.from_numpy(model.config.pair_features(frame, (np.array([i]), np.array([j]))))

    a = [model.pair_probabilities(one_pair(i, j))[0] for i, j in zip(*ordered_pairs(frame.n))]
    return symmetric_affinities(frame.n, np.array(a))


def timed(fn, frames, repeat=1):
    times = []
    for f in frames:
        start = time.perf_counter()
        for _ in range(repeat):
            fn(f)
        times.append((time.perf_counter() - start) / repeat * 1000)
    return float(np.median(times))


def bench(path: str, frames: int, loop: bool) -> None:
    model = DanteModel.load(path)
    c = model.config
    print(f"\nmodel: {path}: {len(model.members)} member(s) x {'2 (mirror average)' if c.mirror_average else '1'} "
          f"passes, dyad {c.dyad}, context {c.context}, combine {c.combine}, {len(c.angles)} angle(s); "
          f"clusterer {model.method} @ {model.threshold}")
    print(f"{'N':>4} {'pairs':>6} {'batched ms':>11} {'of which cluster':>17} {'loop ms':>9} {'ratio':>7} "
          f"{'crowd ms':>9}")
    for n in (6, 18, 50, 100, 200):
        frames_n = generate(SyntheticConfig(people=n, frames=frames, seed=1)).frames
        crowd = (f"{timed(lambda f: cluster(model.affinity_matrix(f), model.method, model.threshold), frames_n):>9.1f}"
                 if n > CROWD else f"{'-':>9}")
        if n > 100:  # the exact pass and the loop take seconds a frame here
            print(f"{n:>4} {n * (n - 1):>6} {'-':>11} {'-':>17} {'-':>9} {'-':>7} {crowd}")
            continue
        model.affinity_matrix(frames_n[0], crowd=False)  # warm-up
        batched = timed(lambda f: cluster(model.affinity_matrix(f, crowd=False), model.method, model.threshold),
                        frames_n, 3)
        mats = [model.affinity_matrix(f, crowd=False) for f in frames_n]
        clustering = float(np.median([timed(lambda A: cluster(A, model.method, model.threshold), [A], 3)
                                      for A in mats]))
        if loop:
            loop_frames = frames_n[: max(1, min(len(frames_n), 200 // n))]
            slow = timed(lambda f: cluster(loop_affinities(model, f), model.method, model.threshold), loop_frames)
            print(f"{n:>4} {n * (n - 1):>6} {batched:>11.2f} {clustering:>17.2f} {slow:>9.1f} {slow / batched:>6.0f}x "
                  f"{crowd}")
        else:
            print(f"{n:>4} {n * (n - 1):>6} {batched:>11.2f} {clustering:>17.2f} {'-':>9} {'-':>7} {crowd}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--model", action="append", help="checkpoint(s) (default: the shipped all.pt of each dataset)")
    p.add_argument("--frames", type=int, default=20)
    p.add_argument("--threads", type=int, default=1, help="torch threads (the viewer uses 1)")
    p.add_argument("--no-loop", action="store_true", help="skip the pair-by-pair reference")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    print(f"machine: {machine()}, python {platform.python_version()}")
    print(f"crowd: above {CROWD} people, pairs closer than {PAIR_RADIUS} m")
    for path in args.model or [str(checkpoint_dir() / name / "all.pt") for name in ("cocktail", "salsa")]:
        bench(path, args.frames, not args.no_loop)


if __name__ == "__main__":
    main()

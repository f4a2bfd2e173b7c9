"""Affinities + clustering per frame: the batched path against a pair-by-pair Python loop, and crowds.

    python benchmarks/affinity_speed.py [--model CKPT ...] [--frames 20] [--threads 1]

For synthetic crowds of N = 6 to 1000 people, prints milliseconds per frame (median) of (a) "exact":
one batched forward pass per ensemble member over all N(N-1) pairs with everyone as context,
symmetrised, then clustered (N <= 200); (b) "loop": the same affinities pair by pair in a Python loop
(N <= 100); (c) "used": what the viewer and `dante predict` do (above CONTEXT + 2 people each pair's
CONTEXT nearest others as context, above CROWD people only pairs closer than PAIR_RADIUS); and the T=1
F1 of the groups of (a) and (c) against the scenes' truth, with how many frames' groups differ between
them. The machine is printed with the numbers.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np
import torch

from dante import SyntheticConfig, generate
from dante.frames import same_partition
from dante.learn.checkpoint import CONTEXT, CROWD, PAIR_RADIUS, DanteModel
from dante.learn.clustering import cluster, cluster_groups
from dante.learn.geometry import ordered_pairs, symmetric_affinities
from dante.metrics import score
from dante.provenance import machine
from dante.resources import checkpoint_dir


def loop_affinities(model: DanteModel, frame) -> np.ndarray:
    def one_pair(i, j):
        return torch.from_numpy(model.config.pair_features(frame, (np.array([i]), np.array([j]))))

    a = [model.pair_probabilities(one_pair(i, j))[0] for i, j in zip(*ordered_pairs(frame.n))]
    return symmetric_affinities(frame.n, np.array(a))


def timed(fn, frames, repeat=1):
    return timed_together([fn], frames, repeat)[0]


def timed_together(fns, frames, repeat=1) -> list[float]:
    """Median milliseconds per frame of each function, taking turns frame by frame so that both see the
    same state of the machine (caches, clock, a neighbour's load)."""
    times: list[list[float]] = [[] for _ in fns]
    for f in frames:
        for fn, out in zip(fns, times):
            start = time.perf_counter()
            for _ in range(repeat):
                fn(f)
            out.append((time.perf_counter() - start) / repeat * 1000)
    return [float(np.median(t)) for t in times]


def bench(path: str, frames: int, loop: bool) -> None:
    model = DanteModel.load(path)
    c = model.config
    print(f"\nmodel: {path}: {len(model.members)} member(s) x {'2 (mirror average)' if c.mirror_average else '1'} "
          f"passes, dyad {c.dyad}, context {c.context}, combine {c.combine}, {len(c.angles)} angle(s); "
          f"clusterer {model.method} @ {model.threshold}")
    print(f"{'N':>5} {'exact ms':>9} {'of which cluster':>17} {'loop ms':>9} {'loop/exact':>10} {'used ms':>9} "
          f"{'exact/used':>10} {'F1 exact':>9} {'F1 used':>8} {'frames differ':>14}")
    for n in (6, 18, 50, 100, 200, 500, 1000):
        count = frames if n <= 200 else max(3, frames // 4)
        frames_n = generate(SyntheticConfig(people=n, frames=count, seed=1)).frames
        truths = [f.truth for f in frames_n]

        def groups(f, crowd=True):
            return cluster_groups(f.ids, model.affinity_matrix(f, crowd=crowd), model.method, model.threshold)

        for f in frames_n[:3]:  # warm-up of both paths (allocations, folded layers)
            groups(f)
            if n <= 200:  # beyond, the exact pass needs more memory than the machine has (N=1000: over 24 GB)
                groups(f, crowd=False)
        row = [f"{n:>5}"]
        if n <= 200:  # the exact pass costs seconds a frame beyond
            used, exact = timed_together([groups, lambda f: groups(f, crowd=False)], frames_n,
                                         3 if n <= 50 else 1)
        else:
            used = timed(groups, frames_n)
        used_groups = [groups(f) for f in frames_n]
        if n <= 200:
            mats = [model.affinity_matrix(f, crowd=False) for f in frames_n]
            clustering = float(np.median([timed(lambda A: cluster(A, model.method, model.threshold), [A], 3)
                                          for A in mats]))
            exact_groups = [cluster_groups(f.ids, A, model.method, model.threshold) for f, A in zip(frames_n, mats)]
            differ = sum(not same_partition(a, b) for a, b in zip(exact_groups, used_groups))
            row += [f"{exact:>9.2f}", f"{clustering:>17.2f}"]
            if loop and n <= 100:
                loop_frames = frames_n[: max(1, min(len(frames_n), 200 // n))]
                slow = timed(lambda f: cluster(loop_affinities(model, f), model.method, model.threshold), loop_frames)
                row += [f"{slow:>9.1f}", f"{slow / exact:>9.0f}x"]
            else:
                row += [f"{'-':>9}", f"{'-':>10}"]
            row += [f"{used:>9.2f}", f"{exact / used:>9.1f}x", f"{score(truths, exact_groups).f1:>9.3f}",
                    f"{score(truths, used_groups).f1:>8.3f}", f"{differ:>7} of {len(frames_n):<4}"]
        else:
            row += [f"{'-':>9}", f"{'-':>17}", f"{'-':>9}", f"{'-':>10}", f"{used:>9.2f}", f"{'-':>10}", f"{'-':>9}",
                    f"{score(truths, used_groups).f1:>8.3f}", f"{'-':>14}"]
        print(" ".join(row), flush=True)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--model", action="append", help="checkpoint(s) (default: the shipped all.pt of each dataset)")
    p.add_argument("--frames", type=int, default=20)
    p.add_argument("--threads", type=int, default=1, help="torch threads (the viewer uses 1)")
    p.add_argument("--no-loop", action="store_true", help="skip the pair-by-pair reference")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    print(f"machine: {machine()}, python {platform.python_version()}")
    print(f"used: above {CONTEXT + 2} people each pair's {CONTEXT} nearest others as context; above {CROWD} people "
          f"only pairs closer than {PAIR_RADIUS} m")
    for path in args.model or [str(checkpoint_dir() / name / "all.pt") for name in ("cocktail", "salsa")]:
        bench(path, args.frames, not args.no_loop)


if __name__ == "__main__":
    main()

"""What saving a correction costs, early and after thousands of actions.

    python benchmarks/save_cost.py [--dataset salsa] [--actions 3200]

One ProjectLabels on a fresh SQLite project in a temporary folder; every action changes one frame's
labels (everyone alone, then back to the published labels, cycling through the labelled frames, so
after one pass every frame has an entry) and is committed (WAL, synchronous FULL) before the next.
Prints the median, 95th percentile, mean and largest milliseconds per action over the first and the
last 100 actions and over all of them, and the size of the project.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
import warnings
from pathlib import Path

from annotators.human.labels import ProjectLabels
from dante import load_dataset
from dante.frames import singletons
from dante.provenance import machine


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--dataset", default="salsa")
    p.add_argument("--actions", type=int, default=3200)
    args = p.parse_args()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = load_dataset(args.dataset)
    frames = [f for f in ds.frames if f.labelled]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "corrections.sqlite"
        store = ProjectLabels(path, ds, user="benchmark")
        ms = []
        for k in range(args.actions):
            f = frames[k % len(frames)]
            groups = singletons(f.ids) if (k // len(frames)) % 2 == 0 else f.truth
            start = time.perf_counter()
            store.set(f, groups, "edit")
            ms.append((time.perf_counter() - start) * 1000)
        store.release()
        sizes = f"project {path.stat().st_size // 1024} KB"
    print(f"machine: {machine()}")
    print(f"{args.dataset}: {args.actions} actions over {len(frames)} frames; {sizes}")
    for name, part in (("first 100", ms[:100]), (f"last 100 (after {args.actions - 100})", ms[-100:]),
                       ("every action", ms)):
        p95 = statistics.quantiles(part, n=20, method="inclusive")[-1] if len(part) > 1 else part[0]
        print(f"{name:>24}: median {statistics.median(part):.2f} ms, 95th percentile {p95:.2f} ms, "
              f"mean {statistics.mean(part):.2f} ms, largest {max(part):.1f} ms")


if __name__ == "__main__":
    main()

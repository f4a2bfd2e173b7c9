"""The scene generator's time: seconds to simulate a synthetic scene, beside an earlier revision's generator.

    python benchmarks/synthetic_speed.py [--people 48] [--frames 50000] [--seed 0] [--against REV]

Times `dante.data.synthetic.generate` on the scene asked (no cache), and with `--against REV` the
generator of that git revision (its dante/data/synthetic.py loaded as a module) on the same scene in
the same run, so that a speed-up is measured on one state of the machine. Prints the machine, the
seconds of each, frames per second and the scene's share of grouped people (a check that both simulate
a comparable room; the same seed gives another scene where the generator changed).
"""

from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import ModuleType

from dante.data import synthetic
from dante.provenance import machine

ROOT = Path(__file__).resolve().parents[1]


def generator_at(revision: str) -> ModuleType:
    """dante/data/synthetic.py as it was at `revision`, imported under another name."""
    source = subprocess.run(["git", "-C", str(ROOT), "show", f"{revision}:dante/data/synthetic.py"],
                            capture_output=True, text=True, check=True).stdout
    path = Path(tempfile.mkdtemp()) / f"synthetic_{revision.replace('/', '_')}.py"
    path.write_text(source)
    spec = importlib.util.spec_from_file_location(path.stem, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[path.stem] = module
    spec.loader.exec_module(module)
    return module


def timed_scene(module: ModuleType, people: int, frames: int, seed: int) -> tuple[float, float]:
    """(seconds, share of person-frames in a group of two or more) of one simulated scene."""
    start = time.perf_counter()
    dataset = module.generate(module.SyntheticConfig(people=people, frames=frames, seed=seed))
    seconds = time.perf_counter() - start
    grouped = sum(len(g) for f in dataset.frames for g in f.groups if len(g) > 1)
    return seconds, grouped / max(1, people * frames)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--people", type=int, default=48)
    p.add_argument("--frames", type=int, default=50000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--against", metavar="REV", help="also time the generator of this git revision (e.g. 85ff87a)")
    args = p.parse_args()
    print(f"machine: {machine()}")
    print(f"scene: {args.people} people x {args.frames:,} frames, seed {args.seed}")
    print("| generator | seconds | frames/s | grouped share |")
    print("|---|---|---|---|")
    runs = [("this checkout", synthetic)] + ([(args.against, generator_at(args.against))] if args.against else [])
    for name, module in runs:
        seconds, grouped = timed_scene(module, args.people, args.frames, args.seed)
        print(f"| {name} | {seconds:.1f} | {args.frames / seconds:,.0f} | {grouped:.2f} |", flush=True)


if __name__ == "__main__":
    main()

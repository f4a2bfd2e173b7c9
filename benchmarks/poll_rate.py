"""How often a viewer reads its project for other writers' actions while another process writes.

    python benchmarks/poll_rate.py [--dataset salsa] [--seconds 30] [--every 0.2] [--span 5]

Builds a viewer's shared state (app/logic/page_work.py: the workspace, its warm-up and the project poll,
every POLL_SECONDS) on a fresh project, and writes to the same project from a second store (another
annotator) an accepted span of `--span` frames every `--every` seconds. Prints the polls counted against
those asked, how long each took (mean and largest), and the machine.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

from annotators.human.labels import ProjectLabels
from annotators.methods import page_layers
from app.logic.page_work import POLL_SECONDS, PageWork
from dante import load_dataset
from dante.provenance import machine


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", default="salsa")
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--every", type=float, default=0.2, help="seconds between the other writer's actions")
    parser.add_argument("--span", type=int, default=5, help="frames each of its actions accepts")
    args = parser.parse_args(argv)
    dataset = load_dataset(args.dataset)
    path = Path(tempfile.mkdtemp()) / "poll.sqlite"
    store = ProjectLabels(path, dataset)
    store.claim()
    work = PageWork(dataset, page_layers(dataset, None), store, lambda _what: None)
    polls: list[float] = []
    poll = work.ws.poll

    def timed() -> set[str]:
        began = time.perf_counter()
        try:
            return poll()
        finally:
            polls.append(time.perf_counter() - began)

    work.ws.poll = timed  # type: ignore[method-assign]
    work.start()
    other = ProjectLabels(path, dataset, user="other")
    frames, k = dataset.frames, 0
    end = time.monotonic() + args.seconds
    while time.monotonic() < end:
        span = [frames[(k + j) % len(frames)] for j in range(args.span)]
        other.act_span([(f, tuple((p,) for p in f.ids)) for f in span], "play")
        k += args.span
        time.sleep(args.every)
    asked = args.seconds / POLL_SECONDS
    print(f"machine: {machine()}")
    print(f"{args.dataset}: {len(polls)} polls in {args.seconds:g} s ({asked:.0f} asked, one every {POLL_SECONDS} s) "
          f"while another writer accepted {args.span} frames every {args.every} s; a poll took "
          f"{1000 * statistics.fmean(polls):.1f} ms on average, {1000 * max(polls):.1f} ms at most")
    return 0


if __name__ == "__main__":
    status = main()
    sys.stdout.flush()
    os._exit(status)  # the viewer's daemon threads may be inside torch: an ordinary exit would abort under them

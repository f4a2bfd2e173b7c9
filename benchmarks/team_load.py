"""A team at once: how long each action takes to be acknowledged (committed to the shared project) while
several annotators play and edit on one project, and that none is lost.

    python benchmarks/team_load.py [--dataset salsa] [--annotators 5] [--actions 300]

Each annotator is its own process with its own ProjectLabels on one SQLite project in a temporary folder
(five viewers on one project, as a team on a network share or on one machine would run them), with the
viewer's poll of the others' actions every half second. Each works through its own fifth of the frames
as a person with accept and play does: a span of 5 frames accepted in one action, then an edit (one
person made alone) on the next frame, then again; no pause between actions, so this is a bounded worst
case (a person makes an action every second or two). Prints the median, 95th percentile and largest
milliseconds from a call to its return (the action is committed when it returns) per annotator and over
all, and checks that the project holds every acknowledged action.
"""

from __future__ import annotations

import argparse
import multiprocessing
import statistics
import tempfile
import threading
import time
import warnings
from pathlib import Path

from annotators.human.labels import ProjectLabels
from annotators.human.sqlite_file import history
from dante import load_dataset
from dante.frames import singletons
from dante.provenance import machine

SPAN = 5  # frames accepted by one playback action
POLL_SECONDS = 0.5  # as the viewer polls the project for other viewers' actions


def quiet_dataset(name: str):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_dataset(name)


def annotator(name: str, dataset: str, path: str, frames: range, actions: int, start: float, out) -> None:
    """One annotator's process: `actions` actions over `frames`, each timed; sends back the milliseconds."""
    ds = quiet_dataset(dataset)
    store = ProjectLabels(Path(path), ds, user=name)
    stop = threading.Event()

    def poll():
        while not stop.wait(POLL_SECONDS):
            store.poll()

    threading.Thread(target=poll, daemon=True).start()
    while time.time() < start:  # every annotator begins at once
        time.sleep(0.001)
    ms, k, saved = [], 0, 0  # k: frames passed so far; each pass over the share flips every frame's labels

    def labels(f, passed: int):
        truth = f.groups or singletons(f.ids)
        return truth if (passed // len(frames)) % 2 == 0 else singletons(f.ids)

    def frame(passed: int):
        return ds.frames[frames.start + passed % len(frames)]

    for n in range(actions):
        begun = time.perf_counter()
        if n % 2 == 0:  # accept and play: a span of frames, as shown
            done = store.act_span([(frame(k + j), labels(frame(k + j), k + j)) for j in range(SPAN)],
                                  "accept and play", origin=name)
            k += SPAN
        else:  # an edit on the frame after the span: it takes this pass's labels (the span then passes it)
            done = store.act(frame(k), labels(frame(k), k), "edit", origin=name)
        ms.append((time.perf_counter() - begun) * 1000)
        saved += done  # False: it changed nothing, so nothing was saved
    stop.set()
    out.put((name, ms, saved))
    store.release()


def p95(values: list[float]) -> float:
    return statistics.quantiles(values, n=20, method="inclusive")[-1] if len(values) > 1 else values[0]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--dataset", default="salsa")
    p.add_argument("--annotators", type=int, default=5)
    p.add_argument("--actions", type=int, default=300, help="actions per annotator")
    args = p.parse_args()
    n = len(quiet_dataset(args.dataset))
    share = n // args.annotators
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "team.sqlite"
        ProjectLabels(path, quiet_dataset(args.dataset), user="setup").claim()  # the project, made once
        context = multiprocessing.get_context("spawn")
        results = context.Queue()
        start = time.time() + 3.0  # after every process has loaded the data
        names = [f"annotator{k + 1}" for k in range(args.annotators)]
        procs = [context.Process(target=annotator, args=(name, args.dataset, str(path),
                                                         range(k * share, (k + 1) * share), args.actions, start,
                                                         results)) for k, name in enumerate(names)]
        for proc in procs:
            proc.start()
        got = [results.get(timeout=600) for _ in procs]
        for proc in procs:
            proc.join(60)
        saved = len(history(path))
    print(f"machine: {machine()}")
    print(f"{args.dataset}: {args.annotators} annotators at once, {args.actions} actions each (spans of {SPAN} "
          f"frames and edits, alternately, no pause between them), one project")
    every = []
    for name, ms, _ in sorted(got):
        every += ms
        print(f"{name:>12}: median {statistics.median(ms):.1f} ms, 95th percentile {p95(ms):.1f} ms, "
              f"largest {max(ms):.1f} ms")
    print(f"{'all':>12}: median {statistics.median(every):.1f} ms, 95th percentile {p95(every):.1f} ms, "
          f"largest {max(every):.1f} ms over {len(every)} actions")
    acknowledged = sum(count for _, _, count in got)
    print(f"saved: {saved} actions in the project for {acknowledged} acknowledged"
          f"{'' if saved == acknowledged else ' (LOST SOME)'}")
    if saved != acknowledged:
        raise SystemExit(1)


if __name__ == "__main__":
    main()

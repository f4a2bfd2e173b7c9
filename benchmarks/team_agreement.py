"""A simulated team of two on one independent project, then its agreement report and an adjudication.

    python benchmarks/team_agreement.py [--dataset salsa] [--split 645,501] [--out results/team]

Annotator "truth" reviews frames 1..645 giving the published labels; annotator "dante" reviews frames
501..N giving DANTE's held-out labels (the fold model that never saw the frame), corrected to the
published labels on every other block of ten frames (half of them), as an annotator who fixes only
some of the model's mistakes. Frames 501..645 are double-annotated. The script writes the project,
runs `dante agree` on it (printed and saved as JSON), then adjudicates as the page's keys do: adopt
wherever the two agree (one action), then on each disagreement adopt "truth" (one key each), and scores
the exported consensus against the published labels. Prints the machine.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
import warnings
from pathlib import Path

from annotators.dante_model import dante_annotator
from annotators.human.labels import ProjectLabels
from annotators.human.sqlite_file import INDEPENDENT
from annotators.human.team import annotator_layers
from app.logic.session import Session
from app.logic.workspace import Workspace
from dante import load_dataset
from dante.frames import Groups
from dante.metrics import evaluate_groups
from dante.provenance import machine

BLOCK = 10


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--dataset", default="salsa")
    p.add_argument("--split", default="645,501", help="LAST frame of the first annotator, FIRST of the second")
    p.add_argument("--out", default="results/team")
    args = p.parse_args()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = load_dataset(args.dataset)
    last_a, first_b = (int(v) for v in args.split.split(","))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    project = out / f"{args.dataset}-team.sqlite"
    for old in out.glob(f"{project.name}*"):
        old.unlink()
    start = time.perf_counter()
    model = dante_annotator(ds)
    predicted: dict[str, Groups] = {}
    model.annotate_frames(ds, ds.frames, lambda key, a: predicted.__setitem__(key, a.groups) if a else None)
    truth = ProjectLabels(project, ds, user="truth", mode=INDEPENDENT)
    truth.team.assign("truth", [(0, last_a - 1)])
    truth.team.assign("dante", [(first_b - 1, len(ds) - 1)])
    for f in ds.frames[:last_a]:
        if f.groups is not None:  # an unlabelled frame has no truth to give
            truth.act(f, f.truth, "accept")
    dante = ProjectLabels(project, ds, user="dante")
    for k, f in enumerate(ds.frames[first_b - 1:], first_b - 1):
        corrected = (k // BLOCK) % 2 == 0 and f.groups is not None
        dante.act(f, f.truth if corrected else predicted[f.key], "edit" if corrected else "accept")
    built = time.perf_counter() - start
    run = subprocess.run([sys.executable, "-m", "app.cli.dante", "agree", "--dataset", args.dataset, "--annotations",
                          str(project), "--json"], capture_output=True, text=True)
    if run.returncode:
        sys.exit(run.stderr)
    report = json.loads(run.stdout)
    (out / f"{args.dataset}-agreement.json").write_text(json.dumps(report, indent=1) + "\n")
    text = subprocess.run([sys.executable, "-m", "app.cli.dante", "agree", "--dataset", args.dataset, "--annotations",
                           str(project)], capture_output=True, text=True).stdout
    judge = ProjectLabels(project, ds, user="carol", label_set="consensus")
    ws = Workspace(ds, dict(annotator_layers(project, ds)), judge)
    s = Session(ws)
    keys = 1 if s.adopt_agreed() else 0
    for k in s.open_disagreements():
        s.go(k)
        keys += s.adopt("truth")
    consensus = judge.corrected_dataset(with_carried=True)
    labelled = [k for k, f in enumerate(ds.frames) if f.groups is not None]
    scored = evaluate_groups([ds.frames[k] for k in labelled], [consensus.frames[k].truth for k in labelled])
    print(f"machine: {machine()}")
    print(f"{args.dataset}: truth reviews frames 1-{last_a}, dante {first_b}-{len(ds)} (DANTE held out, "
          f"corrected on every other block of {BLOCK}); built in {built:.0f} s")
    print(text.strip())
    print(f"adjudication: {keys} actions (1 adopting every agreed frame, then one key per disagreement); the "
          f"consensus against the published labels: T=1 F1 {scored['T=1']['f1']:.3f}, "
          f"T=2/3 {scored['T=2/3']['f1']:.3f} on the {len(labelled)} labelled frames")


if __name__ == "__main__":
    main()

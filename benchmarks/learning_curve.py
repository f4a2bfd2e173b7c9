"""Does retraining on corrections beat keeping the model? A learning curve across datasets.

    python benchmarks/learning_curve.py salsa@cocktail-model --json > curve.json
    python benchmarks/learning_curve.py cocktail@salsa-head --salsa-head-model CKPT --sizes 50,100,200

A model of another dataset annotates the target (SALSA from the model trained on all Cocktail Party
frames; Cocktail Party from a SALSA model on head angles). A person corrects N frames in time order (their
answers: the target's published labels), from each of `--starts` starting points spread over the
recording; DANTE is retrained on them as the page's Retrain tab does (annotators/human/retraining.py:
every way, validation blocks of the corrected frames choosing, kept only where it beats the start model
on their held-out blocks); then the start model, the retrained model, the one kept and the target's own
nested model (its held-out fold models, which trained on other folds of the target) are scored, T=1 and
T=2/3 F1, on the `--eval` frames right after the corrected ones, which neither the start model nor the
retrained one saw. Fewer than 18 corrected frames do not retrain (the split needs six blocks of three):
the start model is kept. Each row gives the mean and the spread (standard deviation) over the starts.

`--workers N` runs each (size, start) as one task on a local Dask cluster of N processes, `--scheduler
ADDRESS` on a running one (dante/learn/cluster.py); every task trains what the serial run trains, one
torch thread each, so the rows are the serial run's.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import sys
import tempfile
import time
import warnings
from pathlib import Path

import torch

from annotators.dante_model import DanteAnnotator, dante_annotator
from annotators.human.labels import ProjectLabels
from annotators.human.retraining import retrain
from dante import Dataset, load_dataset
from dante.errors import InputError
from dante.metrics import evaluate_groups
from dante.provenance import machine

HERE = Path(__file__).resolve().parent
DIRECTIONS = ("salsa@cocktail-model", "cocktail@salsa-head")
SIZES = (25, 50, 100, 200, 400)


def start_points(n_frames: int, size: int, evaluated: int, starts: int) -> list[int]:
    """Up to `starts` distinct first frames, spread evenly, each leaving `size` + `evaluated` frames."""
    room = n_frames - size - evaluated
    if room < 0:
        return []
    if starts == 1 or room == 0:
        return [0]
    return sorted({round(k * room / (starts - 1)) for k in range(starts)})


def f1s(frames, groups) -> dict:
    scores = evaluate_groups(frames, groups)
    return {"T=1": round(scores["T=1"]["f1"], 4), "T=2/3": round(scores["T=2/3"]["f1"], 4)}


def one_run(truth: Dataset, blind: Dataset, start_model: DanteAnnotator, own: DanteAnnotator, first: int,
            size: int, evaluated: int, epochs: int, folder: Path) -> dict:
    """One start and size: `start_model` annotates the target, `own` is the target's held-out fold models."""
    frames = truth.frames
    corrected, scored = frames[first:first + size], frames[first + size:first + size + evaluated]
    scored = [f for f in scored if f.labelled]
    store = ProjectLabels(folder / f"n{size}-s{first}.sqlite", blind, user="learning curve")
    for f in corrected:
        if f.labelled:
            store.set(blind.frames[blind.index_of(f.key)], f.truth, "corrected")
    shown = [blind.frames[blind.index_of(f.key)] for f in scored]
    row = {"size": size, "first": first, "evaluated": len(scored),
           "start": f1s(scored, [start_model.annotate(f).groups for f in shown]),
           "own_nested": f1s(scored, [own.annotate(f).groups for f in shown])}
    began = time.perf_counter()
    try:
        outcome = retrain(blind, store, start_model.fallback, lambda f: start_model.annotate(f).groups, epochs=epochs)
    except InputError as e:
        return {**row, "retrained": None, "kept": row["start"], "way": None, "better": False, "note": str(e)}
    new = outcome.model
    retrained = f1s(scored, [new.groups(f) for f in shown])
    return {**row, "retrained": retrained, "kept": retrained if outcome.better else row["start"],
            "way": outcome.chosen, "ways_val_f1": {k: round(v, 4) for k, v in outcome.tried.items()},
            "held_out_before": outcome.before["T=1"]["f1"], "held_out_after": outcome.after["T=1"]["f1"],
            "better": outcome.better, "seconds": round(time.perf_counter() - began, 1)}


def curve_task(truth: Dataset, blind: Dataset, ckpt: str | None, first: int, size: int, evaluated: int,
               epochs: int) -> dict:
    """One run on its own (a cluster task): the two annotators loaded where it runs."""
    with tempfile.TemporaryDirectory() as tmp:
        return one_run(truth, blind, dante_annotator(blind, ckpt), dante_annotator(blind), first, size, evaluated,
                       epochs, Path(tmp))


def report_line(row: dict) -> str:
    return (f"N={row['size']:4d} from frame {row['first']:4d}: start {row['start']['T=1']:.3f}, retrained "
            f"{row['retrained']['T=1'] if row['retrained'] else float('nan'):.3f} ({row['way']}), kept "
            f"{row['kept']['T=1']:.3f}, own nested {row['own_nested']['T=1']:.3f} on {row['evaluated']} "
            f"frames [{row.get('seconds', 0):.0f} s]")


def run_on_cluster(args, runs: list[tuple[int, int, int]], truth: Dataset, blind: Dataset,
                   ckpt: str | None) -> list[dict]:
    """Every (size, first, evaluated) as one task; the rows in the serial run's order."""
    from dante.learn.cluster import Cluster

    tasks = [((size, first), curve_task, (truth, blind, ckpt, first, size, evaluated, args.epochs))
             for size, first, evaluated in runs]
    with Cluster(args.workers, args.scheduler, threads=1) as cluster:
        done = cluster.run(tasks, lambda key, row: print(report_line(row), file=sys.stderr))
    return [done[(size, first)] for size, first, _ in runs]


def summary(rows: list[dict]) -> list[dict]:
    """Mean and spread over the starts, per size, of each model's T=1 F1."""
    out = []
    for size in sorted({r["size"] for r in rows}):
        mine = [r for r in rows if r["size"] == size]
        line = {"size": size, "starts": len(mine)}
        for key in ("start", "retrained", "kept", "own_nested"):
            values = [r[key]["T=1"] for r in mine if r[key] is not None]
            if values:
                line[key] = {"mean": round(statistics.fmean(values), 4),
                             "spread": round(statistics.pstdev(values), 4) if len(values) > 1 else 0.0}
        line["kept_retrained"] = sum(bool(r["better"]) for r in mine)
        line["ways"] = [r["way"] for r in mine]
        out.append(line)
    return out


def setting(direction: str, salsa_head: str | None) -> tuple[Dataset, str | None]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if direction == "salsa@cocktail-model":
            return load_dataset("salsa"), str(HERE.parent / "models" / "cocktail" / "all.pt")
        if not salsa_head:
            raise SystemExit("cocktail@salsa-head needs --salsa-head-model (a SALSA model on head angles: "
                             "dante train salsa --angles head ...)")
        return load_dataset("cocktail"), salsa_head


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("direction", choices=DIRECTIONS)
    p.add_argument("--salsa-head-model", help="a SALSA model on head angles only, for cocktail@salsa-head")
    p.add_argument("--sizes", default=",".join(map(str, SIZES)), help="how many frames are corrected, comma-separated")
    p.add_argument("--starts", type=int, default=3, help="starting points spread over the recording")
    p.add_argument("--eval", type=int, default=200, help="frames scored after the corrected ones (fewer where the "
                                                         "recording ends sooner)")
    p.add_argument("--epochs", type=int, default=10, help="the most retraining epochs (as the Retrain tab)")
    p.add_argument("--frames", type=int, help="use only the first FRAMES frames of the target (a quick check)")
    p.add_argument("--json", action="store_true")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N", help="run the runs as tasks on a local Dask cluster")
    where.add_argument("--scheduler", metavar="ADDRESS", help="run the runs as tasks on a running Dask cluster")
    args = p.parse_args()
    torch.set_num_threads(1)
    truth, ckpt = setting(args.direction, args.salsa_head_model)
    if args.frames:
        truth = dataclasses.replace(truth, frames=truth.frames[:args.frames])
    blind = dataclasses.replace(truth, frames=[f.with_groups(None) for f in truth.frames])
    runs = []
    for size in (int(s) for s in args.sizes.split(",")):
        evaluated = min(args.eval, len(truth.frames) - size)
        runs += [(size, first, evaluated) for first in start_points(len(truth.frames), size, evaluated, args.starts)]
    if args.workers is not None or args.scheduler is not None:
        rows = run_on_cluster(args, runs, truth, blind, ckpt)
    else:
        rows = []
        start_model, own = dante_annotator(blind, ckpt), dante_annotator(blind)  # loaded once for every run
        with tempfile.TemporaryDirectory() as tmp:
            for size, first, evaluated in runs:
                rows.append(one_run(truth, blind, start_model, own, first, size, evaluated, args.epochs, Path(tmp)))
                print(report_line(rows[-1]), file=sys.stderr)
    result = {"direction": args.direction, "start_model": ckpt, "epochs": args.epochs, "rows": rows,
              "summary": summary(rows), "machine": machine()}
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(f"machine: {machine()}; {args.direction}, start model {ckpt}")
    for line in result["summary"]:
        cells = [f"{k} {line[k]['mean']:.3f} ± {line[k]['spread']:.3f}" for k in ("start", "retrained", "kept",
                                                                                   "own_nested") if k in line]
        print(f"N={line['size']:4d} ({line['starts']} starts): " + " · ".join(cells)
              + f" · retrained kept {line['kept_retrained']} of {line['starts']}")


if __name__ == "__main__":
    main()

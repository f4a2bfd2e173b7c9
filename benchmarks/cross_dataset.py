"""What to expect on data a model never saw: models trained on one dataset scored on another, beside the
in-domain (held-out) numbers and the baselines with the source's parameters.

    python benchmarks/cross_dataset.py [--models cocktail=models/cocktail,salsa-head=runs/salsa-head]
                                       [--targets cocktail salsa synthetic] [--out results/cross/table.json]

Each model is a folder's all.pt (trained on every labelled frame of its source) or a .pt file; it reads
the angles it was trained on (a head-only model on SALSA uses SALSA's head angles; a two-angle model
is not scored on head-only data). Each target's labelled frames are split into the same five contiguous
folds as training uses, and the table gives the T=1 and T=2/3 F1 (mean and standard deviation over the
folds), frame by frame and with the model's temporal context. The synthetic target is a scene of the
source's typical crowd (seed 99, 300 frames). Baselines on a target use the source's all-frames
parameters (models/SOURCE/baselines.json). In-domain rows read the target's own held-out results.json.
Nothing here is a choice: no number feeds back into training. Prints the machine. `--workers N` scores
each (model, target) as one task on a local Dask cluster of N processes (`--scheduler ADDRESS`: a running
one; dante/learn/cluster.py), with the serial run's numbers.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import warnings
from pathlib import Path

from annotators.baselines import make
from annotators.methods import tuned as tuned_methods
from dante import SyntheticConfig, generate, load_dataset
from dante.learn.checkpoint import DanteModel
from dante.learn.folds import fold_split
from dante.learn.pretraining import typical_people
from dante.metrics import evaluate_groups
from dante.provenance import machine
from dante.resources import checkpoint_dir

FOLDS = 5


def load_target(name: str, like: str | None = None):
    if name == "synthetic":
        people = typical_people(load_dataset(like).labelled_frames) if like and like != "synthetic" else 12
        return generate(SyntheticConfig(people=people, frames=300, seed=99))
    if name.startswith("synthetic:"):
        return generate(SyntheticConfig.parse(name))
    return load_dataset(name)


def load_model(path: Path) -> DanteModel:
    return DanteModel.load(path / "all.pt" if path.is_dir() else path)


def by_folds(frames, score) -> dict:
    """Mean and standard deviation over five contiguous folds of score(frames) -> evaluate_groups dict."""
    rows = []
    for fold in range(FOLDS):
        test = [frames[i] for i in fold_split(len(frames), fold, FOLDS).test]
        rows.append(score(test))
    out = {}
    for T in ("T=1", "T=2/3"):
        values = [r[T]["f1"] for r in rows]
        out[T] = {"mean": statistics.mean(values), "sd": statistics.stdev(values) if len(values) > 1 else 0.0}
    return out


def model_row(model: DanteModel, frames) -> dict | None:
    need = max(model.config.angles) + 1
    if frames[0].angles.shape[1] < need:
        return None  # a two-angle model on head-only data
    matrices = {f.key: model.affinity_matrix(f) for f in frames}

    def frame_by_frame(test):
        return evaluate_groups(test, [model.groups(f, matrices[f.key]) for f in test])

    def sequence(test):
        return evaluate_groups(test, model.sequence_groups(test, [matrices[f.key] for f in test]))

    return {"frame by frame": by_folds(frames, frame_by_frame), "temporal": by_folds(frames, sequence)}


def baseline_rows(source: str, frames) -> dict:
    path = checkpoint_dir() / source.split("-")[0] / "baselines.json"
    if not path.exists():
        return {}
    tuned = json.loads(path.read_text())["methods"]
    out = {}
    for m in tuned_methods():
        if m.name not in tuned or m.tuning is None:
            continue
        annotator = make(m.name, m.tuning.params(**tuned[m.name]["all"]))
        out[m.title] = by_folds(frames, lambda test, a=annotator: evaluate_groups(
            test, [a.annotate(f).groups for f in test]))
    return out


def in_domain(target: str) -> dict | None:
    path = checkpoint_dir() / target / "results.json"
    if not path.exists():
        return None
    folds = json.loads(path.read_text())["folds"]
    out: dict[str, dict] = {}
    for label, key in (("frame by frame", ""), ("temporal", "sequence ")):
        for T in ("T=1", "T=2/3"):
            values = [f[f"{key}{T} f1"] for f in folds]
            out.setdefault(label, {})[T] = {"mean": statistics.mean(values), "sd": statistics.stdev(values)}
    return out


def fmt(cell: dict | None) -> str:
    return "–" if cell is None else f"{cell['T=1']['mean']:.3f} ± {cell['T=1']['sd']:.3f}"


def table_row(name: str, path: str, target: str) -> dict:
    """One model on one target (a cluster task where --workers asks)."""
    warnings.simplefilter("ignore")
    model, source = load_model(Path(path)), name.split("-")[0]
    frames = load_target(target, source).labelled_frames
    return {"model": name, "source": source, "target": target, "frames": len(frames),
            "dante": model_row(model, frames), "baselines": baseline_rows(source, frames),
            "in_domain": in_domain(target)}


def row_line(row: dict) -> str:
    dante = row["dante"] or {}
    return (f"{row['model']:>12} -> {row['target']:<10} {row['frames']:5d} frames  DANTE "
            f"{fmt(dante.get('frame by frame'))} (temporal {fmt(dante.get('temporal'))})  "
            + "  ".join(f"{k} {fmt(v)}" for k, v in row["baselines"].items())
            + (f"  | in-domain DANTE {fmt(row['in_domain']['temporal'])}" if row["in_domain"] else ""))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--models", default="cocktail=models/cocktail,salsa=models/salsa,salsa-head=runs/salsa-head",
                   help="NAME=PATH,... (NAME: the source dataset, with a suffix after '-' for variants)")
    p.add_argument("--targets", nargs="+", default=["cocktail", "salsa", "synthetic"])
    p.add_argument("--out", help="write the table as JSON")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N", help="score on a local Dask cluster of N processes")
    where.add_argument("--scheduler", metavar="ADDRESS", help="score on a running Dask cluster")
    args = p.parse_args()
    warnings.simplefilter("ignore")
    pairs = []
    for item in args.models.split(","):
        name, _, path = item.partition("=")
        if not Path(path).exists():
            print(f"{name}: {path} not found; left out", file=sys.stderr)
            continue
        # all.pt saw every frame of its source: the in-domain numbers are the held-out ones in each row
        pairs += [(name, path, target) for target in args.targets if target != name.split("-")[0]]
    if args.workers is not None or args.scheduler is not None:
        from dante.learn.cluster import Cluster

        with Cluster(args.workers, args.scheduler, threads=1) as cluster:
            done = cluster.run([(k, table_row, pair) for k, pair in enumerate(pairs)], lambda *_: None)
        table = [done[k] for k in range(len(pairs))]
        for row in table:
            print(row_line(row), flush=True)
    else:
        table = []
        for pair in pairs:
            table.append(table_row(*pair))
            print(row_line(table[-1]), flush=True)
    print(f"machine: {machine()}")
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps({"machine": machine(), "rows": table}, indent=1) + "\n")


if __name__ == "__main__":
    main()

"""Five-fold cross-validated training: a small search, ensembles, the clusterer, checkpoints, results.

For each fold: every candidate architecture trains once (seed 0) and the one with the best
validation F1 wins (with arch_rule "1se": the cheapest within one standard error of it); more seeds
of it make an ensemble; the clusterer and threshold are chosen on validation; the test fold is
scored once. A final model trains on all labelled frames with the most chosen architecture (ties:
the cheaper), the median early-stopping epoch and the most chosen clusterer.
"""

from __future__ import annotations

import dataclasses
import json
import statistics
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from .checkpoint import DanteModel, machine, now
from .clustering import CLUSTERERS
from .fileio import atomic_write_text
from .folds import fold_split
from .frames import Dataset, Frame
from .metrics import EXACT, score
from .model import DanteConfig
from .training import (PairSet, TrainConfig, TrainResult, affinities, bootstrap_se, choose_clusterer, detect,
                       evaluate_groups, train_model)

SMALL = {"dyad": (16, 32), "context": (32, 64), "combine": (64,)}
SEARCHES: dict[str, list[dict]] = {
    "none": [{}],
    # two sizes of network
    "small": [{**SMALL, "dropout": 0.2}, {"dyad": (32, 64), "context": (64, 128), "combine": (128, 32), "dropout": 0.1}],
    # the smaller network with two dropouts: for crowds, where the context transform dominates the cost
    "light": [{**SMALL, "dropout": 0.2}, {**SMALL, "dropout": 0.1}],
}


@dataclass
class CVConfig:
    folds: int = 5  # contiguous folds
    members: int = 3  # networks per ensemble (seeds 0, 1, ...)
    search: str = "small"  # candidate architectures, a key of SEARCHES
    rule: str = "1se"  # clusterer choice on validation: "1se" or "best"
    arch_rule: str = "best"  # architecture choice: "best" validation F1, or "1se" (cheapest within one SE)
    refit: bool = False  # after every choice is made on validation, retrain on train + validation
    train: TrainConfig = field(default_factory=TrainConfig)


Progress = Callable[[str, dict], None]  # (label of the model being trained, epoch record)


def candidates(base: DanteConfig, search: str) -> list[DanteConfig]:
    if search not in SEARCHES:
        raise ValueError(f"unknown search {search!r}; expected one of {', '.join(SEARCHES)}")
    return [dataclasses.replace(base, **variant) for variant in SEARCHES[search]]


def _keys(frames: Sequence[Frame]) -> list[str]:
    return [f.key for f in frames]


def dataset_meta(dataset: Dataset) -> dict:
    return {"name": dataset.name, "sha256": dict(dataset.sha256), "digest": dataset.digest(),
            "angle_names": list(dataset.angle_names), "source": dataset.source}


def _train(config: DanteConfig, train: PairSet, val: PairSet | None, cfg: TrainConfig, seed: int, label: str,
           progress: Progress | None, **kw) -> TrainResult:
    cfg = dataclasses.replace(cfg, seed=seed)
    report = (lambda record: progress(label, record)) if progress else None
    return train_model(config, train, val, cfg, progress=report, **kw)


def choose_architecture(search: list[dict], rule: str = "best") -> dict:
    """The winning row of a fold's search (rows: config, val_f1, val_loss, multiply_adds, rows).

    Rule "best": the highest validation F1 (ties: the lower validation loss). Rule "1se": the cheapest
    candidate whose F1 is within one bootstrap standard error (over validation frames) of the best's;
    candidates that cost as much as the best compete on F1 alone. A larger network that validation
    cannot tell apart from a smaller one costs inference time for nothing.
    """
    if rule not in ("1se", "best"):
        raise ValueError(f"unknown architecture rule {rule!r}; expected 1se or best")
    best = max(search, key=lambda row: (row["val_f1"], -row["val_loss"]))
    if rule == "best":
        return best
    for row in sorted(search, key=lambda r: (r["multiply_adds"], -r["val_f1"])):
        if row["multiply_adds"] >= best["multiply_adds"]:
            break
        row["se_vs_best"] = se = bootstrap_se(best["rows"], row["rows"])
        if best["val_f1"] - row["val_f1"] <= se:
            return row
    return best


def per_clusterer_test(choice, val_frames, val_mats, test_frames, test_mats) -> dict:
    """Test T=1 F1 of every clusterer at its own best validation threshold (for the results table)."""
    out = {}
    for method, row in choice.table.items():
        threshold = max(row, key=row.get)
        f1 = score([f.groups for f in test_frames], detect(test_frames, test_mats, method, threshold), EXACT).f1
        out[method] = {"threshold": threshold, "val_f1": row[threshold], "test_f1": f1}
    return out


def train_fold(frames: Sequence[Frame], fold: int, base: DanteConfig, cv: CVConfig, meta: dict,
               progress: Progress | None = None, log: Callable[[str], None] = print) -> DanteModel:
    start = time.perf_counter()
    split = fold_split(len(frames), fold, cv.folds)
    parts = {name: [frames[i] for i in getattr(split, name)] for name in ("train", "val", "test")}
    sets = {name: PairSet.build(fs, base) for name, fs in parts.items()}
    largest = max(f.n for f in frames)  # candidates' costs are compared at the data's largest frame
    search = []
    for k, config in enumerate(candidates(base, cv.search)):
        result = _train(config, sets["train"], sets["val"], cv.train, 0, f"fold {fold} candidate {k}", progress)
        model = DanteModel(config, [result.model]).round_trip()
        choice = choose_clusterer(parts["val"], affinities(model, sets["val"]), rule=cv.rule)
        search.append({"config": config.to_dict(), "val_f1": choice.f1, "best_epoch": result.best_epoch,
                       "val_loss": result.history[result.best_epoch - 1]["val_loss"],
                       "multiply_adds": config.multiply_adds(largest), "result": result, "rows": choice.rows})
    winner = choose_architecture(search, cv.arch_rule)
    config = DanteConfig.from_dict(winner["config"])
    results = [winner["result"]] + [
        _train(config, sets["train"], sets["val"], cv.train, seed, f"fold {fold} member {seed}", progress)
        for seed in range(1, cv.members)]
    model = DanteModel(config, [r.model for r in results]).round_trip()
    val_mats = affinities(model, sets["val"])
    choice = choose_clusterer(parts["val"], val_mats, rule=cv.rule)
    model.method, model.threshold = choice.method, choice.threshold
    val = evaluate_groups(parts["val"], detect(parts["val"], val_mats, choice.method, choice.threshold))
    if cv.refit:
        model, _ = refit(config, choice.method, choice.threshold, parts["train"] + parts["val"],
                         [r.best_epoch for r in results], cv, f"fold {fold} refit", progress)
    test_mats = affinities(model, sets["test"])  # pair features depend on the angles only, as in `base`
    test = evaluate_groups(parts["test"], detect(parts["test"], test_mats, choice.method, choice.threshold))
    seconds = time.perf_counter() - start
    model.meta = {
        "dataset": meta, "fold": fold, "folds": cv.folds, "created": now(), "parent": None,
        "frames": {name: _keys(fs) for name, fs in parts.items()},
        "refit": cv.refit,  # True: the weights also trained on the val frames, after every choice was made
        "clusterer": choice.to_dict(),
        "scores": {"val": val, "test": test,
                   "test_by_clusterer": per_clusterer_test(choice, parts["val"], val_mats, parts["test"], test_mats)},
        "training": {"train_config": dataclasses.asdict(cv.train), "members": cv.members, "search": cv.search,
                     "arch_rule": cv.arch_rule, "winner": search.index(winner),
                     "candidates": [{k: v for k, v in row.items() if k not in ("result", "rows")} for row in search],
                     "best_epochs": [r.best_epoch for r in results], "seconds": seconds, "machine": machine()},
    }
    log(f"fold {fold}: test T=1 F1 {test['T=1']['f1']:.3f}, T=2/3 {test['T=2/3']['f1']:.3f} "
        f"({choice.method} @ {choice.threshold:.2f}; val {choice.f1:.3f}) in {seconds:.0f} s")
    return model


def refit(config: DanteConfig, method: str, threshold: float, frames: Sequence[Frame], best_epochs: Sequence[int],
          cv: CVConfig, label: str, progress: Progress | None = None) -> tuple[DanteModel, TrainConfig]:
    """An ensemble of `config` trained on `frames` for the median early-stopping epoch, no validation."""
    pairs = PairSet.build(frames, config)
    fixed = dataclasses.replace(cv.train, epochs=max(int(statistics.median(best_epochs)), 1))
    members = [_train(config, pairs, None, fixed, seed, f"{label} member {seed}", progress).model
               for seed in range(cv.members)]
    return DanteModel(config, members, method, threshold).round_trip(), fixed


def train_all(frames: Sequence[Frame], fold_models: Sequence[DanteModel], cv: CVConfig, meta: dict,
              progress: Progress | None = None) -> DanteModel:
    """The model for unseen data: all labelled frames, choices taken from the folds."""
    start = time.perf_counter()
    largest = max(f.n for f in frames)
    votes = Counter(json.dumps(m.config.to_dict(), sort_keys=True) for m in fold_models)
    configs = {key: DanteConfig.from_dict(json.loads(key)) for key in votes}
    config = configs[max(votes, key=lambda key: (votes[key], -configs[key].multiply_adds(largest)))]
    epochs = [e for m in fold_models for e in m.meta["training"]["best_epochs"]]
    method, threshold = Counter((m.method, m.threshold) for m in fold_models).most_common(1)[0][0]
    model, fixed = refit(config, method, threshold, frames, epochs, cv, "all", progress)
    model.meta = {"dataset": meta, "fold": None, "folds": cv.folds, "created": now(), "parent": None,
                  "frames": {"train": _keys(frames), "val": [], "test": []},
                  "clusterer": {"method": method, "threshold": threshold, "rule": "most chosen by the folds"},
                  "scores": {},
                  "training": {"train_config": dataclasses.asdict(fixed), "members": cv.members,
                               "epochs": fixed.epochs, "seconds": time.perf_counter() - start, "machine": machine()}}
    return model


SCORE_KEYS = ("f1", "precision", "recall", "micro_f1")


def fold_row(fold: int, scores: dict, **extra) -> dict:
    """One row of a results table: T=1 and T=2/3 F1, precision, recall and micro F1 of a test fold."""
    return {"fold": fold, **extra, **{f"{T} {k}": scores[T][k] for T in ("T=1", "T=2/3") for k in SCORE_KEYS}}


def table(rows: list[dict]) -> dict:
    """Rows and their overall: the mean over folds of every score."""
    keys = [k for k in rows[0] if k.startswith("T=")]
    return {"folds": rows, "overall": {k: float(np.mean([r[k] for r in rows])) for k in keys}}


def summarise(fold_models: Sequence[DanteModel]) -> dict:
    """Per-fold and overall (mean over folds) test scores of fold checkpoints."""
    return table([fold_row(m.meta["fold"], m.meta["scores"]["test"], clusterer=m.method, threshold=m.threshold,
                           **{f"T=1 f1 {c}": m.meta["scores"]["test_by_clusterer"][c]["test_f1"] for c in CLUSTERERS})
                  for m in fold_models])


def reusable(path: Path, fold: int, base: DanteConfig, cv: CVConfig, meta: dict) -> DanteModel | None:
    """The fold checkpoint at `path` if it was trained exactly as this run would train it, else None."""
    if not path.exists():
        return None
    model = DanteModel.load(path)
    info, training = model.meta, model.meta.get("training", {})
    same = (info.get("fold") == fold and info.get("folds") == cv.folds
            and info.get("dataset", {}).get("digest") == meta["digest"]
            and training.get("train_config") == dataclasses.asdict(cv.train)
            and training.get("members") == cv.members and training.get("search") == cv.search
            and training.get("arch_rule", "best") == cv.arch_rule
            and info.get("clusterer", {}).get("rule") == cv.rule and info.get("refit", False) == cv.refit
            and model.config.angles == base.angles and model.config.use_context == base.use_context)
    return model if same else None


def cross_validate(dataset: Dataset, base: DanteConfig, cv: CVConfig, out: Path | None = None,
                   progress: Progress | None = None, log: Callable[[str], None] = print,
                   command: str = "", resume: bool = False) -> dict:
    """Train and score every fold, then the all-frames model; write checkpoints and results.json.

    With `resume`, fold checkpoints already in `out` that were trained with the same data and settings
    are kept instead of trained again (an interrupted run goes on where it stopped).
    """
    start = time.perf_counter()
    frames = dataset.labelled_frames
    meta = dataset_meta(dataset)
    fold_models, resumed = [], []
    for fold in range(cv.folds):
        path = Path(out) / f"fold{fold}.pt" if out is not None else None
        model = reusable(path, fold, base, cv, meta) if resume and path is not None else None
        if model is not None:
            resumed.append(fold)
            log(f"fold {fold}: kept {path} (test T=1 F1 {model.meta['scores']['test']['T=1']['f1']:.3f})")
        else:
            model = train_fold(frames, fold, base, cv, meta, progress, log)
            if path is not None:
                model.save(path)
        fold_models.append(model)
    final = train_all(frames, fold_models, cv, meta, progress)
    training_seconds = sum(m.meta["training"]["seconds"] for m in (*fold_models, final))
    results = {"dataset": meta, "variant": "DANTE" if base.use_context else "DANTE-NoContext",
               "command": command, "machine": machine(), "created": now(),
               "seconds": training_seconds, "wall_seconds": time.perf_counter() - start,
               "resumed_folds": resumed, **summarise(fold_models)}
    if out is not None:
        final.save(Path(out) / "all.pt")
        atomic_write_text(Path(out) / "results.json", json.dumps(results, indent=2) + "\n")
    log(f"overall: T=1 F1 {results['overall']['T=1 f1']:.3f}, T=2/3 {results['overall']['T=2/3 f1']:.3f} "
        f"in {results['seconds'] / 60:.1f} min of training")
    return results

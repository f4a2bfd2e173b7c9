"""The paper's baselines as annotators, their parameters tuned per fold on training + validation frames.

`tune` runs a coordinate search from the published setting over each parameter's list of values,
scoring T=1 F1 on the frames given. `cross_validate_baseline` tunes on each fold's training and
validation frames and scores its test frames once, on the same folds as DANTE.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from annotators.base import Annotation, Annotator
from annotators.gcff import GCFF, GCFFParams
from annotators.heuristic import DSHeuristic, HeuristicParams
from dante.data.fileio import atomic_write_text
from dante.errors import InputError
from dante.frames import Dataset, Frame
from dante.learn.folds import fold_split
from dante.metrics import EXACT, evaluate_groups, fold_row, fold_table, score
from dante.provenance import DatasetRef

MAX_TUNING_FRAMES = 300  # longer sets are subsampled evenly for tuning (neighbouring frames are alike)
# Each baseline's largest frame shown in the viewer (Tuning.max_people): beyond it
# a frame takes seconds to minutes (this 2-core Xeon: GCFF 0.09 s at 100 people, 2.5 s at 300, 155 s at
# 2000; the DS heuristic 0.1 s at 300, 39 s at 2000), and whole-dataset warm-up of pure Python would
# hold the page.


@dataclass(frozen=True)
class Tuning:
    """How a baseline's parameters are chosen: a coordinate search from the published setting over each
    parameter's values, on each fold's training and validation frames (below)."""

    annotator: type[Annotator]  # the annotator class, built from one params instance
    params: type  # the parameters' dataclass; its defaults are the published setting
    space: dict[str, list]  # the values the search tries per parameter
    max_people: int  # the largest frame it is shown for in the page (beyond it a frame takes minutes)


STRIDES = [0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
TUNINGS = {  # the tuned baselines (registered as methods in annotators/methods.py), by method name
    "gcff": Tuning(GCFF, GCFFParams, {"stride": STRIDES, "mdl": [0.25, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0]}, 300),
    "ds-heuristic": Tuning(DSHeuristic, HeuristicParams,
                           {"stride": STRIDES, "sigma": [0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0, 1.3, 1.6, 2.0],
                            "threshold": [0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]}, 1000),
}


def tuning_of(name: str) -> Tuning:
    if name not in TUNINGS:
        raise InputError(f"{name} is not a tuned baseline; expected one of {', '.join(TUNINGS)}")
    return TUNINGS[name]


def title(name: str) -> str:
    """A baseline's title (in the page and the tables): its annotator's name."""
    return tuning_of(name).annotator.name


def make(name: str, params) -> Annotator:
    return tuning_of(name).annotator(params)  # type: ignore[call-arg]  # a baseline takes its params


def f1_of(method: str, params, frames: Sequence[Frame]) -> float:
    annotator = make(method, params)
    return score([f.groups or () for f in frames], [annotator.groups_of(f) for f in frames], EXACT).f1


def tune(method: str, frames: Sequence[Frame], n_angles: int = 1, log: Callable[[str], None] | None = None):
    """(params, T=1 F1) found by coordinate search from the default parameters on these frames."""
    tuning = tuning_of(method)
    params_class, space = tuning.params, {**tuning.space, "angle": list(range(n_angles))}
    if len(frames) > MAX_TUNING_FRAMES:
        step = len(frames) / MAX_TUNING_FRAMES
        frames = [frames[int(k * step)] for k in range(MAX_TUNING_FRAMES)]
    best = params_class()
    cache: dict = {}

    def value(p) -> float:
        if p not in cache:
            cache[p] = f1_of(method, p, frames)
        return cache[p]

    best_f1 = value(best)
    improved = True
    while improved:
        improved = False
        for name, options in space.items():
            current = getattr(best, name)
            k = options.index(current) if current in options else 0
            for j in {max(k - 1, 0), min(k + 1, len(options) - 1)} | ({0, 1} if name == "angle" else set()):
                if j >= len(options):
                    continue
                candidate = dataclasses.replace(best, **{name: options[j]})
                if value(candidate) > best_f1 + 1e-12:
                    best, best_f1, improved = candidate, value(candidate), True
    if log:
        log(f"{title(method)}: {best} (T=1 F1 {best_f1:.3f} on {len(frames)} tuning frames, {len(cache)} tried)")
    return best, best_f1


def cross_validate_baseline(dataset: Dataset, method: str, folds: int = 5,
                            log: Callable[[str], None] = print) -> dict:
    """Per-fold tuned parameters and test scores, plus parameters tuned on all labelled frames."""
    start = time.perf_counter()
    frames = dataset.labelled_frames
    n_angles = len(dataset.angle_names)
    rows = []
    for fold in range(folds):
        split = fold_split(len(frames), fold, folds)
        tuning = [frames[i] for i in sorted([*split.train, *split.val])]
        test = [frames[i] for i in split.test]
        params, tuned_f1 = tune(method, tuning, n_angles)
        annotator = make(method, params)
        scores = evaluate_groups(test, [annotator.groups_of(f) for f in test])
        rows.append({"fold": fold, "params": dataclasses.asdict(params), "tuning_f1": tuned_f1,
                     "test": scores, "test_keys": [f.key for f in test]})
        log(f"{title(method)} fold {fold}: T=1 F1 {scores['T=1']['f1']:.3f}, T=2/3 {scores['T=2/3']['f1']:.3f} "
            f"with {params}")
    everything, _ = tune(method, frames, n_angles)
    summary = fold_table([fold_row(r["fold"], r["test"]) for r in rows])
    return {"method": method, "tuned": rows, "all": dataclasses.asdict(everything), **summary,
            "seconds": time.perf_counter() - start}


class HeldOutBaseline(Annotator):
    """A baseline whose parameters were tuned without the frame: per-fold parameters for each fold's
    test frames, the all-frames parameters elsewhere."""

    def __init__(self, method: str, tuned: dict):
        tuning = tuning_of(method)
        params_class = tuning.params
        self.name = title(method)
        self.has_affinities = tuning.annotator.has_affinities
        self.params = params_class(**tuned["all"])  # the all-frames parameters
        self.fallback = make(method, self.params)
        self.by_key: dict[str, Annotator] = {}
        self.params_by_key: dict[str, dict] = {}
        for row in tuned.get("tuned", []):
            params = params_class(**row["params"])
            annotator = make(method, params)
            for key in row.get("test_keys", ()):
                self.by_key[key], self.params_by_key[key] = annotator, dataclasses.asdict(params)

    def annotate(self, frame: Frame) -> Annotation | None:
        return self.by_key.get(frame.key, self.fallback).annotate(frame)

    def digest(self) -> str:
        import hashlib

        chosen = dict(sorted(self.params_by_key.items()))
        text = json.dumps({"method": self.name, "all": dataclasses.asdict(self.params), "by_key": chosen},
                          sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()


def save_tuned(path: str | Path, dataset: Dataset, results: dict[str, dict]) -> None:
    """The baselines' tuned parameters (per fold with its test frames, and on all frames) for the viewer."""
    data = {"dataset": DatasetRef.of(dataset).to_dict(), "methods": results}
    atomic_write_text(path, json.dumps(data, indent=1) + "\n")


def too_large(dataset: Dataset | None) -> dict[str, str]:
    """Baselines too slow for this data's largest frame: title -> why (they are left out of the viewer)."""
    largest = max((f.n for f in dataset.frames), default=0) if dataset is not None else 0
    return {t.annotator.name: f"{t.annotator.name} is off: frames of up to {largest} people, and it is built for "
                              f"up to {t.max_people} (a frame would take minutes)"
            for t in TUNINGS.values() if largest > t.max_people}


def held_out_layer(dataset: Dataset | None, name: str) -> Annotator:
    """A baseline for the viewer: held-out per-fold parameters on the data they were tuned on, the
    all-frames parameters of that data (the shipped Cocktail Party ones by default) elsewhere, the data
    files' own settings (GCFF's settings.mat) over those."""
    from dante.resources import checkpoint_dir

    candidates = ([checkpoint_dir() / dataset.name / "baselines.json"] if dataset else []) + [
        checkpoint_dir() / "cocktail" / "baselines.json"]
    tuned_params: dict = next((json.loads(p.read_text("utf-8")) for p in candidates if p.exists()), {"methods": {}})
    same_data = dataset is not None and tuned_params.get("dataset", {}).get("digest") == dataset.digest()
    entry = tuned_params["methods"].get(name, {"all": dataclasses.asdict(tuning_of(name).params())})
    own = dataset.params.get(name, {}) if dataset is not None and not same_data else {}
    if own:  # the files' own settings (GCFF's settings.mat, converted to metres) over the tuned ones
        entry = {"all": {**entry["all"], **own}}
    return HeldOutBaseline(name, entry if same_data else {"all": entry["all"]})

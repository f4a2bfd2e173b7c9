"""Five-fold cross-validated training under a nested protocol: every choice from validation frames only.

For each fold (its train, validation and test frames as in dante/folds.py):

1. Architecture. Every candidate network trains once (early stopping on the validation loss). The
   rule that picks among them ("best" validation F1, or "1se": the cheapest within one standard error)
   and the clusterer rule are meta-choices, made by cross-fitting on the validation frames: choices
   made on one half are scored on the other half (dante/selection.py).
2. Ensemble. More seeds of the winner train; how many of them to average (1 to `members`) and the
   clusterer rule are chosen the same way.
3. Refit. Whether to retrain on train + validation once every choice is made: cross-fitted too, by
   training on train + one half of the validation frames and scoring on the other half.
4. The clusterer, its threshold and the temporal variant (dante/temporal.py) are then chosen on all
   validation frames under the chosen rule; the test fold is scored once.

Nothing reads a test frame's label before its fold is scored: a test checks that scrambling them
changes no choice. A final model trains on all labelled frames with the choices most folds made.
"""

from __future__ import annotations

import dataclasses
import json
import statistics
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dante.data.fileio import atomic_write_text
from dante.errors import InputError
from dante.frames import Dataset, Frame
from dante.learn.checkpoint import DanteModel
from dante.learn.clustering import CLUSTERERS
from dante.learn.config import SEARCHES, CVConfig, TrainConfig
from dante.learn.cv_report import fold_line, pretrain_of, summarise
from dante.learn.folds import fold_split
from dante.learn.model import DanteConfig
from dante.learn.pretraining import Pretrained
from dante.learn.selection import (
    THRESHOLDS,
    Evidence,
    Selection,
    bootstrap_se,
    choose_option,
    cross_fit,
    halves,
    select,
)
from dante.learn.temporal import NONE, OPTIONS
from dante.learn.training import PairSet, TrainResult, affinities, train_model
from dante.metrics import evaluate_groups, macro_f1
from dante.provenance import DatasetRef, FrameSplit, ModelMeta, TrainingRecord, cpu_capability, machine, now


def temporal_options(cv: CVConfig) -> tuple:
    """The temporal variants validation may choose among (frame by frame alone where `temporal` is off)."""
    return OPTIONS if cv.temporal else (NONE,)


Progress = Callable[[str, dict], None]  # (label of the model being trained, epoch record)


def candidates(base: DanteConfig, search: str) -> list[DanteConfig]:
    if search not in SEARCHES:
        raise InputError(f"unknown search {search!r}; expected one of {', '.join(SEARCHES)}")
    return [dataclasses.replace(base, **variant) for variant in SEARCHES[search]]


def _keys(frames: Sequence[Frame]) -> list[str]:
    return [f.key for f in frames]


def _train(config: DanteConfig, train: PairSet, val: PairSet | None, cfg: TrainConfig, seed: int, label: str,
           progress: Progress | None, **kw) -> TrainResult:
    cfg = dataclasses.replace(cfg, seed=seed)
    report = (lambda record: progress(label, record)) if progress else None
    return train_model(config, train, val, cfg, progress=report, **kw)


def choose_architecture(search: list[dict], rule: str = "best") -> dict:
    """The winning row of a fold's search (rows: val_f1, val_loss, multiply_adds, rows).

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


@dataclass
class FoldData:
    """One fold's frames (with their places in the labelled frames) and pair sets."""

    parts: dict[str, list[Frame]]
    order: dict[str, np.ndarray]
    sets: dict[str, PairSet]

    @classmethod
    def build(cls, frames: Sequence[Frame], fold: int, folds: int, base: DanteConfig) -> "FoldData":
        split = fold_split(len(frames), fold, folds)
        order = {name: np.asarray(getattr(split, name)) for name in ("train", "val", "test")}
        parts = {name: [frames[i] for i in idx] for name, idx in order.items()}
        return cls(parts, order, {name: PairSet.build(fs, base) for name, fs in parts.items()})

    def evidence(self, model: DanteModel, part: str = "val") -> Evidence:
        """What the model predicts on a part; validation is split into halves for cross-fitting."""
        breaks = [len(self.parts[part]) // 2] if part == "val" else []
        return Evidence(self.parts[part], affinities(model, self.sets[part]), self.order[part], breaks)


def _median_epochs(results: Sequence[TrainResult]) -> int:
    return max(int(statistics.median(r.best_epoch for r in results)), 1)


def refit(config: DanteConfig, method: str, threshold: float, frames: Sequence[Frame], epochs: int, members: int,
          cv: CVConfig, label: str, progress: Progress | None = None,
          start: dict | None = None) -> tuple[DanteModel, TrainConfig]:
    """An ensemble of `config` trained on `frames` for `epochs` epochs, no validation (from the start its
    pretraining source gives: `Pretrained.start`)."""
    pairs = PairSet.build(frames, config)
    fixed = dataclasses.replace(cv.train, epochs=epochs)
    trained = [_train(config, pairs, None, fixed, cv.member_seed(k), f"{label} member {k}", progress,
                      **(start or {})).model for k in range(members)]
    return DanteModel(config, trained, method, threshold).round_trip(), fixed


class FoldTrainer:
    """The nested protocol of one fold (see the module's docstring), step by step."""

    def __init__(self, frames: Sequence[Frame], fold: int, base: DanteConfig, cv: CVConfig,
                 progress: Progress | None = None, pretrained: Pretrained | None = None):
        self.fold, self.base, self.cv, self.progress = fold, base, cv, progress
        self.pretrained = pretrained
        self.data = FoldData.build(frames, fold, cv.folds, base)
        self.n_val = len(self.data.parts["val"])
        self.largest = max(f.n for f in frames)  # candidates' costs are compared at the data's largest frame
        self.choices: dict[str, dict] = {}

    def _select(self, evidence: Evidence, rule: str) -> Callable[[np.ndarray], tuple[Evidence, Selection]]:
        return lambda subset: (evidence, select(evidence, subset, rule, temporal_options(self.cv))[0])

    # -- 1. architecture --------------------------------------------------------------------------

    def search(self) -> list[dict]:
        """Every candidate architecture, from no weights and from each pretrained network offered."""
        d, rows = self.data, []
        for k, config in enumerate(candidates(self.base, self.cv.search)):
            for source in self.cv.pretrain:
                start = self.pretrained.start(config, source) if self.pretrained is not None else {}
                result = _train(config, d.sets["train"], d.sets["val"], self.cv.train, self.cv.member_seed(0),
                                f"fold {self.fold} candidate {k} ({source})", self.progress, **start)
                model = DanteModel(config, [result.model]).round_trip()
                rows.append({"config": config, "pretrain": source, "start": start, "result": result,
                             "evidence": d.evidence(model),
                             "val_loss": result.history[result.best_epoch - 1]["val_loss"],
                             "multiply_adds": config.multiply_adds(self.largest)})
        return rows

    def architecture(self, search: list[dict]) -> dict:
        def winner(option, subset) -> dict:
            arch_rule, rule = option
            table = []
            for row in search:
                selection, f1 = select(row["evidence"], subset, rule, temporal_options(self.cv))
                table.append({**row, "selection": selection, "val_f1": f1,
                              "rows": row["evidence"].rows(selection)[subset]})
            return choose_architecture(table, arch_rule)

        def procedure(option):
            return lambda subset: (lambda w: (w["evidence"], w["selection"]))(winner(option, subset))

        options = {(a, r): f"architecture rule {a}, clusterer rule {r}"
                   for a in self.cv.arch_rules for r in self.cv.rules}
        chosen, evidence = choose_option(options, self.n_val, procedure)
        best = winner(chosen, np.arange(self.n_val))
        index = next(k for k, row in enumerate(search)
                     if row["config"] == best["config"] and row["pretrain"] == best["pretrain"])
        self.choices["architecture"] = {"rule": chosen[0], "clusterer_rule": chosen[1], "winner": index,
                                        "pretrain": best["pretrain"],
                                        "cross_fit_f1": evidence,
                                        "val_f1": [select(r["evidence"], None, chosen[1], temporal_options(self.cv))[1]
                                                   for r in search]}
        return search[index]

    # -- 2. ensemble ------------------------------------------------------------------------------

    def ensemble(self, winner: dict) -> tuple[list[TrainResult], dict[int, Evidence], tuple[int, str]]:
        config, d = winner["config"], self.data
        results = [winner["result"]] + [
            _train(config, d.sets["train"], d.sets["val"], self.cv.train, self.cv.member_seed(k),
                   f"fold {self.fold} member {k}", self.progress, **winner["start"])
            for k in range(1, self.cv.members)]
        counts = [self.cv.members] if self.cv.all_members else range(self.cv.members, 0, -1)
        evidence = {1: winner["evidence"]}
        for m in (m for m in counts if m > 1):  # a seed ensemble scores only its own size
            evidence[m] = d.evidence(DanteModel(config, [r.model for r in results[:m]]).round_trip())
        options = {(m, r): f"{m} member(s), clusterer rule {r}" for m in counts for r in self.cv.rules}
        chosen, scores = choose_option(options, self.n_val, lambda o: self._select(evidence[o[0]], o[1]))
        self.choices["ensemble"] = {"members": chosen[0], "clusterer_rule": chosen[1], "cross_fit_f1": scores}
        return results, evidence, chosen

    # -- 3. refit ---------------------------------------------------------------------------------

    def refit_choice(self, config: DanteConfig, results: list[TrainResult], evidence: Evidence, rule: str,
                     members: int, start: dict | None = None) -> bool:
        if len(self.cv.refits) == 1:
            self.choices["refit"] = {"refit": self.cv.refits[0], "cross_fit_f1": {}}
            return self.cv.refits[0]
        d, epochs = self.data, _median_epochs(results[:members])
        no_refit, _ = cross_fit(self.n_val, self._select(evidence, rule))
        pooled = []
        for k, (choose_on, score_on) in enumerate(zip(halves(self.n_val), halves(self.n_val)[::-1])):
            selection = select(evidence, choose_on, rule, temporal_options(self.cv))[0]
            frames = d.parts["train"] + [d.parts["val"][i] for i in choose_on]
            model, _ = refit(config, selection.method, selection.threshold, frames, epochs, members, self.cv,
                             f"fold {self.fold} refit check {k}", self.progress, start)
            held = [d.parts["val"][i] for i in score_on]
            pairs = PairSet.build(held, config)
            scored = Evidence(held, affinities(model, pairs), d.order["val"][score_on])
            pooled.append(scored.rows(selection))
        with_refit = macro_f1(np.concatenate(pooled))
        chosen = with_refit > no_refit
        self.choices["refit"] = {"refit": chosen, "epochs": epochs,
                                 "cross_fit_f1": {"no refit": no_refit, "refit on train + validation": with_refit}}
        return chosen

    # -- the whole fold ---------------------------------------------------------------------------

    def run(self) -> DanteModel:
        start = time.perf_counter()
        d = self.data
        search = self.search()
        winner = self.architecture(search)
        config = winner["config"]
        results, evidence, (members, rule) = self.ensemble(winner)
        val = evidence[members]
        sequence, sequence_f1 = select(val, None, rule, temporal_options(self.cv))
        frame_by_frame, frame_f1 = select(val, None, rule, (NONE,))
        model = DanteModel(config, [r.model for r in results[:members]], frame_by_frame.method,
                           frame_by_frame.threshold, sequence=sequence).round_trip()
        if self.refit_choice(config, results, val, rule, members, winner["start"]):
            refitted, _ = refit(config, frame_by_frame.method, frame_by_frame.threshold,
                                d.parts["train"] + d.parts["val"], _median_epochs(results[:members]), members,
                                self.cv, f"fold {self.fold} refit", self.progress, winner["start"])
            model.members = refitted.members
        test = d.evidence(model, "test")
        self.choices["selection"] = {"sequence": sequence.to_dict(), "sequence_val_f1": sequence_f1,
                                     "frame": frame_by_frame.to_dict(), "frame_val_f1": frame_f1, "rule": rule}
        model.meta = ModelMeta(
            fold=self.fold, folds=self.cv.folds, created=now(), refit=self.choices["refit"]["refit"],
            frames=FrameSplit(train=tuple(_keys(d.parts["train"])), val=tuple(_keys(d.parts["val"])),
                              test=tuple(_keys(d.parts["test"]))),
            clusterer={"method": model.method, "threshold": model.threshold, "rule": rule, "val_f1": frame_f1,
                       "sequence": sequence.to_dict()},
            choices=self.choices,
            scores={"val": evaluate_groups(val.frames, val.groups(frame_by_frame)),
                    "test": evaluate_groups(test.frames, test.groups(frame_by_frame)),
                    "test_sequence": evaluate_groups(test.frames, test.groups(sequence)),
                    "test_by_clusterer": per_clusterer_test(val, test)},
            training=TrainingRecord(
                train_config=dataclasses.asdict(self.cv.train), members=members,
                best_epochs=tuple(r.best_epoch for r in results[:members]), seconds=time.perf_counter() - start,
                machine=machine(),
                extra={"cv": self.cv.to_dict(), "search": self.cv.search,
                       "pretrain": winner["pretrain"],
                       "candidates": [{"config": row["config"].to_dict(), "pretrain": row["pretrain"],
                                       "best_epoch": row["result"].best_epoch,
                                       "val_loss": row["val_loss"], "multiply_adds": row["multiply_adds"]}
                                      for row in search]}))
        return model


def per_clusterer_test(val: Evidence, test: Evidence) -> dict:
    """Test T=1 F1 of every clusterer at its own best validation threshold, frame by frame (a comparison
    for the results table, never a choice)."""
    out = {}
    for method in CLUSTERERS:
        f1 = {t: macro_f1(val.rows(Selection(method, t))) for t in THRESHOLDS}
        threshold = max(f1, key=f1.__getitem__)
        out[method] = {"threshold": threshold, "val_f1": f1[threshold],
                       "test_f1": macro_f1(test.rows(Selection(method, threshold)))}
    return out


def train_fold(frames: Sequence[Frame], fold: int, base: DanteConfig, cv: CVConfig, dataset: DatasetRef,
               progress: Progress | None = None, log: Callable[[str], None] = print,
               pretrained: Pretrained | None = None) -> DanteModel:
    model = FoldTrainer(frames, fold, base, cv, progress, pretrained).run()
    model.meta.dataset = dataset
    log(fold_line(model))
    return model


FOLDS_DONE = "folds done"  # the progress label a cluster run counts its folds with ({"done", "folds"})


def run_pretrained(cv: CVConfig, pretraining: dict[str, list[Frame]] | None, progress: Progress | None) -> Pretrained:
    """The pretrained networks of a run, trained on first use (the same seed wherever they are made)."""
    return Pretrained(pretraining or {}, cv.train, cv.member_seed(0), progress, cv.pretraining)


def fold_task(frames: Sequence[Frame], fold: int, base: DanteConfig, cv: CVConfig, dataset: DatasetRef,
              pretraining: dict[str, list[Frame]], progress: Progress | None) -> DanteModel:
    """One fold trained on its own (a cluster task, dante/learn/cluster.py): the pretraining it needs is
    computed here, as the serial run computes it once for every fold (the same seeds: the same weights)."""
    return train_fold(frames, fold, base, cv, dataset, progress, lambda _line: None,
                      run_pretrained(cv, pretraining, progress))


def all_task(frames: Sequence[Frame], fold_models: Sequence[DanteModel], cv: CVConfig, dataset: DatasetRef,
             pretraining: dict[str, list[Frame]], progress: Progress | None) -> DanteModel:
    """The model on all labelled frames, as a cluster task."""
    return train_all(frames, fold_models, cv, dataset, progress, run_pretrained(cv, pretraining, progress))


def train_all(frames: Sequence[Frame], fold_models: Sequence[DanteModel], cv: CVConfig, dataset: DatasetRef,
              progress: Progress | None = None, pretrained: Pretrained | None = None) -> DanteModel:
    """The model for unseen data: all labelled frames, each choice the one most folds made."""
    start = time.perf_counter()
    largest = max(f.n for f in frames)
    votes = Counter(json.dumps(m.config.to_dict(), sort_keys=True) for m in fold_models)
    configs = {key: DanteConfig.from_dict(json.loads(key)) for key in votes}
    config = configs[max(votes, key=lambda key: (votes[key], -configs[key].multiply_adds(largest)))]
    members = Counter(len(m.members) for m in fold_models).most_common(1)[0][0]
    epochs = [e for m in fold_models for e in m.meta.training.best_epochs]
    method, threshold = Counter((m.method, m.threshold) for m in fold_models).most_common(1)[0][0]
    sequence = Counter(m.sequence_selection for m in fold_models).most_common(1)[0][0]
    source = Counter(pretrain_of(m) for m in fold_models).most_common(1)[0][0]
    begin = pretrained.start(config, source) if pretrained is not None else {}
    model, fixed = refit(config, method, threshold, frames, max(int(statistics.median(epochs)), 1), members, cv,
                         "all", progress, begin)
    model.sequence = sequence
    model.meta = ModelMeta(
        dataset=dataset, folds=cv.folds, created=now(), frames=FrameSplit(train=tuple(_keys(frames))),
        clusterer={"method": method, "threshold": threshold, "rule": "most chosen by the folds",
                   "sequence": sequence.to_dict()},
        training=TrainingRecord(train_config=dataclasses.asdict(fixed), members=members, epochs=fixed.epochs,
                                seconds=time.perf_counter() - start, machine=machine(),
                                extra={"cv": cv.to_dict(), "pretrain": source}))
    return model


def with_defaults(recorded: dict, defaults: dict) -> dict:
    """Recorded settings with those added since (at any depth) taking their defaults."""
    out = {k: v for k, v in defaults.items() if k not in recorded}
    for k, v in recorded.items():
        out[k] = with_defaults(v, defaults[k]) if isinstance(v, dict) and isinstance(defaults.get(k), dict) else v
    return out


def reusable(path: Path, fold: int, base: DanteConfig, cv: CVConfig, dataset: DatasetRef) -> DanteModel | None:
    """The fold checkpoint at `path` if it was trained exactly as this run would train it, else None."""
    if not path.exists():
        return None
    model = DanteModel.load(path)
    expected = json.loads(json.dumps(cv.to_dict()))
    defaults = json.loads(json.dumps(CVConfig().to_dict()))  # settings added since take their defaults
    recorded = model.meta.training.extra.get("cv")
    if recorded is not None:
        recorded = with_defaults(recorded, defaults)
    same = (model.meta.fold == fold and model.meta.dataset.digest == dataset.digest
            and recorded == expected
            and model.config.angles == base.angles and model.config.use_context == base.use_context)
    return model if same else None


def cross_validate(dataset: Dataset, base: DanteConfig, cv: CVConfig, out: Path | None = None,
                   progress: Progress | None = None, log: Callable[[str], None] = print,
                   command: str = "", resume: bool = False,
                   pretraining: dict[str, list[Frame]] | None = None, cluster=None) -> dict:
    """Train and score every fold, then the all-frames model; write checkpoints and results.json.

    With `resume`, fold checkpoints already in `out` that were trained with the same data and settings
    are kept instead of trained again (an interrupted run goes on where it stopped). `pretraining`: the
    frames of each pretraining source `cv.pretrain` offers (dante/learn/pretraining.py). `cluster`: a
    dante/learn/cluster.py Cluster that trains each fold as a task (else one after another, here).
    """
    start = time.perf_counter()
    frames = dataset.labelled_frames
    meta = DatasetRef.of(dataset)
    paths = {fold: Path(out) / f"fold{fold}.pt" if out is not None else None for fold in range(cv.folds)}
    models: dict[int, DanteModel] = {}
    for fold, path in paths.items():
        model = reusable(path, fold, base, cv, meta) if resume and path is not None else None
        if model is not None:
            models[fold] = model
            log(f"fold {fold}: kept {path} (test T=1 F1 {model.meta.scores['test']['T=1']['f1']:.3f})")
    resumed = sorted(models)

    def trained(fold: int, model: DanteModel, line: bool = False) -> None:  # saved as it ends: --resume goes on
        models[fold] = model
        path = paths[fold]
        if path is not None:
            model.save(path)
        if line:
            log(fold_line(model))
            if progress is not None:
                progress(FOLDS_DONE, {"done": len(models), "folds": cv.folds})

    todo = [fold for fold in range(cv.folds) if fold not in models]
    if cluster is None:
        pretrained = run_pretrained(cv, pretraining, progress)
        for fold in todo:
            trained(fold, train_fold(frames, fold, base, cv, meta, progress, log, pretrained))
        fold_models = [models[fold] for fold in range(cv.folds)]
        final = train_all(frames, fold_models, cv, meta, progress, pretrained)
    else:
        cluster.run([(fold, fold_task, (frames, fold, base, cv, meta, pretraining or {},
                                        cluster.progress(f"fold {fold}: "))) for fold in todo],
                    lambda fold, model: trained(fold, model, line=True), progress)
        fold_models = [models[fold] for fold in range(cv.folds)]
        final = cluster.run([("all", all_task, (frames, fold_models, cv, meta, pretraining or {},
                                                cluster.progress("all: ")))], lambda *_: None, progress)["all"]
    training_seconds = sum(m.meta.training.seconds for m in (*fold_models, final))
    results = {"dataset": meta.to_dict(), "variant": "DANTE" if base.use_context else "DANTE-NoContext",
               "command": command, "machine": machine(), "cpu_capability": cpu_capability(), "created": now(),
               "seed": cv.seed,
               "protocol": "nested: every choice on validation (dante/crossval.py)",
               "seconds": training_seconds, "wall_seconds": time.perf_counter() - start,
               "resumed_folds": resumed, **summarise(fold_models)}
    if out is not None:
        final.save(Path(out) / "all.pt")
        atomic_write_text(Path(out) / "results.json", json.dumps(results, indent=2) + "\n")
    o = results["overall"]
    log(f"overall: T=1 F1 {o['T=1 f1']:.3f} frame by frame, {o['sequence T=1 f1']:.3f} with temporal context "
        f"(T=2/3 {o['T=2/3 f1']:.3f} / {o['sequence T=2/3 f1']:.3f}) in {results['seconds'] / 60:.1f} min of training")
    return results

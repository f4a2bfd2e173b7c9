"""`dante`: the command line for data, training and evaluation.

Every sub-command prints a readable report, or with ``--json`` one JSON object on stdout (progress and
warnings go to stderr). Errors in the user's input end with one line ``dante: error: ...`` and exit 2.
Building the parser loads neither torch nor viser: each command imports what it needs when it runs.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from annotators.names import MODEL
from app.cli.apart import check_apart, outputs_of, project_files, refuse_overwrite
from app.cli.options import (
    add_annotations_argument,
    add_dataset_argument,
    add_device_argument,
    add_source_arguments,
    agents_from,
    camera_up,
    check_output,
    dataset_from,
    floor_from,
    open_labels,
    run_command,
    use_device_of,
)
from dante.data import registry
from dante.errors import InputError, MissingFileError

COMMANDS: dict[str, tuple[str, Callable[[argparse.ArgumentParser], None]]] = {}


def command(name: str, help: str):
    """Register `add_arguments` for the sub-command `name`; its `func` default runs it."""
    def register(add_arguments):
        COMMANDS[name] = (help, add_arguments)
        return add_arguments
    return register


def add_json_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print the result as JSON (keys stay stable across versions)")


def emit(args, report: dict, text: str) -> None:
    print(json.dumps(report, indent=2) if getattr(args, "json", False) else text)


@command("fetch", "download a registered dataset into the user cache and check its sha256")
def _fetch(p):
    p.add_argument("name", choices=registry.registered(), help="the dataset to download")
    add_json_argument(p)

    def run(args):
        folder = registry.fetch(args.name)
        m = registry.manifest(args.name)
        emit(args, {"name": args.name, "folder": str(folder), "files": m["files"]},
             f"{m['title']}: {', '.join(m['files'])} verified in {folder}")
    p.set_defaults(func=run)


@command("info", "summarise a dataset: frames, labels, people, angles")
def _info(p):
    add_dataset_argument(p)
    add_json_argument(p)

    def run(args):
        s = dataset_from(args).summary()
        sizes = ", ".join(f"{k}: {v}" for k, v in s["group_sizes"].items())
        text = (f"{s['name']}: {s['frames']} frames ({s['labelled_frames']} labelled), "
                f"{s['min_people']}-{s['max_people']} people per frame, {s['distinct_people']} in all\n"
                f"angles: {', '.join(s['angles'])}; units: {s['units']}\n"
                f"group sizes (count): {sizes or 'no labels'}\nsource: {s['source']}")
        emit(args, s, text)
    p.set_defaults(func=run)


class EpochBars:
    """One tqdm bar per model being trained, on stderr."""

    def __init__(self, enabled: bool = True):
        self.enabled = enabled
        self.bars: dict = {}

    def __call__(self, label: str, record: dict) -> None:
        if not self.enabled:
            return
        from tqdm import tqdm

        bar = self.bars.get(label)
        if bar is None:
            for old in self.bars.values():
                old.close()
            self.bars = {label: tqdm(total=record["epochs"], desc=label, unit="epoch", leave=False, file=sys.stderr)}
            bar = self.bars[label]
        epoch_done(bar, record)

    def close(self):
        for bar in self.bars.values():
            bar.close()


def epoch_done(bar, record: dict) -> None:
    """One more epoch on a model's bar, with its losses and best epoch so far."""
    bar.update(1)
    bar.set_postfix(loss=f"{record['train_loss']:.3f}", val=f"{record.get('val_loss', float('nan')):.3f}",
                    best=record["best_epoch"])


class TaskBars:
    """On a cluster: a bar counting the folds trained, and one line per running task (a fold, or the
    all-frames model) with its current network's epochs, on stderr."""

    def __init__(self, enabled: bool, folds: int):
        from tqdm import tqdm

        self.enabled = enabled
        self.lines: dict[str, Any] = {}
        self.folds = tqdm(total=folds, desc="folds trained", unit="fold", position=0, file=sys.stderr,
                          disable=not enabled)

    def __call__(self, label: str, record: dict) -> None:
        from dante.learn.crossval import FOLDS_DONE

        if label == FOLDS_DONE:
            self.folds.update(record["done"] - self.folds.n)
            return
        if not self.enabled:
            return
        from tqdm import tqdm

        task = label.partition(": ")[0]
        bar = self.lines.get(task)
        if bar is None:
            bar = self.lines[task] = tqdm(total=record["epochs"], desc=label, unit="epoch", leave=False,
                                          position=len(self.lines) + 1, file=sys.stderr)
        if bar.desc != label:
            bar.reset(total=record["epochs"])
            bar.set_description(label)
        epoch_done(bar, record)

    def close(self):
        for bar in (*self.lines.values(), self.folds):
            bar.close()


@command("train", "cross-validated DANTE training: one checkpoint per fold plus one on all labelled frames")
def _train(p):
    from dante.learn.config import SEARCHES, CVConfig, PretrainConfig, TrainConfig

    add_dataset_argument(p)
    p.add_argument("--no-context", action="store_true", help="DANTE-NoContext (no context transform)")
    p.add_argument("--transition", action="store_true",
                   help="the transition model instead: each frame's groups given the last reviewed frame's "
                        "(dante/learn/transition.py); writes fold0.pt ... all.pt and results.json to --out "
                        "(default runs/NAME-transition)")
    add_annotations_argument(p, "annotation project whose labels override the dataset's, frame by frame")
    add_with_carried_argument(p)
    p.add_argument("--out", help="folder for fold0.pt ... all.pt and results.json (default runs/NAME[-nocontext])")
    p.add_argument("--angles", help="comma-separated angle names to use (default: all the data has)")
    members = p.add_mutually_exclusive_group()
    members.add_argument("--members", type=int, default=CVConfig.members,
                         help="the most networks per ensemble (validation chooses how many of them to use)")
    members.add_argument("--seeds", type=int, metavar="K",
                         help="a seed ensemble: every fold averages the affinities of exactly K networks of the "
                              "chosen architecture, trained with K seeds (validation does not choose how many)")
    p.add_argument("--search", default=CVConfig.search, choices=list(SEARCHES), help="candidate architectures")
    p.add_argument("--seed", type=int, default=CVConfig.seed, help="the run's seed (the shipped models are seed 0)")
    p.add_argument("--rule", default="auto", choices=["auto", "1se", "best"],
                   help="clusterer rule; auto: validation chooses by cross-fitting")
    p.add_argument("--arch-rule", default="auto", choices=["auto", "best", "1se"],
                   help="architecture rule (the best F1, or the cheapest within one standard error); "
                        "auto: validation chooses")
    p.add_argument("--refit", nargs="?", const="yes", default="auto", choices=["auto", "yes", "no"],
                   help="retrain each fold on train + validation once the choices are made; auto: validation decides")
    p.add_argument("--temporal", default="auto", choices=["auto", "none"],
                   help="temporal context from neighbouring frames (auto: validation chooses, none among the options)")
    p.add_argument("--epochs", type=int, default=TrainConfig.epochs,
                   help="the most epochs per network (early stopping may end sooner)")
    p.add_argument("--patience", type=int, default=TrainConfig.patience,
                   help="stop after this many epochs without a better validation loss")
    p.add_argument("--lr", type=float, default=TrainConfig.lr, help="Adam learning rate")
    p.add_argument("--batch-size", type=int, default=TrainConfig.batch_size, help="ordered pairs per training batch")
    p.add_argument("--threads", type=int, default=0, help="torch threads (default: all cores)")
    p.add_argument("--pretrain", default="none", metavar="auto|none|synthetic|other|joint|A,B",
                   help="start each fold's networks from weights pretrained on synthetic scenes or on another "
                        "dataset (head angles), or train them on the fold's and the other dataset's frames "
                        "together (joint); A,B: validation chooses among those; auto: among none, synthetic "
                        "and other")
    p.add_argument("--pretrain-on", metavar="NAME",
                   help="the other dataset to pretrain (or train jointly) on "
                        "(default: salsa for cocktail, cocktail for salsa)")
    p.add_argument("--pretrain-frames", type=int, metavar="N",
                   help="the most frames of the other dataset pretraining (or joint training) learns from, "
                        "taken evenly (0: all; "
                        f"default {PretrainConfig.other_frames})")
    p.add_argument("--pretrain-scenes", type=int, metavar="N",
                   help="synthetic scenes pretraining learns from, the last one stopping it early "
                        f"(default {PretrainConfig.scenes})")
    p.add_argument("--pretrain-scene-frames", type=int, metavar="N",
                   help=f"frames per synthetic scene (default {PretrainConfig.scene_frames})")
    p.add_argument("--pretrain-epochs", type=int, metavar="N",
                   help=f"the most pretraining epochs, never more than --epochs (default {PretrainConfig.epochs})")
    p.add_argument("--pretrain-patience", type=int, metavar="N",
                   help="stop pretraining after this many epochs without a better loss on its own source's frames, "
                        f"never later than --patience (default {PretrainConfig.patience})")
    p.add_argument("--pretrain-body-as-head", action="store_true",
                   help="where the other dataset has head angles only (Cocktail Party) and this network reads body "
                        "angles too (SALSA), take each of its people's body angle to be their head angle")
    p.add_argument("--resume", action="store_true",
                   help="keep fold checkpoints in --out trained with the same data and settings")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N",
                       help="train the folds as tasks on a local Dask cluster of N processes (one thread each "
                            "unless --threads; the weights are the serial run's with the same --threads)")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="train the folds as tasks on a running Dask cluster, e.g. tcp://10.0.0.5:8786 "
                            "(a Slurm one through dask-jobqueue: see the README)")
    add_device_argument(p)
    add_json_argument(p)

    def run(args):
        import contextlib

        import torch

        from dante.learn.config import BUDGET_OPTIONS
        from dante.learn.crossval import cross_validate
        from dante.learn.model import DanteConfig

        if args.threads:
            torch.set_num_threads(args.threads)
        ds = dataset_from(args)
        if args.annotations:
            store = open_labels(args, ds)
            ds = store.corrected_dataset(args.with_carried)
            print(f"training on reviewed labels and the data's own; {carried_note(store, args.with_carried)}",
                  file=sys.stderr)
        if args.transition:
            return train_transition_models(args, ds)
        names = args.angles.split(",") if args.angles else list(ds.angle_names)
        unknown = [n for n in names if n not in ds.angle_names]
        if unknown:
            raise InputError(f"--angles: {', '.join(unknown)} not in this data ({', '.join(ds.angle_names)})")
        base = DanteConfig(angles=tuple(ds.angle_names.index(n) for n in names), use_context=not args.no_context)
        auto = {"rule": CVConfig.rules, "arch_rule": CVConfig.arch_rules, "refit": CVConfig.refits}  # validation picks
        fixed = {"yes": True, "no": False}
        given = {name: getattr(args, option[2:].replace("-", "_")) for name, (option, _) in BUDGET_OPTIONS.items()}
        budget = PretrainConfig(**{name: value for name, value in given.items() if value is not None},
                                body_as_head=args.pretrain_body_as_head)
        sources, pretraining = pretraining_sources(args, ds, base, budget)
        if args.seeds is not None and args.seeds < 1:
            raise InputError(f"--seeds: expected at least 1 network, found {args.seeds}")
        cv = CVConfig(members=args.seeds or args.members, all_members=args.seeds is not None, search=args.search,
                      seed=args.seed, pretrain=sources, pretraining=budget,
                      rules=auto["rule"] if args.rule == "auto" else (args.rule,),
                      arch_rules=auto["arch_rule"] if args.arch_rule == "auto" else (args.arch_rule,),
                      refits=auto["refit"] if args.refit == "auto" else (fixed[args.refit],),
                      temporal=args.temporal == "auto",
                      train=TrainConfig(epochs=args.epochs, patience=args.patience, lr=args.lr,
                                        batch_size=args.batch_size))
        out = Path(args.out or f"runs/{ds.name}{'-nocontext' if args.no_context else ''}")
        bars = EpochBars(not args.quiet)
        log = (lambda m: print(m, file=sys.stderr)) if args.json else print
        cluster = None
        if args.workers is not None or args.scheduler is not None:
            from dante.learn.cluster import Cluster

            cluster = Cluster(args.workers, args.scheduler, args.threads)
            bars = TaskBars(not args.quiet, cv.folds)
        try:
            with cluster or contextlib.nullcontext():
                results = cross_validate(ds, base, cv, out, progress=bars, log=log, command=" ".join(sys.argv),
                                         resume=args.resume, pretraining=pretraining, cluster=cluster)
        finally:
            bars.close()
        emit(args, results, f"checkpoints and results.json written to {out}")
    p.set_defaults(func=run)


def train_transition_models(args, ds) -> None:
    """`dante train NAME --transition`: the five fold models and all.pt, with their scores."""
    from dante.learn.transition import TransitionConfig
    from dante.learn.transition_cv import cross_validate_transition

    out = Path(args.out or f"runs/{ds.name}-transition")
    log = (lambda m: print(m, file=sys.stderr)) if args.json or args.quiet else print
    config = TransitionConfig(seed=args.seed)  # its own epochs, patience and rate: a small network on pairs
    results = cross_validate_transition(ds, config, out, log=log, command=" ".join(sys.argv))
    o = results["overall"]["from_reviewed"]
    emit(args, results, f"transition checkpoints and results.json written to {out}: from reviewed T=1 F1 "
                        f"{o['T=1 f1']['mean']:.3f} +- {o['T=1 f1']['sd']:.3f}, exact at changes "
                        f"{o['exact_at_change']['mean']:.3f}, elsewhere {o['exact_elsewhere']['mean']:.3f}")


OTHER_DATASET = {"cocktail": "salsa", "salsa": "cocktail"}


def pretraining_sources(args, ds, base, budget) -> tuple[tuple[str, ...], dict]:
    """The pretraining options --pretrain offers validation, and the frames of each."""
    from dante.data.loading import load_dataset
    from dante.learn.pretraining import JOINT, NONE, OTHER, SOURCES, SYNTHETIC, source_frames

    head_only = base.angles == (0,)
    other_name = args.pretrain_on or OTHER_DATASET.get(args.dataset or args.name)
    if args.pretrain == "auto":
        sources = (NONE, SYNTHETIC) + ((OTHER,) if (head_only or budget.body_as_head) and other_name else ())
    else:
        sources = tuple(s.strip() for s in args.pretrain.split(","))
        unknown = [s for s in sources if s not in SOURCES]
        if unknown:
            raise InputError(f"--pretrain: expected auto or some of {', '.join(SOURCES)}, found {', '.join(unknown)}")
    needs_other = [s for s in sources if s in (OTHER, JOINT)]
    if args.pretrain_on and not needs_other:
        angles = ", ".join(ds.angle_names)
        why = (f"--pretrain auto leaves the other dataset out for data with a body angle ({angles}): add "
               "--pretrain-body-as-head" if args.pretrain == "auto" else
               f"--pretrain {args.pretrain} learns from no other dataset: add {OTHER} or {JOINT} to --pretrain")
        raise InputError(f"--pretrain-on {args.pretrain_on} would be ignored; {why}")
    if needs_other and not other_name:
        raise InputError(f"--pretrain {needs_other[0]}: name the other dataset with --pretrain-on NAME")
    other = load_dataset(other_name) if needs_other and other_name else None
    if other is not None and other.digest() == ds.digest():
        raise InputError(f"--pretrain-on {other_name}: that is the dataset being trained; pretraining on it would "
                         "learn from its test folds too. Name another dataset")
    return sources, {s: source_frames(s, ds, base, other, budget) for s in sources if s != NONE}


def carried_note(store, with_carried: bool) -> str:
    """How many frames have carried labels only, and whether training learns from them."""
    return (f"{store.carried_count()} frame(s) with carried labels only "
            + ("included (--with-carried)" if with_carried else "left out (--with-carried includes them)"))


def add_with_carried_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--with-carried", action="store_true",
                   help="also learn from frames whose only labels were carried forward from a reviewed frame "
                        "(suggestions nobody reviewed; by default only reviewed frames and the data's own labels)")


@command("retrain", "retrain DANTE on corrected labels; compare before/after on held-out frames; keep or discard")
def _retrain(p):
    add_dataset_argument(p, flag=True)
    add_annotations_argument(p, "the annotation project (as the viewer writes it)", required=True)
    p.add_argument("--model",
                   help="the current model: a .pt file or folder (default: the version in use, else shipped)")
    p.add_argument("--from-scratch", action="store_true",
                   help="only train new networks (the same as --way 'from scratch')")
    p.add_argument("--way", action="append", metavar="WAY",
                   help="a way of retraining to try (repeatable; default every one, validation choosing): "
                        "fine-tune, replay, 'last layers', 'from scratch', joint")
    p.add_argument("--epochs", type=int, default=10, help="the most fine-tuning epochs (early stopping may end sooner)")
    add_with_carried_argument(p)
    p.add_argument("--keep", action="store_true",
                   help="save the new model as the next version and use it, where it beats the current model on "
                        "the held-out frames")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    add_device_argument(p)
    add_json_argument(p)

    def run(args):
        from annotators.dante_model import dante_annotator
        from annotators.human.retraining import Versions, retrain

        ds = dataset_from(args)
        store = open_labels(args, ds, readonly=False)
        versions = Versions(store.path)
        model_path = args.model or (versions.path(versions.current()) if versions.current() else None)
        current = dante_annotator(ds, model_path)
        bars = EpochBars(not args.quiet)
        outcome = retrain(ds, store, current.fallback, lambda f: current.annotate(f).groups,
                          from_scratch=args.from_scratch, epochs=args.epochs, choices=args.way,
                          progress=lambda r: bars(f"{r['way']}, member {r['member']}", r),
                          parent=str(model_path or "shipped"), with_carried=args.with_carried)
        bars.close()
        kept = versions.add(outcome.model) if args.keep and outcome.better else None
        if kept:
            versions.use(kept)
        report = {"split": outcome.split, "before": outcome.before, "after": outcome.after, "kept": kept,
                  "versions": str(versions.folder), "way": outcome.chosen, "ways_val_f1": outcome.tried,
                  "not_tried": outcome.left_out, "better": outcome.better}
        h = outcome.split["held_out"]
        report["carried_frames"] = store.carried_count()
        report["with_carried"] = args.with_carried
        lines = [f"held-out frames: {h['frames']} ({h['corrected']} corrected); "
                 f"{carried_note(store, args.with_carried)}"]
        for name, s in (("before", outcome.before), ("after ", outcome.after)):
            lines.append(f"{name}: T=1 F1 {s['T=1']['f1']:.3f}, T=2/3 {s['T=2/3']['f1']:.3f}")
        lines.append(f"chosen on validation: {outcome.why()}")
        lines.append(f"kept as {kept} in {versions.folder}" if kept else
                     "discarded: it scores no higher than the current model on the held-out frames"
                     if not outcome.better else "discarded (pass --keep to keep it)")
        emit(args, report, "\n".join(lines))
    p.set_defaults(func=run)


@command("evaluate", "per-fold and overall T=1 / T=2/3 F1, precision, recall and micro F1 of one method")
def _evaluate(p):
    add_dataset_argument(p)
    from annotators.methods import REGISTRY, scored

    p.add_argument("--method", default="dante", choices=scored(),
                   help="; ".join(f"{n}: {REGISTRY[n].help}" for n in scored()))
    p.add_argument("--model", help="folder of checkpoints (default: the shipped models for NAME)")
    p.add_argument("--no-context", action="store_true", help="same as --method dante-nocontext")
    add_from_reviewed_arguments(p)
    add_device_argument(p)
    add_json_argument(p)

    def run(args):
        from annotators.comparison import method_table, text_table

        ds = dataset_from(args)
        if args.from_reviewed:
            from annotators import from_reviewed

            report = from_reviewed.from_reviewed_table(ds, args.model, args.transition_model)
            return emit(args, report, from_reviewed.text_table(report))
        method = "dante-nocontext" if args.no_context else args.method
        summary = method_table(ds, method, args.model)
        report = {"dataset": ds.name, "method": method, **{k: v for k, v in summary.items() if k != "tuned"}}
        if "tuned" in summary:
            report["params"] = [row["params"] for row in summary["tuned"]]
        where = f" ({summary['model']})" if "model" in summary else " (tuned per fold on train + validation)"
        emit(args, report, f"{ds.name}: {REGISTRY[method].title}{where}\n{text_table(summary)}")
    p.set_defaults(func=run)


@command("compare", "one table of every method with scores, on the same folds (--methods)")
def _compare(p):
    from annotators.methods import scored

    add_dataset_argument(p)
    p.add_argument("--methods", default=",".join(scored()), help="comma-separated, from " + ", ".join(scored()))
    p.add_argument("--out", help="also write the table as Markdown to this file")
    p.add_argument("--tuned-out", help="write the baselines' tuned parameters (for the viewer's layers) here")
    add_device_argument(p)
    add_json_argument(p)

    def run(args):
        import time

        from annotators.baselines import save_tuned
        from annotators.comparison import comparison_frame, markdown, method_table
        from dante.data.fileio import atomic_write_text

        ds = dataset_from(args)
        methods = [m.strip() for m in args.methods.split(",") if m.strip()]
        unknown = [m for m in methods if m not in scored()]
        if unknown:
            raise InputError(f"--methods: unknown {', '.join(unknown)}; expected some of {', '.join(scored())}")
        results, seconds = {}, {}
        for method in methods:
            start = time.perf_counter()
            results[method] = method_table(ds, method, log=lambda m: print(m, file=sys.stderr))
            seconds[method] = time.perf_counter() - start
        if args.tuned_out:
            save_tuned(args.tuned_out, ds, {m: {k: results[m][k] for k in ("tuned", "all")}
                                            for m in methods if "tuned" in results[m]})
        text = (f"{ds.name}: {len(ds.labelled_frames)} labelled frames, 5 contiguous folds\n\n"
                + markdown(comparison_frame(results, seconds), bold="T=1 F1"))
        if args.out:
            atomic_write_text(args.out, text + "\n")
        emit(args, {"dataset": ds.name, "methods": {m: {k: v for k, v in r.items() if k != "tuned"}
                                                    for m, r in results.items()}, "seconds": seconds}, text)
    p.set_defaults(func=run)


@command("predict", "write predicted groups (and affinities) for the frames of a dataset")
def _predict(p):
    add_dataset_argument(p)
    p.add_argument("--model", help="folder of checkpoints, or one .pt file (default: the shipped models)")
    p.add_argument("--no-context", action="store_true", help="the shipped DANTE-NoContext models")
    p.add_argument("--held-out", action="store_true",
                   help="each labelled frame by the fold model that never saw it (else all.pt for every frame)")
    p.add_argument("--out", required=True, help="groups in the group_names.txt layout")
    p.add_argument("--affinities", help="also write the affinity matrices (.npz or .json)")
    p.add_argument("--frame-by-frame", action="store_true",
                   help="each frame on its own, without the temporal context that validation may have chosen")
    p.add_argument("--causal", action="store_true",
                   help="the temporal context from earlier frames only (as live mode has them), not later ones")
    add_from_reviewed_arguments(p)
    add_device_argument(p)
    add_json_argument(p)

    def run(args):  # --out was checked before torch was imported (main)
        check_output(args.affinities, "--affinities")
        if args.from_reviewed:
            return write_from_reviewed(args)
        from annotators.comparison import check_dataset
        from dante.learn.checkpoint import ModelFamily
        from dante.resources import shipped_models

        ds = dataset_from(args)
        given = args.dataset or args.name
        registered = ds.name if given in registry.registered() else None  # user data: the demo models
        folder = Path(args.model) if args.model else shipped_models(registered, args.no_context)
        family = ModelFamily.load(folder)
        if args.held_out and not family.trained_on(ds.digest()):
            raise InputError(f"--held-out: the checkpoints in {folder} were trained on other data than {ds.name} "
                             "(dataset digest differs), so none of them held these frames out; leave out --held-out")
        check_dataset(ds, family)
        frames = ds.labelled_frames if args.held_out else ds.frames
        if not args.held_out and "all" not in family.models and len(family.models) > 1:
            raise MissingFileError(f"{folder}: expected all.pt in the model folder (or pass --held-out)")
        write_predictions(args, ds, frames, family)
        emit(args, {"frames": len(frames), "out": args.out, "affinities": args.affinities},
             f"{len(frames)} frames of predicted groups written to {args.out}")
    p.set_defaults(func=run)


def add_from_reviewed_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--from-reviewed", action="store_true",
                   help="each labelled frame given the frame before it reviewed with its true labels, as the page "
                        "suggests after a review: the transition model's groups (evaluate: beside DANTE's and "
                        "carrying's, with exact shares at changes and elsewhere and edits per frame)")
    p.add_argument("--transition-model", metavar="DIR",
                   help="folder of transition checkpoints (default: the shipped ones for NAME)")


def write_from_reviewed(args) -> None:
    """`dante predict NAME --from-reviewed`: the transition model's groups, one line per frame."""
    from annotators.from_reviewed import predictions, transition_family
    from dante.data.dante_format import format_group_line
    from dante.data.fileio import atomic_file

    if args.affinities:
        raise InputError("--affinities: the transition model writes groups only; leave out --affinities")
    ds = dataset_from(args)
    family = transition_family(ds, args.transition_model)
    if args.held_out and not family.trained_on(ds.digest()):
        raise InputError(f"--held-out: the transition checkpoints in {family.folder} were trained on other data "
                         f"than {ds.name}; leave out --held-out")
    count = 0
    with atomic_file(args.out) as out:
        for frame, groups in predictions(ds, family, args.held_out):
            out.write((format_group_line(frame.key, groups) + "\n").encode("utf-8"))
            count += 1
    emit(args, {"frames": count, "out": args.out, "affinities": None, "from_reviewed": True},
         f"{count} frames of groups given the frame before reviewed written to {args.out}")


def write_predictions(args, ds, frames, family) -> None:
    """Each frame's groups (and affinities) written as it is predicted, with a progress bar: memory holds
    a chunk of frames' matrices, not the recording's (dante/learn/predict.py)."""
    import contextlib

    from tqdm import tqdm

    from dante.data.affinity_files import affinity_writer
    from dante.data.dante_format import format_group_line
    from dante.data.fileio import atomic_file
    from dante.learn.predict import stream_predictions

    predictions = stream_predictions(ds, frames, family, args.held_out, temporal=not args.frame_by_frame,
                                     causal=args.causal)
    with contextlib.ExitStack() as files:
        groups_file = files.enter_context(atomic_file(args.out))
        matrices = files.enter_context(affinity_writer(args.affinities)) if args.affinities else None
        bar = files.enter_context(tqdm(total=len(frames), desc="frames predicted", unit="frame", file=sys.stderr,
                                       disable=None, leave=False))
        for frame, groups, A in predictions:
            groups_file.write((format_group_line(frame.key, groups) + "\n").encode("utf-8"))
            if matrices is not None:
                matrices.add(frame.key, frame.ids, A)
            bar.update()


@command("export", "write the corrected annotations of every frame in one of the export formats (--format)")
def _export(p):
    from annotators.human.export import FORMAT_HELP

    add_dataset_argument(p, flag=True)
    add_annotations_argument(p, "annotation project (default: the viewer's for this data, where there is one; else "
                                "the dataset's own labels: a format conversion)")
    p.add_argument("--format", default="dante", choices=list(FORMAT_HELP),
                   help="; ".join(f"{name}: {text}" for name, text in FORMAT_HELP.items()))
    p.add_argument("--out", required=True, help="the file to write (groundtruth.mat for --format gcff)")
    add_json_argument(p)

    def run(args):
        check_output(args.out)
        from annotators.human.export import export_file
        from annotators.human.project_file import default_annotations_path

        ds = dataset_from(args)
        store = open_labels(args, ds, default_annotations_path(ds, args.dataset))  # the viewer's, as render reads
        if not store.in_memory:
            refuse_overwrite(outputs_of(args), dict.fromkeys(project_files(str(store.path)), "the project read"))
        from tqdm import tqdm

        with tqdm(total=len(ds), desc="frames exported", unit="frame", file=sys.stderr, disable=None,
                  leave=False) as bar:
            export_file(args.out, ds, store, args.format, progress=lambda done: bar.update(done - bar.n))
        edited, reviewed = store.edited_keys(), store.reviewed_keys()
        where = "" if store.in_memory else f" of {store.describe()}"
        emit(args, {"out": args.out, "format": args.format, "frames": len(ds), "corrected_frames": len(edited),
                    "reviewed_frames": len(reviewed), "annotations": None if store.in_memory else str(store.path),
                    "label_set": None if store.in_memory else store.label_set},
             f"{len(ds)} frames ({len(reviewed)} reviewed{where}, {len(edited)} of them changed from the data's "
             f"own labels) written to {args.out} as {args.format}")
    p.set_defaults(func=run)


@command("backup", "a consistent copy of an annotation project, safe while viewers write to it (one file)")
def _backup(p):
    p.add_argument("project", help="the annotation project (.sqlite), open in viewers or not")
    p.add_argument("out", help="the copy to write (a new file: an existing one is never written over)")
    add_json_argument(p)

    def run(args):
        from annotators.human.project_file import backup

        report = backup(args.project, args.out)
        emit(args, report, f"{report['actions']} actions of {report['project']} copied to {report['copy']} "
                           f"({report['bytes']} bytes, one file)")
    p.set_defaults(func=run)


@command("agree", "agreement between annotators of a project or label files: group F1, Krippendorff's alpha "
                  "with a block bootstrap interval, DANTE beside each annotator, and each one's progress")
def _agree(p):
    add_dataset_argument(p, flag=True)
    add_annotations_argument(p, "the annotation project (an independent one: each annotator's labels are their own)")
    p.add_argument("--labels", nargs="+", metavar="FILE",
                   help="label files instead of a project, one per annotator: group_names.txt, CSV or JSON exports")
    p.add_argument("--model", help="DANTE checkpoint (.pt) or folder (default: the shipped models, held out per fold)")
    p.add_argument("--no-model", action="store_true", help="leave DANTE out")
    p.add_argument("--resamples", type=int, default=1000, help="block bootstrap resamples for alpha's interval")
    add_json_argument(p)

    def run(args):
        from annotators.human.store import ProjectLabels
        from annotators.human.team import agreement, progress, read_label_file, reviewed_labels

        if bool(args.annotations) == bool(args.labels):
            raise InputError("expected --annotations PROJECT or --labels FILE FILE ..., one of the two")
        ds = dataset_from(args)
        if args.labels:
            labels = {Path(f).name: read_label_file(f, ds) for f in args.labels}
            rows = []
        else:
            store = ProjectLabels(args.annotations, ds, retarget=args.retarget_annotations, readonly=True)
            if not store.path.exists():
                raise InputError(f"{args.annotations}: no such annotation project")
            labels, rows = reviewed_labels(store.path, ds), progress(store)
        if len(labels) < 2:
            raise InputError(f"expected labels of at least two annotators, found {len(labels)} "
                             f"({', '.join(labels) or 'none'}); agreement needs an independent project or two files")
        model = None if args.no_model else model_labels(ds, args.model)
        report = agreement(ds, labels, model, args.resamples)
        report["progress"] = rows
        emit(args, report, agreement_text(report))
    p.set_defaults(func=run)


def model_labels(ds, model_path):
    """frames -> DANTE's groups on them (held out where fold models exist)."""
    from annotators.dante_model import dante_annotator

    annotator = dante_annotator(ds, model_path)

    def predict(frames):
        out = {}
        annotator.annotate_frames(ds, frames, lambda key, a: out.__setitem__(key, a.groups) if a else None)
        return out
    return predict


def agreement_text(report: dict) -> str:
    def num(v):
        return "  n/a" if v is None else f"{v:.3f}"

    lines = ["pair                     frames  F1 T=1  F1 T=2/3  alpha  (95% interval)     DANTE vs each (T=1)"]
    for r in report["pairs"]:
        ci = r["alpha_ci"]
        interval = f"({ci[0]:.3f} to {ci[1]:.3f})" if ci else ("(too few frames)" if r["alpha_ci_note"] else "(n/a)")
        model = "  ".join(f"{w}: {num(r[f'model_vs_{w}']['T=1 f1'])}" for w in (r["a"], r["b"])
                          if f"model_vs_{w}" in r)
        lines.append(f"{r['a'] + ' / ' + r['b']:<24} {r['frames']:>6}  {num(r['T=1 f1'])}   {num(r['T=2/3 f1'])}  "
                     f"{num(r['alpha'])}  {interval:<18} {model}")
    o = report["overall"]
    ci = o["alpha_ci"]
    lines.append(f"all annotators: alpha {num(o['alpha'])} on {o['frames']} frames"
                 + (f" (95% interval {ci[0]:.3f} to {ci[1]:.3f})" if ci else
                    f" ({o['alpha_ci_note']})" if o["alpha_ci_note"] else ""))
    differ = sum(v > 0 for v in report["disagreement"].values())
    lines.append(f"{differ} of {len(report['disagreement'])} frames labelled by two or more differ")
    for r in report["progress"]:
        lines.append(f"{r['annotator']}: {r['reviewed_assigned']} of {r['assigned']} assigned frames reviewed "
                     f"({r['reviewed']} in all), {r['actions']} actions, {r['seconds'] / 60:.1f} min")
    return "\n".join(lines)


@command("record", "record a live stream (or convert Kinect offline_processor JSON) to a replayable .jsonl file")
def _record(p):
    p.add_argument("--source", required=True,
                   help="synthetic[:people=18,fps=15,...], kinect, or an offline_processor .json file")
    p.add_argument("--out", required=True, help="the recording (.jsonl)")
    p.add_argument("--seconds", type=float, help="stop after this long (live sources)")
    p.add_argument("--frames", type=int, help="stop after this many frames")
    p.add_argument("--fast", action="store_true", help="synthetic: simulate as fast as possible, not in real time")
    add_source_arguments(p)
    add_json_argument(p)

    def run(args):
        check_output(args.out)
        from dante.data.kinect_body import load_offline_json
        from dante.data.recording import Recorder
        from dante.live.agents import add_agents

        agents = agents_from(args)
        if args.source.endswith(".json"):
            if args.floor == "imu":
                raise InputError(f"{args.source}: offline_processor JSON holds no IMU data; give --camera-height "
                                 "and --camera-tilt (--floor config)")
            ds = load_offline_json(args.source, floor_from(args), camera_up(args))
            with Recorder(args.out, ds.angle_names, source=args.source) as recorder:
                for f in ds.frames[: args.frames]:
                    recorder.write(add_agents(f, agents))
        else:
            recorder = record_live(args, agents)
        emit(args, {"out": args.out, "frames": recorder.frames},
             f"{recorder.frames} frames recorded to {args.out}; replay: dante-viewer --replay {args.out}")
    p.set_defaults(func=run)


def record_live(args, agents):
    """Every frame of a live source into a recording, until --seconds or --frames."""
    import queue
    import time

    from dante.data.recording import Recorder
    from dante.live.sources import open_source

    if args.seconds is None and args.frames is None:
        raise InputError("a live source needs --seconds or --frames to know when to stop")
    source = open_source(args.source, agents, realtime=not args.fast, floor=floor_from(args, live=True),
                         camera_height=args.camera_height)
    frames = source.subscribe()
    start = time.perf_counter()
    with Recorder(args.out, source.angle_names, source=args.source) as recorder:
        source.start()
        try:
            while args.frames is None or recorder.frames < args.frames:
                if args.seconds is not None and time.perf_counter() - start >= args.seconds:
                    break
                try:
                    recorder.write(frames.get(timeout=0.05))
                except queue.Empty:
                    if source.finished.is_set():
                        break
        finally:
            source.stop()
    if source.error is not None:
        raise source.error
    return recorder


VIDEO_FPS = 5.0  # watchable: Cocktail Party's frames are 5 s apart, live recordings 1/15 s


def video_rate(text: str) -> float | None:
    """--fps: frames per second, or None for the recorded speed ('recorded')."""
    if text == "recorded":
        return None
    try:
        fps = float(text)
    except ValueError:
        fps = 0.0
    if not 0 < fps <= 120:
        raise InputError(f"--fps: expected frames per second (0 to 120) or 'recorded', found {text!r}")
    return fps


@command("render", "draw the viewer's top-down picture of frames to a PNG (one frame or a grid) or an MP4")
def _render(p):
    add_dataset_argument(p, flag=True)
    p.add_argument("--frames", required=True, help="frame numbers as the page shows them: N, A:B or N,M,...")
    p.add_argument("--layer", default=MODEL, help=f"the layer to draw (default {MODEL}; also Labels, Suggested, "
                                                   "Ground truth, GCFF, DS heuristic, Proximity)")
    p.add_argument("--compare", help="comma-separated layers drawn side by side, e.g. Labels,GCFF,DANTE")
    p.add_argument("--out", required=True,
                   help="FILE.png (a frame, or a grid of frames), FILE.mp4 (H.264) or FILE.webm (VP9)")
    p.add_argument("--fps", default=str(VIDEO_FPS),
                   help=f"video frames per second, or 'recorded' for the recorded speed (default {VIDEO_FPS})")
    add_annotations_argument(p, "annotation project whose labels are the reference (default: the viewer's)")
    p.add_argument("--model", help="DANTE checkpoint (.pt) or folder (default: the shipped models)")
    p.add_argument("--size", default="720x560", help="pixels of one panel, WIDTHxHEIGHT")
    p.add_argument("--no-ids", action="store_true", help="leave out the person ids")
    p.add_argument("--no-legend", action="store_true", help="leave out the legend")
    add_device_argument(p)
    add_json_argument(p)

    def run(args):  # --out was checked before torch was imported (main)
        out = Path(args.out)
        if out.suffix.lower() not in (".png", ".mp4", ".webm"):
            raise InputError(f"--out: expected a .png, .mp4 or .webm file, found {out.name!r}")
        from annotators.human.project_file import default_annotations_path
        from annotators.methods import page_layers
        from app.logic.render import Renderer, Style, frame_range
        from app.logic.session import Workspace
        from dante.data.fileio import atomic_write_bytes

        ds = dataset_from(args)
        fps = video_rate(args.fps)
        try:
            width, height = (int(v) for v in args.size.lower().split("x"))
        except ValueError:
            raise InputError(f"--size: expected WIDTHxHEIGHT in pixels, found {args.size!r}") from None
        store = open_labels(args, ds, default_annotations_path(ds, args.dataset))
        ws = Workspace(ds, page_layers(ds, args.model), store)
        layers = [v.strip() for v in args.compare.split(",")] if args.compare else [args.layer]
        unknown = [name for name in layers if name not in ws.layer_names()]
        if unknown:
            raise InputError(f"unknown layer {', '.join(unknown)}; expected one of {', '.join(ws.layer_names())}")
        indices = frame_range(args.frames, len(ds))
        renderer = Renderer(ws, Style(panel=(width, height), ids=not args.no_ids, legend=not args.no_legend))
        if out.suffix.lower() in (".mp4", ".webm"):
            out.parent.mkdir(parents=True, exist_ok=True)
            out, fps = renderer.video(out, indices, layers, fps)
        else:
            fps = None
            ok, png = renderer.cv2.imencode(".png", renderer.grid(indices, layers))
            atomic_write_bytes(out, png.tobytes())
        rate = f" at {fps:g} frames/s" if fps else ""
        emit(args, {"out": str(out), "frames": len(indices), "layers": layers, "fps": fps},
             f"{len(indices)} frame(s) of {', '.join(layers)} drawn to {out}{rate}")
    p.set_defaults(func=run)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="dante", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (help_, add_arguments) in COMMANDS.items():
        add_arguments(sub.add_parser(name, help=help_, description=help_))
    return parser


INFERENCE_COMMANDS = {"evaluate", "predict", "compare", "retrain", "render"}


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)

    def work():
        check_apart(args)
        if args.command in INFERENCE_COMMANDS:
            check_output(getattr(args, "out", None))  # a wrong --out is refused before torch is imported
            import torch

            torch.set_num_threads(1)  # small batches: one thread is fastest, and never oversubscribes the cores
        use_device_of(args)
        args.func(args)

    return run_command("dante", work)


if __name__ == "__main__":
    sys.exit(main())

"""`dante train`: cross-validated DANTE training (or the transition model's, `--transition`), with its
pretraining options."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from app.cli.commands.progress import EpochBars, TaskBars
from app.cli.commands.registry import add_json_argument, command, emit
from app.cli.options import (
    add_annotations_argument,
    add_dataset_argument,
    add_device_argument,
    dataset_from,
    open_labels,
)
from dante.errors import InputError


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
        auto: dict[str, tuple[Any, ...]] = {"rule": CVConfig.rules, "arch_rule": CVConfig.arch_rules,
                                            "refit": CVConfig.refits}  # validation picks among these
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
        bars: EpochBars | TaskBars = EpochBars(not args.quiet)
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

"""`dante evaluate` and `dante compare`: the scores of one method, and of every method on the same folds."""

from __future__ import annotations

import sys

from app.cli.commands.predict import add_from_reviewed_arguments
from app.cli.commands.registry import add_json_argument, command, emit
from app.cli.options import (
    add_dataset_argument,
    add_device_argument,
    dataset_from,
)
from dante.errors import InputError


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

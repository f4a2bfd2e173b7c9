"""`dante agree`: agreement between the annotators of a project or label files."""

from __future__ import annotations

from pathlib import Path

from app.cli.commands.registry import add_json_argument, command, emit
from app.cli.options import (
    add_annotations_argument,
    add_dataset_argument,
    dataset_from,
)
from dante.errors import InputError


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
        from annotators.human.labels import ProjectLabels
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
        out: dict[str, object] = {}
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

"""`dante retrain`: DANTE retrained on an annotation project's reviewed labels, compared before and after on
held-out frames, kept or discarded."""

from __future__ import annotations

from app.cli.commands.progress import EpochBars
from app.cli.commands.registry import add_json_argument, command, emit
from app.cli.commands.train import add_with_carried_argument, carried_note
from app.cli.options import (
    add_annotations_argument,
    add_dataset_argument,
    add_device_argument,
    dataset_from,
    open_labels,
)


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
        current_version = versions.current()
        model_path = args.model or (versions.path(current_version) if current_version else None)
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

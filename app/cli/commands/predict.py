"""`dante predict`: predicted groups (and affinities) of a dataset's frames, frame by frame, in time or from
reviewed frames."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from app.cli.commands.registry import add_json_argument, command, emit
from app.cli.options import (
    add_dataset_argument,
    add_device_argument,
    check_output,
    dataset_from,
)
from dante.data import registry
from dante.errors import InputError, MissingFileError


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
        from annotators.model_scores import check_dataset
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

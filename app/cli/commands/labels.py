"""`dante export` and `dante backup`: an annotation project's labels written out, and a consistent copy of it."""

from __future__ import annotations

import sys

from app.cli.apart import outputs_of, project_files, refuse_overwrite
from app.cli.commands.registry import add_json_argument, command, emit
from app.cli.options import (
    add_annotations_argument,
    add_dataset_argument,
    check_output,
    dataset_from,
    open_labels,
)
from dante.errors import InputError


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
        from annotators.human.export import export_file, read_labels
        from annotators.human.sqlite_file import default_annotations_path

        ds = dataset_from(args)
        store = open_labels(args, ds, default_annotations_path(ds, args.dataset))  # the viewer's, as render reads
        if not store.in_memory:
            refuse_overwrite(outputs_of(args), dict.fromkeys(project_files(str(store.path)), "the project read"))
        read = read_labels(ds, store)  # one moment's labels: what the line counts is what the file holds
        written = read.frames_held(args.format)
        if written == 0:
            raise InputError(f"--out {args.out}: no frame of {args.dataset} has groups (no labels of its own and "
                             f"none reviewed), and --format {args.format} holds labelled frames only: nothing "
                             "to write; review frames first, or export --format csv or json (every frame)")
        from tqdm import tqdm

        with tqdm(total=len(ds), desc="frames exported", unit="frame", file=sys.stderr, disable=None,
                  leave=False) as bar:
            export_file(args.out, ds, store, args.format, progress=lambda done: bar.update(done - bar.n),
                        read=read)
        where = "" if store.in_memory else f" of {store.describe()}"
        held = (f"{written} frame{'s' * (written != 1)} with groups of {len(ds)}" if written < len(ds)
                else f"{len(ds)} frames")
        emit(args, {"out": args.out, "format": args.format, "frames": len(ds), "frames_written": written,
                    "corrected_frames": len(read.edited),
                    "reviewed_frames": read.reviewed, "annotations": None if store.in_memory else str(store.path),
                    "label_set": None if store.in_memory else store.label_set},
             f"{held} ({read.reviewed} reviewed{where}, {len(read.edited)} of them changed from the data's "
             f"own labels) written to {args.out} as {args.format}")
    p.set_defaults(func=run)


@command("backup", "a consistent copy of an annotation project, safe while viewers write to it (one file)")
def _backup(p):
    p.add_argument("project", help="the annotation project (.sqlite), open in viewers or not")
    p.add_argument("out", help="the copy to write (a new file: an existing one is never written over)")
    add_json_argument(p)

    def run(args):
        from annotators.human.sqlite_file import backup

        report = backup(args.project, args.out)
        emit(args, report, f"{report['actions']} actions of {report['project']} copied to {report['copy']} "
                           f"({report['bytes']} bytes, one file)")
    p.set_defaults(func=run)

"""No command writes over one of its own inputs: each output path is compared with every input the
command reads (the data file or folder, the annotation project with its journal, a model, label files,
a recording) and with the other outputs, after following symbolic links and relative paths, before
anything is read or written.

`check_apart(args, writes=...)` is called by `dante` and `dante-viewer` as they start; a command that
finds one more input later (export's default project) calls `refuse_overwrite` with it.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from dante.data import registry
from dante.data.fileio import is_stream
from dante.errors import InputError

# argparse dest -> how the user spelt it, for the inputs and outputs a command may have
INPUTS = {"name": "NAME", "dataset": "--dataset", "annotations": "--annotations", "model": "--model",
          "labels": "--labels", "project": "PROJECT", "source": "--source", "agents": "--agents",
          "replay": "--replay"}
OUTPUTS = {"out": "--out", "affinities": "--affinities", "tuned_out": "--tuned-out"}
PROJECT_SIDECARS = ("-wal", "-shm", "-journal")  # SQLite's files beside a project: part of it


def real(path: str | Path) -> str:
    """The absolute path with every link followed; a loop of links is left as it stands (never raises)."""
    return os.path.realpath(os.path.expanduser(str(path)))


def same_file(a: str, b: str) -> bool:
    """The same place (after links), or two names of one file (a hard link)."""
    if a == b:
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def project_files(path: str) -> list[str]:
    """An annotation project's files: itself (the .sqlite beside an old .json too) and SQLite's journal."""
    base = real(path)
    names = [base] + ([str(Path(base).with_suffix(".sqlite"))] if base.endswith(".json") else [])
    return [n + s for n in names for s in ("", *PROJECT_SIDECARS)]


def inputs_of(args: argparse.Namespace, writes: tuple[str, ...] = ()) -> dict[str, str]:
    """Each input path the arguments name (that is not itself written) -> its flag."""
    found: dict[str, str] = {}
    for dest, flag in INPUTS.items():
        if dest in writes:
            continue
        values = getattr(args, dest, None)
        for value in (values if isinstance(values, list) else [values]):
            if not isinstance(value, str) or not value or not Path(value).expanduser().exists() and (
                    ":" in value or value in registry.registered()):
                continue  # absent, a source spec such as synthetic:people=20, or a registered dataset's name
            paths = project_files(value) if dest in ("annotations", "project") else [real(value)]
            for p in paths:
                found.setdefault(p, f"{flag} {value}")
    return found


def outputs_of(args: argparse.Namespace, writes: tuple[str, ...] = ()) -> dict[str, str]:
    """Each output path the arguments name -> its flag (`writes`: inputs this command also writes)."""
    found: dict[str, str] = {}
    for dest, flag in {**OUTPUTS, **{d: INPUTS[d] for d in writes}}.items():
        value = getattr(args, dest, None)
        if not isinstance(value, str) or not value or is_stream(Path(value)):
            continue
        named = f"{flag} {value}"
        for p in (project_files(value) if dest in ("annotations", "project") else [real(value)]):
            if p in found and found[p] != named:
                raise InputError(f"{named}: is also {found[p]}; two outputs of one command would write one "
                                 "file: name two different files")
            found[p] = named
    return found


def inside(path: str, folder: str) -> bool:
    return path.startswith(folder.rstrip("/") + "/")


def is_project_file(path: str) -> bool:
    """An annotation project or its journal: no data loader reads one (the viewer keeps its project in
    the data folder it annotates)."""
    return path.endswith(tuple(".sqlite" + s for s in ("", *PROJECT_SIDECARS)))


def refuse_overwrite(outputs: dict[str, str], inputs: dict[str, str]) -> None:
    """Refuse in one line an output that is one of the inputs (or a file inside an input folder)."""
    for out, out_flag in outputs.items():
        for inp, in_flag in inputs.items():
            if same_file(out, inp):
                raise InputError(f"{out_flag}: is {in_flag}, an input of this command ({inp}); writing it would "
                                 "destroy what is read: name another file")
            if os.path.isdir(inp) and inside(out, inp) and os.path.isfile(out) and not is_project_file(out):
                raise InputError(f"{out_flag}: is a file inside {in_flag}, which this command reads; writing over "
                                 "it could destroy what is read: name a file elsewhere (or a new name)")
            if os.path.isdir(out) and inside(inp, out):
                raise InputError(f"{out_flag}: the folder written holds {in_flag}, an input of this command; "
                                 "name another folder for what it writes")


def check_apart(args: argparse.Namespace, writes: tuple[str, ...] = ()) -> None:
    """Refuse, before any work, outputs that are inputs or each other (`writes`: the inputs this
    command writes into, such as the viewer's annotation project)."""
    refuse_overwrite(outputs_of(args, writes), inputs_of(args, writes))

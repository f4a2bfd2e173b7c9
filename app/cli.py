"""`dante`: the command line for data, training and evaluation.

Every sub-command prints a readable report, or with ``--json`` one JSON object on stdout (progress and
warnings go to stderr). Errors in the user's input end with one line ``dante: error: ...`` and exit 2.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from typing import Callable

from dante import registry
from dante.errors import DataFormatError, DatasetUnavailableError, DataWarning
from dante.loading import describe_sources, load_dataset

EXPECTED_ERRORS = (DataFormatError, DatasetUnavailableError, FileNotFoundError, KeyError, ValueError)

COMMANDS: dict[str, Callable[[argparse.ArgumentParser], None]] = {}


def command(name: str, help: str):
    """Register `add_arguments` for the sub-command `name`; its `func` default runs it."""
    def register(add_arguments):
        COMMANDS[name] = (help, add_arguments)
        return add_arguments
    return register


def emit(args, report: dict, text: str) -> None:
    print(json.dumps(report, indent=2) if getattr(args, "json", False) else text)


def add_dataset_argument(p: argparse.ArgumentParser, flag: bool = False) -> None:
    names = ("--dataset",) if flag else ("name",)
    p.add_argument(*names, metavar="NAME", help=describe_sources(), **({"required": True} if flag else {}))
    p.add_argument("--skip-bad-lines", action="store_true", help="skip malformed lines with one warning")
    p.add_argument("--units", default="m", choices=["m", "cm", "mm"], help="length unit of the user's files")


def dataset_from(args, name: str | None = None):
    return load_dataset(name or getattr(args, "dataset", None) or args.name,
                        skip_bad_lines=args.skip_bad_lines, units=args.units)


@command("fetch", "download a registered dataset into the user cache and check its sha256")
def _fetch(p):
    p.add_argument("name", choices=registry.registered())
    p.add_argument("--json", action="store_true")

    def run(args):
        folder = registry.fetch(args.name)
        m = registry.manifest(args.name)
        emit(args, {"name": args.name, "folder": str(folder), "files": m["files"]},
             f"{m['title']}: {', '.join(m['files'])} verified in {folder}")
    p.set_defaults(func=run)


@command("info", "summarise a dataset: frames, labels, people, angles")
def _info(p):
    add_dataset_argument(p)
    p.add_argument("--json", action="store_true")

    def run(args):
        s = dataset_from(args).summary()
        sizes = ", ".join(f"{k}: {v}" for k, v in s["group_sizes"].items())
        text = (f"{s['name']}: {s['frames']} frames ({s['labelled_frames']} labelled), "
                f"{s['min_people']}-{s['max_people']} people per frame, {s['distinct_people']} in all\n"
                f"angles: {', '.join(s['angles'])}; units: {s['units']}\n"
                f"group sizes (count): {sizes or 'no labels'}\nsource: {s['source']}")
        emit(args, s, text)
    p.set_defaults(func=run)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="dante", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (help_, add_arguments) in COMMANDS.items():
        add_arguments(sub.add_parser(name, help=help_, description=help_))
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    warnings.simplefilter("always", DataWarning)
    warnings.showwarning = lambda message, *a, **k: print(f"dante: warning: {message}", file=sys.stderr)
    try:
        args.func(args)
    except EXPECTED_ERRORS as e:
        message = e.args[0] if isinstance(e, KeyError) and e.args else e
        print(f"dante: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("dante: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())

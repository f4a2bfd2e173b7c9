"""`dante`: the command line for data, training and evaluation.

Every sub-command prints a readable report, or with ``--json`` one JSON object on stdout (progress and
warnings go to stderr). Errors in the user's input end with one line ``dante: error: ...`` and exit 2.
Building the parser loads neither torch nor viser: each command imports what it needs when it runs.
"""

from __future__ import annotations

import argparse
import sys

import app.cli.commands  # noqa: F401  # every sub-command registers itself
from app.cli.apart import check_apart
from app.cli.commands.registry import COMMANDS, in_order
from app.cli.options import check_output, run_command, use_device_of


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="dante", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in in_order():
        help_, add_arguments = COMMANDS[name]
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

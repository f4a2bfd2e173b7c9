"""The sub-command registry of `dante` (one entry per sub-command, each module of app/cli/commands
registering its own) and what every command prints through."""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable

COMMANDS: dict[str, tuple[str, Callable[[argparse.ArgumentParser], None]]] = {}
ORDER = ("fetch", "info", "train", "retrain", "evaluate", "compare", "predict", "export", "backup", "agree", "record",
         "render")  # as `dante --help` lists them: data, models, scores, labels


def in_order() -> list[str]:
    """The registered sub-commands in ORDER (any other after them, as registered)."""
    return sorted(COMMANDS, key=lambda name: ORDER.index(name) if name in ORDER else len(ORDER))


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

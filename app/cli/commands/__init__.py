"""The sub-commands of `dante`, one module each (or a pair that share a job), each registering itself
in app/cli/commands/registry.py's COMMANDS as it is imported."""

from app.cli.commands import agree, data, labels, predict, record, render, retrain, scores, train  # noqa: F401

"""Reading the JSON corrections files of earlier versions (a snapshot ``NAME.json`` and its log
``NAME.json.log``), to import them into an annotation project. They are only ever read."""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from dante.data.fileio import read_text, sha256_file
from dante.errors import DataFormatError

FORMATS = ("dante-corrections/1", "dante-corrections/2", "dante-corrections/3")


@dataclass
class LegacyFile:
    """What an old corrections file holds: every frame's entry (the log replayed), the digest of the data
    it was made for, and the sha256 of the files read."""

    path: Path
    frames: dict[str, dict]
    made_for: dict
    sha256: dict[str, str]
    origins: dict[str, tuple[Path, int]]  # frame key -> the file and line its entry was read from (0: the file)


def later_actions(log_path: Path, after: int) -> Iterable[tuple[int, dict]]:
    """(line number, record) of each logged action numbered above `after` that carries its entries."""
    if log_path.is_dir():
        raise DataFormatError(log_path, 0, "expected the corrections file's log (a text file), found a folder")
    lines = read_text(log_path).splitlines() if log_path.exists() else []
    for number, line in enumerate(lines, 1):
        try:
            record = json.loads(line)
        except RecursionError:
            raise DataFormatError(log_path, number, "expected one JSON action per line; this one is nested too "
                                                    "deeply to be one") from None
        except json.JSONDecodeError:
            if number == len(lines):
                return  # cut short by a crash while being written: that action never counted
            raise DataFormatError(log_path, number, "expected one JSON action per line") from None
        if not isinstance(record, dict) or not isinstance(record.get("action"), int):
            raise DataFormatError(log_path, number, "expected a JSON object with an action number")
        entries = record.get("entries")
        if record["action"] > after and entries is not None:
            if not isinstance(entries, dict):
                raise DataFormatError(log_path, number, "expected 'entries' to map frame keys to labels")
            yield number, record


def legacy_digests(path: Path) -> dict[str, str]:
    """sha256 of an old corrections file and of its log, where there is one."""
    return {p.name: sha256_file(p) for p in (path, path.with_name(path.name + ".log")) if p.exists()}


def read_legacy(path: Path) -> LegacyFile:
    """The frames of an old corrections file with its log's later actions applied."""
    try:
        data = json.loads(read_text(path))
    except json.JSONDecodeError as e:
        raise DataFormatError(path, e.lineno, f"expected a JSON corrections file ({e.msg})") from None
    except RecursionError:
        raise DataFormatError(path, 1, "expected a JSON corrections file; this one is nested too deeply to be "
                                       "one") from None
    if not isinstance(data, dict) or data.get("format") not in FORMATS:
        found = data.get("format") if isinstance(data, dict) else type(data).__name__
        raise DataFormatError(path, 0, f"expected a corrections file of format {' or '.join(FORMATS)}, found "
                                       f"{found!r}")
    frames = data.get("frames", {})
    if not isinstance(frames, dict):
        raise DataFormatError(path, 0, f"expected 'frames' to map frame keys to labels, found {type(frames).__name__}")
    if not isinstance(data.get("log", []), list):
        raise DataFormatError(path, 0, f"expected 'log' to be a list of edits, found {type(data['log']).__name__}")
    actions = data.get("actions", len(data.get("log", [])))
    if not isinstance(actions, int):
        raise DataFormatError(path, 0, f"expected 'actions' to be a whole number, found {json.dumps(actions)[:40]}")
    frames = dict(frames)
    origins = {key: (path, 0) for key in frames}
    log = path.with_name(path.name + ".log")
    for number, record in later_actions(log, actions):
        for key, entry in record["entries"].items():
            if entry is None:
                frames.pop(key, None)
                origins.pop(key, None)
            else:
                frames[key], origins[key] = entry, (log, number)
    made_for: dict = data["dataset"] if isinstance(data.get("dataset"), dict) else {}
    return LegacyFile(path, frames, made_for, legacy_digests(path), origins)

"""The DANTE text layout: ``features.txt`` and ``group_names.txt`` in one folder.

``features.txt``: one frame per line, ``<time> ID x y θ [θ2 ...] ID x y θ ...``; every person has the
same number of angle columns; ``fake`` tokens pad missing people and are ignored.
``group_names.txt``: ``<time> < ID ID > < ID > ...``, one line per labelled frame.
"""

from __future__ import annotations

import math
import re
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dante.errors import BadLines, DataFormatError, DataWarning, InputError
from dante.frames import Dataset, Frame, Groups, as_groups

from .fileio import angle_spread, atomic_write_text, metres_per, parse_number, radians_per, read_text, sha256_file

FEATURES = "features.txt"
GROUP_NAMES = "group_names.txt"
PADDING = "fake"


def _number(token: str) -> float | None:
    return parse_number(token)


@dataclass
class _FeatureLine:
    line: int
    key: str
    time: float
    ids: list[str]
    values: np.ndarray  # (N, 2 + A)


_NUMBER_LIKE = re.compile(r"[+-]?[\d_.,]*\d[\d_.,]*([eE][+-]?\d+)?")  # digits with separators: a number, badly written


def _field_name(k: int) -> str:
    return ("x", "y")[k] if k < 2 else f"angle {k - 1}"


def _split_people(tokens: list[str]) -> list[tuple[str, list[str]]]:
    """[(id, value tokens)] where an id is any token that is not a number; a number written with digit
    separators or a decimal comma ('1_000', '1,5') where x, y or the angle is due is refused by name,
    not taken for the next person's id."""
    people: list[tuple[str, list[str]]] = []
    for token in tokens:
        if _number(token) is None and people and len(people[-1][1]) < 3 and _NUMBER_LIKE.fullmatch(token):
            pid, fields = people[-1]
            raise ValueError(f"expected a plain number for {_field_name(len(fields))} of {pid!r}, found {token!r} "
                             "(no digit separators or decimal commas)")
        if _number(token) is None or not people:
            people.append((token, []))
        else:
            people[-1][1].append(token)
    return people


def _parse_feature_line(tokens: list[str], n_angles: int | None) -> tuple[str, float, list[str], list[list[float]]]:
    """Key, time, ids and values of one line; ValueError saying what was expected."""
    key, rest = tokens[0], [t for t in tokens[1:] if t.lower() != PADDING]
    time = _number(key)
    if time is None or not math.isfinite(time):
        raise ValueError(f"expected a time stamp as the first field, found {key!r}")
    if not rest:
        raise ValueError("expected at least one person 'ID x y angle' after the time, found none")
    people = _split_people(rest)
    width = None if n_angles is None else 2 + n_angles
    ids, values = [], []
    for pid, fields in people:
        if _number(pid) is not None:
            raise ValueError(f"expected a person id (like ID_001) before {pid!r}")
        expected = width if width is not None else max(3, len(fields))
        if len(fields) != expected:
            raise ValueError(f"expected {expected} numbers after {pid!r} (x y and "
                             f"{expected - 2} angle(s)), found {len(fields)}: {' '.join(fields) or 'none'}")
        parsed = [_number(t) for t in fields]
        numbers = [v for v in parsed if v is not None]
        if len(numbers) < len(parsed):
            raise ValueError(f"expected plain numbers after {pid!r}, found {' '.join(fields)}")
        if not all(math.isfinite(v) for v in numbers):
            raise ValueError(f"expected finite numbers after {pid!r}, found {' '.join(fields)}")
        if pid in ids:
            raise ValueError(f"person {pid!r} appears twice in this frame")
        width = expected
        ids.append(pid)
        values.append(numbers)
    return key, time, ids, values


def _unique_lines(path: str | Path, bad: BadLines, parse):
    """(line number, key, parsed) of each non-blank line whose key (its first field) is new; a line that
    parse() rejects with ValueError, or a repeated key, is reported to `bad`."""
    seen: dict[str, int] = {}
    for line_no, line in enumerate(read_text(path).split("\n"), start=1):
        tokens = line.split()
        if not tokens:
            continue
        try:
            parsed = parse(tokens)
        except ValueError as e:
            bad.report(line_no, str(e))
            continue
        key = tokens[0]
        if key in seen:
            bad.report(line_no, f"expected each time stamp once; {key!r} is also on line {seen[key]}")
            continue
        seen[key] = line_no
        yield line_no, key, parsed


def read_features(path: str | Path, *, skip_bad_lines: bool = False,
                  bad: BadLines | None = None) -> tuple[list[_FeatureLine], int]:
    """The frames of a features.txt and the number of angle columns per person."""
    bad = bad or BadLines(path, skip_bad_lines)
    frames: list[_FeatureLine] = []
    n_angles: int | None = None  # set by the first good line; later lines must match it

    def parse(tokens):
        nonlocal n_angles
        parsed = _parse_feature_line(tokens, n_angles)
        n_angles = len(parsed[3][0]) - 2
        return parsed

    for line_no, key, (_, time, ids, values) in _unique_lines(path, bad, parse):
        frames.append(_FeatureLine(line_no, key, time, ids, np.array(values, dtype=np.float64)))
    if not frames and not bad.skipped:
        raise DataFormatError(path, 0, "expected one frame per line ('<time> ID x y angle ...'), found no frames")
    return frames, (n_angles or 1)


def _parse_group_line(tokens: list[str]) -> tuple[str, list[list[str]]]:
    key = tokens[0]
    groups: list[list[str]] = []
    current: list[str] | None = None
    if _number(key) is None:
        raise ValueError(f"expected a time stamp as the first field, found {key!r}")
    for token in tokens[1:]:
        if token == "<":
            if current is not None:
                raise ValueError("expected '>' to close a group before the next '<'")
            current = []
        elif token == ">":
            if current is None:
                raise ValueError("found '>' with no '<' opening a group")
            groups.append(current)
            current = None
        elif current is None:
            raise ValueError(f"expected '<' to open a group before {token!r}")
        elif token.lower() != PADDING:
            current.append(token)
    if current is not None:
        raise ValueError("expected '>' to close the last group, found the end of the line")
    return key, [g for g in groups if g]


def read_group_names(path: str | Path, *, skip_bad_lines: bool = False,
                     bad: BadLines | None = None) -> dict[str, tuple[int, list[list[str]]]]:
    """time key -> (line number, groups as written)."""
    bad = bad or BadLines(path, skip_bad_lines)
    return {key: (line_no, groups) for line_no, key, (_, groups) in
            _unique_lines(path, bad, _parse_group_line)}


@dataclass
class _Repairs:
    """Counts of the known defects of public label files, repaired while loading."""

    left_out: int = 0  # frames where someone in features.txt is in no group: they are alone
    alone_and_grouped: int = 0  # frames where someone is listed alone and in a group: in the group

    def notes(self, path: Path) -> list[str]:
        notes = []
        if self.left_out:
            notes.append(f"{path.name}: in {self.left_out} frame(s) someone in {FEATURES} is in no group; "
                         "they are treated as alone")
        if self.alone_and_grouped:
            notes.append(f"{path.name}: in {self.alone_and_grouped} frame(s) someone is listed both alone and "
                         "in a group; they are kept in the group")
        return notes


def _repair_groups(ids: Sequence[str], written: list[list[str]], repairs: _Repairs) -> list[list[str]]:
    """A partition of `ids` from the written groups, or ValueError for what cannot be repaired."""
    known = set(ids)
    in_group: dict[str, int] = {}
    for k, group in enumerate(written):
        if len(set(group)) != len(group):
            raise ValueError(f"expected each person once per group; a group lists someone twice: {' '.join(group)}")
        for pid in group:
            if pid not in known:
                raise ValueError(f"group member {pid!r} is not a person of this frame in {FEATURES}")
            if len(group) >= 2:
                if pid in in_group:
                    raise ValueError(f"expected each person in at most one group; {pid!r} is in two groups")
                in_group[pid] = k
    groups, placed, doubled = [], set(), False
    for group in written:
        if len(group) == 1 and group[0] in in_group:
            doubled = True
            continue
        if len(group) == 1 and group[0] in placed:  # a singleton listed twice
            continue
        groups.append(list(group))
        placed.update(group)
    left_out = [pid for pid in ids if pid not in placed]
    groups.extend([pid] for pid in left_out)
    repairs.alone_and_grouped += doubled
    repairs.left_out += bool(left_out)
    return groups


def load_dante_folder(folder: str | Path, *, name: str | None = None, units: str = "m",
                      angle_names: Sequence[str] | None = None, skip_bad_lines: bool = False,
                      source: str = "", angle_units: str = "rad", px_per_m: float | None = None) -> Dataset:
    """A Dataset from a folder holding features.txt and, optionally, group_names.txt."""
    folder = Path(folder)
    features_path, labels_path = folder / FEATURES, folder / GROUP_NAMES
    if not features_path.is_file():
        raise DataFormatError(features_path, 0, f"expected a {FEATURES} file in the DANTE layout; there is none")
    bad_features = BadLines(features_path, skip_bad_lines)
    lines, n_angles = read_features(features_path, bad=bad_features)
    bad_labels = BadLines(labels_path, skip_bad_lines)
    labels = read_group_names(labels_path, bad=bad_labels) if labels_path.is_file() else {}
    by_key = {fl.key: fl for fl in lines}
    for key, (line_no, _) in labels.items():
        if key not in by_key:
            bad_labels.report(line_no, f"expected a time stamp of {FEATURES}; {key!r} is not one")
    scale, turn = metres_per(units, px_per_m), radians_per(angle_units)
    repairs = _Repairs()
    frames = []
    raw_angles = angle_spread(np.concatenate([fl.values[:, 2:].ravel() for fl in lines] or [np.zeros(0)]) * turn)
    for fl in lines:
        groups = None
        if fl.key in labels:
            line_no, written = labels[fl.key]
            try:
                groups = _repair_groups(fl.ids, written, repairs)
            except ValueError as e:
                bad_labels.report(line_no, str(e))
        frames.append(Frame(fl.key, fl.time, tuple(fl.ids), fl.values[:, :2] * scale, fl.values[:, 2:] * turn,
                            as_groups(groups)))
    notes = [s for s in (bad_features.summary(), bad_labels.summary()) if s]
    notes += repairs.notes(labels_path)
    if labels_path.is_file() and not labels and not bad_labels.skipped:
        notes.append(f"{labels_path} holds no labels (it is empty): every frame is unlabelled")
    unlabelled = sum(not f.labelled for f in frames)
    if labels and unlabelled:
        notes.append(f"{unlabelled} frame(s) of {FEATURES} have no line in {GROUP_NAMES}; they are unlabelled")
    for note in notes:
        warnings.warn(note, DataWarning, stacklevel=2)
    files = [features_path] + ([labels_path] if labels_path.is_file() else [])
    if angle_names is None:
        angle_names = ("head", "body")[:n_angles] if n_angles <= 2 else tuple(f"angle{k}" for k in range(n_angles))
    return Dataset(name=name or folder.name, frames=frames, angle_names=tuple(angle_names), units="m",
                   source=source or str(folder), sha256={p.name: sha256_file(p) for p in files}, notes=notes,
                   raw_angles=raw_angles)


def layout_token(text: str, what: str) -> str:
    """`text` as one field of the DANTE text layout, or InputError naming it: a space or a < or > in it
    (possible in a CSV) would read back as other fields, other people or other groups."""
    if not text or any(c.isspace() or c in "<>" for c in text):
        raise InputError(f"{what} {text!r} cannot be written in the DANTE text layout (fields are separated by "
                         "spaces and groups by < >); rename it, or export as CSV or JSON")
    return text


def format_group_line(key: str, groups: Groups) -> str:
    return layout_token(key, "frame key") + " " + " ".join(
        "< " + " ".join(layout_token(p, "person id") for p in g) + " >" for g in groups)


def write_group_names(path: str | Path, labelled: Iterable[tuple[str, Groups]]) -> None:
    """Write (key, groups) pairs, one line each, in the group_names.txt layout."""
    atomic_write_text(path, "".join(format_group_line(k, g) + "\n" for k, g in labelled))


def write_features(path: str | Path, frames: Iterable[Frame]) -> None:
    """Write frames (positions in metres, angles in radians) in the features.txt layout."""
    lines = []
    for f in frames:
        people = (" ".join([layout_token(pid, "person id"), *(f"{v:.9g}" for v in (*f.positions[k], *f.angles[k]))])
                  for k, pid in enumerate(f.ids))
        lines.append(f"{layout_token(f.key, 'frame key')} {' '.join(people)}\n")
    atomic_write_text(path, "".join(lines))

"""A frame's saved labels in a label set (an Entry) and one user action over them (an Action), as an
annotation project stores them (annotators/human/labels.py)."""

from __future__ import annotations

import dataclasses
import json
import sqlite3
from dataclasses import dataclass
from pathlib import Path

from dante.errors import DataFormatError
from dante.frames import Dataset, Groups, canonical_groups, partition_problem

REVIEWED, CARRIED = "reviewed", "carried"


@dataclass(frozen=True)
class Entry:
    """A frame's saved labels in one label set."""

    groups: Groups
    state: str  # REVIEWED or CARRIED
    by: str = ""
    at: str = ""
    action: int = 0  # the action that set it

    def to_dict(self) -> dict:
        return {"groups": [list(g) for g in self.groups], "state": self.state, "by": self.by, "at": self.at,
                "action": self.action}


@dataclass
class Action:
    """One user action: the entries it changed, before and after (None: no entry)."""

    number: int
    kind: str
    key: str  # the frame the user acted on
    before: dict[str, Entry | None]
    after: dict[str, Entry | None]


def dumps_entry(entry: Entry | None) -> str | None:
    return None if entry is None else json.dumps(entry.to_dict())


def dumps_groups(groups: Groups) -> str:
    """A partition as its labels row and its action row hold it."""
    return json.dumps([list(g) for g in groups])


def write_first_action(conn: sqlite3.Connection, label_set: str, user: str, at: str, kind: str,
                       entries: dict[str, Entry], carried: list[str]) -> None:
    """Action 1 of a new project setting `entries` (an import, a rescue): its row, one change per frame
    and the frames' labels (nothing where there are no entries)."""
    if not entries:
        return
    conn.execute("INSERT INTO actions VALUES (1, ?, ?, ?, ?, ?, NULL, ?, NULL)",
                 (label_set, user, at, kind, next(iter(entries)), json.dumps(carried)))
    for key, e in entries.items():
        e = dataclasses.replace(e, action=1)
        conn.execute("INSERT INTO changes VALUES (1, ?, NULL, ?)", (key, dumps_entry(e)))
        conn.execute("INSERT INTO labels VALUES (?, ?, ?, ?, ?, ?, 1)",
                     (label_set, key, dumps_groups(e.groups), e.state, e.by, e.at))


def parse_entry(dataset: Dataset, key: str, entry, where: Path, line: int = 0) -> Entry:
    """One frame's saved labels read back (from the project, or an old file at `where`, `line`), checked
    against the dataset: its frame, a partition of its people, a known state."""
    try:
        frame = dataset.frames[dataset.index_of(key)]
    except KeyError:
        raise DataFormatError(where, line, f"frame {key!r} is not in dataset {dataset.name!r}; "
                                           "expected labels made for this dataset") from None
    if not isinstance(entry, dict) or not isinstance(entry.get("groups"), list):
        raise DataFormatError(where, line, f"frame {key!r}: expected {{\"groups\": [[id, ...], ...]}}, "
                                           f"found {json.dumps(entry)[:60]}")
    groups = entry["groups"]
    if not all(isinstance(g, list) and all(isinstance(p, str) for p in g) for g in groups):
        raise DataFormatError(where, line, f"frame {key!r}: expected groups as lists of person ids")
    problem = partition_problem(frame.ids, groups)
    if problem:
        raise DataFormatError(where, line, f"frame {key!r}: expected a partition of its people; {problem}")
    state = entry.get("state", REVIEWED)
    if state not in (REVIEWED, CARRIED):
        raise DataFormatError(where, line, f"frame {key!r}: expected state {REVIEWED} or {CARRIED}, "
                                           f"found {state!r}")
    action = entry.get("action", 0)
    return Entry(canonical_groups(frame.ids, groups), state, str(entry.get("by", "")), str(entry.get("at", "")),
                 action if isinstance(action, int) else 0)

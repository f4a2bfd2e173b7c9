"""Single-bit flips of a closed project: is each one refused in one line, or opened whole?

    python benchmarks/bit_flips.py [--flips 1000] [--actions 30] [--seed 0]

Saves `--actions` actions to a fresh project of a small synthetic scene, closes it, then for each flip
(a random bit of the .sqlite) opens the damaged copy as the viewer does and reads it as the reports do
(`label_sets`). Counts: refused in one line naming the file (a UserError); opened with exactly the
labels of the clean project and a file that passes SQLite's full integrity_check; and the failures:
opened with other labels, opened though the file fails integrity_check, a report reading it without a
one-line error, or any other exception. Prints the counts and the machine.
"""

from __future__ import annotations

import argparse
import random
import sqlite3
import tempfile
from collections import Counter
from pathlib import Path

from annotators.human.labels import ProjectLabels
from annotators.human.sqlite_file import label_sets
from dante import SyntheticConfig, generate
from dante.errors import UserError
from dante.provenance import machine


def outcome(path: Path, data, clean_labels: dict) -> str:
    """What opening and reading one damaged copy gave."""
    try:
        store = ProjectLabels(path, data)
    except UserError as e:
        return "refused in one line" if "\n" not in str(e) and str(path) in str(e) else "refused, unclear"
    except Exception as e:  # the failure this counts
        return f"escaped: {type(e).__name__}"
    labels = {k: (e.groups, e.state) for k, e in store.entries.items()}
    store.release()
    conn = sqlite3.connect(path)
    sound = conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    conn.close()
    try:
        label_sets(path)
    except UserError:
        pass
    except Exception as e:
        return f"report escaped: {type(e).__name__}"
    if not sound:
        return "opened, fails integrity_check"
    return "opened whole" if labels == clean_labels else "opened, other labels"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--flips", type=int, default=1000)
    parser.add_argument("--actions", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    data = generate(SyntheticConfig(people=6, frames=40, seed=3))
    folder = Path(tempfile.mkdtemp())
    store = ProjectLabels(folder / "clean.sqlite", data)
    for k in range(args.actions):
        f = data.frames[k % len(data)]
        store.set(f, (tuple(f.ids),) if (k // len(data)) % 2 == 0 else tuple((p,) for p in f.ids))
    clean_labels = {k: (e.groups, e.state) for k, e in store.entries.items()}
    store.release()
    clean = store.path.read_bytes()
    rng = random.Random(args.seed)
    counts: Counter[str] = Counter()
    for k in range(args.flips):
        damaged = bytearray(clean)
        damaged[rng.randrange(len(clean))] ^= 1 << rng.randrange(8)
        path = folder / f"flip{k}.sqlite"
        path.write_bytes(bytes(damaged))
        counts[outcome(path, data, clean_labels)] += 1
        for p in (path, path.with_name(path.name + "-wal"), path.with_name(path.name + "-shm")):
            p.unlink(missing_ok=True)
    print(f"machine: {machine()}")
    print(f"{args.flips} single-bit flips of a {len(clean):,}-byte project ({args.actions} actions), seed {args.seed}:")
    for name, n in counts.most_common():
        print(f"  {name}: {n}")
    bad = sum(n for name, n in counts.items() if name not in ("refused in one line", "opened whole"))
    print(f"failures (other labels, unsound file opened, an error not one line): {bad}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

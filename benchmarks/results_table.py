"""Print the Markdown results table of the trained model folders (their results.json files).

    python benchmarks/results_table.py models/cocktail models/cocktail-nocontext models/salsa models/salsa-nocontext
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

PAPER = {("cocktail", "DANTE"): 0.73, ("cocktail", "DANTE-NoContext"): 0.64,
         ("salsa", "DANTE"): 0.65, ("salsa", "DANTE-NoContext"): 0.57}


def fold_seconds(folder: Path) -> list[float]:
    """Training seconds of each fold checkpoint, from the checkpoints themselves."""
    import torch

    return [torch.load(p, weights_only=True)["meta"]["training"]["seconds"]
            for p in sorted(folder.glob("fold*.pt"))]


def main(folders: list[str]) -> None:
    print("| dataset | variant | T=1 F1 (mean of folds) | paper T=1 | per fold T=1 | clusterer per fold | "
          "T=2/3 F1 | T=1 micro F1 | T=1 F1 by clusterer (DS / avg-link / log-odds) | training time |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    machines = set()
    for folder in folders:
        r = json.loads((Path(folder) / "results.json").read_text())
        o, name, variant = r["overall"], r["dataset"]["name"], r["variant"]
        folds = " / ".join(f"{f['T=1 f1']:.2f}" for f in r["folds"])
        clusterers = " / ".join(f"{f['clusterer'].split('-')[0]}@{f['threshold']:.2f}" for f in r["folds"])
        by = " / ".join(f"{o[f'T=1 f1 {c}']:.3f}" for c in ("dominant-sets", "average-linkage", "log-odds"))
        print(f"| {name} | {variant} | **{o['T=1 f1']:.3f}** | {PAPER.get((name, variant), '-')} | {folds} | "
              f"{clusterers} | {o['T=2/3 f1']:.3f} | {o['T=1 micro_f1']:.3f} | {by} | {r['seconds'] / 60:.1f} min |")
        machines.add(r["machine"])
    print()
    for folder in folders:
        r = json.loads((Path(folder) / "results.json").read_text())
        fold_minutes = " / ".join(f"{s / 60:.1f}" for s in fold_seconds(Path(folder)))
        resumed = (f"; folds {r['resumed_folds']} kept from an interrupted run (--resume)"
                   if r.get("resumed_folds") else "")
        print(f"- `{r['command'].replace(sys.prefix + '/bin/', '')}` -> {folder}: minutes per fold "
              f"{fold_minutes}{resumed}")
    print(f"- machine: {'; '.join(sorted(machines))}")


if __name__ == "__main__":
    main(sys.argv[1:])

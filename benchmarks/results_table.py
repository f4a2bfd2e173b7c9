"""The Markdown results tables of training runs (their results.json files): mean and spread over seeds.

    python benchmarks/results_table.py runs/cocktail-s0 runs/cocktail-s1 runs/cocktail-s2 runs/salsa-s0 ...

Runs of one dataset and variant are the seeds of one row: the T=1 F1 (mean over the five test folds)
of each seed, their mean, standard deviation and range; frame by frame, and with the temporal context
that each fold's validation chose. A second table gives the per-fold scores and clusterer choices of
each run, a third the other choices each fold's validation made (network, ensemble members, refit),
as recorded in results.json.
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

import pandas as pd

PAPER = {("cocktail", "DANTE"): 0.73, ("cocktail", "DANTE-NoContext"): 0.64,
         ("salsa", "DANTE"): 0.65, ("salsa", "DANTE-NoContext"): 0.57}


def runs(folders: list[str]) -> pd.DataFrame:
    rows = []
    for folder in folders:
        r = json.loads((Path(folder) / "results.json").read_text())
        o = r["overall"]
        rows.append({"dataset": r["dataset"]["name"], "variant": r["variant"], "seed": r.get("seed", 0),
                     "folder": folder, "T=1": o["T=1 f1"], "T=1 temporal": o.get("sequence T=1 f1", o["T=1 f1"]),
                     "T=2/3": o["T=2/3 f1"], "T=2/3 temporal": o.get("sequence T=2/3 f1", o["T=2/3 f1"]),
                     "minutes": r["seconds"] / 60, "folds": r["folds"], "command": r["command"],
                     "machine": r["machine"]})
    return pd.DataFrame(rows)


def spread(values: pd.Series) -> str:
    if len(values) == 1:
        return f"{values.iloc[0]:.3f} (one seed)"
    return f"{values.mean():.3f} ± {values.std(ddof=1):.3f} ({values.min():.3f}–{values.max():.3f})"


def seeds_table(df: pd.DataFrame) -> str:
    lines = ["| dataset | variant | seeds | T=1 F1 frame by frame | T=1 F1 with temporal context | T=2/3 F1 | "
             "T=2/3 with temporal | paper T=1 | minutes per run |", "|---|---|---|---|---|---|---|---|---|"]
    for (dataset, variant), g in df.groupby(["dataset", "variant"], sort=False):
        lines.append(f"| {dataset} | {variant} | {', '.join(map(str, sorted(g['seed'])))} | **{spread(g['T=1'])}** | "
                     f"{spread(g['T=1 temporal'])} | {g['T=2/3'].mean():.3f} | {g['T=2/3 temporal'].mean():.3f} | "
                     f"{PAPER.get((dataset, variant), '-')} | {g['minutes'].mean():.1f} |")
    return "\n".join(lines)


def folds_table(df: pd.DataFrame) -> str:
    lines = ["| run | per fold T=1 (frame by frame) | per fold T=1 (temporal) | clusterer per fold | "
             "temporal per fold |", "|---|---|---|---|---|"]

    def joined(values) -> str:
        return " / ".join(values)

    for _, r in df.iterrows():
        folds = r["folds"]
        plain = joined(f"{f['T=1 f1']:.2f}" for f in folds)
        temporal = joined(f"{f.get('sequence T=1 f1', f['T=1 f1']):.2f}" for f in folds)
        clusterers = joined(f"{f['clusterer'].split('-')[0]}@{f['threshold']:.2f}" for f in folds)
        windows = joined(f.get("temporal", "none") for f in folds)
        lines.append(f"| {r['folder']} | {plain} | {temporal} | {clusterers} | {windows} |")
    return "\n".join(lines)


def fold_choices(fold: dict) -> str:
    """The network, members and refit that a fold's validation chose, e.g. `16,32/32,64 p0.2 x1 refit 3`."""
    net = fold["network"]
    sizes = f"{','.join(map(str, net['dyad']))}/{','.join(map(str, net['context']))}" if net["use_context"] \
        else ",".join(map(str, net["dyad"]))
    refit = f" refit {fold['choices']['refit']['epochs']}" if fold["refit"] else ""
    return f"{sizes} p{net['dropout']:g} x{fold['members']}{refit}"


def choices_table(df: pd.DataFrame) -> str:
    lines = ["| run | network (dyad/context), dropout, members, refit epochs, per fold |", "|---|---|"]
    for _, r in df.iterrows():
        lines.append(f"| {r['folder']} | {' / '.join(fold_choices(f) for f in r['folds'])} |")
    return "\n".join(lines)


def shown_command(command: str) -> str:
    """The command as a user types it: `dante train ...`, paths relative to the working folder."""
    command = re.sub(r"^\S*(app/cli\.py|/dante)\s", "dante ", command)
    return command.replace(str(Path.cwd()) + "/", "")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", help="training output folders holding results.json")
    df = runs(parser.parse_args().folders)
    print(seeds_table(df))
    print()
    print(folds_table(df))
    print()
    print(choices_table(df))
    print()
    for command in dict.fromkeys(df["command"]):
        print(f"- `{shown_command(command)}`")
    print(f"- machine: {'; '.join(sorted(set(df['machine'])))}")


if __name__ == "__main__":
    main()

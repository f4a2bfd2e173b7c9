"""Methods compared on the same five folds: DANTE and DANTE-NoContext from their checkpoints (scores
recomputed from the data), the baselines tuned per fold on training + validation frames."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pandas as pd

from annotators.methods import method as method_named
from annotators.methods import scored, title
from dante.errors import InputError
from dante.frames import Dataset
from dante.metrics import SCORE_KEYS


def method_table(ds: Dataset, method: str, model: str | Path | None = None,
                 log: Callable[[str], None] = lambda m: None) -> dict:
    """Per-fold and overall test scores of one method (annotators/methods.py) on the same five folds."""
    m = method_named(method)
    if m.scores is None:
        raise InputError(f"{method} has no scores on the folds; expected one of {', '.join(scored())}")
    return m.scores(ds, None if model is None else str(model), log)


def fold_frame(summary: dict) -> pd.DataFrame:
    """One row per fold and one for the mean over folds: T=1 and T=2/3 scores, and how it was clustered."""
    rows = pd.DataFrame(summary["folds"])
    mean = pd.DataFrame([{"fold": "mean", **summary["overall"]}])
    return pd.concat([rows, mean], ignore_index=True)


def text_table(summary: dict) -> str:
    """The per-fold table `dante evaluate` prints."""
    df = fold_frame(summary)
    if "clusterer" in df:
        df["clusterer"] = [f"{c} @ {t:.2f}" if isinstance(c, str) else ""
                           for c, t in zip(df["clusterer"], df["threshold"])]
    columns = ["fold"] + [c for c in ("clusterer", "temporal") if c in df] + [
        f"{T} {k}" for T in ("T=1", "T=2/3") for k in SCORE_KEYS] + [
        c for c in ("sequence T=1 f1", "causal T=1 f1") if c in df]
    return df[columns].fillna("").to_string(index=False, float_format=lambda v: f"{v:.3f}")


def markdown(df: pd.DataFrame, bold: str | None = None) -> str:
    """A Markdown table of a data frame, numbers to three decimals (the column `bold` in bold)."""
    def cell(column, value):
        text = f"{value:.3f}" if isinstance(value, float) else str(value)
        return f"**{text}**" if column == bold else text
    lines = ["| " + " | ".join(map(str, df.columns)) + " |", "|" + "---|" * len(df.columns)]
    for row in df.itertuples(index=False):
        lines.append("| " + " | ".join(cell(c, v) for c, v in zip(df.columns, row)) + " |")
    return "\n".join(lines)


def comparison_frame(results: dict[str, dict], seconds: dict[str, float]) -> pd.DataFrame:
    """Methods by rows: each fold's T=1 F1, the mean T=1 and T=2/3 scores, and the time it took."""
    rows = []
    for method, r in results.items():
        o = r["overall"]
        row = {"method": title(method), **{f"fold {f['fold']} T=1": f["T=1 f1"] for f in r["folds"]},
               "T=1 F1": o["T=1 f1"], "T=2/3 F1": o["T=2/3 f1"], "T=1 P": o["T=1 precision"],
               "T=1 R": o["T=1 recall"], "T=1 micro F1": o["T=1 micro_f1"], "seconds": f"{seconds[method]:.0f}"}
        rows.append(row)
        if "sequence T=1 f1" in o:
            rows.append({**row, "method": f"{title(method)} + temporal",
                         **{f"fold {f['fold']} T=1": f["sequence T=1 f1"] for f in r["folds"]},
                         "T=1 F1": o["sequence T=1 f1"], "T=2/3 F1": o["sequence T=2/3 f1"],
                         "T=1 P": o["sequence T=1 precision"], "T=1 R": o["sequence T=1 recall"],
                         "T=1 micro F1": o["sequence T=1 micro_f1"]})
    return pd.DataFrame(rows)

"""How many actions a person needs to correct a dataset: a simulated annotator who knows the labels.

    python benchmarks/correction_effort.py salsa --annotations /tmp/salsa-effort.json --mode both

The annotator drives the page's own state module (app/session.py) through the actions its buttons and
keys call, never writing labels directly, on the dataset with its labels hidden from the page (they
are the annotator's knowledge only). It visits every labelled frame: in `assisted` mode in the page's
review order (Next unreviewed) and shown the Suggested layer, which carries earlier corrections
forward; in `frame` mode in time order, shown DANTE's prediction, nothing carried. Where what it is
shown equals the truth it presses Accept; else it makes the fewest edits (new group, join, alone) that
make it equal, one at a time, each selection click counted. The model is DANTE's held-out prediction
(the fold model that never saw the frame). At the end every labelled frame's saved labels in the
corrections file must equal its truth, and the file's log must hold exactly one entry per action.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
import warnings
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

import torch  # noqa: E402

from annotators.dante_model import dante_annotator  # noqa: E402
from annotators.human.edits import fewest_edits  # noqa: E402
from annotators.human.store import CorrectionStore  # noqa: E402
from annotators.names import MODEL  # noqa: E402
from app.session import SUGGESTED, Session, Workspace  # noqa: E402
from dante import load_dataset  # noqa: E402
from dante.frames import same_partition  # noqa: E402
from dante.provenance import machine  # noqa: E402


def correct(session: Session, true, counts: dict) -> None:
    """Edit the shown frame until it shows the truth, one planned edit at a time, counting them."""
    while not same_partition(session.shown(), true):
        edit = fewest_edits(session.frame.ids, session.shown(), true)[0]
        counts["edits"] += 1
        counts["clicks"] += edit.clicks
        session.select([])
        for n, person in enumerate(edit.people):
            session.click(person, shift=n > 0)
        if edit.kind == "new group":
            session.new_group()
        elif edit.kind == "alone":
            session.alone()
        else:
            session.arm_join()
            session.click(edit.target)


def annotate(name: str, path: Path, mode: str, model: str | None = None, log=print) -> dict:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        truth = load_dataset(name)
    blind = dataclasses.replace(truth, frames=[f.with_groups(None) for f in truth.frames])
    for p in (path, path.with_name(path.name + ".log")):
        p.unlink(missing_ok=True)
    store = CorrectionStore(path, blind, user="simulated annotator")
    ws = Workspace(blind, {MODEL: dante_annotator(blind, model)}, store, carry=mode == "assisted")
    session = Session(ws, layer=SUGGESTED)  # with nothing carried (frame mode): the model, until edited
    labelled = [k for k, f in enumerate(truth.frames) if f.labelled]
    counts = {"edits": 0, "clicks": 0, "accepts": 0, "frames": len(labelled), "carried_right": 0}
    start, visited, seen = time.perf_counter(), 0, set()
    order = iter(labelled)
    session.go(labelled[0])
    while True:
        k = session.index if mode == "assisted" else next(order, None)
        if k is None or k in seen:  # assisted: Next unreviewed came back to an unlabelled frame it left as is
            break
        seen.add(k)
        session.go(k)
        true = truth.frames[k].groups
        if truth.frames[k].labelled:
            was_carried = store.carried(session.frame.key) is not None
            if same_partition(session.shown(), true):
                session.accept()
                counts["accepts"] += 1
                counts["clicks"] += 1
                counts["carried_right"] += was_carried
            correct(session, true, counts)
            visited += 1
            if visited % 100 == 0:
                log(f"  {mode}: {visited} of {len(labelled)} frames, {counts['edits']} edits so far")
        if mode == "assisted" and session.next_unreviewed() is None:
            break
    seconds = time.perf_counter() - start
    saved = CorrectionStore(path, blind)
    wrong = [truth.frames[k].key for k in labelled if not same_partition(saved.correction(truth.frames[k].key),
                                                                  truth.frames[k].groups)]
    entries = len(path.with_name(path.name + ".log").read_text().splitlines())
    actions = counts["edits"] + counts["accepts"]
    if wrong or entries != actions:
        raise SystemExit(f"the annotation is not what it should be: {len(wrong)} frames differ from their truth "
                         f"(first: {wrong[:3]}); {entries} log entries for {actions} actions")
    return {**counts, "mode": mode, "dataset": name, "seconds": round(seconds, 1), "log_entries": entries,
            "rule": ws.suggester.rule() if mode == "assisted" else None}


def ranking(name: str, model: str | None = None) -> dict:
    """What share of the model's mistakes (the edits its prediction needs) the 10% of frames that Next
    uncertain visits first hold, against 10% for a random order."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        truth = load_dataset(name)
    blind = dataclasses.replace(truth, frames=[f.with_groups(None) for f in truth.frames])
    ws = Workspace(blind, {MODEL: dante_annotator(blind, model)}, CorrectionStore(Path("/nonexistent.json"), blind))
    labelled = [k for k, f in enumerate(truth.frames) if f.labelled]
    edits = {k: len(fewest_edits(truth.frames[k].ids, ws.groups(MODEL, blind.frames[k]), truth.frames[k].groups))
             for k in labelled}
    first = [k for k in Session(ws).uncertain_order() if k in edits][: max(1, len(labelled) // 10)]
    wrong = [k for k in labelled if edits[k]]
    return {"dataset": name, "frames": len(labelled), "edits": sum(edits.values()), "frames_wrong": len(wrong),
            "top10_share_of_edits": sum(edits[k] for k in first) / max(sum(edits.values()), 1),
            "top10_share_of_wrong_frames": sum(1 for k in first if edits[k]) / max(len(wrong), 1)}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("name", help="a labelled dataset: cocktail, salsa, a folder, a CSV file ...")
    p.add_argument("--annotations", required=True, help="the corrections file the annotator writes (replaced)")
    p.add_argument("--mode", default="both", choices=["frame", "assisted", "both"])
    p.add_argument("--model", help="DANTE checkpoints (default: the shipped ones)")
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    torch.set_num_threads(1)
    path = Path(args.annotations)
    modes = ["frame", "assisted"] if args.mode == "both" else [args.mode]
    results, ranked = [], ranking(args.name, args.model)
    for mode in modes:
        target = path if len(modes) == 1 else path.with_name(f"{path.stem}-{mode}{path.suffix}")
        results.append(annotate(args.name, target, mode, args.model, log=lambda m: print(m, file=sys.stderr)))
    if args.json:
        print(json.dumps({"machine": machine(), "results": results, "ranking": ranked}, indent=2))
        return
    print(f"machine: {machine()}")
    for r in results:
        print(f"{r['dataset']} {r['mode']:8s}: {r['edits']} edits, {r['clicks']} clicks, {r['accepts']} accepts "
              f"over {r['frames']} labelled frames ({r['carried_right']} accepted as carried; rule at the end: "
              f"{r['rule']}) in {r['seconds']:.0f} s")
    print(f"{ranked['dataset']} ranking: the 10% most uncertain frames hold {ranked['top10_share_of_edits']:.1%} of "
          f"the model's {ranked['edits']} edits and {ranked['top10_share_of_wrong_frames']:.1%} of its "
          f"{ranked['frames_wrong']} wrong frames (a random order: 10%)")


if __name__ == "__main__":
    main()

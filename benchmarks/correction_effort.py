"""How much work a person needs to correct a dataset: a simulated annotator who knows the labels,
counting every key press, person clicked and frame step, in four ways of working.

    python benchmarks/correction_effort.py salsa --annotations /tmp/effort/salsa.sqlite --mode all
    python benchmarks/correction_effort.py --scenarios all --annotations /tmp/effort/ --json

The annotator drives the page's own modules (app/logic/session.py, app/logic/playback.py) through the actions its
buttons and keys call, never writing labels directly, on the data with its true labels hidden from the
page (they are the annotator's knowledge only). Modes:

- `frame`: every frame in time order (N to step), shown the suggestion with nothing carried: the
  data's own labels where it has them, else the model's; Enter where it is right, else the fewest
  edits (new group, join, alone) that make it right, one at a time: it clicks the first person the edit
  moves and, where one of the page's offered fixes for that person (annotators/human/fixes.py) puts them
  in their true group, presses its number (one click, one key); else it makes the edit as planned.
- `assisted`: the review of the last round: Enter or edits, then Next unreviewed (R); each action
  carries its labels forward by the rule learnt from the annotator.
- `play`: accept and play at PlaySettings' rate: the annotator looks at the frame playback stands on,
  fixes it if wrong, presses Play; it presses stop `--reaction` seconds after the first wrong frame is
  shown (default 1.0 s, a person's; the page's margin is 1.0 s too; `--reaction-spread S` draws each
  stop's from reaction +- S, and `--learn-margin` lets the page's margin follow them). What the stop
  accepted that was wrong (a reaction slower than the margin) it steps back to (B, each press counted),
  fixes, and checks forward frame by frame; frames the margin left unaccepted before the wrong one it
  accepts one by one (Enter, N).
  A pause of playback by itself is looked at like any stop.
- `online`: `play`, with the model layer learning from the reviewed frames as the annotator works
  (annotators/human/online.py: recalibrations and retrained networks, each judged on the reviews after
  it); `frame-online`: `frame` with the same learning, where the model's prediction is the only
  suggestion (its effect alone).

Every run ends with every labelled frame equal to its truth, at any rate, reaction and margin. Each record
also says how many wrong frames stops accepted (`wrong_accepted`), how many frames were stepped back over
(`stepped_back`), and how many of the true changes (a frame whose true groups differ from the frame
before's) playback paused at before passing them (`changes_caught` of `true_changes`).

Time is estimated by a keystroke-level model whose constants are fixed here and never tuned: 0.28 s per
key press, 1.3 s per person clicked, 1.35 s per decision (one per frame looked at while stopped, one per
edit), 1/rate s per frame passed during playback. At the end every labelled frame's reviewed labels in
the corrections file must equal its truth and the log must hold one entry per action, else it fails.

Scenarios (`--scenarios`): in domain (cocktail and salsa, the held-out fold models); across datasets
(SALSA from the model trained on all Cocktail Party frames; Cocktail Party from a SALSA model on head
angles only, `--salsa-head-model`); imported labels (the data's labels replaced by GCFF's held-out
groups, the truth hidden: a person correcting another tool's output); a synthetic recording that played
no part in designing any of this. `NAME@perfect-model` (not in `all`) gives the page the true groups as its
model's, with certain affinities: the edits left are what the way of working needs whatever the model,
the bound that no learning while annotating can pass.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import random
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import torch

from annotators.human.edits import PlannedEdit, fewest_edits
from annotators.human.labels import ProjectLabels
from annotators.human.online import OnlineLearner
from annotators.human.sqlite_file import history
from annotators.names import MODEL
from app.logic.playback import DECISION, KEY, PERSON, Player, PlaySettings
from app.logic.session import Session
from app.logic.workspace import SUGGESTED, Workspace
from dante import Dataset
from dante.frames import Groups, group_of, same_partition
from dante.provenance import machine

from _effort_scenarios import ALL_SCENARIOS, Scenario, scenario

MODES = ("frame", "assisted", "play", "online", "frame-online")


@dataclass
class Effort:
    keys: int = 0  # key presses and button clicks: steps, accepts, play and stop, edit buttons
    persons: int = 0  # people clicked to select them (or to join their group)
    decisions: int = 0  # frames looked at while stopped, and edits
    edits: int = 0
    accepts: int = 0  # accept actions: Enter, and each span accepted by playback
    steps: int = 0  # frame steps (N, R)
    plays: int = 0  # playback started
    stops: int = 0  # playback stopped by the annotator
    passed: int = 0  # frames shown during playback
    took_model: int = 0  # edits that took the model's groups for the frame (D), counted among the edits
    adopted: int = 0  # online: candidates adopted (recalibrations and networks), of `fits`
    fits: int = 0
    wrong_accepted: int = 0  # wrong frames a stop accepted (a reaction slower than the margin)
    stepped_back: int = 0  # frames stepped back over to fix them (B presses, counted among the keys)
    fixes_used: int = 0  # edits made with one of the fixes offered for the person clicked (one click, one key)
    paused_at: set[int] = field(default_factory=set)  # frames playback paused at by itself
    paused_for: dict[int, str] = field(default_factory=dict)  # frame -> why playback paused there (the last time)

    @property
    def presses(self) -> int:
        return self.keys + self.persons

    def seconds(self, rate: float) -> float:
        return KEY * self.keys + PERSON * self.persons + DECISION * self.decisions + self.passed / rate


class SimulatedAnnotator:
    def __init__(self, scenario: Scenario, path: Path, mode: str, settings: PlaySettings, reaction: float = 1.0,
                 spread: float = 0.0, seed: int = 0):
        """`reaction` +- `spread`: each stop's reaction drawn uniformly from that interval (seeded)."""
        for p in (path, *(path.with_name(path.name + end) for end in ("-wal", "-shm"))):
            p.unlink(missing_ok=True)
        self.scenario, self.mode, self.settings, self.reaction = scenario, mode, settings, reaction
        self.reactions: list[float] = []  # the reactions drawn
        self.spread, self.rng = spread, random.Random(seed)
        self.store = ProjectLabels(path, scenario.shown, user="simulated annotator")
        self.ws = Workspace(scenario.shown, {MODEL: scenario.model}, self.store, carry=not mode.startswith("frame"),
                            transition=scenario.transition.fresh() if scenario.transition else None)
        self.session = Session(self.ws, layer=SUGGESTED)
        self.effort = Effort()
        self.now = 0.0  # the simulated clock of playback
        self.player = Player(self.session, settings, clock=lambda: self.now)
        self.learner = (OnlineLearner(scenario.shown, self.store, scenario.model,
                                      lambda f: self.ws.annotation_by(scenario.model, f),
                                      suggester=self.ws.carrying())
                        if mode.endswith("online") else None)

    # -- what the annotator knows and does --------------------------------------------------------

    def truth(self, k: int) -> Groups | None:
        return self.scenario.truth.frames[k].groups

    def right(self, k: int | None = None) -> bool:
        """What frame k shows (the current one: with playback's preview) is its truth (no truth: anything)."""
        k = self.session.index if k is None else k
        true = self.truth(k)
        return true is None or same_partition(self.session.shown(k), true)

    def fix(self) -> None:
        """The fewest edits, one at a time, until the current frame shows its truth; first the model's
        groups (one key, D) where they need fewer edits than what is shown."""
        s, true = self.session, self.truth(self.session.index)
        model = self.ws.model_annotation(s.frame)
        if true is not None and model is not None and not self.right():
            shown = s.shown() or ()
            if len(fewest_edits(s.frame.ids, model.groups, true)) < len(fewest_edits(s.frame.ids, shown, true)):
                s.take_model()
                e = self.effort
                e.edits, e.decisions, e.keys, e.took_model = e.edits + 1, e.decisions + 1, e.keys + 1, e.took_model + 1
        while true is not None and not self.right():
            edit = fewest_edits(s.frame.ids, s.shown() or (), true)[0]
            e = self.effort
            e.edits, e.decisions, e.keys = e.edits + 1, e.decisions + 1, e.keys + 1
            s.select([])
            s.click(edit.people[0])  # the first person to move: the page offers their likeliest fixes
            e.persons += 1
            if self.offered_fix(edit, true):
                self.learn()
                continue
            e.persons += len(edit.people) - 1 + (edit.target is not None)
            for person in edit.people[1:]:
                s.click(person, shift=True)
            if edit.kind == "new group":
                s.new_group()
            elif edit.kind == "alone":
                s.alone()
            else:
                s.arm_join()
                s.click(edit.target or edit.people[0])  # a join always names its target
            self.learn()

    def offered_fix(self, edit: PlannedEdit, true: Groups) -> bool:
        """Press the number of an offered fix for the person clicked, where one puts them in their true
        group and leaves no more edits to make than the planned one would (a fix moves one person's group;
        an edit may free several people at once)."""
        s, person = self.session, edit.people[0]
        ids, shown = s.frame.ids, s.shown()
        wanted = group_of(true)[person]
        left_after_edit = len(fewest_edits(ids, edit.apply(ids, shown or ()), true))
        for k, fix in enumerate(s.fixes(), 1):
            if frozenset(fix.members) == wanted and len(fewest_edits(ids, fix.groups, true)) <= left_after_edit:
                s.apply_fix(k)
                self.effort.fixes_used += 1
                return True
        return False

    def accept(self) -> None:
        self.session.accept()
        self.effort.keys, self.effort.accepts = self.effort.keys + 1, self.effort.accepts + 1
        self.learn()

    def step(self, to: int) -> None:
        self.session.go(to)
        self.effort.keys, self.effort.steps = self.effort.keys + 1, self.effort.steps + 1

    def learn(self) -> None:
        """Online: every review judges the learner's pending candidates (adopting or dropping one swaps the
        layer), and a fit after every few reviews (in the page both run off the page's thread; here a fit's
        candidates are judged from the next review on, though the page has them seconds later)."""
        if self.learner is None:
            return
        if self.learner.observe():
            self.ws.replace_layer(MODEL, self.learner.annotator())
        if self.learner.due():
            self.learner.fit()

    # -- the modes --------------------------------------------------------------------------------

    def run(self) -> Effort:
        n = len(self.scenario.shown)
        if self.mode.startswith("frame"):
            for k in range(n):
                if k:
                    self.step(k)
                self.look_and_settle(accept=True)
        elif self.mode == "assisted":
            while True:
                self.look_and_settle(accept=True)
                if self.session.next_unreviewed() is None:
                    break
                self.effort.keys, self.effort.steps = self.effort.keys + 1, self.effort.steps + 1
        else:
            self.play()
        return self.effort

    def look_and_settle(self, accept: bool) -> None:
        """Look at the current frame; fix it where wrong, else (if asked) accept it."""
        self.effort.decisions += 1
        if self.right():
            if accept and not self.session.reviewed():
                self.accept()
        else:
            self.fix()

    def play(self) -> None:
        s, last = self.session, len(self.scenario.shown) - 1
        known_wrong: int | None = None  # a frame seen wrong during playback, not yet fixed
        while True:
            k = s.index
            if known_wrong is not None and k < known_wrong:  # rewound before the frame seen wrong
                self.look_and_settle(accept=True)
                self.step(k + 1)
                continue
            if known_wrong is not None and k > known_wrong:  # the stop accepted the wrong frame: back to it
                self.step_back_and_fix(known_wrong, k)
            known_wrong = None
            self.player.settle()
            self.look_and_settle(accept=k == last)
            if k == last and s.reviewed():
                return
            self.effort.keys, self.effort.plays = self.effort.keys + 1, self.effort.plays + 1
            self.player.start()
            known_wrong = self.watch()

    def step_back_and_fix(self, wrong: int, resume: int) -> None:
        """A stop accepted frames from `wrong` on, the first of them wrong: step back to it (B per frame),
        fix it, and check each accepted frame after it (N), fixing what is wrong, back to `resume`."""
        truth, shown = self.scenario.truth.frames, self.scenario.shown.frames
        self.effort.wrong_accepted += sum(truth[j].groups is not None and not same_partition(
            self.store.correction(shown[j].key), truth[j].groups) for j in range(wrong, resume))
        self.effort.stepped_back += resume - wrong
        for j in range(resume - 1, wrong - 1, -1):
            self.step(j)
        for j in range(wrong, resume):
            self.look_and_settle(accept=False)
            self.step(j + 1)

    def watch(self) -> int | None:
        """Watch playback until it pauses or the annotator stops it, `reaction` seconds after it first
        shows a wrong frame; returns that wrong frame."""
        p, e, rate = self.player, self.effort, self.settings.rate
        wrong: int | None = None
        press = 0.0  # when the annotator's stop lands (a microsecond early: a reaction equal to the margin
        # is within it, as the page's "shown longer than the margin" counts)
        while True:
            if wrong is not None and self.now + 1.0 / rate > press:  # the stop lands before the next frame
                self.now = press
                e.keys, e.stops = e.keys + 1, e.stops + 1
                p.stop()
                return wrong
            self.now += 1.0 / rate
            reason = p.advance()
            if reason is not None:  # paused at a likely change: the annotator stops if it just saw a mistake
                e.paused_at.add(self.session.index)
                e.paused_for[self.session.index] = reason
                if wrong is not None:
                    e.keys, e.stops = e.keys + 1, e.stops + 1
                    p.stop()
                return wrong
            e.passed += 1
            if wrong is None and not self.right():
                wrong, press = self.session.index, self.now + self.next_reaction() - 1e-6

    def next_reaction(self) -> float:
        """Seconds from a wrong frame shown to this stop: the person's reaction, varying by +- spread."""
        r = self.reaction + (self.rng.uniform(-self.spread, self.spread) if self.spread else 0.0)
        self.reactions.append(r)
        return r

    def check(self, path: Path) -> None:
        truth, frames = self.scenario.truth, self.scenario.shown.frames
        saved = ProjectLabels(path, self.scenario.shown)
        wrong = [f.key for f, t in zip(frames, truth.frames)
                 if t.groups is not None and not same_partition(saved.correction(f.key), t.groups)]
        entries = len(history(path))
        if wrong or entries != self.store.actions:
            raise SystemExit(f"{self.scenario.name} {self.mode}: the annotation is not what it should be: {len(wrong)} "
                             f"frames differ from their truth (first: {wrong[:3]}); {entries} saved actions for "
                             f"{self.store.actions} actions")


def true_changes(truth: Dataset) -> list[int]:
    """The frames whose true groups differ from the frame before's (both labelled)."""
    frames = truth.frames
    return [k for k in range(1, len(frames)) if frames[k].groups is not None and frames[k - 1].groups is not None
            and not same_partition(frames[k].groups, frames[k - 1].groups)]


def transition_learning(transition) -> dict:
    """What the transition model learnt while the annotator worked: candidate biases judged, adopted, the last."""
    if transition is None:
        return {}
    return {"transition_fits": len(transition.history), "transition_adopted": sum(a for _, a in transition.history),
            "transition_bias": transition.bias}


def annotate(scenario: Scenario, path: Path, mode: str, settings: PlaySettings | None = None,
             reaction: float = 1.0, spread: float = 0.0, seed: int = 0) -> dict:
    settings = settings or PlaySettings()
    start = time.perf_counter()
    annotator = SimulatedAnnotator(scenario, path, mode, settings, reaction, spread, seed)
    effort = annotator.run()
    effort.accepts = annotator.store.actions - effort.edits  # Enter, and each span playback accepted
    if annotator.learner is not None:
        effort.fits = len(annotator.learner.history)
        effort.adopted = sum(c.adopted for c in annotator.learner.history)
    annotator.check(path)
    changes = true_changes(scenario.truth)
    record = {k: v for k, v in dataclasses.asdict(effort).items() if k not in ("paused_at", "paused_for")}
    for_change = [k for k, why in effort.paused_for.items() if why in ("change", "model")]
    return {"scenario": scenario.name, "mode": mode, "presses": effort.presses, "edits": effort.edits,
            "accepts": effort.accepts, "estimated_seconds": round(effort.seconds(settings.rate), 1),
            "frames": len(scenario.shown), "annotations": str(path), **record,
            "rate": settings.rate, "margin": settings.margin, "reaction": reaction, "reaction_spread": spread,
            "seed": seed, "learn_margin": settings.learn_margin, "margin_at_end": round(annotator.player.margin, 3),
            "reactions_drawn": len(annotator.reactions),
            "true_changes": len(changes), "changes_caught": len(set(changes) & effort.paused_at),
            "pauses_for_change": len(for_change), "pauses_at_a_change": len(set(for_change) & set(changes)),
            "transition": scenario.transition is not None, **transition_learning(annotator.ws.suggester.transition),
            "rule": annotator.ws.suggester.rule(), "notes": scenario.notes,
            "seconds": round(time.perf_counter() - start, 1)}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("name", nargs="?", help="one scenario (a dataset name, or one of --scenarios' names)")
    p.add_argument("--scenarios", help=f"comma-separated, or all: {', '.join(ALL_SCENARIOS)}")
    p.add_argument("--annotations", required=True,
                   help="the corrections file the annotator writes (replaced), or a folder for several runs")
    p.add_argument("--mode", default="all", choices=[*MODES, "all"])
    p.add_argument("--salsa-head-model", help="a SALSA model on head angles only, for cocktail@salsa-head")
    p.add_argument("--rate", type=float, default=PlaySettings.rate, help="playback frames per second")
    p.add_argument("--margin", type=float, default=PlaySettings.margin,
                   help="seconds before a stop whose frames are not accepted (the page's reaction margin)")
    p.add_argument("--reaction", type=float, default=1.0,
                   help="seconds from the first wrong frame shown to the annotator's stop (a person's: 1.0)")
    p.add_argument("--reaction-spread", type=float, default=0.0, metavar="S",
                   help="each stop's reaction drawn uniformly from reaction +- S (seeded by --seed; recorded)")
    p.add_argument("--seed", type=int, default=0, help="the seed of the reactions drawn")
    p.add_argument("--learn-margin", action="store_true",
                   help="the page's margin follows the annotator's reactions (app/logic/playback.py Reactions)")
    p.add_argument("--no-transition", action="store_true", help="the page without a transition model")
    p.add_argument("--stops", default=",".join(sorted(PlaySettings.stops)),
                   help="where playback pauses by itself: some of break, people, model (empty: only at the end)")
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    torch.set_num_threads(1)
    names = ([args.name] if args.name else []) + (
        list(ALL_SCENARIOS) if args.scenarios == "all" else [n for n in (args.scenarios or "").split(",") if n])
    if not names:
        p.error("name a scenario or pass --scenarios")
    modes = list(MODES) if args.mode == "all" else [args.mode]
    out = Path(args.annotations)
    several = len(names) * len(modes) > 1
    if several:
        out.mkdir(parents=True, exist_ok=True)
    records = []
    for name in names:
        sc = scenario(name, args.salsa_head_model)
        sc = dataclasses.replace(sc, transition=None) if args.no_transition else sc
        for mode in modes:
            path = out / f"{name.replace('@', '-at-')}-{mode}.sqlite" if several else out
            stops = frozenset(x for x in args.stops.split(",") if x)
            settings = PlaySettings(rate=args.rate, margin=args.margin, stops=stops, learn_margin=args.learn_margin)
            r = annotate(sc, path, mode, settings, args.reaction, args.reaction_spread, args.seed)
            records.append(r)
            print(f"{r['scenario']:22s} {r['mode']:8s} {r['presses']:6d} presses ({r['keys']} keys, {r['persons']} "
                  f"people), {r['edits']:5d} edits, {r['accepts']:5d} accepts, ~{r['estimated_seconds'] / 60:6.1f} min "
                  f"over {r['frames']} frames ({r['plays']} plays, {r['stops']} stops, {r['adopted']}/{r['fits']} "
                  f"refits kept; {r['wrong_accepted']} wrong accepted, {r['stepped_back']} stepped back, "
                  f"{r['changes_caught']}/{r['true_changes']} changes caught) [{r['seconds']:.0f} s]", file=sys.stderr)
    if args.json:
        print(json.dumps([{**r, "machine": machine()} for r in records], indent=2))
        return
    print(f"machine: {machine()}")
    for r in records:
        print(f"{r['scenario']:22s} {r['mode']:8s} presses {r['presses']:6d}  edits {r['edits']:5d}  accepts "
              f"{r['accepts']:5d}  est. {r['estimated_seconds'] / 60:6.1f} min  ({r['frames']} frames)")


if __name__ == "__main__":
    main()

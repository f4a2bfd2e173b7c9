"""No freeze: two tabs, the project's poll, the suggester's learning and a second process act on one project
at once, and every thread keeps going (the locks are taken in one order: app/logic/workspace.py)."""

from __future__ import annotations

import contextlib
import random
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from annotators.human.labels import ProjectLabels
from app.logic.session import Session
from app.logic.workspace import Workspace
from dante.errors import UserError

from helpers import Fixed, scene

pytestmark = pytest.mark.slow  # acts for a minute
REPO = str(Path(__file__).resolve().parents[1])
SECONDS = 60.0

OTHER_WRITER = """
import sys, time, random
sys.path.insert(0, {repo!r}); sys.path.insert(0, {repo!r} + "/tests")
from annotators.human.labels import ProjectLabels
from app.logic.session import Session
from app.logic.workspace import Workspace
from helpers import scene
data = scene(8, 30, seed=4)
s = Session(Workspace(data, {{}}, ProjectLabels({path!r}, data, user="bob"), carry=True), origin="bob")
rng = random.Random(1)
end = time.time() + {seconds}
while time.time() < end:
    s.go(rng.randrange(len(s)))
    s.select([rng.choice(s.frame.ids)])
    s.alone() if rng.random() < 0.5 else s.accept()
print("done", flush=True)
"""


def tab_loop(session: Session, seed: int, end: float, beats: dict, name: str) -> None:
    """A person's tab: steps, selects, edits, accepts, undoes as fast as it can."""
    rng = random.Random(seed)
    while time.time() < end:
        session.go(rng.randrange(len(session)))
        session.select(rng.sample(session.frame.ids, 2))
        choice = rng.random()
        with contextlib.suppress(UserError):  # an undo of a frame someone changed since is refused
            if choice < 0.3:
                session.new_group()
            elif choice < 0.5:
                session.alone()
            elif choice < 0.8:
                session.accept()
            else:
                session.undo()
        beats[name] = time.time()


def test_two_tabs_the_poll_and_another_process_acting_at_once_never_freeze(tmp_path):
    """For a minute two tabs act, each redrawing on every change (a tab's lock held while it reads
    the labels, as the page does), the poll applies the other process's actions and the suggester learns
    from all of them: no thread stops for long, and every thread ends."""
    data = scene(8, 30, seed=4)
    path = tmp_path / "c.sqlite"
    ws = Workspace(data, {"DANTE": Fixed(data.frames[0].groups)}, ProjectLabels(path, data, user="ann"))
    tabs = [Session(ws, origin=f"tab {k}") for k in range(2)]
    locks = [threading.RLock() for _ in tabs]
    beats: dict[str, float] = {}
    end = time.time() + SECONDS

    def draw(_keys):  # what ViewerTab.draw reads, under the tab's lock
        for session, lock in zip(tabs, locks):
            with lock:
                session.shown()
                session.states()
                ws.colours(session.index, session.shown())
        beats["draws"] = time.time()

    ws.listeners.append(draw)

    def poll():
        while time.time() < end:
            ws.poll()
            beats["poll"] = time.time()
            time.sleep(0.05)

    def locked_tab(k):
        def act():  # a button's handler holds its tab's lock, as the playback and review panels do
            with locks[k]:
                return real[k]()
        return act

    real = [tab.accept for tab in tabs]
    for k, tab in enumerate(tabs):
        tab.accept = locked_tab(k)  # type: ignore[method-assign]
    other = subprocess.Popen([sys.executable, "-c", OTHER_WRITER.format(repo=REPO, path=str(path), seconds=SECONDS)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    threads = [threading.Thread(target=tab_loop, args=(tab, k, end, beats, f"tab {k}"), daemon=True)
               for k, tab in enumerate(tabs)] + [threading.Thread(target=poll, daemon=True)]
    for t in threads:
        t.start()
    out, err = other.communicate(timeout=SECONDS + 120)
    for t in threads:
        t.join(timeout=60)
    stuck = [t.name for t in threads if t.is_alive()]
    assert not stuck, f"threads frozen: {stuck}; last beats {beats}"
    assert "done" in out, err[-2000:]
    assert {"tab 0", "tab 1", "poll", "draws"} <= set(beats)
    ws.store.poll()
    reopened = ProjectLabels(path, data)  # what both processes saved, as one project
    assert reopened.actions == ws.store.actions > 100 and reopened.entries == ws.store.entries

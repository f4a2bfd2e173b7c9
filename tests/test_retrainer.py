"""The page's retraining without a browser: start, follow, cancel, keep, and what the tabs are shown."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import pytest

from annotators.dante_model import dante_annotator
from annotators.human.labels import ProjectLabels
from annotators.human.retraining import SCRATCH
from annotators.names import MODEL
from app.logic.retrainer import SHIPPED, Retrainer
from dante import load_dataset

from _page_driver import wait_for

SCENE = "synthetic:people=8,frames=60,seed=11,max_group=3,alone_fraction=0.1,walker_fraction=0"


class Page:
    """What a Retrainer needs of the page's work (app/logic/page_work.py): the layers, the store, the
    dataset, and a redraw (each remembering whether a retraining was running when it was drawn)."""

    def __init__(self, tmp_path):
        self.dataset = load_dataset(SCENE)
        self.store = ProjectLabels(tmp_path / "c.sqlite", self.dataset)
        self.ws: Any = SimpleNamespace(layers={MODEL: dante_annotator(self.dataset)},
                                  groups=lambda layer, f: self.ws.layers[layer].annotate(f).groups)
        self.drawn: list[bool] = []
        self.replaced: list[str] = []
        self.retrainer: Retrainer | None = None

    def replace_layer(self, name, annotator):
        self.ws.layers[name] = annotator
        self.replaced.append(name)

    def redraw(self, what):
        assert what == "retrain"
        assert self.retrainer is not None
        self.drawn.append(self.retrainer.job.running)


@pytest.fixture
def page(tmp_path):
    p = Page(tmp_path)
    p.retrainer = Retrainer(p)
    return p


def wait_until_ended(retrainer: Retrainer, seconds: float = 120) -> None:
    wait_for(lambda: not retrainer.job.running, timeout=seconds, every=0.05)


class Client:
    def add_notification(self, *args, **kwargs):
        raise AssertionError(f"a notification: {args} {kwargs}")


def test_a_finished_retraining_is_drawn_as_ended_and_can_be_kept(page):
    """After the run the tabs are drawn with nothing running; Keep saves v1 and makes it the model layer
    where it beats the current model on the held-out frames, and keeps nothing otherwise."""
    r = page.retrainer
    assert r.start(None, 1, Client()) and not r.start(None, 1, Client())  # one at a time
    wait_until_ended(r)
    wait_for(lambda: page.drawn and page.drawn[-1] is False)  # the drawing after the run ended
    assert r.outcome is not None and "held-out frames" in r.status and "Chosen on the validation frames" in r.status
    if not r.outcome.better:
        assert r.keep() is None and "not offered for keeping" in r.status and r.versions.current() is None
        r.outcome.after = {**r.outcome.after, "T=1": {**r.outcome.after["T=1"], "f1": 2.0}}  # as if it did
    assert r.keep() == "v1" and page.replaced == [MODEL] and r.versions.current() == "v1"
    r.use_version(SHIPPED)
    assert page.ws.layers[MODEL] is r.shipped and r.versions.current() is None


def test_a_cancelled_retraining_is_drawn_as_ended(page):
    """Cancel: the last drawing of every tab shows nothing running, so Retrain is enabled again."""
    r = page.retrainer
    assert r.start((SCRATCH,), 5, Client())
    r.job.cancel()
    wait_until_ended(r)
    wait_for(lambda: page.drawn and page.drawn[-1] is False)
    assert r.status.startswith("Cancelled") and r.outcome is None
    assert r.start((SCRATCH,), 1, Client())  # and it starts again
    r.job.cancel()
    wait_until_ended(r)


def test_an_early_stop_is_said_and_the_counts_agree_with_the_seen_frames():
    """Training that stops before the epochs asked for says so, naming the epochs run and the best one;
    a run of every epoch says nothing of the kind."""
    from app.logic.retrainer import early_stop_note

    history = [{"member": 0, "epoch": e, "best_epoch": 2} for e in range(1, 6)]
    note = early_stop_note(history, 10)
    assert "Stopped early: 5 (best 2) of the 10 epochs asked for" in note
    assert early_stop_note(history, 5) == ""


def test_the_status_names_validation_frames_beside_training_ones(page):
    """'trained on N' beside 'M of these frames were seen': the status names the validation frames too,
    so the two counts add up."""
    r = page.retrainer
    assert r.start(None, 1, Client())
    wait_until_ended(r)
    split = r.outcome.split
    assert f"trained on {split['train']['frames']}" in r.status
    assert f"validated on {split['val']['frames']}" in r.status

"""A crowd too large to annotate inside a request handler: the page draws the frame at once and the
model's groups follow from the tab's worker (the viewer on a server, its scene standing in for a tab)."""

from __future__ import annotations

import threading
import time

import pytest
import viser
from _server_tab import ServerAsClient

from annotators.human.labels import ProjectLabels
from annotators.methods import page_layers

from conftest import needs_data


@pytest.fixture
def crowded_tab(cocktail, tmp_path, monkeypatch):
    """A viewer tab on Cocktail Party colouring by DANTE, where frames beyond 3 people count as crowds."""
    import app.logic.layer_cache as layer_cache_module
    from app.page.viewer_page import ViewerApp, ViewerTab

    monkeypatch.setattr(layer_cache_module, "FRAME_INLINE_PEOPLE", 3)
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    app = ViewerApp(server, cocktail, page_layers(cocktail, None), ProjectLabels(tmp_path / "c.sqlite", cocktail))
    tab = app.tabs[0] = ViewerTab(app, ServerAsClient.of(server))
    tab.gui_layer.value = "DANTE"  # type: ignore[misc]
    tab.on_layer()
    yield tab
    end = time.monotonic() + 120  # torch still running on a daemon thread at exit aborts the interpreter
    while not (all(app.work.ready(name) for name in app.ws.layers) and app.ws.uncertainty_ready) \
            and time.monotonic() < end:
        time.sleep(0.1)
    server.stop()


def settled(tab, seconds: float = 60.0) -> bool:
    """Whether the tab's shown frame gets its groups, and is drawn again with them, within `seconds`."""
    end = time.monotonic() + seconds
    while ((tab.session.pending() or "computing" in tab.gui_frame_info.content)
           and time.monotonic() < end):
        time.sleep(0.05)
    return not tab.session.pending()


@needs_data
def test_a_step_onto_a_crowd_draws_it_and_the_groups_follow(crowded_tab):
    """The frame is drawn saying its groups are being computed; the worker annotates it and draws it again."""
    tab = crowded_tab
    frame = tab.session.frame
    tab.step(200)
    assert tab.session.frame is not frame
    assert "computing" in tab.gui_frame_info.content or not tab.session.pending()
    assert settled(tab)
    assert tab.ws.annotation("DANTE", tab.session.frame, compute=False) is not None
    assert "computing" not in tab.gui_frame_info.content


@needs_data
def test_enter_on_a_crowd_still_being_computed_saves_nothing(crowded_tab):
    """Accept before the groups are drawn says so and saves nothing; once drawn it saves what was drawn."""
    tab = crowded_tab
    gate, annotate = threading.Event(), tab._annotator.handle
    tab._annotator.handle = lambda wanted: (gate.wait(60), annotate(wanted))  # the model slow to answer
    tab.step(300)
    assert tab.session.pending() and "computing" in tab.gui_frame_info.content
    tab.review.accept()
    assert not tab.session.reviewed()
    gate.set()
    assert settled(tab)
    shown = tab.session.shown()
    tab.review.accept()
    assert tab.session.reviewed() and tab.app.store.correction(tab.session.frame.key) == shown

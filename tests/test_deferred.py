"""Answers about every frame off the page: the last one known at once, the new one in the background."""

from __future__ import annotations

import threading

import pytest

from app.logic.deferred import Deferred, small

from helpers import scene


def test_a_deferred_answer_hands_out_the_last_one_known_while_the_new_one_is_computed():
    """The first ask gets None, later asks the last answer computed; on_ready runs once the new one is in."""
    release, ready = threading.Event(), threading.Event()

    def slow(key):
        release.wait(10)
        return f"answer {key}"

    d = Deferred(slow, inline=False, on_ready=ready.set)
    assert d.get(1) is None and not d.fresh(1)
    release.set()
    assert ready.wait(10) and d.get(1) == "answer 1" and d.fresh(1)
    ready.clear()
    release.clear()
    assert d.get(2) == "answer 1"  # the old answer while the new one is computed
    release.set()
    assert ready.wait(10) and d.get(2) == "answer 2"


def test_a_first_answer_waits_for_the_pages_first_draw():
    """Given a first-draw event, the first background answer is computed only once a page has drawn."""
    drawn, ready = threading.Event(), threading.Event()
    calls = []
    def compute(key):
        calls.append(key)
        return key

    d = Deferred(compute, inline=False, on_ready=ready.set, first_draw=drawn)
    assert d.get(1) is None and not ready.wait(0.5) and calls == []
    drawn.set()
    assert ready.wait(10) and d.get(1) == 1 and calls == [1]


def test_an_inline_answer_is_computed_at_once_and_kept_per_key():
    calls = []
    def double(key):
        calls.append(key)
        return key * 2

    d = Deferred(double, inline=True)
    assert d.get(3) == 6 and d.get(3) == 6 and d.get(4) == 8 and calls == [3, 4]


@pytest.mark.slow
def test_small_data_is_answered_at_once_and_a_crowd_of_thousands_is_not():
    assert small(scene(18, 100)) and not small(scene(1100, 1))

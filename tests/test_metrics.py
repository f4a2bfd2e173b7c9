"""The evaluation protocol of ../shared/spec/evaluation.md, including its worked examples."""

from __future__ import annotations

import pytest

from dante.metrics import LENIENT, frame_counts, gdsr, precision_recall, score


def test_worked_example_one():
    """{ABC},{DE},{F} vs {ABC},{D},{EF}: TP=1 FP=1 FN=1, P=R=0.5."""
    truth = [["A", "B", "C"], ["D", "E"], ["F"]]
    detected = [["A", "B", "C"], ["D"], ["E", "F"]]
    assert frame_counts(truth, detected) == (1, 1, 1)
    assert precision_recall(1, 1, 1) == (0.5, 0.5)
    s = score([truth], [detected])
    assert (s.precision, s.recall, s.f1) == (0.5, 0.5, 0.5)


def test_worked_example_two_thresholds():
    """{AB} vs {ABC}: no match at T=1, a match at T=2/3."""
    assert frame_counts([["A", "B"]], [["A", "B", "C"]]) == (0, 1, 1)
    assert frame_counts([["A", "B"]], [["A", "B", "C"]], LENIENT) == (1, 0, 0)


def test_only_singletons_on_both_sides_is_perfect():
    """Truth and detections of people alone only: P = R = 1."""
    assert precision_recall(*frame_counts([["A"], ["B"]], [["A"], ["B"]])) == (1.0, 1.0)


def test_edge_cases():
    """No truth but detections: P=0, R=1; truth but no detections: P=1, R=0."""
    assert precision_recall(*frame_counts([["A"], ["B"]], [["A", "B"]])) == (0.0, 1.0)
    assert precision_recall(*frame_counts([["A", "B"]], [["A"], ["B"]])) == (1.0, 0.0)


def test_macro_average_then_f1_and_micro():
    """F1 comes from the frame-averaged P and R; micro F1 from summed counts."""
    truths = [[["A", "B"], ["C", "D"]], [["A", "B"]]]
    detections = [[["A", "B"], ["C", "D"]], [["A"], ["B"]]]
    s = score(truths, detections)
    assert (s.precision, s.recall) == (1.0, 0.5)
    assert s.f1 == pytest.approx(2 / 3)
    assert s.micro_f1 == pytest.approx(2 * 1 * (2 / 3) / (1 + 2 / 3))


def test_gdsr_is_recall_at_point_six():
    """GDSR: {ABCDE} found as {ABC}+{DE} matches (3/5 = 0.6); as {AB}+{CD}+{E} it does not."""
    truth = [[["A", "B", "C", "D", "E"]]]
    assert gdsr(truth, [[["A", "B", "C"], ["D", "E"]]]) == 1.0
    assert gdsr(truth, [[["A", "B"], ["C", "D"], ["E"]]]) == 0.0

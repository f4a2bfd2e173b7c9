"""The timeline's span (app/logic/timeline.py): zooming about a frame, panning, following the frame shown."""

from app.logic.timeline import FRAME_PIXELS, Span


def test_a_zoom_step_halves_the_frames_about_the_one_under_the_pointer():
    """In: half the frames, the frame under the pointer where it was on the track; out: double, within all."""
    span = Span(1145)
    assert span.zoom(572, inwards=True, track_pixels=200) and (span.first, span.last) == (286, 858)
    assert span.length == 573 and abs((572 - span.first) / (span.length - 1) - 0.5) < 0.01
    assert span.zoom(572, inwards=False, track_pixels=200) and span.whole


def test_zooming_in_stops_at_one_frame_per_ten_pixels():
    """However many steps in, a 200 px track shows at least 200 / FRAME_PIXELS frames."""
    span = Span(1145)
    for _ in range(20):
        span.zoom(10, inwards=True, track_pixels=200)
    assert span.length == 200 // FRAME_PIXELS and span.first <= 10 <= span.last


def test_panning_and_spans_stay_within_the_frames():
    """A pan past either end stops there; a span asked for past the end is moved inside, its length kept."""
    span = Span(100, 10, 29)
    assert span.pan(-50) and (span.first, span.last) == (0, 19)
    assert span.pan(500) and (span.first, span.last) == (80, 99)
    assert span.show(95, 120) and (span.first, span.last) == (74, 99)
    assert not span.show(74, 99)  # nothing changed


def test_the_span_follows_the_frame_shown_past_its_ends():
    """Stepping or playing past the end of a zoomed span pans it by as much; inside it, nothing moves."""
    span = Span(100, 20, 39)
    assert not span.follow(30)
    assert span.follow(41) and (span.first, span.last) == (22, 41)
    assert span.follow(5) and (span.first, span.last) == (5, 24)

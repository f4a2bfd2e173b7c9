"""What the page reports, without viser: who must move, where they belong, the legend, layer scores."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from app.logic.palette import ALONE, MISTAKE, PALETTE, legend_rows
from app.logic.review import LayerScores, must_move, where_each_belongs, wrong_group
from dante import Dataset, Frame
from dante.frames import Groups

IDS = ("A", "B", "C", "D")
TRUTH = (("A", "B", "C"), ("D",))
SHOWN = (("A", "B"), ("C",), ("D",))


def test_the_rings_are_everyone_whose_group_is_wrong():
    """Truth {A,B,C},{D} shown as {A,B},{C},{D}: A, B and C are in a wrong group (the rings); D is not."""
    assert wrong_group(IDS, SHOWN, TRUTH) == {"A", "B", "C"}
    assert wrong_group(IDS, TRUTH, TRUTH) == set() and wrong_group(IDS, None, TRUTH) == set()


def test_must_move_is_who_the_fewest_edits_select():
    """Truth {A,B,C},{D} shown as {A,B},{C},{D}: only C must move (to join A and B)."""
    assert must_move(IDS, SHOWN, TRUTH) == {"C"}
    assert must_move(IDS, TRUTH, TRUTH) == set()
    assert must_move(IDS, None, TRUTH) == set() and must_move(IDS, SHOWN, None) == set()


def test_where_each_belongs_names_the_group_to_join():
    """The line names each mover's true mates in frame order, or says alone."""
    assert where_each_belongs(IDS, {"C"}, TRUTH) == "Fewest edits: C → with A, B"
    assert where_each_belongs(IDS, {"D", "A"}, (("B", "A"), ("C",), ("D",))) == "Fewest edits: A → with B; D → alone"
    assert where_each_belongs(IDS, set(), TRUTH) == ""


def test_the_legend_lists_groups_in_palette_order_then_the_marks():
    """Rows: each group by its palette colour and size, then alone, must move, head (body only with body
    angles), edges."""
    palette = {frozenset("DE"): 0, frozenset("ABC"): 3}
    rows = legend_rows((("A", "B", "C"), ("D", "E"), ("F",)), palette, has_body=False)
    assert [r.text for r in rows] == ["group of 2", "group of 3", "alone", "wrong group", "head", "affinity low / high"]
    assert rows[0].rgb == tuple(PALETTE[0]) and rows[1].rgb == tuple(PALETTE[3])
    assert rows[2].rgb == ALONE and rows[3].rgb == MISTAKE
    assert "body" in [r.text for r in legend_rows(None, {}, has_body=True)]


def scores_of(layer_groups: dict[str, list], references: list, calls: list):
    frames = [Frame(str(k), float(k), IDS, np.arange(8.0).reshape(4, 2), np.zeros(4)) for k in range(len(references))]
    version = [0]

    def groups(layer, frame):
        calls.append((layer, frame.key))
        return layer_groups[layer][int(frame.key)]

    scores = LayerScores(Dataset("t", frames), lambda f: references[int(f.key)], groups, lambda: version[0])
    return scores, version


def test_layer_scores_are_computed_once_until_the_labels_change():
    """Scores and the per-frame curve are cached by the labels' version; a new version recomputes."""
    calls: list = []
    references: list[Groups | None] = [TRUTH, TRUTH, None]
    scores, version = scores_of({"m": [TRUTH, SHOWN, SHOWN]}, references, calls)
    curve = scores.curve("m")
    assert curve[0] == 1.0 and curve[1] == 0.0 and np.isnan(curve[2])
    assert "All 2 labelled frames: T=1 F1 **0.500** (P 0.50, R 0.50)" in scores.text("m")
    before = len(calls)
    scores.curve("m")
    scores.text("m")
    assert len(calls) == before
    references[1] = SHOWN
    version[0] += 1
    assert scores.curve("m")[1] == 1.0 and "T=1 F1 **1.000**" in scores.text("m")


def test_layer_scores_say_when_frames_were_seen_in_training():
    """A layer that trained on some scored frames says so beside its score."""
    frames = [Frame(str(k), float(k), IDS, np.arange(8.0).reshape(4, 2), np.zeros(4)) for k in range(3)]
    scores = LayerScores(Dataset("t", frames), lambda f: TRUTH, lambda layer, f: TRUTH, lambda: 0,
                         trained_on=lambda layer, f: f.key != "0")
    assert "(2 of these frames were seen in training" in scores.text("m")


@pytest.mark.parametrize("module", ["app.logic.render", "app.logic.review", "app.logic.palette",
                                    "annotators.baselines"])
def test_importing_the_renderer_or_a_baseline_loads_neither_torch_nor_viser(module):
    """The figure code, the page's logic and the baselines start without the network or the page."""
    code = f"import sys, {module}; assert not {{'torch', 'viser'}} & set(sys.modules), sorted(sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr[-2000:]


def test_the_legend_names_each_group_by_the_id_the_exports_give_it():
    """A group that continues a reference group is named by its id with its size; a new one by its size."""
    palette = {frozenset("DE"): 0, frozenset("ABC"): 3}
    rows = legend_rows((("A", "B", "C"), ("D", "E"), ("F",)), palette, has_body=False,
                       group_ids={frozenset("ABC"): 7})
    assert [r.text for r in rows[:2]] == ["group of 2", "group 7: 3 people"]


def test_ids_in_a_dense_scene_neither_overlap_nor_hide_a_person():
    """SALSA-like density (18 people, some 0.5 m apart): every id sits clear of every other person's disc
    and of the other ids (ids about 0.3 m wide at the page's scale)."""
    from app.logic.palette import BODY_RADIUS, label_positions

    from helpers import scene

    for f in scene(18, 6, seed=4, density=1.2).frames:
        spots = label_positions(f.positions, f.angles[:, 0])
        to_people = np.linalg.norm(spots[:, None] - f.positions[None], axis=-1)
        to_people[np.arange(f.n), np.arange(f.n)] = np.inf  # one's own disc may be near
        between = np.linalg.norm(spots[:, None] - spots[None], axis=-1) + np.eye(f.n) * 9
        assert to_people.min() > BODY_RADIUS and between.min() > 0.25, (to_people.min(), between.min())


def test_the_timeline_is_numbered_in_round_steps():
    """The timeline's marks: the first and last frame and round steps between, readable at 1,145 frames."""
    from app.logic.timeline import timeline_ticks

    assert timeline_ticks(1, 1145) == [1, 200, 400, 600, 800, 1145]  # 1000 would touch 1145's label
    assert timeline_ticks(1, 320) == [1, 100, 200, 320] and timeline_ticks(1, 2) == [1, 2]
    assert timeline_ticks(1, 0) == []
    assert timeline_ticks(301, 360) == [301, 310, 320, 330, 340, 350, 360]  # a zoomed span: round steps within


def test_timeline_marks_leave_a_digit_between_their_labels():
    """However zoomed, no two marks' labels (centred, one digit wide per digit) come within a digit."""
    from app.logic.timeline import TRACK_DIGITS, timeline_ticks

    for first, last in ((1, 1145), (24404, 25404), (1, 50000), (99, 131), (1000, 1145), (1, 9)):
        ticks = timeline_ticks(first, last)
        for a, b in zip(ticks, ticks[1:]):
            assert (b - a) / (last - first) * TRACK_DIGITS >= (len(str(a)) + len(str(b))) / 2 + 1, (first, last, ticks)


def test_the_scale_bar_shows_a_round_length_of_a_readable_size():
    """Pixels per metre from the camera (exact top-down); the bar is 10 cm ... 100 m long and 50-160 px."""
    from app.page.overlays import bar_length, length_text, pixels_per_metre

    px = pixels_per_metre((0, 0, 10), (0, 0, 0), np.deg2rad(90), 800)  # 20 m of floor over 800 px
    assert px == pytest.approx(40.0)
    for px_per_m in (3.0, 40.0, 99.0, 150.0, 900.0):
        metres = bar_length(px_per_m)
        assert 50 <= metres * px_per_m <= 160, (px_per_m, metres)
    assert bar_length(40.0) == 2.0 and length_text(0.5) == "50 cm" and length_text(2.0) == "2 m"


def test_the_timeline_paints_each_frame_by_its_state_and_shades_doubt_by_value():
    """Equal doubts shade equally, no doubt shades nothing; a bin shows its most urgent state; runs of
    one colour are one stop of the gradient, which spans 0 to 100 %."""
    from app.logic.palette import STRIP
    from app.page.overlays import gradient, strip_colours

    states = ["reviewed", "unreviewed", "unreviewed", "disagrees", "carried", "unreviewed"]
    flat = strip_colours(states, [0.5] * 6, bins=6)
    assert flat[1] == flat[2] == flat[5] != STRIP["unreviewed"]
    assert strip_colours(states, [0.0] * 6, bins=6)[1] == STRIP["unreviewed"]
    assert strip_colours(states, None, bins=3) == [STRIP["unreviewed"], STRIP["disagrees"], STRIP["unreviewed"]]
    css = gradient(flat)
    assert css.count("rgb(") == 5 and "0.000%" in css and css.rstrip(")").endswith("100.000%")


def test_text_from_data_is_shown_as_written_in_markdown():
    """HTML and Markdown marks in an id are escaped, so the page shows the id, not markup."""
    from app.logic.text import plain

    assert plain("<i>p9</i>") == "&lt;i&gt;p9&lt;/i&gt;"
    assert plain("ID_*1*") == r"ID\_\*1\*" and plain("ann") == "ann"


def test_a_name_that_looks_like_a_link_is_never_one():
    """A URL, www. or an e-mail address shows as written with an invisible word joiner where a link would
    be found; a path keeps its dots."""
    from app.logic.text import JOINER, plain

    assert plain("https://x.org/a") == f"https:{JOINER}//x.org/a" and plain("WWW.x.org") == f"WWW{JOINER}.x.org"
    assert plain("a@b.c") == f"a{JOINER}@b.c" and plain("/tmp/ann.sqlite") == "/tmp/ann.sqlite"


def test_side_by_side_takes_the_layout_that_draws_the_views_larger():
    """A SALSA-wide floor on a 1366x768 laptop: the third view goes below the first (larger than a row
    of three); a narrow, deep floor on a wide screen keeps the paper's row."""
    from app.page.compare_panel import view_offsets

    laptop = view_offsets(6.0, 4.0, 1366 / 768)
    assert laptop == [(7.0, 0.0), (0.0, -5.0)]
    assert view_offsets(3.0, 8.0, 2560 / 1080) == [(4.0, 0.0), (8.0, 0.0)]


def test_a_long_timeline_sends_one_letter_per_bin_whatever_its_length():
    """100,000 frames make 600 bins: the page gets a bounded readout, each bin its most urgent state."""
    from app.page.overlays import PanelTimeline, binned

    states = ["reviewed"] * 100_000
    states[5_000] = "disagrees"
    per_bin = binned(states, None, PanelTimeline.MOST_BINS)
    assert len(per_bin) == 600 and per_bin[30] == ("disagrees", None) and per_bin[31] == ("reviewed", None)


def test_a_crowds_legend_shows_its_groups_by_id_so_that_the_first_rows_differ_in_colour():
    """With more groups than colours the legend lists groups by id, and its first rows show every colour;
    with few groups the strongest colours come first."""
    groups = tuple(tuple(f"P{k}-{i}" for i in range(2)) for k in range(3 * len(PALETTE)))
    index = {frozenset(g): k % len(PALETTE) for k, g in enumerate(groups)}
    ids = {frozenset(g): k for k, g in enumerate(groups)}
    rows = [r for r in legend_rows(groups, index, False, ids) if r.text.startswith("group")]
    assert len({r.rgb for r in rows[:len(PALETTE)]}) == len(PALETTE)
    few = groups[:3]
    rows = legend_rows(few, {frozenset(g): 2 - k for k, g in enumerate(few)}, False)
    assert [r.rgb for r in rows[:3]] == [tuple(int(v) for v in PALETTE[c]) for c in (0, 1, 2)]

"""The page at a laptop's 1366x768 in a real browser: what stays on screen when zooming, the panel's fit,
keys from the first moment and after typing, ranges by I and O."""

from __future__ import annotations

import re
import time

import pytest

from annotators.human.sqlite_file import saved_frames

from browser_support import browser_page, needs_browser, panel_tab, running, settled, wait_for
from helpers import found

pytestmark = [pytest.mark.browser, needs_browser]
DENSE = "synthetic:people=18,frames=40,seed=3"  # SALSA's crowd, small enough to load at once
LAPTOP = (1366, 768)


def frame_shown(page) -> int:
    return int(found(r"Frame (\d+) / ", page.locator(".dante-frame-info").inner_text()))


def frame_box(page):
    """The number box beside the Frame slider (the panel's first text or number box)."""
    return page.locator('input[inputmode="numeric"], input[type="text"]').first


def test_the_scale_bar_stays_put_and_re_measures_itself_when_zooming(tmp_path):
    """A wheel zoom leaves the scale bar where it was on screen; its length in pixels per metre grows."""
    with running("--dataset", DENSE, "--annotations", str(tmp_path / "a.sqlite")) as viewer:
        with browser_page(viewer.url, *LAPTOP) as page:
            bar = page.locator(".dante-scale-bar")

            def measured():  # None while the page swaps the bar for a new one
                box, metres = page.locator(".dante-scale-bar-line").bounding_box(), bar.get_attribute("data-metres")
                return (box, box["width"] / float(metres)) if box and metres else None

            before, px_per_m = wait_for(measured)
            canvas = page.locator("canvas").first.bounding_box()
            page.mouse.move(canvas["x"] + 400, canvas["y"] + 300)
            for _ in range(5):
                page.mouse.wheel(0, -300)
                time.sleep(0.2)
            after, _ = wait_for(lambda: (m := measured()) and m[1] > 1.5 * px_per_m and m, timeout=10)
            assert (after["x"], after["y"] + after["height"]) == (before["x"], before["y"] + before["height"])
            assert 50 <= after["width"] <= 160


def test_the_timeline_is_the_frame_slider_painted_with_the_frames_and_a_click_goes_there(tmp_path):
    """The Frame slider's track shows the frames' states, numbered; the pointer over it reads out the frame
    under it; a click at three quarters goes to frame ~30 of 40; zooming leaves it where it was."""
    with running("--dataset", DENSE, "--annotations", str(tmp_path / "a.sqlite")) as viewer:
        with browser_page(viewer.url, *LAPTOP) as page:
            track = page.locator(".mantine-Slider-track").first
            wait_for(lambda: "linear-gradient" in track.evaluate("t => getComputedStyle(t).backgroundImage"))
            marks = page.locator(".mantine-Slider-root").first.locator(".mantine-Slider-markLabel").all_inner_texts()
            assert marks[:3] == ["1", "10", "20"] and marks[-1] == "40"  # numbered like timeline_ticks(40)
            box = track.bounding_box()
            page.mouse.move(box["x"] + 0.22 * box["width"], box["y"] + box["height"] / 2, steps=3)
            readout = page.locator(".dante-timeline-readout")
            try:
                wait_for(lambda: readout.is_visible() and readout.inner_text().startswith("Frame 9 · not reviewed"))
            except AssertionError:
                raise AssertionError(readout.all_inner_texts()) from None
            page.mouse.click(box["x"] + 0.75 * box["width"], box["y"] + box["height"] / 2)
            wait_for(lambda: abs(frame_shown(page) - 30) <= 1)
            canvas = page.locator("canvas").first.bounding_box()
            page.mouse.move(canvas["x"] + 400, canvas["y"] + 300)
            before_zoom = page.locator("canvas").first.screenshot()
            page.mouse.wheel(0, -900)
            wait_for(lambda: page.locator("canvas").first.screenshot() != before_zoom)  # the view zoomed
            settled(page)
            assert track.bounding_box() == box


def test_at_1366x768_the_tabs_take_one_row_and_the_review_tools_need_no_scrolling(tmp_path):
    """Every tab on one row; the Keys list and the first plot in view without scrolling; the buttons stay
    where they were from frame to frame (the legend and the frame line keep their height)."""
    with running("--dataset", DENSE, "--annotations", str(tmp_path / "a.sqlite")) as viewer:
        with browser_page(viewer.url, *LAPTOP) as page:
            tabs = page.get_by_role("tab").all()
            assert len(tabs) >= 6 and len({round(t.bounding_box()["y"]) for t in tabs}) == 1
            assert page.get_by_text("Keys", exact=True).first.bounding_box()["y"] < LAPTOP[1]
            plot = page.get_by_text("T=1 F1 of the shown layer, frame by frame").bounding_box()
            assert plot["y"] + plot["height"] < LAPTOP[1]
            accept = page.get_by_role("button", name="Accept suggestion", exact=True)
            places = set()
            for k in range(6):
                places.add(round(accept.bounding_box()["y"]))
                page.keyboard.press("n")
                wait_for(lambda k=k: frame_shown(page) == k + 2)
            assert len(places) == 1, places


def test_keys_work_from_the_first_moment_and_enter_in_the_frame_box_gives_them_back(tmp_path):
    """N steps before anything is clicked; after typing 7 and Enter in the Frame box N steps to 8, and
    Ctrl+Z undoes the last action instead of the box's text."""
    ann = tmp_path / "a.sqlite"
    with running("--dataset", DENSE, "--annotations", str(ann)) as viewer:
        with browser_page(viewer.url, *LAPTOP) as page:
            page.keyboard.press("n")
            wait_for(lambda: frame_shown(page) == 2)
            page.keyboard.press("Enter")  # accept frame 2
            wait_for(lambda: len(saved_frames(ann)) == 1)
            box = frame_box(page)
            box.click()
            box.fill("7")
            page.keyboard.press("Enter")
            wait_for(lambda: frame_shown(page) == 7)
            assert page.evaluate("document.activeElement.tagName") == "BODY"
            page.keyboard.press("n")
            wait_for(lambda: frame_shown(page) == 8)
            page.keyboard.press("Control+z")
            wait_for(lambda: not saved_frames(ann))


def test_i_and_o_pick_a_range_that_one_action_accepts(tmp_path):
    """I at frame 2, O at frame 5: the range 2-5 appears with its buttons; Accept the range reviews four
    frames in one action; Esc forgets a range."""
    ann = tmp_path / "a.sqlite"
    with running("--dataset", DENSE, "--annotations", str(ann)) as viewer:
        with browser_page(viewer.url, *LAPTOP) as page:
            accept_range = page.get_by_role("button", name="Accept the range", exact=True)
            assert not accept_range.is_visible()
            page.keyboard.press("n")
            wait_for(lambda: frame_shown(page) == 2)
            page.keyboard.press("i")
            for frame in (3, 4, 5):
                page.keyboard.press("n")
                wait_for(lambda frame=frame: frame_shown(page) == frame)
            page.keyboard.press("o")
            page.get_by_text("Range: frames 2–5").wait_for(timeout=5000)
            accept_range.click()
            wait_for(lambda: len(saved_frames(ann)) == 4)
            wait_for(lambda: not accept_range.is_visible())
            page.keyboard.press("i")
            accept_range.wait_for(timeout=5000)
            page.keyboard.press("Escape")
            wait_for(lambda: not accept_range.is_visible())
            panel_tab(page, "Relabel")  # the tabs still answer after all that


def test_a_person_id_that_is_html_shows_as_written(tmp_path):
    """A CSV whose person id is an HTML tag shows that id as text when selected, not as markup (viser
    renders raw HTML inside Markdown: an `<img src=x onerror=...>` id drew an image)."""
    odd = "<i>p9</i>"
    rows = ["frame,id,x,y,theta,group"]
    for frame in range(3):
        for k, (x, y, theta) in enumerate([(0, 0, 0), (1, 0, 3.1416), (3, 3, 1.0)]):
            rows.append(f"{frame},{odd if k == 2 else f'p{k}'},{x},{y},{theta},{'a' if k < 2 else 'b'}")
    data = tmp_path / "people.csv"
    data.write_text("\n".join(rows) + "\n")
    with running("--dataset", str(data), "--annotations", str(tmp_path / "a.sqlite")) as viewer:
        with browser_page(viewer.url, *LAPTOP) as page:
            panel_tab(page, "Relabel")
            page.get_by_label("Select by id").click()
            page.get_by_role("option", name=odd).click()
            shown = page.locator("strong").filter(has_text="p9")
            shown.wait_for(timeout=5000)
            assert shown.inner_text() == odd and shown.locator("i").count() == 0


def test_ids_in_a_dense_scene_neither_touch_each_other_nor_cover_anyone(tmp_path):
    """18 people at 1.2 per square metre: the page with ids minus the page without them leaves 18 separate
    pieces of text (no two ids touch), none over a person's centre."""
    import cv2
    import numpy as np

    from dante import load_dataset

    from browser_support import extent, screenshot_rgb, top_down_pixel

    name = "synthetic:people=18,frames=6,seed=4,density=1.2"
    scene = load_dataset(name)
    with running("--dataset", name, "--annotations", str(tmp_path / "a.sqlite")) as viewer:
        with browser_page(viewer.url, *LAPTOP) as page:
            panel_tab(page, "Layers")
            settled(page)
            before_canvas = page.locator("canvas").first.screenshot()
            with_ids = screenshot_rgb(page.screenshot())
            page.get_by_label("Show ids").uncheck()
            wait_for(lambda: page.locator("canvas").first.screenshot() != before_canvas)
            settled(page)
            text = (np.abs(with_ids - screenshot_rgb(page.screenshot())).sum(-1) > 60).astype(np.uint8)
            text[:, page.get_by_role("tab").first.bounding_box()["x"] - 10:] = 0  # the panel's own change
            pieces = cv2.dilate(text, np.ones((3, 9), np.uint8))  # the letters of one id as one piece
            _, _, stats, _ = cv2.connectedComponentsWithStats(pieces)
            ids = [s for s in stats[1:] if s[4] > 20]
            assert len(ids) == 18, sorted(int(s[2]) for s in ids)
            lo, hi = extent(scene)
            for x, y in (top_down_pixel(page, p, lo, hi) for p in scene.frames[0].positions):
                assert not any(s[0] <= x <= s[0] + s[2] and s[1] <= y <= s[1] + s[3] for s in ids), (x, y)


def test_the_timeline_zooms_pans_and_its_readout_and_range_follow(tmp_path):
    """On a long recording, the wheel over the timeline zooms about the frame under the pointer (its marks,
    ends and readout in the zoomed frames), shift+wheel pans, shift+drag zooms to the frames dragged over,
    a double click shows all; a picked range's band follows; the readout stays in the window and viser's
    own value label never shows over it."""
    name = "synthetic:people=6,frames=2000,seed=8"
    with running("--dataset", name, "--annotations", str(tmp_path / "a.sqlite")) as viewer:
        with browser_page(viewer.url, *LAPTOP) as page:
            slider = page.get_by_role("slider").first
            marks = page.locator(".mantine-Slider-root").first.locator(".mantine-Slider-markLabel")
            ends = lambda: (int(slider.get_attribute("aria-valuemin")), int(slider.get_attribute("aria-valuemax")))  # noqa: E731
            wait_for(lambda: page.locator(".dante-timeline-data").count())
            assert ends() == (1, 2000)
            track = page.locator(".mantine-Slider-track").first
            box = track.bounding_box()
            y = box["y"] + box["height"] / 2
            page.mouse.move(box["x"] + 0.5 * box["width"], y)
            for k in range(3):
                page.mouse.wheel(0, -100)
                wait_for(lambda k=k: ends()[1] - ends()[0] + 1 <= 2000 / 2 ** (k + 1) + 1)
            first, last = ends()
            assert first > 1 and last < 2000 and first <= 1000 <= last  # about the frame under the pointer
            assert marks.first.inner_text() == str(first) and marks.last.inner_text() == str(last)
            page.mouse.move(box["x"] + 0.25 * box["width"], y)
            readout = page.locator(".dante-timeline-readout")
            wait_for(lambda: readout.is_visible())
            shown = int(found(r"^Frames? (\d+)", readout.inner_text()))
            assert abs(shown - (first + 0.25 * (last - first))) <= 3, (shown, first, last)
            page.mouse.move(box["x"] + box["width"] - 1, y)  # the readout at the right end stays in the window
            wait_for(lambda: readout.bounding_box()["x"] + readout.bounding_box()["width"] <= LAPTOP[0])
            assert not page.locator(".mantine-Slider-label").filter(has_text=re.compile(r"\d")).is_visible()
            page.keyboard.down("Shift")
            page.mouse.wheel(0, 100)
            page.keyboard.up("Shift")
            wait_for(lambda: ends()[0] > first)  # panned later, the same length
            assert ends()[1] - ends()[0] == last - first
            page.mouse.dblclick(box["x"] + 0.5 * box["width"], y)
            wait_for(lambda: ends() == (1, 2000))
            here = frame_shown(page)  # the double click's clicks went to a frame, as a click does
            page.keyboard.down("Shift")
            page.mouse.move(box["x"] + 0.4 * box["width"], y)
            page.mouse.down()
            page.mouse.move(box["x"] + 0.6 * box["width"], y, steps=4)
            page.mouse.up()
            page.keyboard.up("Shift")
            wait_for(lambda: ends() != (1, 2000))
            a, b = ends()
            assert abs(a - 800) <= 20 and abs(b - 1200) <= 20, (a, b)
            assert frame_shown(page) == here  # the drag zoomed the view, it did not move the frame


LAYOUT = """() => {
  const box = (s) => document.querySelector(s).getBoundingClientRect();
  const info = document.querySelector('.dante-frame-info'), fixes = document.querySelector('.dante-fixes');
  const items = [...document.querySelectorAll('.dante-legend > span')];
  const marks = [...document.querySelector('.mantine-Slider-root').querySelectorAll('.mantine-Slider-markLabel')]
    .map((m) => m.getBoundingClientRect()).sort((a, b) => a.left - b.left);
  return {infoClipped: info.scrollHeight > info.clientHeight + 1, fixesCut: fixes.scrollWidth > fixes.clientWidth + 1,
          itemsSplit: items.filter((s) => s.getClientRects().length > 1).length, items: items.length,
          legendIntoFixes: box('.dante-legend').bottom > box('.dante-fixes').top + 1,
          marksOverlap: marks.slice(1).filter((m, k) => m.left < marks[k].right).length, marks: marks.length};
}"""


def test_at_1366x768_with_a_dozen_groups_nothing_in_the_panel_is_cut_or_overlaps(tmp_path):
    """The frame readout fits its box, the fixes hint is whole, no legend item is split over two lines and
    the legend scrolls in its own box above the fixes line, and the timeline's numbers never overlap."""
    with running("--dataset", "synthetic:people=44,frames=1200,seed=5", "--annotations",
                 str(tmp_path / "a.sqlite")) as viewer:
        with browser_page(viewer.url, *LAPTOP) as page:
            wait_for(lambda: page.locator(".dante-legend > span").count() >= 12)
            layout = page.evaluate(LAYOUT)
            assert layout["items"] >= 12 and layout["marks"] >= 3, layout
            assert not (layout["infoClipped"] or layout["fixesCut"] or layout["legendIntoFixes"]), layout
            assert layout["itemsSplit"] == 0 and layout["marksOverlap"] == 0, layout

"""Regenerate the PNGs in screenshots/ from the real viewer in headless Debian chromium, and the figure
drawn without a browser by `dante render`.

    python screenshots/regenerate.py            # needs the Cocktail Party and SALSA data (DANTE_DATA_DIR)

Writes top-down.png (Cocktail Party coloured by DANTE, with its affinity edges), mistake.png (the next
frame where DANTE disagrees with the labels: the people who must move ringed, where each belongs said),
relabel.png (a selection about to join another group), 3d.png, compare.png (labels | GCFF | DANTE side
by side on the next frame where GCFF and DANTE disagree), review.png (SALSA after a few frames were
accepted: corrections carried forward, the timeline painted on the Frame slider) and render.png (`dante render`).
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))  # the page driver, beside the benchmarks

from annotators.human.labels import ProjectLabels  # noqa: E402
from dante import load_dataset  # noqa: E402

from _page_driver import (  # noqa: E402
    Viewer,
    browser_page,
    close_notifications,
    extent,
    panel_tab,
    script,
    top_down_pixel,
)

HERE = Path(__file__).resolve().parent

SIZE = (1366, 768)  # a laptop screen


def choose(page, label: str, option: str) -> None:
    """Pick an option of one of the panel's dropdowns."""
    page.get_by_label(label).first.click()
    page.get_by_role("option", name=option, exact=True).first.click()
    time.sleep(1.5)


def button(page, name: str, wait: float = 1.5) -> None:
    page.get_by_role("button", name=name, exact=True).first.click()
    time.sleep(wait)


def cocktail(tmp: Path) -> None:
    dataset = load_dataset("cocktail")
    lo, hi = extent(dataset)
    viewer = Viewer("--dataset", "cocktail", "--annotations", str(tmp / "cocktail.sqlite"))
    try:
        with browser_page(viewer.url, *SIZE) as page:
            panel_tab(page, "Layers")
            choose(page, "Colour by", "DANTE")
            panel_tab(page, "Review")
            page.get_by_text("All 320 labelled frames").wait_for(timeout=120000)
            time.sleep(2.0)
            close_notifications(page)
            page.screenshot(path=str(HERE / "top-down.png"))
            button(page, "Next mistake")
            page.screenshot(path=str(HERE / "mistake.png"))
            frame = dataset.frames[int(page.get_by_role("slider").first.get_attribute("aria-valuenow")) - 1]
            panel_tab(page, "Relabel")
            k = min(range(frame.n), key=lambda k: frame.positions[k, 0])
            page.mouse.click(*top_down_pixel(page, frame.positions[k], lo, hi))
            time.sleep(1.0)
            button(page, "Join group of next click")
            page.screenshot(path=str(HERE / "relabel.png"))
            button(page, "Clear selection")
            panel_tab(page, "Layers")
            button(page, "3D")
            time.sleep(1.0)
            page.screenshot(path=str(HERE / "3d.png"))
            button(page, "Top-down")
            panel_tab(page, "Compare")
            page.get_by_text("Side by side", exact=True).first.click()
            time.sleep(2.0)
            button(page, "Next frame where they disagree")
            page.screenshot(path=str(HERE / "compare.png"))
    finally:
        viewer.stop()


def salsa(tmp: Path) -> None:
    viewer = Viewer("--dataset", "salsa", "--annotations", str(tmp / "salsa.sqlite"))
    try:
        with browser_page(viewer.url, *SIZE) as page:
            for k in range(40):  # accept forty frames, one after another
                button(page, "Accept suggestion", 0.2)
                page.get_by_text(f"{k + 1} of 1145 frames reviewed").wait_for(timeout=30000)
                button(page, "Next frame", 0.2)
            button(page, "Previous frame")
            panel_tab(page, "Layers")
            choose(page, "Colour by", "DANTE")
            panel_tab(page, "Review")
            time.sleep(2.0)
            close_notifications(page)
            page.add_style_tag(content=".mantine-Notification-root{display:none !important}")  # the software-GL toast
            page.screenshot(path=str(HERE / "review.png"))
    finally:
        viewer.stop()


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        cocktail(Path(tmp))
        salsa(Path(tmp))
        empty = Path(tmp) / "render.sqlite"  # no corrections: the published labels
        ProjectLabels(empty, load_dataset("cocktail")).claim()
        subprocess.run([script("dante"), "render", "--dataset", "cocktail", "--frames", "40",
                        "--compare", "Labels,GCFF,DANTE", "--size", "640x500", "--out", str(HERE / "render.png"),
                        "--annotations", str(empty)], check=True)
    print("wrote", ", ".join(sorted(p.name for p in HERE.glob("*.png"))))


if __name__ == "__main__":
    main()

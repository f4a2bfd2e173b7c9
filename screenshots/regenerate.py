"""Regenerate the PNGs in screenshots/ from the real viewer in headless Debian chromium.

    python screenshots/regenerate.py            # needs the Cocktail Party data (DANTE_DATA_DIR)

Writes top-down.png (DANTE colours and affinity edges), 3d.png, relabel.png (a selection about to join
another group) and mistake.png (the next frame where DANTE disagrees with the labels, marked in red) and compare.png
(labels | GCFF | DANTE side by side on the next frame where GCFF and DANTE disagree).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

from dante import load_dataset  # noqa: E402

from browser_support import Viewer, browser_page, close_notifications, extent, top_down_pixel  # noqa: E402


def main() -> None:
    dataset = load_dataset("cocktail")
    lo, hi = extent(dataset)
    with tempfile.TemporaryDirectory() as tmp:
        viewer = Viewer("--dataset", "cocktail", "--annotations", str(Path(tmp) / "corrections.json"))
        try:
            with browser_page(viewer.url, 1400, 860) as page:
                def button(name):
                    page.get_by_role("button", name=name, exact=True).click()
                    time.sleep(1.5)

                page.get_by_text("All 320 labelled frames").wait_for(timeout=120000)
                time.sleep(3.0)
                close_notifications(page)
                page.screenshot(path=str(HERE / "top-down.png"))
                button("Next mistake")
                page.screenshot(path=str(HERE / "mistake.png"))
                frame = dataset.frames[int(page.get_by_role("slider").first.get_attribute("aria-valuenow"))]
                button("Top-down")
                k = min(range(frame.n), key=lambda k: frame.positions[k, 0])
                page.mouse.click(*top_down_pixel(page, frame.positions[k], lo, hi))
                time.sleep(1.0)
                button("Join group of next click")
                page.screenshot(path=str(HERE / "relabel.png"))
                button("Clear selection")
                button("3D")
                time.sleep(1.0)
                page.screenshot(path=str(HERE / "3d.png"))
                button("Top-down")
                page.get_by_text("Compare", exact=True).first.click()
                page.get_by_text("Side by side", exact=True).first.click()
                time.sleep(2.0)
                button("Next frame where they disagree")
                page.screenshot(path=str(HERE / "compare.png"))
        finally:
            viewer.stop()
    print("wrote", ", ".join(sorted(p.name for p in HERE.glob("*.png"))))


if __name__ == "__main__":
    main()

"""Many browser pages on one viewer: each steps and accepts on its own frames at once; how long from a key
press to the page's drawing, and that nothing is lost.

    python benchmarks/pages_load.py [--dataset salsa] [--pages 10] [--rounds 10] [--size 1366x768]

Runs `dante-viewer` on the dataset with a fresh project, opens `--pages` tabs of one headless Debian
chromium (software GL) at the window size, sends each tab to its own part of the recording (a click on
its timeline), then for each round presses N in every tab one after the other without waiting, and
then Enter in every tab the same way: all tabs act at once. For each press it measures, on that page's
clock, the time to the page's drawing of its answer (the frame readout showing the next frame, then
"reviewed", and a render of the canvas begun after that has ended). Prints the median, 95th percentile
and largest over all presses, per kind, and the machine; then stops the viewer and checks that the
project holds every frame accepted (each tab's frames reviewed, none missing).
"""

from __future__ import annotations

import argparse
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from annotators.human.labels import ProjectLabels
from dante import load_dataset
from dante.provenance import machine

from _page_driver import (
    READOUT_DRAWN,
    SHOWN,
    Viewer,
    arm,
    armed,
    browser,
    frame_other_than,
    open_page,
    reviewed_at,
    wait_until_idle,
)


def press_everywhere(pages, key: str, expect) -> list[float]:
    """`key` in every page, one after the other without waiting; then seconds from each press to its drawing
    (`expect(frame shown before)`: the readout the page must come to show)."""
    pressed = []
    for page in pages:
        arm(page, READOUT_DRAWN, expect(page.evaluate(SHOWN)))
        pressed.append(page.evaluate("performance.now()"))
        page.keyboard.press(key)
    answers = [armed(page) for page in pages]
    return [float("inf") if a is None else (a[1] - start) / 1000 for a, start in zip(answers, pressed)]  # inf: 30 s


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--dataset", default="salsa")
    p.add_argument("--pages", type=int, default=10)
    p.add_argument("--rounds", type=int, default=10, help="steps and accepts each page makes")
    p.add_argument("--size", default="1366x768", help="the browser window, WIDTHxHEIGHT")
    args = p.parse_args()
    width, height = (int(v) for v in args.size.split("x"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        dataset = load_dataset(args.dataset)
    print(f"machine: {machine()}; {args.pages} pages at {args.size} on one viewer of {args.dataset}, "
          f"{args.rounds} rounds of N then Enter in every page at once")
    times: dict[str, list[float]] = {"step (N) to drawn": [], "accept (Enter) to drawn": []}
    accepted: set[int] = set()
    with tempfile.TemporaryDirectory() as tmp:
        project = Path(tmp) / "pages.sqlite"
        viewer = Viewer("--dataset", args.dataset, "--annotations", str(project))
        try:
            with browser(width, height) as context:
                pages = [open_page(context, viewer.url, dpr=None) for _ in range(args.pages)]
                wait_until_idle(viewer.proc.pid)
                for k, page in enumerate(pages):  # each to its own part of the recording
                    track = page.locator(".mantine-Slider-track").first.bounding_box()
                    page.mouse.click(track["x"] + track["width"] * (k + 0.1) / args.pages,
                                     track["y"] + track["height"] / 2)
                time.sleep(1.0)
                for _ in range(args.rounds):
                    times["step (N) to drawn"] += press_everywhere(pages, "n", frame_other_than)
                    times["accept (Enter) to drawn"] += press_everywhere(pages, "Enter", reviewed_at)
                    accepted |= {page.evaluate(SHOWN) - 1 for page in pages}
        finally:
            viewer.stop()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            reviewed = set(ProjectLabels(project, dataset).reviewed_keys())
    for what, seconds in times.items():
        print(f"{what}: median {np.median(seconds):.2f} s, 95th percentile {np.percentile(seconds, 95):.2f} s, "
              f"largest {max(seconds):.2f} s over {len(seconds)} presses")
    missing = [i for i in sorted(accepted) if dataset.frames[i].key not in reviewed]
    print(f"frames accepted: {len(accepted)}; in the project after the viewer stopped: {len(accepted) - len(missing)}"
          f" ({'none lost' if not missing else f'{len(missing)} lost: frames {[i + 1 for i in missing[:10]]}'})")


if __name__ == "__main__":
    main()

"""Accept and play on SALSA in a real browser: frames drawn per second as the page shows them.

    python benchmarks/playback_rate.py [--dataset salsa] [--rate 12] [--sizes 800x500,960x600,1280x800] [--repeats 3]

Runs `dante-viewer --dataset salsa` (the data from DANTE_DATA_DIR or the cache), opens it in Debian's
headless chromium (software GL, as on the machines without a GPU), waits for the background warm-up to
finish, presses Accept and play at the given rate (playing on after the pauses the page makes at first),
and counts, with requestAnimationFrame in the page, each frame number it shows; prints the best two
seconds of steady playing per window size and repeat, and the machine. `--dpr auto` (the default) leaves
the canvas's resolution to the page, as a person gets it; `--dpr 1` pins it (the worst case).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from dante import load_dataset
from dante.provenance import machine

from _page_driver import COUNT_FRAMES, Viewer, browser_page, drawn_rate, wait_until_idle

HERE = Path(__file__).resolve().parent


def measure(url: str, pid: int, size: tuple[int, int], rate: float, frames: int, seconds: float = 20.0,
            dpr: str | None = None) -> float:
    with browser_page(url, *size, dpr=dpr) as page:
        page.get_by_text(f"Frame 1 / {frames}").wait_for(timeout=60000)
        wait_until_idle(pid)
        page.get_by_label("Accept and play rate (frames/s)").fill(f"{rate:g}")
        page.evaluate(COUNT_FRAMES.replace("1145", str(frames)))
        page.get_by_role("button", name="Accept and play", exact=True).click()
        deadline = time.time() + seconds
        while time.time() < deadline:
            play_on = page.get_by_role("button", name="Play on (P)", exact=True)
            if play_on.count():
                play_on.click()
                time.sleep(0.5)
            time.sleep(0.2)
        page.keyboard.press("Escape")  # stops it if it still plays (it may have reached the end meanwhile)
        return drawn_rate(page.evaluate("window.__shown"))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rate", type=float, default=12.0, help="the accept-and-play rate asked for (frames/s)")
    p.add_argument("--sizes", default="800x500,960x600,1280x800", help="browser windows, WIDTHxHEIGHT")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--dataset", default="salsa", help="what plays (SALSA from DANTE_DATA_DIR or the cache)")
    p.add_argument("--seconds", type=float, default=20.0, help="how long each run plays")
    p.add_argument("--dpr", default="auto", help="the canvas's device pixel ratio: 'auto' (the page's default: viser "
                                                  "lowers it to 0.75 while drawing is slow) or a number such as 1")
    args = p.parse_args()
    frames = len(load_dataset(args.dataset))
    print(f"machine: {machine()}; asked for {args.rate:g} frames/s; device pixel ratio {args.dpr}")
    for size in args.sizes.split(","):
        width, height = (int(v) for v in size.split("x"))
        rates = []
        for _ in range(args.repeats):
            with tempfile.TemporaryDirectory() as tmp:
                viewer = Viewer("--dataset", args.dataset, "--annotations", str(Path(tmp) / "play.sqlite"))
                try:
                    rates.append(measure(viewer.url, viewer.proc.pid, (width, height), args.rate, frames,
                                         args.seconds, None if args.dpr == "auto" else args.dpr))
                finally:
                    viewer.stop()
        print(f"{size}: {', '.join(f'{r:.1f}' for r in rates)} frames drawn per second (best 2 s of each run)")


if __name__ == "__main__":
    main()

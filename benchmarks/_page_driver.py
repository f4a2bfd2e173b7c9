"""The real `dante-viewer` in a subprocess and Debian chromium through playwright: what the browser tests,
the benchmarks and the screenshots drive the page with. Playwright is imported only when a browser starts
(it comes with the test extra)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np


def script(name: str) -> str:
    """The console script installed beside this interpreter (the venv's), else the one on PATH."""
    beside = Path(sys.executable).parent / name
    return str(beside) if beside.exists() else name


CHROMIUM = "/usr/bin/chromium"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]

class Viewer:
    """`dante-viewer ARGS` running until stopped; `url` once it serves (`urls`: every page's, once
    `pages` of them are printed)."""

    def __init__(self, *args: str, pages: int = 1):
        args = args if "--port" in args else (*args, "--port", "0")
        self.proc = subprocess.Popen([script("dante-viewer"), *args], stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True, bufsize=1)
        self.lines: list[str] = []
        self.urls: list[str] = []
        ready = threading.Event()

        def read():
            for line in self.proc.stdout or ():
                self.lines.append(line)
                m = re.search(r"at (http://\S+)$", line.strip())
                if m:
                    self.urls.append(m.group(1))
                    if len(self.urls) == pages:
                        ready.set()
            ready.set()

        threading.Thread(target=read, daemon=True).start()
        ready.wait(120)
        if not self.urls:
            self.stop()
            raise RuntimeError("dante-viewer did not start:\n" + "".join(self.lines))

    @property
    def url(self) -> str:
        """The first page's address."""
        return self.urls[0]

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()

    @property
    def output(self) -> str:
        return "".join(self.lines)


@contextmanager
def running(*args: str, pages: int = 1):
    """A `dante-viewer ARGS` for the duration of a with-block."""
    viewer = Viewer(*args, pages=pages)
    try:
        yield viewer
    finally:
        viewer.stop()


@contextmanager
def browser(width: int = 1280, height: int = 800):
    """Debian chromium with a fresh profile; yields the playwright browser context (tabs share it)."""
    from playwright.sync_api import sync_playwright

    profile = tempfile.mkdtemp(prefix="dante-chromium-")
    try:
        with sync_playwright() as p:
            context = p.chromium.launch_persistent_context(
                profile, executable_path=CHROMIUM, headless=True, args=FLAGS,
                viewport={"width": width, "height": height}, accept_downloads=True)
            try:
                yield context
            finally:
                context.close()
    finally:
        shutil.rmtree(profile, ignore_errors=True)


# The first frame's readout is in the panel: a dataset's "Frame 1 / N", a live page's "Frame 1 / live".
FIRST_FRAME_SHOWN = """() => document.querySelector('.dante-frame-info b')"""


def open_page(context, url: str, dpr: str | None = "1"):
    """A new tab on `url`, connected, with the scene drawn and the software-GL toast closed; its canvas at
    device pixel ratio `dpr` (None: viser's own, which lowers it while the page draws slowly)."""
    page = context.new_page()
    page.goto(url + (("&" if "?" in url else "/?") + f"fixedDpr={dpr}" if dpr else ""))
    page.wait_for_selector("canvas", timeout=30000)
    page.get_by_role("tab").first.wait_for(timeout=30000)  # the control panel's tabs are built
    page.wait_for_function(FIRST_FRAME_SHOWN, timeout=30000)
    close_notifications(page)
    settled(page)  # geometry fades in after the connection
    return page


def settled(page, timeout: float = 5.0, every: float = 0.25) -> bool:
    """Wait until two screenshots of the canvas `every` seconds apart are the same (the scene has stopped
    changing: faded in, redrawn); False where it still changes after `timeout` (a live source)."""
    canvas = page.locator("canvas").first
    end = time.time() + timeout
    last = canvas.screenshot()
    while time.time() < end:
        time.sleep(every)
        shot = canvas.screenshot()
        if shot == last:
            return True
        last = shot
    return False


def close_notifications(page) -> None:
    """Close the toasts (the client's 'Software WebGL rendering detected' among them)."""
    from playwright.sync_api import Error as PlaywrightError

    for button in page.locator(".mantine-Notification-root button").all():
        try:
            button.click(timeout=1000)
        except PlaywrightError:
            continue  # the toast closed itself meanwhile (or is closing): nothing left to click


@contextmanager
def browser_page(url: str, width: int = 1280, height: int = 800, dpr: str | None = "1"):
    """One tab of a fresh browser on `url` (`dpr` as open_page takes it)."""
    with browser(width, height) as context:
        yield open_page(context, url, dpr)


def top_down_pixel(page, point, lo, hi, z: float = 0.6):
    """Screen pixel of a point `z` metres above the floor in the viewer's top-down view of the box lo..hi
    (the scene's 1st-99th percentile box)."""
    from app.page.base import camera_pose

    box = page.locator("canvas").first.bounding_box()
    position, look_at, fov = camera_pose(np.asarray(lo), np.asarray(hi), "Top-down")
    half_v = np.tan(fov / 2)
    aspect = box["width"] / box["height"]
    distance = position[2] - z
    u = 0.5 + 0.5 * (point[0] - look_at[0]) / (distance * half_v * aspect)
    v = 0.5 - 0.5 * (point[1] - look_at[1]) / (distance * half_v)
    return box["x"] + u * box["width"], box["y"] + v * box["height"]


def panel_tab(page, name: str) -> None:
    """Open one tab of the control panel (Review, Relabel, Layers, ...)."""
    page.get_by_role("tab", name=name).first.click()


def extent(dataset):
    pts = np.concatenate([f.positions for f in dataset.frames])
    return np.percentile(pts, 1, axis=0), np.percentile(pts, 99, axis=0)


def screenshot_rgb(png: bytes) -> np.ndarray:
    """(H, W, 3) int RGB pixels of a screenshot."""
    import cv2

    image = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
    if image is None:
        raise ValueError("not a PNG the browser took")
    return image[..., ::-1].astype(int)


def coloured_pixels(png: bytes, colours) -> int:
    """How many pixels of a screenshot are within a small distance of one of `colours` (RGB)."""
    img = screenshot_rgb(png)
    near = np.zeros(img.shape[:2], bool)
    for c in colours:
        near |= np.abs(img - np.asarray(c)).sum(-1) < 60
    return int(near.sum())


def wait_for(predicate, timeout: float = 10.0, every: float = 0.1):
    """Poll until predicate() is truthy; returns its value or raises AssertionError."""
    end = time.time() + timeout
    while time.time() < end:
        value = predicate()
        if value:
            return value
        time.sleep(every)
    raise AssertionError("condition not met in time")


def wait_until_idle(pid: int, timeout: float = 120.0) -> None:
    """Until the process uses under a fifth of a core over a second (its background work is done)."""
    def cpu() -> float:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")

    deadline = time.time() + timeout
    while time.time() < deadline:
        before = cpu()
        time.sleep(1.0)
        if cpu() - before < 0.2:
            return


def drawn_rate(shown: list, window: float = 2000.0) -> float:
    """Frames drawn per second over the best `window` ms of playing forward: each frame number the page
    showed counts once (a frame it skipped was never drawn)."""
    best = 0.0
    for start, (t0, _) in enumerate(shown):
        inside = [(t, k) for t, k in shown[start:] if t - t0 <= window]
        frames = [k for _, k in inside]
        steady = all(b > a for a, b in zip(frames, frames[1:]))
        if len(inside) > 1 and steady and inside[-1][0] - t0 >= 0.9 * window:
            best = max(best, (len(inside) - 1) / ((inside[-1][0] - t0) / 1000))
    return best


COUNT_FRAMES = """() => {
  window.__shown = [];
  let last = null;
  const look = () => {
    const node = document.evaluate("//div[@class='dante-frame-info']/b", document, null,
                                   XPathResult.FIRST_ORDERED_NODE_TYPE, null).singleNodeValue;
    const m = node && node.textContent.match(/^Frame (\\d+) \\/ 1145/);
    if (m && m[1] !== last) { last = m[1]; window.__shown.push([performance.now(), +m[1]]); }
    requestAnimationFrame(look);
  };
  look();
}"""


# In the page: once the frame readout (its text) matches the regular expression `re`, the frame's number and
# when a render of the canvas that began after that had ended (app/page/overlays.py notes each render's start),
# on the page's clock (ms). A step to another frame: frame_other_than(k); an accept: reviewed_at(k).
READOUT_DRAWN = """(re) => new Promise((done) => {
  let seen = null;
  (function look() { const box = document.querySelector('.dante-frame-info');
    const text = box ? box.textContent : '', m = text.match(/^Frame (\\d+) \\//);
    if (!seen && m && new RegExp(re).test(text)) seen = [+m[1], performance.now()];
    if (seen && window.danteRenderStart > seen[1]) { setTimeout(() => done([seen[0], performance.now()]), 0); return; }
    requestAnimationFrame(look); })(); })"""
SHOWN = """() => +document.querySelector('.dante-frame-info b').textContent.match(/^Frame (\\d+) \\//)[1]"""


def frame_other_than(k: int) -> str:
    return rf"^Frame (?!{k} /)\d+ /"


def reviewed_at(k: int) -> str:
    return rf"^Frame {k} /.* · reviewed ·"


def arm(page, waiter: str, arg) -> None:
    """Start `waiter` (JavaScript: a function of one argument giving a promise, as READOUT_DRAWN) in the page
    now, before the input it waits on; `armed(page)` then gives what it resolved to."""
    page.evaluate(f"(a) => {{ window.__until = ({waiter})(a); }}", arg)


def armed(page, timeout: float = 30.0):
    """What the waiter `arm` started resolved to, or None where it did not within `timeout` seconds."""
    return page.evaluate("(ms) => Promise.race([window.__until, new Promise((r) => setTimeout(() => r(null), ms))])",
                         timeout * 1000)

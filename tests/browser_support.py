"""The browser tests' helpers: app/page/headless.py (the viewer in a subprocess, Debian chromium via
playwright), and the mark that skips them where chromium is not installed."""

from __future__ import annotations

from pathlib import Path

import pytest

from _page_driver import (  # noqa: F401  # re-exported for the tests
    CHROMIUM,
    COUNT_FRAMES,
    FIRST_FRAME_SHOWN,
    FLAGS,
    SHOWN,
    Viewer,
    browser,
    browser_page,
    close_notifications,
    coloured_pixels,
    drawn_rate,
    extent,
    open_page,
    panel_tab,
    running,
    screenshot_rgb,
    settled,
    top_down_pixel,
    wait_for,
    wait_until_idle,
)

needs_browser = pytest.mark.skipif(not Path(CHROMIUM).exists(), reason="Debian chromium is not installed")

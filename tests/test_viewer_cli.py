"""`dante-viewer` start-up: loopback by default, a warning for any other host, the next port when busy."""

from __future__ import annotations

import re
import socket
import urllib.request

from browser_support import running


def test_busy_port_is_reported_and_the_next_free_one_used(tmp_path):
    """A port held by someone else is named; the viewer serves on the next one and says which."""
    holder = socket.socket()
    holder.bind(("127.0.0.1", 0))
    holder.listen()
    busy = holder.getsockname()[1]
    try:
        with running("--dataset", "synthetic:people=4,frames=3", "--annotations", str(tmp_path / "a.json"),
                     "--port", str(busy)) as viewer:
            assert f"port {busy} is busy; using" in viewer.output
            port = int(re.search(r":(\d+)$", viewer.url).group(1))
            assert port != busy and viewer.url.startswith("http://127.0.0.1:")
            assert urllib.request.urlopen(viewer.url, timeout=10).status == 200
    finally:
        holder.close()


def test_another_host_only_when_asked_and_with_a_warning(tmp_path):
    """--host other than 127.0.0.1 serves there and warns that others can reach the page."""
    with running("--dataset", "synthetic:people=4,frames=3", "--annotations", str(tmp_path / "a.json"),
                 "--host", "127.0.0.2") as viewer:
        assert viewer.url.startswith("http://127.0.0.2:")
        assert "warning: serving on 127.0.0.2" in viewer.output

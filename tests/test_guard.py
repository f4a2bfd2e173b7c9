"""Only the viewer's own page may talk to it: the launch token and the Origin check, against a real
`dante-viewer` on loopback."""

from __future__ import annotations

import http.server
import threading
import urllib.error
import urllib.request
from urllib.parse import urlsplit

import pytest

from browser_support import browser_page, needs_browser, running, wait_for
from helpers import viser_socket

pytestmark = pytest.mark.slow  # starts the viewer in a subprocess
SCENE = "synthetic:people=4,frames=3"


@pytest.fixture(scope="module")
def viewer(tmp_path_factory):
    with running("--dataset", SCENE, "--annotations", str(tmp_path_factory.mktemp("g") / "a.sqlite")) as v:
        yield v


def token_of(viewer) -> str:
    return viewer.url.split("token=")[1]


def test_the_page_needs_the_printed_address_with_its_token_and_sets_no_cookie(viewer):
    """Without the token the page is 403; with it, 200, the page with its websocket script, and no cookie
    (a cookie would reach every port of the host)."""
    parts = urlsplit(viewer.url)
    with pytest.raises(urllib.error.HTTPError) as refused:
        urllib.request.urlopen(f"http://{parts.netloc}/", timeout=10)
    assert refused.value.code == 403
    with urllib.request.urlopen(viewer.url, timeout=10) as response:
        assert response.headers["Set-Cookie"] is None
        assert b'searchParams.set("websocket"' in response.read()


def test_a_websocket_from_another_origin_is_refused(viewer):
    """A page elsewhere (Origin http://evil.example) cannot connect, even with the token."""
    netloc = urlsplit(viewer.url).netloc
    with pytest.raises(Exception, match="403"):
        viser_socket(f"ws://{netloc}/?token={token_of(viewer)}", "http://evil.example")


def test_a_websocket_without_an_origin_is_refused(viewer):
    """A program that sends no Origin is refused, even with the token."""
    netloc = urlsplit(viewer.url).netloc
    with pytest.raises(Exception, match="403"):
        viser_socket(f"ws://{netloc}/?token={token_of(viewer)}")


def test_a_websocket_without_the_token_is_refused_and_with_it_connects(viewer):
    """The viewer's own origin without the token is refused; with it the handshake succeeds."""
    netloc = urlsplit(viewer.url).netloc
    with pytest.raises(Exception, match="403"):
        viser_socket(f"ws://{netloc}", f"http://{netloc}")
    with viser_socket(f"ws://{netloc}/?token={token_of(viewer)}", f"http://{netloc}") as ws:
        assert ws.response is not None and ws.response.status_code == 101  # switched protocols: let through


@pytest.mark.browser
@needs_browser
def test_another_port_of_the_host_never_receives_the_token(viewer):
    """With the page open and connected, a plain server on another port of 127.0.0.1 that the browser
    visits gets no cookie and no token."""
    seen: list[str] = []

    class Recorder(http.server.BaseHTTPRequestHandler):
        def do_GET(self):  # noqa: N802 (http.server's name)
            seen.append(f"{self.path} {self.headers.get('Cookie', '')}")
            self.send_response(200)
            self.end_headers()

        def log_message(self, *args):
            pass

    other = http.server.HTTPServer(("127.0.0.1", 0), Recorder)
    threading.Thread(target=other.serve_forever, daemon=True).start()
    try:
        with browser_page(viewer.url) as page:
            page.get_by_text("Frame 1 / 3").wait_for(timeout=30000)  # connected: the websocket took the token
            page.evaluate(f"fetch('http://127.0.0.1:{other.server_port}/probe', {{credentials: 'include', "
                          f"mode: 'no-cors'}})")
            wait_for(lambda: seen)
    finally:
        other.shutdown()
    assert token_of(viewer) not in seen[0] and "dante_viewer" not in seen[0], seen

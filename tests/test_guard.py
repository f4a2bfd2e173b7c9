"""Only the viewer's own page may talk to it: the launch token and the Origin check, against a real
`dante-viewer` on loopback."""

from __future__ import annotations

import urllib.error
import urllib.request
from urllib.parse import urlsplit

import pytest
from websockets.sync.client import connect

from browser_support import running

pytestmark = pytest.mark.slow  # starts the viewer in a subprocess
SCENE = "synthetic:people=4,frames=3"


@pytest.fixture(scope="module")
def viewer(tmp_path_factory):
    with running("--dataset", SCENE, "--annotations", str(tmp_path_factory.mktemp("g") / "a.sqlite")) as v:
        yield v


def page_cookie(url: str) -> str:
    with urllib.request.urlopen(url, timeout=10) as response:
        assert response.status == 200
        return response.headers["Set-Cookie"].split(";")[0]


def test_the_page_needs_the_printed_address_with_its_token(viewer):
    """Without the token the page is 403; with it, 200 and a cookie kept to this site."""
    parts = urlsplit(viewer.url)
    with pytest.raises(urllib.error.HTTPError) as refused:
        urllib.request.urlopen(f"http://{parts.netloc}/", timeout=10)
    assert refused.value.code == 403
    with urllib.request.urlopen(viewer.url, timeout=10) as response:
        assert "SameSite=Strict" in response.headers["Set-Cookie"] and "HttpOnly" in response.headers["Set-Cookie"]


def test_a_websocket_from_another_origin_is_refused(viewer):
    """A page elsewhere (Origin http://evil.example) cannot connect, even with the cookie."""
    netloc = urlsplit(viewer.url).netloc
    cookie = page_cookie(viewer.url)
    with pytest.raises(Exception, match="403"):
        connect(f"ws://{netloc}", origin="http://evil.example", additional_headers={"Cookie": cookie},
                subprotocols=["viser-v1"], open_timeout=10)


def test_a_websocket_without_the_token_is_refused_and_with_it_connects(viewer):
    """The viewer's own origin without the cookie is refused; with the cookie the handshake succeeds."""
    netloc = urlsplit(viewer.url).netloc
    with pytest.raises(Exception, match="403"):
        connect(f"ws://{netloc}", origin=f"http://{netloc}", subprotocols=["viser-v1"], open_timeout=10)
    with connect(f"ws://{netloc}", origin=f"http://{netloc}", additional_headers={"Cookie": page_cookie(viewer.url)},
                 subprotocols=["viser-v1"], open_timeout=10) as ws:
        assert ws.response.status_code == 101  # switched protocols: the guard let it through

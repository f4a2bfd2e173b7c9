"""Only the viewer's own page may talk to it: a per-launch token and an Origin check.

viser 1.1.1 serves its page and websocket with websockets' `serve` and checks neither the Origin nor
any secret, so any web page the user has open could connect to ws://127.0.0.1:PORT, read the scene
and make edits. While the server starts, `guarded_serve` wraps that `serve` so that every request
first passes `Guard.check`:

- the page only with the launch token in its address (?token=..., as printed);
- the websocket only with that token in its own address and an Origin that is this server itself.

No cookie carries the token: browsers send a cookie to every port of a host, so any other local
service the browser visits would receive it. Instead the page keeps it in its address: a script added
to the page's head names the websocket address, token included, in viser's own `websocket` parameter
before viser's client starts. A foreign page can read neither; its requests carry its own Origin (or,
outside a browser, none) and are refused with 403.
"""

from __future__ import annotations

import http
import secrets
from collections.abc import Callable
from contextlib import contextmanager
from urllib.parse import parse_qs, urlsplit

LOOPBACK_NAMES = ("127.0.0.1", "localhost", "[::1]")
WILDCARDS = ("0.0.0.0", "::", "")  # every interface of the machine


def own_names() -> set[str]:
    """This machine's names and addresses as a browser elsewhere may write them in the address bar."""
    import socket

    names = {socket.gethostname(), socket.getfqdn()}
    for name in list(names):
        try:
            names |= {str(info[4][0]) for info in socket.getaddrinfo(name, None)}
        except OSError:
            pass
    outbound = outbound_address()
    if outbound:
        names.add(outbound)
    return {f"[{n}]" if ":" in n else n for n in names if n}


def outbound_address() -> str | None:
    """The address other machines reach this one at (the interface of the default route; no packet is
    sent), or None without a network."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.connect(("192.0.2.1", 9))  # TEST-NET-1: never routed, only the route is looked up
            return s.getsockname()[0]
        except OSError:
            return None


def reachable_host(host: str) -> str:
    """The host to print in the page's address: a wildcard is no address a browser can open."""
    if host not in WILDCARDS:
        return host
    return outbound_address() or "127.0.0.1"


def kept_token(key: str) -> str:
    """The launch token of a page that serves `key` (a project and an annotator), kept in the user's data
    folder, readable by the user only, so that a restarted viewer keeps it and open tabs reconnect."""
    import os

    from dante.resources import keyed_user_file

    path = keyed_user_file("tokens", key, ".token")
    folder = path.parent
    try:
        token = path.read_text().strip()
        if len(token) >= 16:
            return token
    except OSError:
        pass
    token = secrets.token_urlsafe(18)
    try:
        folder.mkdir(parents=True, exist_ok=True, mode=0o700)
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "w") as f:
            f.write(token)
    except OSError:
        pass  # not kept: this launch's token still guards the page
    return token


class Guard:
    def __init__(self, host: str, port: int, token: str | None = None, allowed_origins=()):
        self.token = token or secrets.token_urlsafe(18)
        self.host, self.port = host, port
        self.allowed_origins = {o.rstrip("/") for o in allowed_origins}  # e.g. a proxy's https://viewer.lab
        # what the page tells the server (app/page/overlays.py's script): (tab key, what, frame, page time in ms)
        self.on_report: Callable[[str, str, int, float], None] | None = None
        self._own = own_names() if host in WILDCARDS else set()

    @property
    def origins(self) -> set[str]:
        names = set(LOOPBACK_NAMES) | {f"[{self.host}]" if ":" in self.host else self.host} | self._own
        return {f"http://{name}:{self.port}" for name in names} | self.allowed_origins

    def url(self, host: str) -> str:
        shown = f"[{host}]" if ":" in host else host
        return f"http://{shown}:{self.port}/?token={self.token}"

    def _token_ok(self, request) -> bool:
        given = parse_qs(urlsplit(request.path).query).get("token", [""])[0]
        return bool(given) and secrets.compare_digest(given, self.token)

    def refusal(self, request) -> str | None:
        """Why a request is refused; None lets it through."""
        if request.headers.get("Upgrade", "").lower() == "websocket":
            origin = request.headers.get("Origin")
            if origin is None:
                return "websocket without an Origin (only this viewer's page may connect)"
            if origin not in self.origins:
                return f"websocket from another origin ({origin})"
            if not self._token_ok(request):
                return "websocket without this viewer's token"
            return None
        if self._token_ok(request):
            return None
        return "this viewer needs its address with the token, as printed where dante-viewer started"

    def _report(self, request):
        """One report of the page's (token checked already): handed to `on_report`; 204 whatever it says
        (a malformed one is dropped: the page never waits for an answer)."""
        query = parse_qs(urlsplit(request.path).query)
        try:
            tab, kind = query["tab"][0], query["kind"][0]
            frame, at = int(query.get("frame", ["0"])[0]), float(query["at"][0])
        except (KeyError, ValueError, IndexError):
            return _no_content()
        if self.on_report is not None and tab.isalnum() and kind in ("drawn", "stop", *TIMELINE_REPORTS):
            self.on_report(tab, kind, frame, at)
        return _no_content()

    def check(self, connection, request, serve_files):
        """websockets' process_request: a 403 for what is refused, else what viser's own handler answers,
        the page with the script that gives its websocket the token."""
        from websockets.datastructures import Headers
        from websockets.http11 import Response

        why = self.refusal(request)
        if why is not None:
            body = f"403 Forbidden: {why}\n".encode()
            return Response(http.HTTPStatus.FORBIDDEN, "Forbidden",
                            Headers({"Content-Type": "text/plain; charset=utf-8", "Content-Length": str(len(body))}),
                            body)
        if urlsplit(request.path).path == REPORT_PATH:
            return self._report(request)
        response = serve_files(connection, request) if serve_files is not None else None
        if response is not None and response.headers.get("Content-Type", "").startswith("text/html"):
            with_script(response)
        return response


TIMELINE_REPORTS = ("zoom", "pan", "span", "whole")  # the page's gestures over the timeline (ViewerTab.on_timeline)
REPORT_PATH = "/dante/report"  # the page says which frame it drew and when, and when a stop key was pressed


def _no_content():
    from websockets.datastructures import Headers
    from websockets.http11 import Response

    return Response(http.HTTPStatus.NO_CONTENT, "No Content", Headers({"Cache-Control": "no-store"}), b"")


WEBSOCKET_SCRIPT = b"""<script>(() => {
  const here = new URL(location.href), token = here.searchParams.get("token");
  if (!token) return;
  let tab = sessionStorage.getItem("dante-tab");  /* this tab's own key: it survives a reload */
  if (!tab) {
    tab = Array.from(crypto.getRandomValues(new Uint8Array(9)), b => b.toString(16).padStart(2, "0")).join("");
    sessionStorage.setItem("dante-tab", tab);
  }
  const socket = new URL(location.pathname, location.href);
  socket.protocol = location.protocol === "https:" ? "wss:" : "ws:";
  socket.searchParams.set("token", token);
  socket.searchParams.set("tab", tab);
  here.searchParams.set("websocket", socket.href);
  history.replaceState(history.state, "", here.href);
})();</script>"""


def tab_key(server, client_id: int) -> str | None:
    """The key a browser tab keeps across reloads (WEBSOCKET_SCRIPT puts it in the websocket's address),
    for the client `client_id` of a viser server; None where it sent none. viser 1.1.1 keeps each client's
    websocket connection, request included, in its websocket server's `_live_connections`."""
    connections = getattr(getattr(server, "_websock_server", None), "_live_connections", {})
    connection = connections.get(client_id)
    request = getattr(connection, "request", None)
    if request is None:
        return None
    key = parse_qs(urlsplit(request.path).query).get("tab", [""])[0]
    return key if key.isalnum() and len(key) <= 64 else None


def with_script(response) -> None:
    """Put WEBSOCKET_SCRIPT first in the page's head (before viser's client reads its address), and the
    page's set-up of its canvas (app/page/overlays.py) before viser makes it."""
    import gzip

    from app.page.overlays import CANVAS_SCRIPT

    zipped = response.headers.get("Content-Encoding") == "gzip"
    page = gzip.decompress(response.body) if zipped else response.body
    page = page.replace(b"<head>", b"<head>" + WEBSOCKET_SCRIPT + CANVAS_SCRIPT, 1)
    response.body = gzip.compress(page) if zipped else page
    del response.headers["Content-Length"]  # websockets' Headers keeps every value set: replace, not add
    response.headers["Content-Length"] = str(len(response.body))
    response.headers["Cache-Control"] = "no-store"


@contextmanager
def guarded_serve(guard: Guard):
    """While a viser server starts inside this block, its websockets server checks every request with
    `guard` before viser's own handler sees it."""
    import websockets.asyncio.server as server

    original = server.serve

    def serve(handler, *args, process_request=None, **kwargs):
        return original(handler, *args, process_request=lambda c, r: guard.check(c, r, process_request), **kwargs)

    server.serve = serve  # type: ignore[misc,assignment]  # patched for the start, then put back
    try:
        yield
    finally:
        server.serve = original  # type: ignore[misc]

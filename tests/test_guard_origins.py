"""Which origins the page may be opened from: loopback, the host served on, every own address when
serving on all interfaces, and the origins the user names; never another site."""

from __future__ import annotations

from app.page.guard import Guard, outbound_address, own_names, reachable_host


class Upgrade:
    """A websocket handshake from `origin` (None: no Origin header), with the viewer's token."""

    def __init__(self, guard: Guard, origin: str | None):
        self.path = f"/?token={guard.token}"
        self.headers = {"Upgrade": "websocket"} | ({"Origin": origin} if origin is not None else {})


def test_serving_on_every_interface_accepts_the_machines_own_addresses():
    """--host 0.0.0.0: a page opened at this machine's address (or name) connects; another site does not."""
    guard = Guard("0.0.0.0", 8123)
    for name in own_names():
        assert guard.refusal(Upgrade(guard, f"http://{name}:8123")) is None, name
    assert guard.refusal(Upgrade(guard, "http://127.0.0.1:8123")) is None
    assert "another origin" in (guard.refusal(Upgrade(guard, "http://evil.example:8123")) or "")


def test_a_named_origin_is_accepted_and_nothing_else_widens():
    """--allowed-origin https://viewer.lab lets a proxy's page in; the loopback-only guard stays narrow."""
    guard = Guard("127.0.0.1", 8123, allowed_origins=["https://viewer.lab/"])
    assert guard.refusal(Upgrade(guard, "https://viewer.lab")) is None
    assert guard.refusal(Upgrade(guard, f"http://{outbound_address() or '192.0.2.7'}:8123")) is not None


def test_a_websocket_without_an_origin_is_refused_even_with_the_token():
    """A client that sends no Origin (a local program, not this viewer's page) cannot connect."""
    guard = Guard("127.0.0.1", 8123)
    assert "without an Origin" in (guard.refusal(Upgrade(guard, None)) or "")
    assert guard.refusal(Upgrade(guard, "http://127.0.0.1:8123")) is None


def test_the_printed_address_is_one_a_browser_can_open():
    """A wildcard host is printed as the machine's outbound address (or loopback), never 0.0.0.0."""
    assert reachable_host("0.0.0.0") not in ("0.0.0.0", "")
    assert reachable_host("192.0.2.2") == "192.0.2.2"

"""A page tab drawn into the server's shared scene, for the benchmarks that time the server's drawing
without a browser (app/page/base.py's Tab wants a client: this stands in for one)."""

from __future__ import annotations

from typing import cast

import viser


class NoCamera:
    """A camera nobody moves (no browser reports one)."""

    def on_update(self, _callback) -> None:
        pass


class ServerAsClient:
    """What a Tab uses of a viser ClientHandle, taken from the server itself (its scene and panel are the
    ones every browser tab shows); client id 0."""

    client_id = 0

    def __init__(self, server):
        self.server, self.gui, self.scene = server, server.gui, server.scene
        self.camera = NoCamera()

    @classmethod
    def of(cls, server) -> viser.ClientHandle:
        """One, typed as the client handle a Tab takes (it has what a Tab uses of one)."""
        return cast(viser.ClientHandle, cls(server))

    def atomic(self):
        return self.server.atomic()

    def add_notification(self, *args, **kwargs):
        return self.server.add_notification(*args, **kwargs) if hasattr(self.server, "add_notification") else None

    def send_file_download(self, *args, **kwargs):
        pass

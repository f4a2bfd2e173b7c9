"""Button icons read from one open zip. viser 1.1.1 opens its 1.9 MB zip of some 5,000 tabler icons again
for every icon it has not read yet, parsing the whole index each time (0.05-0.15 s per icon here; the
page's 18 icons cost 1 to 2 s of every launch). `share_icon_zip` has viser's GUI modules read them from
one zip opened once; a viser without those modules is left as it is."""

from __future__ import annotations

import functools
import threading
import zipfile

_lock = threading.Lock()


def share_icon_zip() -> None:
    try:
        from viser import _gui_api, _gui_handles, _icons
    except ImportError:
        return
    with _lock:
        if getattr(_gui_api.svg_from_icon, "shared_zip", False) or not hasattr(_icons, "ICONS_DIR"):
            return
        opened: list[zipfile.ZipFile] = []
        original = _icons.svg_from_icon

        @functools.cache
        def svg_from_icon(icon_name: str) -> str:
            with _lock:
                if not opened:
                    opened.append(zipfile.ZipFile(_icons.ICONS_DIR / "tabler-icons.zip"))
                try:
                    return opened[0].read(f"{icon_name}.svg").decode("utf-8")
                except KeyError:
                    return original(icon_name)  # viser's own answer for a name its zip lacks

        svg_from_icon.shared_zip = True  # type: ignore[attr-defined]
        for module in (_gui_api, _gui_handles):
            if hasattr(module, "svg_from_icon"):
                module.svg_from_icon = svg_from_icon  # type: ignore[attr-defined]

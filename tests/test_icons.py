"""The page's button icons come from one open zip (app/page/icons.py), the same text viser reads."""

from viser import _gui_api, _icons

from app.page.icons import share_icon_zip


def test_shared_icons_are_the_svgs_viser_reads_itself():
    """After share_icon_zip, viser's GUI module answers an icon with the very svg its own reader gives."""
    share_icon_zip()
    share_icon_zip()  # a second page changes nothing
    assert getattr(_gui_api.svg_from_icon, "shared_zip", False)
    for name in ("check", "player-play", "users"):
        assert _gui_api.svg_from_icon(name) == _icons.svg_from_icon(name)
        assert _gui_api.svg_from_icon(name).lstrip().startswith("<svg")

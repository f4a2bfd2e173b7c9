"""Text from data files and other users shown in the page's Markdown.

viser 1.1.1 renders raw HTML inside Markdown without sanitising it, so a person id such as
`<img src=x onerror=...>` in someone's CSV would run in the page (which holds the session's token).
Every such string passes through `plain` first. Its marks are backslashed, and an invisible word
joiner (U+2060) goes into each ``://``, ``www.`` and before each ``@``: the page's Markdown turns
``https://...``, ``www.x`` and ``a@b.c`` found in its text into links (escaping them does not stop it,
measured in chromium), and a name is never a link.
"""

from __future__ import annotations

import html
import re

MARKDOWN_SPECIAL = re.compile(r"([\\`*_\[\]{}()#+!|~>-])")
JOINER = "\u2060"  # a word joiner: shown as nothing, it breaks the patterns links are found by
LINK_MAKERS = re.compile(r"(:)(//)|(www)(\.)|()(@)", re.IGNORECASE)  # where a link would be found


def plain(text: object) -> str:
    """`text` shown as itself in Markdown: HTML escaped, Markdown's own marks backslashed, never a link."""
    escaped = MARKDOWN_SPECIAL.sub(r"\\\1", html.escape(str(text), quote=False))
    return LINK_MAKERS.sub(lambda m: JOINER.join(g for g in m.groups() if g is not None), escaped)

"""Text from data files and other users shown in the page's Markdown.

viser 1.1.1 renders raw HTML inside Markdown without sanitising it, so a person id such as
`<img src=x onerror=...>` in someone's CSV would run in the page (which holds the session's token).
Every such string passes through `plain` first. Its marks are backslashed, and so are ``:``, ``@`` and
``.``: GitHub-flavoured Markdown (the page's tables need it) turns ``https://...``, ``www.x`` and
``a@b.c`` in plain text into links, and a name is never a link.
"""

from __future__ import annotations

import html
import re

MARKDOWN_SPECIAL = re.compile(r"([\\`*_\[\]{}()#+!|~>:@.-])")


def plain(text: object) -> str:
    """`text` shown as itself in Markdown: HTML escaped, Markdown's own marks backslashed."""
    return MARKDOWN_SPECIAL.sub(r"\\\1", html.escape(str(text), quote=False))

"""Text from a results folder, a scenario or a plug-in, made inert before it reaches markup.

run.json, trace metadata and scenario files may come from anyone (a shared results folder), so none of
their strings is markup: :func:`markdown_text` for viser's Markdown panels (which render HTML too),
:func:`html_text` for HTML pages, :func:`safe_href` for a link's target, :func:`mpl_text` for
matplotlib labels (``$`` starts mathtext there).
"""

from __future__ import annotations

import html
import re

_MD_OR_HTML = re.compile(r"[\\`*_{}\[\]()#+\-.!|~<>&\"']")
_SAFE_SCHEME = re.compile(r"^(?:https?:|mailto:)", re.I)
_ANY_SCHEME = re.compile(r"^\s*[a-z][a-z0-9+.\-]*:", re.I)


def html_text(value) -> str:
    """``value`` as HTML text: ``<``, ``>``, ``&`` and both quotes escaped."""
    return html.escape(str(value), quote=True)


def markdown_text(value) -> str:
    """``value`` as literal text in Markdown that may contain HTML: each of ``< > & " '`` an HTML
    entity, every other Markdown punctuation mark backslash-escaped (one character at a time, so no
    escape touches an entity: ``'`` shows as ``'``, not ``&#x27;``), line breaks made spaces (no new
    block can start)."""
    text = " ".join(str(value).split())
    return _MD_OR_HTML.sub(lambda m: html_text(m.group()) if m.group() in "<>&\"'" else "\\" + m.group(), text)


def safe_href(href: str) -> str | None:
    """``href`` if it is a relative path or an http(s)/mailto address; None for any other scheme
    (``javascript:``, ``data:``, ``vbscript:``, ...)."""
    href = str(href).strip()
    if _ANY_SCHEME.match(href) and not _SAFE_SCHEME.match(href):
        return None
    return href


def mpl_text(value) -> str:
    """``value`` as a literal matplotlib label (``$`` escaped, so no mathtext is parsed)."""
    return str(value).replace("$", r"\$")

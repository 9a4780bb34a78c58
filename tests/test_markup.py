"""Strings from a results folder are text, never markup: escaped for viser's Markdown, HTML and matplotlib."""

import re

import pytest

from rcmbench.markup import html_text, markdown_text, mpl_text, safe_href
from rcmbench.report.document import Document, Paragraph, Table

PAYLOADS = [
    "<script>document.title='pwned'</script>",
    "<iframe srcdoc=\"<script>parent.document.title='pwned'</script>\"></iframe>",
    "<img src=x onerror=alert(1)>",
    "[click](javascript:alert(1))",
    "![x](javascript:alert(1))",
    "**bold** _it_ `code`\n# heading",
]


@pytest.mark.parametrize("payload", PAYLOADS)
def test_markdown_text_leaves_no_tag_link_or_block(payload):
    out = markdown_text(payload)
    assert "<" not in out and ">" not in out.replace("\\>", "")
    assert not re.search(r"(?<!\\)\[[^\]]*(?<!\\)\]\(", out)  # no live [text](target)
    assert "\n" not in out and "\\&" not in out  # no escape undoes an entity (it would show "&#x27;")
    assert re.sub(r"\\(.)", r"\1", out).replace("&lt;", "<").replace("&gt;", ">").replace("&quot;", '"') \
        .replace("&#x27;", "'").replace("&amp;", "&") == " ".join(payload.split())  # the same text, shown literally


def test_html_text_and_safe_href():
    assert html_text("<a href='x'>") == "&lt;a href=&#x27;x&#x27;&gt;"
    for bad in ("javascript:alert(1)", " JavaScript:alert(1)", "data:text/html,<script>", "vbscript:x"):
        assert safe_href(bad) is None, bad
    for good in ("case1/qp1/replay.html", "https://example.org/x", "figures/a.png"):
        assert safe_href(good) == good
    assert mpl_text("cost $x$") == r"cost \$x\$"


def test_the_report_html_keeps_no_javascript_link(tmp_path):
    doc = Document("t", [Paragraph("[replay](case1/qp1/replay.html) and [x](javascript:alert(1))"),
                         Table(["run"], [["<script>alert(1)</script>"]])])
    page = doc.html(tmp_path)
    assert '<a href="case1/qp1/replay.html">replay</a>' in page
    assert "javascript:" not in page.replace("[x](javascript:alert(1))", "")
    assert "<script>alert" not in page

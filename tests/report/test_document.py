"""The HTML report's tables: ids and numbers never wrap, long names wrap where they read, and a
table wider than the page scrolls in its own box (checked on the markup, and laid out in Chromium)."""

import re
from html.parser import HTMLParser

import pytest

from rcmbench.report.document import Document, Table, _breakable
from rcmbench.vfi_study import HEADER
from tests.viewer.conftest import have_browser  # noqa: F401 - the browser tests' fixture (installs or skips)

IDS = ["C1.1", "C1.2", "C3.1", "C4.4"]


def _document() -> Document:
    """A claims table as the report's (long text beside short ids) and the VFI table (15 columns)."""
    long = "features converged at T (each error <= half its initial value or within 2 px, 2 px, 1 mm, 3 deg) " * 2
    claims = Table(["id", "claim", "measured", "margin [%]", "pass"],
                   [[cid, long, long, "+1517.6", "PASS"] for cid in IDS], nowrap=(0, 3, 4))
    vfi = Table(HEADER, [[f"line_vfi_1p0_dt0.00{i}", "VFI (squared)", "1", "qp2", "0.001", "completed at 10.0 s", "12.393",
                          "12.39", "97", "17.35", "11.85", "11.13", "2.41", "0.9571", "0"] for i in range(3)])
    return Document("t").add(claims, vfi)


class _Cells(HTMLParser):
    """(enclosing div classes, td class, text) of every cell."""

    def __init__(self):
        super().__init__()
        self.divs, self.cells, self._td = [], [], None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "div":
            self.divs.append(a.get("class", ""))
        elif tag == "td":
            self._td = [tuple(self.divs), a.get("class", ""), ""]

    def handle_endtag(self, tag):
        if tag == "div":
            self.divs.pop()
        elif tag == "td":
            self.cells.append(tuple(self._td))
            self._td = None

    def handle_data(self, data):
        if self._td is not None:
            self._td[2] += data


def test_id_cells_do_not_wrap_and_every_table_is_in_a_scrolling_box(tmp_path):
    page = _document().html(tmp_path)
    style = re.search(r"<style>(.*)</style>", page, re.S).group(1)
    assert "td.nw{white-space:nowrap}" in style and ".wide{overflow-x:auto" in style
    assert "anywhere" not in style  # overflow-wrap:anywhere shrinks a column's minimum to one letter
    parser = _Cells()
    parser.feed(page)
    assert {c[2] for c in parser.cells if c[1] == "nw"} >= set(IDS) | {"+1517.6", "PASS"}
    assert all("wide" in c[0] for c in parser.cells)
    assert page.count("<div class='wide'><table") == 2 and page.count("<table class='dense'>") == 1  # the VFI table


def test_long_names_break_after_underscores_only_outside_tags():
    assert _breakable("line_vfi_1p0_dt0.001") == "line_<wbr>vfi_<wbr>1p0_<wbr>dt0.001"
    assert _breakable("peak d_pivot / r_max") == "peak d_pivot / r_max"  # short names stay whole
    link = '<a href="case1/rcm1_rcm_plane/replay.html">rcm1_rcm_plane</a>'
    assert _breakable(link) == '<a href="case1/rcm1_rcm_plane/replay.html">rcm1_<wbr>rcm_<wbr>plane</a>'


@pytest.fixture
def browser(have_browser):
    from rcmbench.viewer.browser import Chromium

    with Chromium(size=(1000, 900)) as c:
        yield c.driver


LAYOUT = """
const lines = el => { const r = document.createRange(); r.selectNodeContents(el);
  return new Set(Array.from(r.getClientRects()).map(q => Math.round(q.top))).size; };
const body = document.body.getBoundingClientRect();
return {
  nowrap_lines: Array.from(document.querySelectorAll('td.nw')).map(lines),
  number_lines: Array.from(document.querySelectorAll('td')).filter(td => /^[-+]?[0-9.]+$/.test(td.textContent)).map(lines),
  boxes_inside: Array.from(document.querySelectorAll('div.wide')).map(d => d.getBoundingClientRect().right <= body.right + 0.5),
  page_scrolls: document.documentElement.scrollWidth > window.innerWidth,
  vfi_fits: (d => d.scrollWidth <= d.clientWidth)(document.querySelectorAll('div.wide')[1]),
};
"""


def test_in_chromium_ids_stay_on_one_line_and_wide_tables_stay_in_their_box(tmp_path, browser):
    page = tmp_path / "report.html"
    page.write_text(_document().html(tmp_path))
    browser.get(page.as_uri())
    got = browser.execute_script(LAYOUT)
    assert got["nowrap_lines"] and set(got["nowrap_lines"]) == {1}, got  # "C1.1" on one line, not "C / 1. / 1"
    assert len(got["number_lines"]) > 30 and set(got["number_lines"]) == {1}, got  # "0.001", not "0." / "001"
    assert all(got["boxes_inside"]) and not got["page_scrolls"], got  # a wide table scrolls in its box, not the page
    assert got["vfi_fits"], got  # the 15 columns of the VFI study fit a 1000 px window, set dense

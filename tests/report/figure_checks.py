"""Helpers of the figure tests: the text a figure draws too small, figures caught instead of saved."""

import matplotlib

matplotlib.use("Agg")
from matplotlib.text import Text  # noqa: E402

from rcmbench.report.figures import FONT_PT  # noqa: E402


def small_texts(fig) -> list[tuple[str, float]]:
    """(text, size [pt]) of every visible, non-empty text of ``fig`` below FONT_PT, after drawing it
    (tick labels, legends, titles, notes, colour-bar labels, cell labels)."""
    fig.canvas.draw()
    return [(t.get_text(), t.get_fontsize()) for t in fig.findobj(Text)
            if t.get_visible() and t.get_text().strip() and t.get_fontsize() < FONT_PT]


def catch(monkeypatch, module: str) -> dict:
    """``module.save`` replaced by one that keeps each figure by its file name (and writes nothing)."""
    figs = {}
    monkeypatch.setattr(f"{module}.save", lambda fig, path: figs.setdefault(path.name, fig) and [])
    return figs


def drawn_text(t: Text) -> str:
    """The characters ``t`` draws, spaces left out: its string as plain text, or the glyphs mathtext
    sets when matplotlib parses it as math (a ``\\$`` outside ``$...$`` is drawn as ``$``)."""
    from matplotlib.mathtext import MathTextParser

    s, ismath = t._preprocess_math(t.get_text())
    if ismath is True:
        s = "".join(chr(g[2]) for g in MathTextParser("path").parse(s, prop=t.get_fontproperties()).glyphs)
    return "".join(s.split())


def texts_showing(fig, literal: str) -> list[Text]:
    """The visible texts of ``fig`` that draw ``literal`` character for character (after drawing
    the figure, which raises if any text is mathtext that does not parse)."""
    fig.canvas.draw()
    want = "".join(literal.split())
    return [t for t in fig.findobj(Text) if t.get_visible() and want in drawn_text(t)]

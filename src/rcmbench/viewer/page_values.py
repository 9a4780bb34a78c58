"""Values a page sends, checked before the playground or the replay uses them.

viser stores what a page (or any client of its WebSocket) sends as a control's value, cast to the
control's type but checked against neither its range nor its options: a slider may arrive as NaN,
a dropdown as a string it does not offer. Each check here gives the value to use, or raises
ValueError naming the control and what it allows; the caller shows the message and puts the
control back to the last value it accepted.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence

FOLDER_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}")


def number(label: str, value, lo: float | None = None, hi: float | None = None) -> float:
    """``value`` as a finite float (within [lo, hi] when given)."""
    allowed = "a finite number" + (f" from {lo:g} to {hi:g}" if lo is not None and hi is not None else "")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{label}: {value!r} is not a number; allowed: {allowed}") from None
    if not math.isfinite(x) or (lo is not None and x < lo) or (hi is not None and x > hi):
        raise ValueError(f"{label}: {value!r} refused; allowed: {allowed}")
    return x


def choice(label: str, value, options: Sequence[str]) -> str:
    """``value`` if it is one of ``options``."""
    if value not in tuple(options):
        raise ValueError(f"{label}: unknown value {value!r}; allowed: {', '.join(options)}")
    return value


def speed(label: str, value, options: Sequence[str]) -> float:
    """The factor of a speed option such as ``"2x"`` (one of ``options``)."""
    return number(label, choice(label, value, options).rstrip("x"), 0.0, math.inf)


def point(label: str, value) -> tuple[float, float, float]:
    """Three finite coordinates."""
    try:
        xyz = tuple(float(x) for x in value)
    except (TypeError, ValueError):
        xyz = ()
    if len(xyz) != 3 or not all(math.isfinite(x) for x in xyz):
        raise ValueError(f"{label}: {value!r} refused; allowed: three finite coordinates")
    return xyz


def folder_name(label: str, value) -> str:
    """A plain folder name: letters, digits, '.', '_' and '-', starting with a letter or digit
    (nothing that leaves the recordings' folder)."""
    text = str(value).strip()
    if not FOLDER_NAME.fullmatch(text):
        raise ValueError(f"{label}: {value!r} refused; allowed: 1-100 letters, digits, '.', '_' or '-', "
                         "starting with a letter or digit")
    return text

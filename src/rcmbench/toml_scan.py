"""A linear pre-scan of a TOML file's text: a hostile file is refused before it is parsed.

``tomllib`` keeps every prefix of a dotted key (``a.a.a...``), so a key of n parts costs it
O(n^2) time and memory (a 200 kB file of one dotted key took 6 GB), and nesting ``[[[...`` or
``{a = {a = ...`` costs a recursion level each. :func:`scan` strips the strings and comments in
one pass (each character looked at once) and then counts, on what is left: the longest dotted key
(parts), the deepest bracket nesting (``[`` and ``{``) and the key/value pairs (``=``). A file
that passes nests at most ``max_depth`` levels by either means, so the parse that follows is
cheap; the exact depth is checked after it.
"""

from __future__ import annotations

import re

_OPEN = re.compile(r'"""|\'\'\'|["\'#]')  # what starts a string or a comment
_IN_BASIC = re.compile(r'\\.|["\n]', re.DOTALL)  # inside "...": an escape, its end, or a line's end
_IN_ML_BASIC = re.compile(r'\\.|"""', re.DOTALL)
# a dotted key of more than n parts (bare, or a stripped string's quote, joined by dots): possessive,
# tried only where a part starts, and matching n + 1 parts only, so the search stays linear in time
# and memory (an open-ended repeat kept a mark per part: 14 MB for a key of 100 000 parts)
_CHAIN = r'(?<![A-Za-z0-9_"-])(?:[A-Za-z0-9_-]++|")(?:[ \t]*+\.[ \t]*+(?:[A-Za-z0-9_-]++|")){{{n}}}'


def _end(text: str, opener: str, at: int) -> int:
    """Where the string or comment opened by ``opener`` (ending at ``at``) ends (unterminated: at
    its line's end, or the text's for a multi-line string)."""
    n = len(text)
    if opener == "#":
        end = text.find("\n", at)
        return n if end < 0 else end
    if opener in ("'''", '"""'):
        if opener == "'''":
            end = text.find("'''", at)
            end = n if end < 0 else end + 3
        else:
            end = next((m.end() for m in _IN_ML_BASIC.finditer(text, at) if m.group(0) == '"""'), n)
        for _ in range(2):  # a closing delimiter may follow up to two quotes of the string's own
            if end < n and text[end] == opener[0]:
                end += 1
        return end
    if opener == "'":
        ends = [e for e in (text.find("'", at), text.find("\n", at)) if e >= 0]
        return min(ends) + 1 if ends else n
    for m in _IN_BASIC.finditer(text, at):
        if m.group(0) in ('"', "\n"):
            return m.end()
    return n


def strip(text: str) -> str:
    """``text`` with each string replaced by ``"`` (and the line breaks it held) and each comment
    removed: the keys, brackets and ``=`` of the file, on their lines."""
    out, pos = [], 0
    while (m := _OPEN.search(text, pos)) is not None:
        out.append(text[pos : m.start()])
        pos = _end(text, m.group(0), m.end())
        if m.group(0) != "#":
            out.append('"' + "\n" * text.count("\n", m.start(), pos))
    out.append(text[pos:])
    return "".join(out)


def deepest(bare: str) -> int:
    """The deepest nesting of ``[`` and ``{`` in stripped text (an array of tables' ``[[`` counts 2)."""
    depth = most = 0
    for c in re.findall(r"[\[\]{}]", bare):
        depth += 1 if c in "[{" else -1
        most = max(most, depth)
    return most


def scan(text: str, max_depth: int, max_keys: int) -> str | None:
    """Why ``text`` is refused before it is parsed (one line), or None: a dotted key of more than
    ``max_depth`` parts, nesting deeper than ``max_depth``, or more than ``max_keys`` key/value pairs."""
    bare = strip(text)
    chain = re.search(_CHAIN.format(n=max_depth), bare)
    if chain is not None:
        return (f"line {bare.count(chr(10), 0, chain.start()) + 1}: a dotted key of more than {max_depth} parts "
                f"(nested deeper than {max_depth} levels)")
    if deepest(bare) > max_depth:
        return f"brackets nested deeper than {max_depth} levels"
    keys = bare.count("=")
    if keys > max_keys:
        return f"{keys} key/value pairs; a scene, scenario, case or sweep file holds at most {max_keys}"
    return None

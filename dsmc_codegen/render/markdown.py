"""Markdown the tool writes (reports, simulation tables): one rule for escaping, so that a
bound like |e| <= 3 stays in its table cell and Ki*T does not start an emphasis."""

from __future__ import annotations

from typing import Iterable

_SPECIAL = str.maketrans({"|": "\\|", "*": "\\*"})  # an intraword _ is no emphasis in CommonMark


def text(value) -> str:
    """Any value as Markdown inline text, with the characters that would start a cell
    boundary or an emphasis escaped."""
    return str(value).translate(_SPECIAL)


def row(cells: Iterable) -> str:
    """One table row: every cell escaped (code spans, written as `...`, are kept as they are)."""
    out = []
    for c in cells:
        c = str(c)
        out.append(c.replace("|", "\\|") if c.startswith("`") and c.endswith("`") else text(c))
    return "| " + " | ".join(out) + " |"


def caption(value: str) -> str:
    return f"*{text(value)}*"

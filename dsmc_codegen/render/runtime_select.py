"""Which of the runtime's primitives a generated ``.c`` calls, for the compilers that emit every
static function they see (sdcc: all of ``dsmc_fixed.h`` is about 8 KB of STM8 flash in each
controller's object, used or not).

The header guards each primitive's definition by ``DSMC_SELECT``/``DSMC_USE_<name>``; a
generated fixed-point ``.c`` defines, under ``__SDCC``, ``DSMC_USE_`` for every primitive its
text calls and every one those call in turn (the header's own call graph, read from its text),
so nothing it needs is left out and the rest is never compiled. Every other compiler sees the
whole header, as before. Pure and deterministic: the names are sorted.
"""

from __future__ import annotations

import functools
import re

_DEFINITION = re.compile(r"static inline\s+.*?\b(dsmc_\w+)\s*\(.*\)\s*$")
_CALL = re.compile(r"\b(dsmc_\w+)\s*\(")
INCLUDE = '#include "dsmc_fixed.h"\n'


@functools.lru_cache(maxsize=4)
def call_graph(header: str) -> dict[str, frozenset[str]]:
    """Every primitive (and implementation helper) the header defines -> the header functions
    its body calls. A definition is a ``static inline`` line not ending in ``;`` whose body
    runs to the next line that is ``}`` alone, as the header writes every function."""
    lines = header.split("\n")
    graph: dict[str, set[str]] = {}
    i = 0
    while i < len(lines):
        m = _DEFINITION.match(lines[i])
        i += 1
        if m is None:
            continue
        body = []
        while i < len(lines) and lines[i] != "}":
            body.append(lines[i])
            i += 1
        graph.setdefault(m.group(1), set()).update(_CALL.findall("\n".join(body)))
    return {name: frozenset(calls & graph.keys() - {name}) for name, calls in graph.items()}


# how a template marks a branch sdcc never compiles (a shape for the other 8-bit compilers)
NOT_SDCC = "&& !defined(__SDCC)"


def sdcc_text(c_text: str) -> str:
    """The text of ``c_text`` sdcc may compile, for the calls in it: without the branches of an
    ``#if`` whose condition ends in ``&& !defined(__SDCC)`` (up to its ``#else``, ``#elif`` or
    ``#endif``; conditionals nested inside counted), which is all a template writes of that
    kind, and without that ``#if``'s own lines. Everything else is kept as it is."""
    out, depth, skip, drop_endif = [], 0, None, set()  # skip: the depth of the branch left out
    for line in c_text.split("\n"):
        s = line.strip()
        if s.startswith("#if"):
            depth += 1
            if skip is None and s.endswith(NOT_SDCC):
                skip = depth
                drop_endif.add(depth)
                continue
        elif s.startswith(("#else", "#elif")) and skip == depth:
            skip = None
            if s.startswith("#else"):
                continue
            line = line.replace("#elif", "#if", 1)  # the rest of the chain, as its own conditional
            drop_endif.discard(depth)
        elif s.startswith("#endif"):
            depth -= 1
            if depth + 1 in drop_endif:
                drop_endif.discard(depth + 1)
                if skip == depth + 1:
                    skip = None
                continue
        if skip is None:
            out.append(line)
    return "\n".join(out)


def used_primitives(c_text: str, header: str) -> list[str]:
    """The header functions sdcc's view of ``c_text`` (:func:`sdcc_text`) calls, with everything
    they call, sorted. That text is read whole, every other ``#if`` branch and macro body
    included, so a call in any branch sdcc may take is kept."""
    graph = call_graph(header)
    todo = [name for name in _CALL.findall(sdcc_text(c_text)) if name in graph]
    seen: set[str] = set()
    while todo:
        name = todo.pop()
        if name not in seen:
            seen.add(name)
            todo.extend(graph[name])
    return sorted(seen)


def select_primitives(c_text: str, header: str) -> str:
    """``c_text`` with the selection before its ``#include "dsmc_fixed.h"``."""
    if c_text.count(INCLUDE) != 1:  # pragma: no cover - every fixed-point template includes it once
        raise ValueError("a fixed-point .c includes dsmc_fixed.h exactly once")
    names = used_primitives(c_text, header)
    block = ("/* sdcc compiles every static function it sees and keeps it: only the runtime's\n"
             " * primitives this file calls are defined (see dsmc_fixed.h). */\n"
             "#ifdef __SDCC\n#define DSMC_SELECT 1\n"
             + "".join(f"#define DSMC_USE_{name} 1\n" for name in names) + "#endif\n")
    return c_text.replace(INCLUDE, block + INCLUDE, 1)

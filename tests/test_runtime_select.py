"""The runtime's primitives a generated .c selects for sdcc (DSMC_SELECT, DSMC_USE_<name>):
sdcc compiles every static function it sees and its linker keeps them, about 8 KB of STM8
flash a controller; the generated fixed-point .c defines, under __SDCC only, the primitives it
calls and those they call, and the header defines only those there."""

from __future__ import annotations

import re

import pytest

from dsmc_codegen.api import Design, Options, generate
from dsmc_codegen.render.runtime_select import call_graph, sdcc_text, used_primitives

from conftest import REPO, have, write

HEADER = (REPO / "c_runtime" / "dsmc_fixed.h").read_text(encoding="utf-8")


def selection(c_text: str) -> list[str]:
    block = re.search(r"#ifdef __SDCC\n#define DSMC_SELECT 1\n(.*?)#endif\n#include \"dsmc_fixed.h\"\n", c_text, re.S)
    assert block, "no selection before the include"
    return re.findall(r"^#define DSMC_USE_(\w+) 1$", block.group(1), re.M)


def test_every_definition_is_guarded_by_its_own_name():
    """Each static inline definition of the header (the AVR asm helpers aside: only avr-gcc
    sees them) is inside #if !defined(DSMC_SELECT) || defined(DSMC_USE_<its name>), closed
    right after its body: a primitive added without its guard, or under another's, fails."""
    lines = HEADER.split("\n")
    guarded = 0
    for i, line in enumerate(lines):
        m = re.match(r"static inline\s+.*?\b(dsmc_\w+)\s*\(.*\)\s*$", line)
        if m is None:
            continue
        name = m.group(1)
        j = i - 1
        if lines[j].rstrip().endswith("*/"):
            while "/*" not in lines[j]:
                j -= 1
            j -= 1
        assert lines[j] == f"#if !defined(DSMC_SELECT) || defined(DSMC_USE_{name})", (name, lines[j])
        end = lines.index("}", i)
        assert lines[end + 1] == "#endif", name
        guarded += 1
    assert guarded == len(call_graph(HEADER)) >= 60


@pytest.mark.parametrize("kw", [dict(), dict(format="q31"), dict(law="zoh", T=1e-4), dict(controller="pid"),
                                dict(T=2e-5)])
def test_the_selection_is_what_the_file_calls_and_what_that_calls(kw):
    """Sorted, closed under the header's calls (a primitive reached only through another is
    there: dsmc_impl_ushr_u32 through the 32-bit shifts), and nothing the file does not reach
    (the default q15 file takes no 64-bit primitive)."""
    default = not kw
    kw = dict(kw)
    T = kw.pop("T", None)
    c = next(t for n, t in generate(Design(T=T) if T else Design(), Options(kw.pop("format", "q15"), **kw))
             .files.items() if n.endswith(".c"))
    names = selection(c)
    assert names == sorted(names) == used_primitives(c, HEADER)
    graph = call_graph(HEADER)
    assert all(callee in names for name in names for callee in graph[name])
    called = set(re.findall(r"\b(dsmc_\w+)\s*\(", c.replace("".join(f"#define DSMC_USE_{n} 1\n" for n in names), "")))
    assert set(names) == {n for n in called if n in graph} | {c2 for n in names for c2 in graph[n]}
    if default:
        assert "dsmc_impl_ushr_u32" in names and "dsmc_impl_ushr_u32" not in called
        assert not [n for n in names if "64" in n]
        assert len(names) < len(graph) / 2


def test_a_branch_sdcc_never_compiles_selects_nothing():
    """A branch under `#if ... && !defined(__SDCC)` (the ZOH law's 8-bit shape, which sdcc does
    not take) is not read for the selection, its #else is, and so is every other #if's text;
    nested conditionals and #elif chains keep their structure."""
    text = ("a();\n#if DSMC_8BIT_SHAPE && !defined(__SDCC)\nx();\n#if Q\ny();\n#endif\n#else\nz();\n#endif\n"
            "#if DSMC_8BIT_SHAPE\nk();\n#endif\n#if A && !defined(__SDCC)\np();\n#elif B\nq();\n#else\nr();\n"
            "#endif\nend();")
    assert sdcc_text(text) == "a();\nz();\n#if DSMC_8BIT_SHAPE\nk();\n#endif\n#if B\nq();\n#else\nr();\n#endif\nend();"
    assert sdcc_text("a();\n#if X\nb();\n#endif") == "a();\n#if X\nb();\n#endif"
    c = generate(Design(T=4e-3), Options("q15", law="zoh")).files["dsmc.c"]
    assert "dsmc_ob_mac_i16" in used_primitives(c.replace("&& !defined(__SDCC)", ""), HEADER)
    assert "dsmc_ob_mac_i16" not in used_primitives(c, HEADER) and selection(c) == used_primitives(c, HEADER)


def test_float_files_select_nothing():
    files = generate(Design(), Options("f32")).files
    assert "DSMC_SELECT" not in files["dsmc.c"] and "dsmc_fixed.h" not in files


@pytest.mark.slow
def test_sdcc_needs_every_selected_primitive(tmp_path):
    """The selection is not vacuous: without one primitive the default file calls only
    through another (dsmc_impl_ushr_u32), sdcc does not compile it clean; with the selection it
    does (tests/test_first_use.py compiles every fixed-point kind)."""
    from dsmc_codegen.prove.pil import PilError
    from dsmc_codegen.prove.pil.runner import compile_code
    if not have("sdcc"):
        pytest.skip("sdcc not installed (CI installs it)")
    files = dict(generate(Design(), Options("q15")).files)
    line = "#define DSMC_USE_dsmc_impl_ushr_u32 1\n"
    assert files["dsmc.c"].count(line) == 1
    files["dsmc.c"] = files["dsmc.c"].replace(line, "")
    d = write(files, tmp_path / "g")
    try:
        said = compile_code("stm8", d)
    except PilError as e:
        said = str(e)
    assert "dsmc_impl_ushr_u32" in said, said

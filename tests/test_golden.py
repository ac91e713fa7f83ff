"""Golden files for the default configuration: any change to the generated C is a
visible diff in review. Regenerate deliberately with DSMC_REGEN_GOLDEN=1.

The controller files are stored as they are and compared byte for byte. The runtime
headers, copied verbatim from c_runtime/ into every file set, are not stored again: the
golden directory keeps one ``runtime.sha256`` (``sha256  filename`` lines, as
``sha256sum`` writes them) and their digests are compared instead."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import pytest

from dsmc_codegen.api import Options, emit
from dsmc_codegen.contract import RUNTIME_FILES_FIXED, RUNTIME_FILES_FLOAT
from dsmc_codegen.design.model import Design
from dsmc_codegen.fixed.formats import parse_format

GOLDEN = Path(__file__).parent / "golden"
RUNTIME_HEADERS = frozenset(RUNTIME_FILES_FIXED) | frozenset(RUNTIME_FILES_FLOAT)
DIGESTS = "runtime.sha256"


def digest_lines(files: dict[str, str]) -> str:
    """The ``sha256  filename`` lines of the runtime headers among `files`, by name."""
    return "".join(f"{hashlib.sha256(text.encode('utf-8')).hexdigest()}  {name}\n"
                   for name, text in sorted(files.items()) if name in RUNTIME_HEADERS)


def golden_view(files: dict[str, str]) -> dict[str, str]:
    """What a golden directory holds for an emitted file set: every file but the runtime
    headers as it is, and the digests of the runtime headers."""
    view = {name: text for name, text in files.items() if name not in RUNTIME_HEADERS}
    view[DIGESTS] = digest_lines(files)
    return view


def golden_mismatches(files: dict[str, str], stored: dict[str, str]) -> list[str]:
    """Where an emitted file set and the stored golden files (name -> text) disagree."""
    want = golden_view(files)
    out = [f"{name}: emitted, not in the golden files" for name in sorted(want.keys() - stored.keys())]
    out += [f"{name}: in the golden files, not emitted" for name in sorted(stored.keys() - want.keys())]
    for name in sorted((want.keys() & stored.keys()) - {DIGESTS}):
        if want[name] != stored[name]:
            out.append(f"{name}: differs from the golden copy")
    got_sums = dict(reversed(line.split("  ", 1)) for line in want[DIGESTS].splitlines())
    stored_sums = dict(reversed(line.split("  ", 1)) for line in stored.get(DIGESTS, "").splitlines())
    for name in sorted(got_sums.keys() | stored_sums.keys()):
        if got_sums.get(name) != stored_sums.get(name):
            out.append(f"{name}: sha256 {got_sums.get(name)} emitted, {stored_sums.get(name)} in {DIGESTS}")
    return out


def read_golden(where: Path) -> dict[str, str]:
    return {p.name: p.read_text() for p in where.iterdir()}


@pytest.mark.parametrize("fmt", ["q15", "f32"])
def test_default_configuration_matches_golden(fmt):
    files = emit(Design(), Options(parse_format(fmt)))
    assert files.keys() & RUNTIME_HEADERS, "no runtime header emitted"
    where = GOLDEN / f"default_{fmt}"
    if os.environ.get("DSMC_REGEN_GOLDEN"):
        where.mkdir(parents=True, exist_ok=True)
        view = golden_view(files)
        for p in where.iterdir():
            if p.name not in view:
                p.unlink()
        for name, text in view.items():
            (where / name).write_text(text)
    assert golden_mismatches(files, read_golden(where)) == [], f"see tests/golden/default_{fmt}/"


def test_golden_check_catches_changes():
    """A changed runtime header, a changed or extra controller file and a missing one all fail."""
    files = emit(Design(), Options(parse_format("q15")))
    stored = read_golden(GOLDEN / "default_q15")
    assert golden_mismatches(files, stored) == []
    runtime = dict(files, **{"dsmc_fixed.h": files["dsmc_fixed.h"].replace("Contract:", "Contract -", 1)})
    assert [m.split(":")[0] for m in golden_mismatches(runtime, stored)] == ["dsmc_fixed.h"]
    controller = dict(files, **{"dsmc.c": files["dsmc.c"] + "\n"})
    assert golden_mismatches(controller, stored) == ["dsmc.c: differs from the golden copy"]
    extra = dict(files, **{"dsmc_extra.h": ""})
    assert golden_mismatches(extra, stored) == ["dsmc_extra.h: emitted, not in the golden files"]
    missing = {name: text for name, text in files.items() if name != "dsmc_runtime.h"}
    assert [m.split(":")[0] for m in golden_mismatches(missing, stored)] == ["dsmc_runtime.h"]


def _tables(markdown_text: str) -> list[list[int]]:
    """Cells per row of every table, as a CommonMark (GFM tables) parser reads them."""
    from markdown_it import MarkdownIt

    tokens = MarkdownIt("commonmark").enable("table").parse(markdown_text)
    tables, rows, cells = [], None, 0
    for t in tokens:
        if t.type == "table_open":
            rows = []
        elif t.type == "tr_open":
            cells = 0
        elif t.type in ("th_open", "td_open"):
            cells += 1
        elif t.type == "tr_close":
            rows.append(cells)
        elif t.type == "table_close":
            tables.append(rows)
    return tables


def test_markdown_the_tool_writes_parses_as_intended(tmp_path):
    """Every table row of the report and of the simulation's tables has its header's cell
    count (a |e| bound or a max|e| in a cell used to split it), and a caption with Ki*T
    stays one emphasis."""
    from dsmc_codegen.render import markdown as md
    from dsmc_codegen.sim import study as S

    report = emit(Design(), Options(parse_format("q15")))["dsmc_report.md"]
    rows = [("Recovery time (to 1.1 x own pre-disturbance max|e|) [s] (DSMC #2/PID #2)", 0.1, 0.2, 50.0),
            ("Settling time (5 %) [s]", 0.35, 0.0, 100.0)]
    texts = [report, S.table_markdown(rows, "PID: generated C (Ki*T, Kd per sample); |x| <= 64"),
             "| h1 | h2 | h3 |\n|---|---|---|\n" + md.row(("a|b", "`c|d`", "Ki*T"))]
    for text in texts:
        tables = _tables(text)
        assert tables, text[:200]
        for table in tables:
            assert len(set(table)) == 1, (table, text[:300])
    from markdown_it import MarkdownIt
    html = MarkdownIt("commonmark").render(md.caption("PID (Ki*T sum(e), e = xd - x)"))
    assert html.count("<em>") == 1 and "Ki*T" in html


def test_a_template_changed_on_disk_is_compiled_again(monkeypatch):
    """The process keeps one Jinja environment, so each template is compiled once; a template
    whose text changed since is compiled again, not served stale."""
    from dsmc_codegen.render import c_text

    env = c_text.environment()
    assert c_text.environment() is env
    before = env.get_template("pid_float.c.j2")
    assert env.get_template("pid_float.c.j2") is before
    original = c_text.read_template
    monkeypatch.setattr(c_text, "read_template", lambda name: "changed {{ 1 + 1 }}" if name == "pid_float.c.j2"
                        else original(name))
    assert env.get_template("pid_float.c.j2").render() == "changed 2"
    monkeypatch.undo()
    again = env.get_template("pid_float.c.j2")
    assert again is not before and env.get_template("pid_float.c.j2") is again
    assert env.loader.get_source(env, "pid_float.c.j2")[0] == original("pid_float.c.j2")

"""The documentation holds: every shell, Python and C block of the README and of the site's
pages (docs/) runs, every warning id the code can print has its troubleshooting entry (and every
entry an id), the error table names every fixed *where* the code raises, the Python API page
lists the package's ``__all__``, and the README stays the short front door.

A block runs in a folder that looks like a clone of the repository (its top-level entries linked
in), one folder per page, the page's blocks in order, so that a block may use what an earlier one
wrote (``generated/``). An HTML comment on the line before a fence tells this test about the block:

- ``<!-- docs-test: skip REASON -->``: an illustration, or a command this test cannot run (the
  reason is required, and said in the test's output);
- ``<!-- docs-test: needs TOOL ... -->``: skipped with that reason when a tool is not on PATH;
- ``<!-- docs-test: include DIR -->``: a C block compiles against DIR (default ``generated``).

Shell blocks run under ``bash -euo pipefail`` with the test's Python environment first on PATH;
Python blocks in a fresh interpreter; C blocks compile (``-c``) with the generated files' own
strict flags. Other fences (text, toml, cmake, verilog) are shown output or fragments: TOML is
parsed, the rest is not run.
"""

from __future__ import annotations

import ast
import os
import re
import shutil
import subprocess
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

import pytest
from markdown_it import MarkdownIt

from dsmc_codegen.errors import WARNING_IDS

from conftest import REPO, run_cli

PAGES = [REPO / "README.md", *sorted((REPO / "docs").rglob("*.md"))]
SHELL, PYTHON, C = ("sh", "bash", "shell"), ("python", "py"), ("c",)
NOT_RUN = ("text", "toml", "cmake", "verilog", "")
MARK = re.compile(r"<!--\s*docs-test:\s*(skip|needs|include)\b\s*(.*?)\s*-->", re.S)
# the README's two set-up commands: each is what another test or CI runs in an installed
# environment (test_packaging installs the wheel and runs dsmc-codegen; .ci/run runs the suite)
STRICT_CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wdouble-promotion", "-Wshadow",
                 "-Werror")


@dataclass
class Block:
    page: Path
    line: int
    lang: str
    text: str
    mark: str | None = None  # skip / needs / include
    arg: str = ""


def blocks(page: Path) -> list[Block]:
    tokens = MarkdownIt().parse(page.read_text(encoding="utf-8"))
    out = []
    for i, tok in enumerate(tokens):
        if tok.type != "fence":
            continue
        b = Block(page, tok.map[0] + 1, tok.info.strip().split(" ")[0].lower(), tok.content)
        prev = tokens[i - 1] if i else None
        if prev is not None and prev.type == "html_block" and prev.map[1] == tok.map[0]:
            m = MARK.search(prev.content)
            if m:
                b.mark, b.arg = m.group(1), m.group(2)
        out.append(b)
    return out


def _id(page: Path) -> str:
    return str(page.relative_to(REPO))


def _clone_like(where: Path) -> Path:
    """A folder whose top-level entries are the repository's (linked), as a clone is."""
    where.mkdir(parents=True, exist_ok=True)
    for entry in REPO.iterdir():
        if entry.name in (".git", "generated", "site", "build", "dist", ".venv", ".ci-venv", "__pycache__") \
                or entry.name.endswith(".egg-info"):
            continue
        (where / entry.name).symlink_to(entry)
    return where


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    env.pop("PYTHONPATH", None)
    env["NO_MKDOCS_2_WARNING"] = "1"
    return env


def _compiler() -> str:
    from dsmc_codegen.prove.build import compiler
    return compiler()


def _run(block: Block, work: Path) -> None:
    where = f"{_id(block.page)}:{block.line}"
    if block.lang in SHELL:
        cmd = ["bash", "-euo", "pipefail", "-c", block.text]
    elif block.lang in PYTHON:
        cmd = [sys.executable, "-c", block.text]
    elif block.lang in C:
        include = work / (block.arg or "generated")
        if not (include / "dsmc.h").is_file():  # the page generated nothing yet: the default files
            made = run_cli("--out", include, "--no-verify", "-q")  # no block of the page: not as a process
            assert made.returncode == 0, made.stderr
        src = work / f"block_{block.line}.c"
        src.write_text(block.text, encoding="utf-8")
        cmd = [_compiler(), *STRICT_CFLAGS, "-I", str(include), "-c", str(src), "-o", str(src.with_suffix(".o"))]
    elif block.lang == "toml":
        tomllib.loads(block.text)
        return
    else:
        return
    r = subprocess.run(cmd, cwd=work, capture_output=True, text=True, env=_env(), timeout=900)
    assert r.returncode == 0, f"{where}: the {block.lang} block exits {r.returncode}\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"


@pytest.mark.slow
@pytest.mark.parametrize("page", PAGES, ids=_id)
def test_every_block_runs(page, tmp_path):
    work = _clone_like(tmp_path / "clone")
    skipped = []
    for block in blocks(page):
        if block.mark == "skip":
            skipped.append(f"line {block.line}: {block.arg}")
            continue
        if block.mark == "needs":
            missing = [t for t in block.arg.split() if not (shutil.which(t) or (t == "mkdocs" and _has_mkdocs()))]
            if missing:
                skipped.append(f"line {block.line}: needs {', '.join(missing)}")
                continue
        _run(block, work)
    if skipped:
        print(f"{_id(page)}: not run: " + "; ".join(skipped))
    # The README's `mkdocs build --strict -d site` is the suite's build of the site (a test of
    # its own built the same site again, 2.5 s): it wrote the page the hooks fill with the CLI
    # reference.
    if page.name == "README.md" and (work / "site").is_dir():
        assert (work / "site" / "reference" / "cli" / "index.html").is_file()


def _has_mkdocs() -> bool:
    import importlib.util
    return importlib.util.find_spec("mkdocs") is not None


def test_every_block_is_of_a_known_kind_and_every_mark_is_sound():
    """A fence is run or is one of the kinds that are shown only; a skip says why; a mark
    precedes a block that runs (a skip on a text block would hide nothing)."""
    for page in PAGES:
        for b in blocks(page):
            where = f"{_id(page)}:{b.line}"
            assert b.lang in SHELL + PYTHON + C + NOT_RUN, f"{where}: fence {b.lang!r} is neither run nor shown"
            if b.mark == "skip":
                assert len(b.arg) > 20, f"{where}: a skipped block says why"
            if b.mark:
                assert b.lang in SHELL + PYTHON + C, f"{where}: a docs-test mark on a {b.lang or 'plain'} block"
            if b.mark == "include":
                assert b.lang in C, f"{where}: include is for C blocks"
    text = "".join(p.read_text(encoding="utf-8") for p in PAGES)
    assert len(re.findall(r"docs-test:", text)) == len(MARK.findall(text)), "a docs-test mark this test does not know"
    # sparingly: the README's two set-up commands and the install line of the site
    assert sum(b.mark == "skip" for p in PAGES for b in blocks(p)) <= 5


def test_the_readme_is_the_front_door():
    text = (REPO / "README.md").read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 200
    for heading in ("## Install and first run", "## Tests", "## Quick start", "--law zoh", "## Documentation"):
        assert heading in text
    # the two set-up commands, exactly
    assert ("python3 -m venv .venv && . .venv/bin/activate && pip install . && dsmc-codegen --out generated"
            in text)
    assert ("python3 -m venv .venv && . .venv/bin/activate && pip install '.[test]' && python -m pytest -n 2"
            in text)


def test_user_docs_cite_no_issue_and_keep_no_log():
    for page in PAGES:
        if page.name in ("architecture.md",):  # for contributors: it names the repository's files
            continue
        text = page.read_text(encoding="utf-8")
        assert not re.search(r"\bissues? \d+|\(#\d+\)|\bi\d\d\b", text), page
        assert "Measured and not kept" not in text and "measured and not kept" not in text, page


# -- warnings: every id the code can print, and its entry -------------------------------------------------------


def _ids_in_code() -> set[str]:
    """The first argument of every ``tag_warning(...)`` call: a string, or a choice of two."""
    found = set()

    def strings(node) -> list[str]:
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            return [node.value]
        if isinstance(node, ast.IfExp):
            return strings(node.body) + strings(node.orelse)
        raise AssertionError(f"a warning id that is not a literal: {ast.dump(node)}")

    for p in (REPO / "dsmc_codegen").rglob("*.py"):
        for n in ast.walk(ast.parse(p.read_text(encoding="utf-8"))):
            if isinstance(n, ast.Call) and getattr(n.func, "id", None) == "tag_warning" and n.args:
                found |= set(strings(n.args[0]))
    return found


def _documented_ids() -> list[str]:
    text = (REPO / "docs" / "troubleshooting.md").read_text(encoding="utf-8")
    section = text[text.index("## Warnings"):text.index("## Errors")]
    return re.findall(r"^### (\S+)\s*$", section, re.M)


def test_every_warning_id_has_its_entry_and_every_entry_an_id():
    in_code, documented = _ids_in_code(), _documented_ids()
    assert in_code == set(WARNING_IDS), (in_code ^ set(WARNING_IDS))  # the table is what the code uses
    assert len(documented) == len(set(documented))
    assert set(documented) == set(WARNING_IDS), (set(documented) ^ set(WARNING_IDS))
    for wid in WARNING_IDS:
        assert re.fullmatch(r"[a-z0-9]+(-[a-z0-9]+)+", wid), wid
    # each entry opens with the line as the tool prints it, ending with that entry's id
    text = (REPO / "docs" / "troubleshooting.md").read_text(encoding="utf-8")
    for wid in documented:
        entry = text[text.index(f"### {wid}\n"):]
        example = re.search(r"`([^`]+)`", entry).group(1)
        assert " ".join(example.split()).endswith(f"[{wid}]"), (wid, example)


def test_warning_lines_end_with_their_id():
    import warnings as w

    import dsmc_codegen as dc
    from dsmc_codegen.errors import warning_id

    for design, kw, wid, topic in ((dc.Design(T=1e-3), {}, "stability-unstable", "stability"),
                                   (dc.Design(T=4.0), {"format": "f32"}, "sampling-period", "sampling"),
                                   (dc.Design(), {"format": "q7"}, "quantisation-qsd-band", "quantisation")):
        with w.catch_warnings(record=True) as got:
            w.simplefilter("always")
            gen = dc.generate(design, **kw)
        lines = [str(x.message) for x in got if issubclass(x.category, dc.DsmcWarning)]
        assert lines == gen.warnings()
        mine = [s for s in lines if warning_id(s) == wid]
        assert mine and mine[0].startswith(f"{topic}: ") and mine[0].endswith(f" [{wid}]"), lines


# -- errors: the table of *where* ----------------------------------------------------------------------------

_ERRORS = {"DsmcError", "ConfigError", "RepresentationError", "BuildError", "VerificationError"}
# wheres built apart from the raise: the refusal of an implausible design (its text made by the kind)
# and the configuration reader's "{where}: ..." (the TOML key or flag itself, e.g. limits.u_max)
_BUILT_ELSEWHERE = {"plausibility", "<section>.<key>"}


def _wheres_in_code() -> set[str]:
    out = set()
    for p in (REPO / "dsmc_codegen").rglob("*.py"):
        for n in ast.walk(ast.parse(p.read_text(encoding="utf-8"))):
            if not (isinstance(n, ast.Raise) and isinstance(n.exc, ast.Call) and isinstance(n.exc.func, ast.Name)
                    and n.exc.func.id in _ERRORS and n.exc.args):
                continue
            a = n.exc.args[0]
            if isinstance(a, ast.Constant) and isinstance(a.value, str):
                lead = a.value
            elif isinstance(a, ast.JoinedStr):
                lead = "".join(v.value if isinstance(v, ast.Constant) else "{}" for v in a.values)
            else:
                continue
            where = lead.split(":")[0] if ":" in lead else ""
            if where and where != "{}" and not (where.startswith("{}") and " " in where) and len(where) < 40:
                out.add(where)
    return out


def _documented_wheres() -> set[str]:
    text = (REPO / "docs" / "troubleshooting.md").read_text(encoding="utf-8")
    table = text[text.index("| where | class | about |"):]
    out = set()
    for row in table.splitlines()[2:]:
        if not row.startswith("|"):
            break
        out |= set(re.findall(r"`([^`]+)`", row.split("|")[1]))
    return out


def test_the_error_table_names_every_where_and_only_those():
    code, docs = _wheres_in_code(), _documented_wheres()
    as_pattern = {w: re.compile(re.escape(w).replace(re.escape("{}"), "<[^>]+>")) for w in code}
    undocumented = [w for w, pat in as_pattern.items() if not any(pat.fullmatch(d) for d in docs)]
    assert not undocumented, f"wheres the code raises that docs/troubleshooting.md lacks: {sorted(undocumented)}"
    stale = [d for d in docs if d not in _BUILT_ELSEWHERE and not any(pat.fullmatch(d) for pat in as_pattern.values())]
    assert not stale, f"wheres docs/troubleshooting.md names that the code no longer raises: {sorted(stale)}"


# -- the API page and the CLI reference (the site's build: the README's block) ------------------------------


def test_the_api_page_lists_the_package():
    import dsmc_codegen

    text = (REPO / "docs" / "reference" / "api.md").read_text(encoding="utf-8")
    listed = set(re.findall(r"^::: dsmc_codegen\.(\w+)$", text, re.M))
    assert set(dsmc_codegen.__all__) <= listed, set(dsmc_codegen.__all__) - listed


def test_the_cli_reference_is_made_from_the_parsers():
    sys.path.insert(0, str(REPO))
    try:
        import mkdocs_hooks
    finally:
        sys.path.remove(str(REPO))
    from dsmc_codegen.cli.main import _parser

    text = mkdocs_hooks.cli_reference()
    top = _parser()
    for name, sub in (("", top), *top.subcommands.items()):
        for action in sub._actions:
            for opt in action.option_strings:
                assert f"`{opt}`" in text, (name, opt)
    assert "<!-- cli-reference -->" in (REPO / "docs" / "reference" / "cli.md").read_text(encoding="utf-8")

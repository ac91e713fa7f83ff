"""File sets all or nothing across interrupted writes (issue 15, item 4).

Every controller file carries the inputs digest; every ``.c`` refuses to compile against a
header of another digest, and ``verify DIR`` refuses a mixed set. The writer writes every
temporary first, then renames; a failure removes its temporaries, and the next run removes
the ones a killed run left and completes the set. The kill is real here: a child process
whose ``os.replace`` calls ``os._exit`` after the first rename (no cleanup can run)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import dsmc_codegen as dc
from dsmc_codegen.cli import main
from dsmc_codegen.cli import writer
from dsmc_codegen.contract import TEMP_NAME, carried_digest, inputs_digest

from conftest import have

pytestmark = pytest.mark.slow  # kills writers mid-write, many times

CASES = [("dsmc", "q15"), ("dsmc", "f32"), ("pid", "q15"), ("pid", "f32")]
CC = [cc for cc in ("gcc", "clang") if have(cc)]
STRICT = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wundef", "-Werror", "-ffreestanding")


def fmt_flags(fmt: str) -> list[str]:
    return ["--float", fmt] if fmt.startswith("f") else ["--fixed", fmt]


def gen(out: Path, controller: str, fmt: str, *extra: str) -> list[str]:
    return ["--no-verify", "-q", "--out", str(out), "--controller", controller, *fmt_flags(fmt), *extra]


def temporaries(d: Path) -> list[str]:
    return sorted(p.name for p in d.iterdir() if p.name.startswith("."))


def compile_c(d: Path, prefix: str, cc: str) -> subprocess.CompletedProcess:
    return subprocess.run([cc, *STRICT, "-c", str(d / f"{prefix}.c"), "-o", str(d / f"{prefix}.o")],
                          capture_output=True, text=True)


def digests(d: Path, prefix: str) -> dict[str, str | None]:
    return {p.name: carried_digest(p.read_text()) for p in sorted(d.iterdir())
            if p.is_file() and p.name.startswith(prefix) and p.suffix in (".c", ".h", ".md", ".json")
            and not p.name.startswith("dsmc_runtime") and not p.name.startswith("dsmc_fixed")}


KILL_AFTER_FIRST_RENAME = """
import os, sys
from dsmc_codegen.cli import main

real = os.replace
calls = []
def replace(src, dst):
    if calls:
        os._exit(9)  # killed: no finally, no cleanup
    calls.append(dst)
    real(src, dst)
os.replace = replace
sys.exit(main(sys.argv[1:]))
"""


def test_the_digest_is_of_the_inputs_and_the_version():
    assert inputs_digest("0.1.0", '{"a":1}') == inputs_digest("0.1.0", '{"a":1}')
    assert inputs_digest("0.1.0", '{"a":1}') != inputs_digest("0.1.1", '{"a":1}')
    assert inputs_digest("0.1.0", '{"a":1}') != inputs_digest("0.1.0", '{"a":2}')
    a, b, c = dc.generate(), dc.generate(dc.Design(limits=dc.Limits(-10.0, 9.0))), dc.generate(prefix="other")
    da, db, dcc = (carried_digest(g["dsmc.h" if "dsmc.h" in g else "other.h"]) for g in (a, b, c))
    assert len({da, db, dcc}) == 3 and all(len(x) == 8 for x in (da, db, dcc))
    assert dc.generate() == a  # deterministic
    for name, text in a.items():  # every controller file of the set carries it, the runtime headers none
        assert carried_digest(text) == (None if name.startswith(("dsmc_runtime", "dsmc_fixed.h")) else da), name
    assert f"#define DSMC_INPUTS_DIGEST 0x{da}u" in a["dsmc.h"]
    assert f"DSMC_INPUTS_DIGEST != 0x{da}u" in a["dsmc.c"] and "regenerate" in a["dsmc.c"]


@pytest.mark.skipif(not CC, reason="no C compiler (gcc or clang) installed")
@pytest.mark.parametrize("controller, fmt", CASES)
def test_a_generation_killed_after_its_first_rename(tmp_path, capsys, controller, fmt):
    out = tmp_path / "gen"
    P = controller
    assert main(gen(out, controller, fmt)) == 0  # design A: the paper's T = 4 ms
    old = {p.name: p.read_text() for p in out.iterdir()}
    for cc in CC:
        assert compile_c(out, P, cc).returncode == 0
    child = subprocess.run([sys.executable, "-c", KILL_AFTER_FIRST_RENAME, *gen(out, controller, fmt, "--u-max", "9")],
                           capture_output=True, text=True)
    assert child.returncode == 9, child.stderr
    assert temporaries(out), "the kill came after the temporaries were written"
    assert all(TEMP_NAME.match(t) for t in temporaries(out))
    now = digests(out, P)
    assert now[f"{P}.h"] != now[f"{P}.c"] == carried_digest(old[f"{P}.c"])  # new .h, old .c: mixed
    for cc in CC:  # the mixed pair does not compile, and says what to do
        r = compile_c(out, P, cc)
        assert r.returncode != 0 and "regenerate" in r.stderr, (cc, r.stderr)
    capsys.readouterr()
    assert main(["verify", str(out), "--vectors", "10"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "a mixed file set" in err and f"{P}.c carries inputs digest" in err, err
    # the next run: stale temporaries gone, the set complete and of one generation
    assert main(gen(out, controller, fmt, "--u-max", "9")) == 0
    assert temporaries(out) == []
    assert len(set(digests(out, P).values())) == 1 and None not in digests(out, P).values()
    assert sorted(p.name for p in out.iterdir()) == sorted(old)
    for cc in CC:
        assert compile_c(out, P, cc).returncode == 0
    capsys.readouterr()
    assert main(["verify", str(out), "--vectors", "50"]) == 0, capsys.readouterr().err


@pytest.mark.skipif(not CC, reason="no C compiler (gcc or clang) installed")
def test_a_header_of_a_nudged_digest_does_not_compile(tmp_path, capsys):
    """The mutant: the header's digest changed by one unit; the .c's check catches it."""
    out = tmp_path / "gen"
    assert main(gen(out, "dsmc", "q15")) == 0
    h = out / "dsmc.h"
    text = h.read_text()
    d = carried_digest(text)
    nudged = f"{(int(d, 16) + 1) % (1 << 32):08x}"
    h.write_text(text.replace(f"DSMC_INPUTS_DIGEST 0x{d}u", f"DSMC_INPUTS_DIGEST 0x{nudged}u"))
    r = compile_c(out, "dsmc", CC[0])
    assert r.returncode != 0 and "regenerate" in r.stderr, r.stderr
    h.write_text(text.replace(f"\n#define DSMC_INPUTS_DIGEST 0x{d}u", ""))  # a header of before the digest
    r = compile_c(out, "dsmc", CC[0])
    assert r.returncode != 0 and "regenerate" in r.stderr, r.stderr


@pytest.mark.parametrize("name", ["dsmc.c", "dsmc_report.md", "dsmc_report.json"])
def test_verify_refuses_any_file_of_another_generation(tmp_path, capsys, name):
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(gen(a, "dsmc", "q15")) == 0 and main(gen(b, "dsmc", "q15", "--u-max", "9")) == 0
    (a / name).write_text((b / name).read_text())
    capsys.readouterr()
    assert main(["verify", str(a), "--vectors", "10", "--skip-render-check"]) == 2
    err = capsys.readouterr().err
    assert f"{name} carries inputs digest {carried_digest((b / name).read_text())}" in err, err


@pytest.mark.parametrize("controller, name", [("dsmc", "dsmc_report.md"), ("dsmc", "dsmc_report.json"),
                                              ("pid", "pid_report.md"), ("pid", "pid_report.json")])
def test_verify_refuses_a_report_of_another_generation_beside_a_verilog_module(tmp_path, capsys, controller, name):
    """A Verilog set is one generation too: the module is the anchor, as the header is for C."""
    a, b = tmp_path / "a", tmp_path / "b"
    for d, extra in ((a, []), (b, ["--u-max", "9"])):
        assert main(["--controller", controller, "--backend", "verilog", "--out", str(d), "--no-verify", "-q",
                     *extra]) == 0
    (a / name).write_text((b / name).read_text())
    capsys.readouterr()
    assert main(["verify", str(a), "--vectors", "10", "--skip-render-check"]) == 2
    err = capsys.readouterr().err
    assert f"{name} carries inputs digest {carried_digest((b / name).read_text())}" in err, err


def replace_then(after: int, exc: BaseException):
    real = os.replace
    calls = []

    def replace(src, dst):
        if len(calls) >= after:
            raise exc
        calls.append(dst)
        real(src, dst)
    return replace


@pytest.mark.parametrize("exc, code", [(OSError(28, "No space left on device"), 2), (KeyboardInterrupt(), 130)])
def test_a_failure_between_renames_removes_the_temporaries(tmp_path, capsys, monkeypatch, exc, code):
    out = tmp_path / "gen"
    assert main(gen(out, "dsmc", "q15")) == 0
    monkeypatch.setattr(os, "replace", replace_then(1, exc))
    capsys.readouterr()
    assert main(gen(out, "dsmc", "q15", "--u-max", "9")) == code
    err = capsys.readouterr().err
    if code == 2:
        assert err.count("\n") == 1 and "1 of 4 files were replaced before it, so the set is mixed" in err, err  # 4 changed: the runtime headers keep their text
    assert temporaries(out) == []
    monkeypatch.undo()
    assert main(gen(out, "dsmc", "q15", "--u-max", "9")) == 0
    assert len(set(digests(out, "dsmc").values())) == 1


def test_a_failure_before_the_renames_changes_nothing(tmp_path, capsys, monkeypatch):
    out = tmp_path / "gen"
    assert main(gen(out, "dsmc", "q15")) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    real, n = writer._fsynced, []

    def full_disk(path, text):
        n.append(path)
        if len(n) == 3:
            raise OSError(28, "No space left on device")
        real(path, text)
    monkeypatch.setattr(writer, "_fsynced", full_disk)
    capsys.readouterr()
    assert main(gen(out, "dsmc", "q15", "--u-max", "9")) == 2
    err = capsys.readouterr().err
    assert "No space left on device; nothing was replaced" in err, err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_only_our_stale_temporaries_are_removed(tmp_path, capsys):
    out = tmp_path / "gen"
    assert main(gen(out, "dsmc", "q15")) == 0
    generated = (out / "dsmc.c").read_text()
    ours = [".dsmc.c.k3j_9x2a.dsmc-tmp", ".dsmc.h.abcdefgh"]  # this writer's pattern, and the one before it
    foreign = {".dsmc.c.zzzzzzzz.dsmc-tmp": "my notes\n",  # our pattern, not our text
               ".notes.txt.abcdefgh": generated,  # our text, not a name we write
               ".dsmc.c.x.dsmc-tmp": generated,  # too short to be tempfile's
               "dsmc.c.abcdefgh.dsmc-tmp": generated}  # not hidden
    for name in ours:
        (out / name).write_text(generated if name.startswith(".dsmc.c") else (out / "dsmc.h").read_text())
    for name, text in foreign.items():
        (out / name).write_text(text)
    assert main(gen(out, "dsmc", "q15")) == 0
    left = {p.name for p in out.iterdir()}
    assert not left & set(ours) and set(foreign) <= left


def test_the_python_api_writes_all_or_nothing_too(tmp_path, monkeypatch):
    out = tmp_path / "gen"
    dc.write(dc.generate(), out)
    monkeypatch.setattr(os, "replace", replace_then(1, SystemExit(1)))
    with pytest.raises(SystemExit):
        dc.write(dc.generate(dc.Design(limits=dc.Limits(-10.0, 9.0))), out)
    assert temporaries(out) == []
    assert len(set(digests(out, "dsmc").values())) == 2  # mixed, and its .c will not compile (above)
    monkeypatch.undo()
    files = dc.generate(dc.Design(limits=dc.Limits(-10.0, 9.0)))
    dc.write(files, out)
    assert {p.name: p.read_text() for p in out.iterdir()} == dict(files)


KILL_AT_CALL = """
import os, sys
from dsmc_codegen.cli import main

at, calls = int(sys.argv[1]), []
real_replace, real_unlink = os.replace, os.unlink
def counted(real):
    def call(*args, **kwargs):
        calls.append(args[0])
        if len(calls) == at:
            os._exit(9)  # killed just before this rename or removal: no finally, no cleanup
        return real(*args, **kwargs)
    return call
os.replace, os.unlink = counted(real_replace), counted(real_unlink)
sys.exit(main(sys.argv[2:]))
"""


def visible(d: Path) -> dict[str, str]:
    return {p.name: p.read_text() for p in sorted(d.iterdir()) if not p.name.startswith(".")} if d.is_dir() else {}


@pytest.mark.parametrize("first, then", [
    (None, ["--fixed", "q15"]),  # into an empty folder
    (["--fixed", "q15"], ["--fixed", "q15", "--u-max", "9"]),  # another design, same files
    (["--fixed", "q15"], ["--float", "f32"]),  # the reports become stale
    (["--float", "f32"], ["--fixed", "q15"]),  # a report and dsmc_fixed.h appear
    (["--backend", "verilog"], ["--fixed", "q15", "--u-max", "9"]),  # the module becomes stale
    (["--fixed", "q15"], ["--backend", "verilog", "--u-max", "9"]),  # the .c and .h become stale
], ids=["fresh", "redesign", "fixed-to-float", "float-to-fixed", "verilog-to-c", "c-to-verilog"])
def test_a_kill_at_any_rename_or_removal_leaves_no_set_verify_accepts(tmp_path, capsys, first, then):
    """A writer killed before each of its renames and removals in turn: the folder is then the
    old set, the new set, or one verify refuses in one line (incomplete or mixed), before
    anything is compiled; never a set of two generations that verify takes for one."""
    start = tmp_path / "start"
    start.mkdir()
    if first:
        assert main(["--no-verify", "-q", "--out", str(start), *first]) == 0
    old = visible(start)
    new_dir = tmp_path / "new"
    shutil.copytree(start, new_dir)
    assert main(["--no-verify", "-q", "--out", str(new_dir), *then]) == 0
    new = visible(new_dir)
    assert new != old
    refused = 0
    for at in range(1, 40):
        d = tmp_path / f"kill{at}"
        shutil.copytree(start, d)
        child = subprocess.run([sys.executable, "-c", KILL_AT_CALL, str(at), "--no-verify", "-q", "--out", str(d),
                                *then], capture_output=True, text=True)
        if child.returncode == 0:  # fewer calls than that: the write completed
            assert visible(d) == new
            break
        assert child.returncode == 9, child.stderr
        state = visible(d)
        if state in (old, new):
            continue
        capsys.readouterr()
        assert main(["verify", str(d), "--vectors", "10"]) == 2, (at, sorted(state))
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and ("an incomplete file set" in err or "a mixed file set" in err), (at, err)
        refused += 1
    else:
        raise AssertionError("the writer never completed")
    assert refused >= 1 and at >= 3, (refused, at)  # the kills did land between renames


@pytest.mark.parametrize("controller, fmt, name", [
    ("dsmc", "q15", "dsmc_report.md"), ("dsmc", "q15", "dsmc_report.json"), ("dsmc", "q15", "dsmc.c"),
    ("dsmc", "q15", "dsmc_fixed.h"), ("dsmc", "f32", "dsmc_runtime.h"), ("pid", "q15", "pid.h")])
def test_verify_refuses_a_set_with_a_file_missing(tmp_path, capsys, controller, fmt, name):
    """A set is the files its options write (--list-outputs lists them): one missing is named
    in one line, exit 2, with --skip-render-check too, before anything is compiled."""
    out = tmp_path / "gen"
    assert main(gen(out, controller, fmt)) == 0
    capsys.readouterr()
    assert main([*gen(out, controller, fmt), "--list-outputs"]) == 0
    assert name in {Path(p).name for p in capsys.readouterr().out.split()}
    (out / name).unlink()
    for extra in ([], ["--skip-render-check"]):
        assert main(["verify", str(out), "--vectors", "10", *extra]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and f"an incomplete file set in {str(out)!r}: {name} is missing" in err, err


KILL_IN_SECOND_WRITE = """
import os, sys
from dsmc_codegen.cli import main, writer

real, calls = writer._fsynced, []
def fsynced(path, text):
    calls.append(path)
    if len(calls) == 2:
        os._exit(9)  # killed after creating the second temporary, before writing a byte of it
    real(path, text)
writer._fsynced = fsynced
sys.exit(main(sys.argv[1:]))
"""


def test_an_empty_temporary_left_by_a_kill_is_removed_by_the_next_write(tmp_path, capsys):
    out = tmp_path / "gen"
    assert main(gen(out, "dsmc", "q15")) == 0
    child = subprocess.run([sys.executable, "-c", KILL_IN_SECOND_WRITE, *gen(out, "dsmc", "q15", "--u-max", "9")],
                           capture_output=True, text=True)
    assert child.returncode == 9, child.stderr
    left = [out / t for t in temporaries(out)]
    assert len(left) == 2 and sorted(p.stat().st_size == 0 for p in left) == [False, True], left
    # empty files a user may have, which are not named as this writer names its temporaries
    users = [".notes.txt.abcdefgh.dsmc-tmp", ".dsmc.c.ABCDEFGH.dsmc-tmp", ".dsmc.c.abc.dsmc-tmp",
             "dsmc.c.abcdefgh.dsmc-tmp", ".dsmc.c.abcdefgh", ".dsmc.c.abcdefgh.dsmc-tmp.bak",
             ".my notes.h.abcdefgh.dsmc-tmp"]
    for name in users:
        (out / name).write_text("")
    assert main(gen(out, "dsmc", "q15", "--u-max", "9")) == 0
    assert temporaries(out) == sorted(n for n in users if n.startswith("."))
    assert all((out / n).read_text() == "" for n in users)
    capsys.readouterr()
    assert main(["verify", str(out), "--vectors", "50"]) == 0, capsys.readouterr().err


@pytest.mark.parametrize("proof", ["formal", "on_target"])
def test_the_api_proofs_refuse_an_incomplete_set(tmp_path, proof):
    """prove_formal and verify_on_target, called from Python, check the set as verify does:
    a report removed is named before any tool runs (so neither needs Frama-C nor a target)."""
    from dsmc_codegen.errors import DsmcError
    from dsmc_codegen.prove.formal import prove_formal
    from dsmc_codegen.prove.on_target import verify_on_target
    out = tmp_path / "gen"
    assert main(gen(out, "dsmc", "q15")) == 0
    (out / "dsmc_report.md").unlink()
    with pytest.raises(DsmcError, match=r"an incomplete file set in .*: dsmc_report\.md is missing"):
        prove_formal(out) if proof == "formal" else verify_on_target(out, "host")

"""The environment is hostile too: a stdout that is closed early or full, flags abbreviated,
prefixes that are not exactly an identifier or that would shadow a standard or runtime header.
Each ends in one line (or, for a reader that went away, in silence) and a non-zero status,
never a traceback, and nothing is written for a refused prefix.

The command runs as a process (``_run``) where the process is the point: a stdout closed or
full, a FIFO that would block forever (the process runs under a timeout), a device that would
fill memory, the working directory and PYTHONPATH, a build cache read by a fresh process (this
one keeps the modules it loaded, ``prove.build._LOADED``). Everything else runs in this process
(``_cli``, conftest.run_cli, with the variables it is given set for the call; the package reads
them when it runs, not when it is imported): a start is 0.4 s of imports, and this file started
some 110.
"""

from __future__ import annotations

import os
import re
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import REPO, run_cli

pytestmark = pytest.mark.slow  # processes, and proofs with their own builds

CLI = [sys.executable, "-m", "dsmc_codegen.cli"]


def _run(args, **kw):
    """The command as a process."""
    return subprocess.run([*CLI, *args], capture_output=True, text=True, cwd=REPO, **kw)


def _cli(args, env=None):
    """The command in this process, with ``env`` (``{name: value}``) set for the call only."""
    with pytest.MonkeyPatch.context() as mp:
        for name, value in (env or {}).items():
            mp.setenv(name, value)
        return run_cli(*args)


def _verify(argv, folder: Path):
    """``verify`` of ``folder``: as a process under a timeout where a FIFO is in it (opened, it
    would block forever), else in this process."""
    if any(stat.S_ISFIFO(p.lstat().st_mode) for p in folder.iterdir()):
        return _run(argv, timeout=120)
    return _cli(argv)


def test_stdout_closed_early_is_silent(tmp_path):
    """`dsmc-codegen ... | head -c 1`: the reader leaves; no traceback, status 1."""
    p = subprocess.Popen([*CLI, "--no-verify", "--out", str(tmp_path / "out")], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, cwd=REPO)
    p.stdout.read(1)
    p.stdout.close()
    err = p.stderr.read().decode()
    assert p.wait() == 1 and "Traceback" not in err and "Exception ignored" not in err, err


@pytest.mark.parametrize("args", [["--no-verify"], ["verify"]])
def test_stdout_full_is_one_line(tmp_path, args):
    out = tmp_path / "out"
    assert _cli(["-q", "--no-verify", "--out", str(out)]).returncode == 0
    # verify's result is the write that fails: a proof of 200 vectors reaches it as 100 000 do
    argv = ["verify", str(out), "--vectors", "200"] if args == ["verify"] else [*args, "--force", "--out", str(out)]
    with open("/dev/full", "w") as full:
        r = subprocess.run([*CLI, *argv], stdout=full, stderr=subprocess.PIPE, text=True, cwd=REPO)
    assert r.returncode == 1 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr, r.stderr
    assert "cannot write the results to stdout" in r.stderr and "No space left" in r.stderr


@pytest.mark.parametrize("abbrev, meant", [(["--fix", "q15"], "--fixed"), (["--flo", "f32"], "--float"),
                                           (["--pref", "motor"], "--prefix"), (["--u-mi", "-1e1"], "--u-min"),
                                           (["--fixd", "q15"], "--fixed")])
def test_flags_are_not_abbreviated(tmp_path, abbrev, meant):
    """An abbreviation (or a typo) is refused in one line that names the flag meant."""
    r = _cli([*abbrev, "-q", "--no-verify", "--out", str(tmp_path / "out")])
    assert r.returncode == 2 and "unrecognized arguments" in r.stderr and r.stderr.count("\n") == 1
    assert f"did you mean {meant}" in r.stderr, r.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("prefix, why", [
    ("dsmc\n", "not a C identifier"), ("dsmc\t", "not a C identifier"),
    ("stdint", "C standard header"), ("stdio", "C standard header"), ("math", "C standard header"),
    ("assert", "C standard header"), ("Limits", "C standard header"),
    ("DSMC_FIXED", "runtime header"), ("Dsmc_Runtime", "runtime header"),
])
def test_prefixes_that_shadow_or_are_not_identifiers(tmp_path, prefix, why):
    r = _cli(["--prefix", prefix, "-q", "--no-verify", "--out", str(tmp_path / "out")])
    assert r.returncode == 2 and why in r.stderr and r.stderr.count("\n") == 1, r.stderr
    assert not (tmp_path / "out").exists()


def test_a_plain_prefix_still_works(tmp_path):
    r = _cli(["--prefix", "stdio_ctl", "-q", "--no-verify", "--out", str(tmp_path / "out")])
    assert r.returncode == 0 and (tmp_path / "out" / "stdio_ctl.h").is_file(), r.stderr


@pytest.fixture
def fifo(tmp_path):
    path = tmp_path / "fifo"
    os.mkfifo(path)
    return path


def test_config_that_is_no_regular_file(tmp_path, fifo):
    """A FIFO with no writer (would block forever), a device (would fill memory), a directory:
    each refused in one line before anything is opened (the FIFO and the device by a process:
    opened, they would hang it or fill its memory)."""
    for path, kind in ((fifo, "a FIFO"), ("/dev/zero", "a character device"), (tmp_path, "a directory")):
        argv = ["--config", str(path), "-q", "--no-verify", "--out", str(tmp_path / "out")]
        r = _cli(argv) if kind == "a directory" else _run(argv, timeout=60)
        assert r.returncode == 2 and f"is {kind}, not a regular file" in r.stderr and r.stderr.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_config_nested_too_deep_and_too_large(tmp_path):
    deep = tmp_path / "deep.toml"
    deep.write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")
    r = _cli(["--config", str(deep), "-q", "--no-verify", "--out", str(tmp_path / "out")])
    assert r.returncode == 2 and "too deep to parse" in r.stderr and "Traceback" not in r.stderr
    big = tmp_path / "big.toml"
    big.write_text("# " + "x" * (2 * 1024 * 1024) + "\n")
    r = _cli(["--config", str(big), "-q", "--no-verify", "--out", str(tmp_path / "out")])
    assert r.returncode == 2 and "expected at most 1048576" in r.stderr


def test_verify_a_fifo_header_and_a_fifo_csv(tmp_path, fifo):
    d = tmp_path / "gen"
    d.mkdir()
    (d / "dsmc.h").symlink_to(fifo)
    r = _run(["verify", str(d), "--prefix", "dsmc"], timeout=60)
    assert r.returncode == 2 and "is a FIFO, not a regular file" in r.stderr and r.stderr.count("\n") == 1
    r = _run(["simulate", "--csv", str(fifo), "--no-plots", "-q", "--out", str(tmp_path / "sim")], timeout=60)
    assert r.returncode == 2 and "is a FIFO, not a regular file" in r.stderr, r.stderr


def _env(**kw):
    return {**os.environ, **kw}


def test_a_compiler_that_writes_nothing_poisons_nothing(tmp_path):
    """CC=true exits 0 and writes no module: one line, exit 1, and no cache entry published
    without its module, so the next run with a real compiler proves as usual (that run a
    process: a fresh one, which loads the module from the cache)."""
    cache, out = tmp_path / "cache", tmp_path / "out"
    r = _cli(["-q", "--out", str(out)], env={"CC": "true", "DSMC_CODEGEN_CACHE": str(cache)})
    assert r.returncode == 1 and "the compiler wrote no module" in r.stderr and r.stderr.count("\n") == 1
    assert not any(p.is_dir() for p in cache.iterdir())
    r = _run(["-q", "--out", str(out), "--vectors", "200"], env=_env(DSMC_CODEGEN_CACHE=str(cache)))
    assert r.returncode == 0, r.stderr


def test_a_corrupt_cached_module_is_built_anew(tmp_path):
    """Processes: this one would load the module from memory, not the corrupt file (and
    overwriting a library it has mapped could crash it). 200 vectors: the build is the point here,
    and in the cache tests below, not the length of the proof."""
    cache, out = tmp_path / "cache", tmp_path / "out"
    assert _run(["-q", "--out", str(out), "--vectors", "200"], env=_env(DSMC_CODEGEN_CACHE=str(cache))).returncode == 0
    modules = list(cache.glob("*/*.so"))
    assert modules
    for so in modules:
        so.write_bytes(b"not an ELF file")
    r = _run(["verify", str(out), "--vectors", "200"], env=_env(DSMC_CODEGEN_CACHE=str(cache)))
    assert r.returncode == 0 and "bit-exact" in r.stdout, r.stderr


# /proc: a folder that is there but takes no new file, not even the lock beside an entry
@pytest.mark.parametrize("cache", ["file", "relative", "/proc/dsmc-cache", "/proc"])
def test_unusable_or_relative_cache_paths(tmp_path, cache):
    out = tmp_path / "out"
    assert _cli(["-q", "--no-verify", "--out", str(out)]).returncode == 0
    if cache == "relative":  # the compiler runs elsewhere: the path is made absolute first (a process: its cwd)
        r = subprocess.run([*CLI, "verify", str(out), "--vectors", "200"], capture_output=True, text=True, cwd=tmp_path,
                           env=_env(DSMC_CODEGEN_CACHE="relcache", PYTHONPATH=str(REPO)))
        assert r.returncode == 0 and (tmp_path / "relcache").is_dir(), r.stderr
        return
    path = tmp_path / "cachefile" if cache == "file" else cache
    if cache == "file":
        path.write_text("")
    r = _cli(["verify", str(out)], env={"DSMC_CODEGEN_CACHE": str(path)})
    assert r.returncode == 1 and "is not a writable directory" in r.stderr and r.stderr.count("\n") == 1


def test_simulate_csv_out_of_range(tmp_path):
    csv = tmp_path / "ref.csv"
    csv.write_text("time,position\n0,0\n0.01,1e300\n0.02,0\n")
    r = _cli(["simulate", "--csv", str(csv), "--no-plots", "-q", "--out", str(tmp_path / "sim")])
    assert r.returncode == 2 and "out of range" in r.stderr and "ref.csv:3" in r.stderr, r.stderr
    assert "RuntimeWarning" not in r.stderr


@pytest.mark.parametrize("first, then", [(["--fixed", "q15"], ["--float", "f32"]),
                                         (["--fixed", "q15"], ["--backend", "verilog"]),
                                         (["--backend", "verilog"], ["--fixed", "q15"])])
def test_another_generation_leaves_one_set(tmp_path, first, then):
    """A complete generation of another kind into the folder removes the earlier set's files
    of the same prefix that it does not write (a report after float, the .c and .h after
    Verilog), so verify accepts the folder; --list-outputs names exactly what is there then."""
    out = tmp_path / "out"
    assert _cli([*first, "-q", "--no-verify", "--out", str(out)]).returncode == 0
    assert _cli([*then, "-q", "--no-verify", "--out", str(out)]).returncode == 0
    listed = _cli([*then, "--list-outputs", "-q", "--out", str(out)])
    assert listed.returncode == 0
    listed_names = {Path(p).name for p in listed.stdout.split()}
    own = {p.name for p in out.iterdir() if p.name.startswith(("dsmc.", "dsmc_report"))}
    assert listed_names <= {p.name for p in out.iterdir()} and own <= listed_names, (listed_names, own)
    r = _cli(["verify", str(out), "--vectors", "2000"])
    assert r.returncode == 0, r.stderr


def test_a_user_file_of_the_prefix_is_never_removed(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "dsmc_report.md").write_text("my notes\n")
    assert _cli(["--float", "f32", "-q", "--no-verify", "--out", str(out)]).returncode == 0
    assert (out / "dsmc_report.md").read_text() == "my notes\n"


def test_a_no_op_run_keeps_every_mtime(tmp_path):
    import time
    out = tmp_path / "out"
    assert _cli(["-q", "--no-verify", "--out", str(out)]).returncode == 0
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    time.sleep(0.05)
    for p in out.iterdir():
        os.utime(p, ns=(before[p.name], before[p.name]))
    assert _cli(["-q", "--no-verify", "--out", str(out)]).returncode == 0
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == before
    listed = _cli(["--list-outputs", "--out", str(out)]).stdout.split()
    assert sorted(listed) == sorted(str(p) for p in out.iterdir())


@pytest.mark.parametrize("odd", ["fifo notes.h", "directory x.h", "dangling link y.h", "all three"])
def test_verify_ignores_unrelated_odd_files_of_the_folder(tmp_path, odd):
    """An unrelated FIFO (no writer: opening it blocks forever), a directory and a dangling
    link named *.h beside a set: verify proves the set as usual, opening none of them (where
    a FIFO is there, as a process under a timeout)."""
    out = tmp_path / "out"
    assert _cli(["-q", "--no-verify", "--out", str(out)]).returncode == 0
    if odd in ("fifo notes.h", "all three"):
        os.mkfifo(out / "notes.h")
    if odd in ("directory x.h", "all three"):
        (out / "x.h").mkdir()
    if odd in ("dangling link y.h", "all three"):
        (out / "y.h").symlink_to(tmp_path / "nowhere.h")
    r = _verify(["verify", str(out), "--vectors", "200"], out)
    assert r.returncode == 0 and "bit-exact" in r.stdout and "Traceback" not in r.stderr, r.stderr


@pytest.mark.parametrize("name, kind", [("dsmc_report.md", "fifo"), ("dsmc_fixed.h", "fifo"),
                                        ("dsmc_report.json", "directory"), ("dsmc.c", "dangling link")])
def test_verify_refuses_a_file_of_the_set_that_is_no_regular_file(tmp_path, name, kind):
    out = tmp_path / "out"
    assert _cli(["-q", "--no-verify", "--out", str(out)]).returncode == 0
    (out / name).unlink()
    if kind == "fifo":
        os.mkfifo(out / name)
    elif kind == "directory":
        (out / name).mkdir()
    else:
        (out / name).symlink_to(tmp_path / "nowhere")
    r = _verify(["verify", str(out), "--vectors", "200"], out)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr, r.stderr
    assert f"an incomplete file set in {str(out)!r}: {name} is missing ({name} is there but not a regular file)" \
        in r.stderr, r.stderr


def test_a_build_failure_is_one_line_and_the_full_output_on_request(tmp_path):
    """A .c that does not compile (here an edited one, proved as it stands): one line naming
    the first error and how many there were, and how to see the rest; with
    DSMC_CODEGEN_COMPILER_OUTPUT=1 the compiler's full output follows that line."""
    out = tmp_path / "out"
    assert _cli(["-q", "--no-verify", "--out", str(out)]).returncode == 0
    c = (out / "dsmc.c").read_text()
    (out / "dsmc.c").write_text(c + "\nint oops = ;\n")
    argv = ["verify", str(out), "--skip-render-check", "--vectors", "100"]
    r = _cli(argv, env={"DSMC_CODEGEN_CACHE": str(tmp_path / "cache")})
    assert r.returncode == 1 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr, r.stderr
    assert "dsmc.c does not compile warning-free" in r.stderr and "dsmc.c:" in r.stderr and ": error: " in r.stderr
    assert re.search(r"\(\d+ errors?; \d+ lines of compiler output\)\. hint: DSMC_CODEGEN_COMPILER_OUTPUT=1 shows the "
                     "compiler's full output", r.stderr), r.stderr
    assert str(tmp_path / "cache") not in r.stderr  # the build folder's path is not the user's
    r = _cli(argv, env={"DSMC_CODEGEN_CACHE": str(tmp_path / "cache"), "DSMC_CODEGEN_COMPILER_OUTPUT": "1"})
    lines = r.stderr.splitlines()
    assert r.returncode == 1 and lines[0].startswith("dsmc-codegen: failed: build: dsmc.c") and len(lines) > 3
    assert lines[1].startswith("$ ") and "-Werror" in lines[1] and "int oops = ;" in r.stderr, r.stderr


def test_a_compiler_that_fails_the_module_build_is_one_line(tmp_path):
    """A CC that passes the warning check (-fsyntax-only) but fails the library's build with a
    long dump: one line, the dump on request only."""
    import shutil
    real = shutil.which("gcc") or shutil.which("cc")
    if real is None:
        pytest.skip("no C compiler")
    cc = tmp_path / "cc"
    cc.write_text(f'#!/bin/sh\ncase "$*" in *-fsyntax-only*) exec {real} "$@";; esac\n'
                  'i=0; while [ $i -lt 40 ]; do echo "x.c:$i:1: error: broken toolchain line $i" >&2; '
                  'i=$((i+1)); done; exit 1\n')
    cc.chmod(0o755)
    env = {"CC": str(cc), "DSMC_CODEGEN_CACHE": str(tmp_path / "cache")}
    r = _cli(["-q", "--out", str(tmp_path / "out")], env=env)
    assert r.returncode == 1 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr, r.stderr
    assert "could not build the proof's library of dsmc.c" in r.stderr and "x.c:0:1: error: broken toolchain line 0" in r.stderr
    assert "40 errors" in r.stderr and "DSMC_CODEGEN_COMPILER_OUTPUT=1" in r.stderr
    assert not (tmp_path / "out").exists()
    r = _cli(["-q", "--out", str(tmp_path / "out")], env={**env, "DSMC_CODEGEN_COMPILER_OUTPUT": "1"})
    assert r.returncode == 1 and "broken toolchain line 39" in r.stderr and r.stderr.count("\n") > 40, r.stderr


# ---- a walk over hostile folders: verify DIR after random changes to a generated set -----------

from hypothesis import HealthCheck, example, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

SET = ("dsmc.h", "dsmc.c", "dsmc_report.md", "dsmc_report.json", "dsmc_fixed.h", "dsmc_runtime.h")
CHANGES = st.lists(st.tuples(st.sampled_from(["remove", "fifo", "directory", "dangling link", "other generation",
                                              "unrelated fifo", "unrelated directory", "unrelated link",
                                              "empty temporary"]),
                             st.sampled_from(SET)), max_size=3)


@pytest.fixture(scope="module")
def two_generations(tmp_path_factory):
    root = tmp_path_factory.mktemp("two")
    for name, extra in (("a", []), ("b", ["--u-max", "9"])):
        assert _cli(["-q", "--no-verify", "--out", str(root / name), *extra]).returncode == 0
    return root


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(changes=CHANGES)
# each verdict, whatever the 30 drawn walks hold (they depend on this function's text: one of
# them was the only mixed set)
@example(changes=[("unrelated link", "dsmc.h"), ("unrelated directory", "dsmc.c"), ("empty temporary", "dsmc.c")])
@example(changes=[("other generation", "dsmc.h")])  # mixed
@example(changes=[("remove", "dsmc_fixed.h")])  # incomplete
@example(changes=[("fifo", "dsmc_report.md"), ("unrelated fifo", "dsmc.h")])  # not a regular file, and a FIFO
def test_verify_walk_over_hostile_folders(two_generations, tmp_path_factory, changes):
    """Whatever is removed, replaced by a FIFO, a directory or a dangling link, taken from
    another generation or added beside the set: verify exits 0 where the set is still whole
    and of one generation, else 2 in one line (incomplete, mixed or no regular file); no
    hang (where a FIFO is there, a process under a timeout), no traceback."""
    import shutil
    d = tmp_path_factory.mktemp("walk") / "out"
    shutil.copytree(two_generations / "a", d)
    for change, name in changes:
        target = d / name
        if change in ("remove", "fifo", "directory", "dangling link", "other generation"):
            if os.path.lexists(target):
                shutil.rmtree(target) if target.is_dir() and not target.is_symlink() else target.unlink()
            if change == "fifo":
                os.mkfifo(target)
            elif change == "directory":
                target.mkdir()
            elif change == "dangling link":
                target.symlink_to(d / "nowhere")
            elif change == "other generation":
                shutil.copy(two_generations / "b" / name, target)
        elif change == "empty temporary":
            (d / f".{name}.abcd1234.dsmc-tmp").write_text("")
        else:
            other = d / f"other_{len(list(d.iterdir()))}.h"
            if change == "unrelated fifo":
                os.mkfifo(other)
            elif change == "unrelated directory":
                other.mkdir()
            else:
                other.symlink_to(d / "nowhere.h")
    # whole: every file of the set a regular file, the controller's all of one generation
    regular = all((d / n).is_file() and not (d / n).is_symlink() for n in SET)
    whole = regular and any(all((d / n).read_bytes() == (two_generations / g / n).read_bytes() for n in SET)
                            for g in ("a", "b"))
    r = _verify(["verify", str(d), "--vectors", "100"], d)
    assert "Traceback" not in r.stderr, (changes, r.stderr)
    if whole:
        assert r.returncode == 0 and "bit-exact" in r.stdout, (changes, r.stderr)
    else:
        assert r.returncode == 2 and r.stderr.count("\n") == 1, (changes, r.stderr)
        assert any(w in r.stderr for w in ("an incomplete file set", "a mixed file set", "not a regular file")), \
            (changes, r.stderr)


def test_a_verilog_module_that_does_not_compile_is_one_line(tmp_path):
    import shutil
    if shutil.which("iverilog") is None:
        pytest.skip("iverilog not installed (CI installs it)")
    out = tmp_path / "out"
    assert _cli(["--backend", "verilog", "-q", "--no-verify", "--out", str(out)]).returncode == 0
    v = (out / "dsmc.v").read_text()
    (out / "dsmc.v").write_text(v.replace("endmodule", "wire oops = ;\nendmodule", 1))
    argv = ["verify", str(out), "--skip-render-check", "--vectors", "50"]
    r = _cli(argv, env={"DSMC_CODEGEN_CACHE": str(tmp_path / "cache")})
    assert r.returncode == 1 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr, r.stderr
    assert "iverilog cannot compile dsmc.v" in r.stderr and "DSMC_CODEGEN_COMPILER_OUTPUT=1" in r.stderr, r.stderr
    r = _cli(argv, env={"DSMC_CODEGEN_CACHE": str(tmp_path / "cache"), "DSMC_CODEGEN_COMPILER_OUTPUT": "1"})
    assert r.returncode == 1 and r.stderr.count("\n") > 1, r.stderr

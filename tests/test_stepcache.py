"""The PIL build's step cache: a compile or link step seen before is copied, not run; any
change to what the step reads, to its command or to the compiler runs it again."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from dsmc_codegen.prove.pil.stepcache import run_cached, step_key

# A "compiler": writes the concatenation of its inputs and of the headers it was pointed at
# to -o's file and a stem.aux beside it, and one diagnostic on stderr.
COMPILER = r'''
import sys, pathlib
args = sys.argv[1:]
out = pathlib.Path(args[args.index("-o") + 1])
inc = [pathlib.Path(args[i + 1]) for i, a in enumerate(args) if a == "-I"]
srcs = [pathlib.Path(a) for a in args if a.endswith(".c")]
text = "".join(p.read_text() for p in srcs) + "".join(h.read_text() for d in inc for h in sorted(d.glob("*.h")))
out.write_text(text)
out.with_suffix(".aux").write_text("aux of " + out.name)
sys.stderr.write("warning: said once\n")
'''


@pytest.fixture
def step(tmp_path, monkeypatch):
    """(run the step in a fresh build folder -> (stderr, how many times the compiler ran), the source folder)."""
    monkeypatch.setenv("DSMC_CODEGEN_CACHE", str(tmp_path / "cache"))
    cc = tmp_path / "cc.py"
    cc.write_text(COMPILER)
    src = tmp_path / "src"
    src.mkdir()
    (src / "a.c").write_text("int a;\n")
    inc = src / "include"  # apart from the source's folder: the -I folder's headers count on their own
    inc.mkdir()
    (inc / "a.h").write_text("#define A 1\n")
    runs = []
    folders = iter(range(1000))

    def go(*flags, src_dir=src):
        bdir = tmp_path / f"b{next(folders)}"
        bdir.mkdir()
        out = bdir / "a.o"
        cmd = [sys.executable, str(cc), *flags, "-I", str(src_dir / "include"), str(src_dir / "a.c"), "-o", str(out)]

        def run():
            runs.append(cmd)
            return subprocess.run(cmd, cwd=bdir, capture_output=True, text=True, check=True)

        p = run_cached(run, cmd, bdir, out)
        return p.stderr, len(runs), out.read_text(), (bdir / "a.aux").read_text()

    return go, src


def test_a_step_seen_before_is_copied_with_its_diagnostics(step):
    go, _ = step
    first = go()
    again = go()
    assert first[1] == 1 and again[1] == 1  # the second build ran no compiler
    assert again == (first[0], 1, first[2], first[3]) and first[0] == "warning: said once\n"
    assert first[3] == "aux of a.o"  # every file of the output's stem comes back


def test_what_the_step_reads_its_command_and_its_folder(step, tmp_path):
    go, src = step
    go()
    (src / "include" / "a.h").write_text("#define A 2\n")  # a header of an -I folder
    assert go()[1:3] == (2, "int a;\n#define A 2\n")
    (src / "a.c").write_text("int b;\n")  # the source
    assert go()[1] == 3
    assert go("-DX=1")[1] == 4  # a flag
    (src / "b.h").write_text("")  # a header beside the source, which it could include
    assert go()[1] == 5
    other = tmp_path / "elsewhere"  # the same files in another folder: the same step
    (other / "include").mkdir(parents=True)
    for f in (*src.glob("*.?"), *src.glob("include/*")):
        (other / f.relative_to(src)).write_bytes(f.read_bytes())
    assert go(src_dir=other)[1] == 5


def test_the_compiler_is_part_of_the_key(tmp_path):
    cmd = ["cc-that-is-not-there", "-c", "a.c"]
    assert step_key(cmd, tmp_path) is None  # no such compiler: no key, the step just runs
    a, b = tmp_path / "cc1", tmp_path / "cc2"
    for c in (a, b):
        c.write_text("#!/bin/sh\n")
        c.chmod(0o755)
    os.utime(b, ns=(1, 1))
    assert step_key([str(a), "-c"], tmp_path) != step_key([str(b), "-c"], tmp_path)


def test_an_unusable_cache_only_runs_the_step(step, tmp_path, monkeypatch):
    go, _ = step
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv("DSMC_CODEGEN_CACHE", str(blocker))
    assert go()[1:3] == (1, "int a;\n#define A 1\n")
    assert go()[1] == 2  # nothing could be kept, so it runs again, and is right again

"""Builders of one cache entry at once: the host build cache and the PIL step cache compile
an entry once however many processes need it together (the suite's two xdist workers, two
verify runs), the ones that waited take the first one's entry, and a holder that died or
stopped holds no one up for long."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import REPO
from dsmc_codegen.prove.build import building

pytestmark = pytest.mark.slow  # processes started together, and builds that take a second on purpose

# Each process gets ready (imports, generation), says so, and looks into the cache only when
# all are ready: the looks fall within milliseconds of each other, well inside one build's time,
# so that without the wait every one of them misses and builds.
MEET = r'''
meet, n = pathlib.Path(sys.argv[1]), int(sys.argv[2])
(meet / f"ready.{sys.argv[3]}").touch()
end = time.monotonic() + 60
while len(list(meet.glob("ready.*"))) < n and time.monotonic() < end:
    time.sleep(0.01)
'''


def _together(tmp_path: Path, ready: str, body: str, env: dict, n: int = 2) -> list:
    """``ready`` then ``body`` in ``n`` processes, the bodies started together; what each printed
    (one JSON value). ``me`` is the process's number, ``work`` the test's folder."""
    meet = tmp_path / "meet"
    meet.mkdir()
    script = tmp_path / "together.py"
    script.write_text("import json, os, pathlib, sys, time\nme, work = int(sys.argv[3]), pathlib.Path(sys.argv[4])\n"
                      + ready + MEET + body)
    env = {**os.environ, "PYTHONPATH": str(REPO), **env}
    procs = [subprocess.Popen([sys.executable, str(script), str(meet), str(n), str(i), str(tmp_path)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env) for i in range(n)]
    said = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), [err for _, err in said]
    return [json.loads(out) for out, _ in said]


# A cross "compiler": a second over each run, which it counts in work/log.
COMPILER = r'''
import pathlib, sys, time
args = sys.argv[1:]
with open(pathlib.Path(args[args.index("-o") + 1]).parents[1] / "log", "a") as log:
    log.write("ran\n")
time.sleep(1.0)
pathlib.Path(args[args.index("-o") + 1]).write_text("compiled " + pathlib.Path(args[-1]).read_text())
sys.stderr.write("warning: said once\n")
'''

STEP_READY = r'''
import subprocess
from dsmc_codegen.prove.pil.stepcache import run_cached
bdir = work / f"b{me}"  # a build folder of its own, as each PIL build has
bdir.mkdir()
cmd = [sys.executable, str(work / "cc.py"), "-o", str(bdir / "a.o"), str(work / "a.c")]
'''
STEP = r'''
p = run_cached(lambda: subprocess.run(cmd, cwd=bdir, capture_output=True, text=True, check=True), cmd, bdir,
               bdir / "a.o")
print(json.dumps([p.stderr, (bdir / "a.o").read_text()]))
'''


def test_two_processes_needing_one_step_run_it_once(tmp_path):
    (tmp_path / "cc.py").write_text(COMPILER)
    (tmp_path / "a.c").write_text("int a;\n")
    got = _together(tmp_path, STEP_READY, STEP, {"DSMC_CODEGEN_CACHE": str(tmp_path / "cache")})
    assert (tmp_path / "log").read_text() == "ran\n"  # one compile; the other copied it
    assert got[0] == got[1] == ["warning: said once\n", "compiled int a;\n"]


BUILD_READY = r'''
import numpy as np
from dsmc_codegen.api import Design, Options, generate
from dsmc_codegen.prove.build import build_files
files = dict(generate(Design(), Options("q15")).files)
'''
BUILD = r'''
c = build_files(files)
x = np.arange(-3000, 3000, 7, dtype=c.x_dtype)
print(json.dumps([str(c.module_path), c.run(x, x[::-1].copy()).tolist()]))
'''


def test_two_processes_needing_one_module_compile_it_once(tmp_path):
    real = shutil.which("gcc") or shutil.which("cc")
    if real is None:
        pytest.skip("no C compiler")
    cc = tmp_path / "cc"  # the C compiler, a second slower over the module, which it counts
    cc.write_text(f'#!/bin/sh\ncase "$*" in *-shared*) echo built >> {tmp_path / "log"}; sleep 1;; esac\n'
                  f'exec {real} "$@"\n')
    cc.chmod(0o755)
    got = _together(tmp_path, BUILD_READY, BUILD, {"DSMC_CODEGEN_CACHE": str(tmp_path / "cache"), "CC": str(cc)})
    assert (tmp_path / "log").read_text() == "built\n"
    assert got[0] == got[1] and len(got[0][1]) > 800  # the one module, loaded by both


HOLD = r'''
import os, signal, sys, time
from pathlib import Path
from dsmc_codegen.prove.build import building
with building(Path(sys.argv[1])):
    print("held", flush=True)
    if sys.argv[2] == "die":
        os.kill(os.getpid(), signal.SIGKILL)
    time.sleep(float(sys.argv[2]))
'''


def _holder(entry: Path, what: str) -> subprocess.Popen:
    p = subprocess.Popen([sys.executable, "-c", HOLD, str(entry), what], stdout=subprocess.PIPE, text=True,
                         env={**os.environ, "PYTHONPATH": str(REPO)})
    assert p.stdout.readline() == "held\n"
    return p


def _waited(entry: Path, wait: float) -> float:
    t0 = time.monotonic()
    with building(entry, wait):
        return time.monotonic() - t0


def test_a_builder_waits_for_a_live_holder_not_a_dead_or_stopped_one(tmp_path):
    entry = tmp_path / "entry"
    p = _holder(entry, "1.5")  # building: the next one waits until it is done
    assert 1.0 < _waited(entry, 60) < 30
    p.wait()
    p = _holder(entry, "die")  # killed while building: the kernel let go of its lock
    p.wait()
    assert _waited(entry, 60) < 1.0
    p = _holder(entry, "120")  # stopped (or hung): waited for as long as asked, then built anyway
    try:
        assert 0.4 < _waited(entry, 0.5) < 30
    finally:
        p.kill()
        p.wait()


def test_no_lock_to_be_had_builds_anyway(tmp_path):
    """A cache folder that is not there or cannot be written (procfs): no lock, no error of its
    own; what the build then does with that folder says what is wrong (its one line)."""
    for entry in (tmp_path / "missing" / "entry", Path("/proc/dsmc-codegen-entry")):
        assert _waited(entry, 60) < 1.0
        assert not os.path.lexists(f"{entry}.lock")

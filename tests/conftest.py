"""Shared fixtures. Hypothesis is derandomised everywhere (CI or not) so a failure
reproduces from the same command; its example database is off for the same reason."""

from __future__ import annotations

import contextlib
import io
import os
import re
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

settings.register_profile("ci", derandomize=True, database=None, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("dev", derandomize=True, database=None, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "dev"))


@pytest.hookimpl(tryfirst=True)
def pytest_cmdline_main(config):
    """``-n N`` without ``--dist``: xdist's worksteal schedule, where an idle worker takes tests
    from a busy one's queue, so that the suite does not end on one core running a file's last
    long proofs (the whole suite 379 s with xdist's default, 362 s with this, back to back on a
    2-core machine). A hook, not an addopts ``--dist``, so that ``-p no:xdist`` still works."""
    if getattr(config.option, "numprocesses", None) and getattr(config.option, "dist", None) == "no":
        config.option.dist = "worksteal"

from dsmc_codegen.api import Options, emit  # noqa: E402
from dsmc_codegen.fixed.formats import parse_format  # noqa: E402
from dsmc_codegen.design.model import Design  # noqa: E402
from dsmc_codegen.cli.main import main  # noqa: E402

REPO = Path(__file__).resolve().parent.parent


def run_cli(*args, cwd=None) -> subprocess.CompletedProcess:
    """``dsmc-codegen ARGS`` in this process (its ``main``, what the script calls): the exit
    status and what it printed, as ``subprocess.run`` gives them. A Python start-up is 0.4 s of
    imports, and the suite ran the command some 370 times; an exception that escapes ``main``
    fails the test as its traceback would fail a user, and a Python warning reaches stderr as
    in a process. What only a process shows (the interpreter's exit, a closed or full stdout,
    the environment it starts with) is tested as one (tests/test_hostile_env.py)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.ExitStack() as stack:
        if cwd is not None:
            stack.enter_context(contextlib.chdir(cwd))
        stack.enter_context(contextlib.redirect_stdout(out))
        stack.enter_context(contextlib.redirect_stderr(err))
        stack.enter_context(warnings.catch_warnings())
        warnings.simplefilter("default")
        warnings.showwarning = lambda msg, cat, fn, ln, file=None, line=None: sys.stderr.write(
            warnings.formatwarning(msg, cat, fn, ln, line))
        try:
            code = main([str(a) for a in args])
        except SystemExit as exc:  # argparse's --help, --version and usage errors
            code = exc.code if isinstance(exc.code, int) else 1
    return subprocess.CompletedProcess(list(args), code, out.getvalue(), err.getvalue())


def write(files: dict[str, str], where: Path) -> Path:
    where.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (where / name).write_text(text, encoding="utf-8")
    return where


@pytest.fixture
def generate(tmp_path):
    """generate(design, "q15", prefix=..., **options) -> directory with the files."""
    counter = iter(range(10_000))

    def _gen(design: Design | None = None, fmt: str = "f32", prefix: str = "dsmc", **options) -> Path:
        files = emit(design or Design(), Options(parse_format(fmt), prefix=prefix, **options))
        return write(files, tmp_path / f"gen{next(counter)}")

    return _gen


def have(tool: str) -> bool:
    return shutil.which(tool) is not None


_DEFINE = re.compile(r"^#define (\w+) (.*?)(?=\s*(?:/\*|$))", re.M)
_INT = re.compile(r"(?<![\w.])(-?\d+)(?=[uL)]*\s*$|[uL]?\)+\s*$)")
_FLOAT = re.compile(r"^\(?(-?[0-9.]+(?:e[+-]?\d+)?)(f?)\)?$")


def mutants(text: str, fmt) -> list[tuple[str, str]]:
    """(macro name, mutated text) for every constant #define of a generated .c."""
    out = []
    for m in _DEFINE.finditer(text):
        name, body = m.group(1), m.group(2)
        if name.startswith("__STDC_"):  # C++ feature-test macros (their value is not read), not constants
            continue
        if name == "DSMC_SELECT" or name.startswith("DSMC_USE_"):  # sdcc's selection of the runtime's
            continue  # primitives: only whether they are defined is read (tests/test_runtime_select.py)
        if fmt.is_fixed:
            v = _INT.search(body)
            if not v:
                continue
            new = body[:v.start(1)] + str(int(v.group(1)) + 1) + body[v.end(1):]
        else:
            v = _FLOAT.match(body)
            if not v:
                continue
            t = np.float32 if fmt.name == "f32" else np.float64
            w = t(float(v.group(1)))
            for _ in range(16):
                w = np.nextafter(w, t(np.inf))
            lit = (str(w) if fmt.name == "f32" else repr(float(w))) + v.group(2)
            new = f"({lit})" if lit.startswith("-") else lit
        out.append((name, text[:m.start(2)] + new + text[m.end(2):]))
    return out


def shape8_forms(c_text: str) -> list[tuple[tuple[str, ...], int, int]]:
    """The 8-bit step's forms in a generated .c: (the flags that build that form, where its
    text starts, where it ends), avr-gcc's (DSMC_OB_GCC_FORM) then sdcc's (built with the
    primitives' avr-gcc forms, DSMC_OB_SAT_FIRST 1, so that a bound the sdcc build ignores is
    still seen)."""
    from dsmc_codegen.prove.build import SHAPE8_CFLAGS
    a = c_text.index("#if DSMC_8BIT_SHAPE && DSMC_OB_GCC_FORM")
    b = c_text.index("#elif DSMC_8BIT_SHAPE", a)
    e = c_text.index("#else", b)
    return [(SHAPE8_CFLAGS, a, b), ((*SHAPE8_CFLAGS, "-DDSMC_OB_GCC_FORM=0"), b, e)]


def in_form(text: str, c_text: str, start: int, end: int) -> str | None:
    """``text`` as it stands in that form of the 8-bit step (avr-gcc's reads xd_prev from a
    local, not from the state), if it occurs there exactly once."""
    for t in (text, text.replace("st->xd_prev", "xd_prev")):
        if c_text.count(t, start, end) == 1:
            return t
    return None

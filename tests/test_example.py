"""The example a user copies into their repository passes on freshly generated files,
and fails on tampered ones."""

import os
import subprocess
import sys

import pytest

from conftest import REPO


def _run(gen_dir):
    env = {**os.environ, "DSMC_GENERATED_DIR": str(gen_dir), "PYTHONPATH": str(REPO)}
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           str(REPO / "examples" / "test_generated_controller.py")],
                          capture_output=True, text=True, env=env)


@pytest.mark.slow
def test_example_passes_then_catches_a_change(tmp_path):
    gen = tmp_path / "generated"
    r = subprocess.run([sys.executable, "-m", "dsmc_codegen.cli", "--out", str(gen), "--no-verify"],
                       capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(REPO)})
    assert r.returncode == 0, r.stderr
    r = _run(gen)
    assert r.returncode == 0 and "1 passed" in r.stdout, r.stdout + r.stderr
    c = gen / "dsmc.c"
    text = c.read_text()
    old = next(ln for ln in text.splitlines() if ln.startswith("#define DSMC_K_SP "))
    mantissa = int(old.split("(int16_t)")[1].strip("() ").split(")")[0])
    c.write_text(text.replace(old, old.replace(f"{mantissa}", f"{mantissa - 1}", 1)))
    r = _run(gen)
    assert r.returncode == 1 and "dsmc.c is not what its config line generates" in r.stdout


def test_example_fails_on_a_missing_directory(tmp_path):
    """A wrong DSMC_GENERATED_DIR in a user's CI must fail, not skip."""
    r = _run(tmp_path / "nowhere")
    assert r.returncode == 1 and "1 failed" in r.stdout and "DSMC_GENERATED_DIR" in r.stdout

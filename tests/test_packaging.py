"""The wheel carries the templates and the C runtime, and the installed command works
from any directory."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from conftest import REPO

pytestmark = pytest.mark.slow  # builds and installs a wheel


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q",
                        "-w", str(out), str(REPO)], capture_output=True, text=True)
    if r.returncode != 0 and "No module named" in r.stderr:
        pytest.skip(f"cannot build a wheel here: {r.stderr.strip().splitlines()[-1]}")
    assert r.returncode == 0, r.stderr
    return next(out.glob("dsmc_codegen-*.whl"))


def test_wheel_contains_templates_and_runtime(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for f in ("dsmc_codegen/templates/controller.h.j2", "dsmc_codegen/templates/float.c.j2",
              "dsmc_codegen/templates/fixed.c.j2", "dsmc_codegen/templates/pid_float.c.j2",
              "dsmc_codegen/templates/pid_fixed.c.j2", "dsmc_codegen/c_runtime/dsmc_runtime.h",
              "dsmc_codegen/c_runtime/dsmc_fixed.h", "dsmc_codegen/cmake/DsmcCodegenConfig.cmake",
              "dsmc_codegen/cmake/DsmcCodegenConfigVersion.cmake", "dsmc_codegen/templates/zoh_fixed.c.j2",
              "dsmc_codegen/templates/zoh_float.c.j2", "dsmc_codegen/docs/law.md", "dsmc_codegen/examples/plant.toml"):
        assert f in names, f


def test_installed_command_runs_from_another_directory(wheel, tmp_path):
    venv = tmp_path / "venv"
    # no pip of its own (ensurepip was 4 of the test's 7 s): this environment's pip installs into it
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", "--without-pip", str(venv)], check=True)
    py = venv / "bin" / "python"
    subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "-q", "--no-deps", "--force-reinstall",
                    str(wheel)], check=True, capture_output=True)
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    r = subprocess.run([str(venv / "bin" / "dsmc-codegen"), "--vectors", "1000"], cwd=work, capture_output=True,
                       text=True, env=env)
    assert r.returncode == 0, r.stderr
    assert (work / "dsmc.c").is_file() and (work / "dsmc.h").is_file()
    # and it really used the installed copy, not this checkout
    r = subprocess.run([str(py), "-c", "import dsmc_codegen, sys; print(dsmc_codegen.__file__)"], cwd=work,
                       capture_output=True, text=True, env=env)
    assert str(venv) in r.stdout
    # the CMake package of the installed copy finds its own dsmc-codegen, with no PATH to it
    cmake_dir = subprocess.run([str(venv / "bin" / "dsmc-codegen"), "--cmake-dir"], capture_output=True, text=True,
                               env=env, check=True).stdout.strip()
    assert cmake_dir.startswith(str(venv))
    if shutil.which("cmake"):
        (work / "CMakeLists.txt").write_text("cmake_minimum_required(VERSION 3.16)\nproject(p C)\n"
                                             "find_package(DsmcCodegen CONFIG REQUIRED)\n"
                                             'message(STATUS "tool: ${DSMC_CODEGEN_EXECUTABLE} ${DsmcCodegen_VERSION}")\n')
        bare = {**env, "PATH": "/usr/bin:/bin"}
        r = subprocess.run(["cmake", "-S", str(work), "-B", str(work / "b"), f"-DDsmcCodegen_DIR={cmake_dir}"],
                           capture_output=True, text=True, env=bare)
        assert r.returncode == 0 and f"tool: {venv}/bin/dsmc-codegen 0.1.0" in r.stdout, r.stderr


def _readme_block(title: str) -> str:
    text = (REPO / "README.md").read_text(encoding="utf-8")
    section = text[text.index(f"## {title}"):]
    return section[section.index("```python") + len("```python"):section.index("```", section.index("```python") + 9)]


def test_readme_python_example_runs(tmp_path, monkeypatch):
    """The README's 'From Python' block, run as written: the default files are exactly
    what the CLI writes, and it writes them."""
    monkeypatch.chdir(tmp_path)
    exec(compile(_readme_block("From Python"), "README.md", "exec"), {})
    written = sorted(p.name for p in (tmp_path / "generated").iterdir())
    assert written == ["dsmc.c", "dsmc.h", "dsmc_fixed.h", "dsmc_report.json", "dsmc_report.md", "dsmc_runtime.h"]
    r = subprocess.run([sys.executable, "-m", "dsmc_codegen.cli", "--out", str(tmp_path / "cli"), "--no-verify"],
                       capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(REPO)})
    assert r.returncode == 0, r.stderr
    for name in written:
        assert (tmp_path / "generated" / name).read_text() == (tmp_path / "cli" / name).read_text()

"""The CMake package (dsmc-codegen --cmake-dir): examples/cmake configured, built and tested with
Ninja and with Make, a no-op rebuild that regenerates nothing, a changed TOML that regenerates,
a cross build with avr-gcc, and the one-line errors of the functions."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import REPO, have

pytestmark = [pytest.mark.slow, pytest.mark.skipif(not have("cmake"), reason="cmake not installed (CI installs it)")]

BIN = str(Path(sys.executable).parent)  # where this environment's dsmc-codegen is
ENV = {**os.environ, "PATH": BIN + os.pathsep + os.environ.get("PATH", "")}


def _cmake_dir() -> str:
    r = subprocess.run([sys.executable, "-m", "dsmc_codegen.cli", "--cmake-dir"], capture_output=True, text=True,
                       check=True)
    return r.stdout.strip()


def _run(cmd, cwd=None, check=True):
    return subprocess.run(cmd, cwd=cwd, env=ENV, capture_output=True, text=True, check=check)


def test_cmake_dir_holds_the_package():
    d = Path(_cmake_dir())
    assert (d / "DsmcCodegenConfig.cmake").is_file() and (d / "DsmcCodegenConfigVersion.cmake").is_file()


@pytest.mark.parametrize("generator", ["Ninja", "Unix Makefiles"])
def test_example_builds_runs_and_proves(tmp_path, generator):
    if generator == "Ninja" and not have("ninja"):
        pytest.skip("ninja not installed (CI installs it)")
    src = tmp_path / "src"
    shutil.copytree(REPO / "examples" / "cmake", src)
    build = tmp_path / "build"
    _run(["cmake", "-S", str(src), "-B", str(build), "-G", generator, f"-DDsmcCodegen_DIR={_cmake_dir()}"])
    out = _run(["cmake", "--build", str(build)]).stdout
    assert "dsmc-codegen: generating piezo" in out
    run = _run([str(build / "step_response")])
    last = run.stdout.strip().splitlines()[-1]
    assert "x =  20.00" in last, run.stdout  # the 20 um step settled
    test = _run(["ctest", "--output-on-failure"], cwd=build)
    assert "100% tests passed" in test.stdout, test.stdout
    again = _run(["cmake", "--build", str(build)]).stdout
    assert "generating" not in again  # nothing changed: nothing generated or rebuilt
    c_file = build / "piezo" / "piezo.c"
    good = c_file.read_text()
    c_file.write_text(good.replace("#define PIEZO_K_G_H ", "#define PIEZO_K_G_H 1 + ", 1))  # a constant corrupted
    assert c_file.read_text() != good
    failed = _run(["ctest", "--output-on-failure"], cwd=build, check=False)
    assert failed.returncode != 0 and "piezo_verify" in failed.stdout, failed.stdout
    c_file.write_text(good)
    (src / "piezo.toml").write_text((src / "piezo.toml").read_text().replace("T = 1e-4", "T = 5e-5"))
    changed = _run(["cmake", "--build", str(build)]).stdout
    assert "dsmc-codegen: generating piezo" in changed
    assert "T = 5e-05" in (build / "piezo" / "piezo.h").read_text()


def test_cross_build_with_avr_gcc(tmp_path):
    if not have("avr-gcc"):
        pytest.skip("avr-gcc not installed (CI installs it)")
    src = tmp_path / "src"
    src.mkdir()
    shutil.copy(REPO / "examples" / "cmake" / "piezo.toml", src)
    (src / "avr.cmake").write_text("set(CMAKE_SYSTEM_NAME Generic)\nset(CMAKE_C_COMPILER avr-gcc)\n"
                                  'set(CMAKE_C_FLAGS_INIT "-mmcu=atmega328p -Os")\n'
                                  "set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)\n")
    (src / "CMakeLists.txt").write_text("cmake_minimum_required(VERSION 3.16)\nproject(fw C)\n"
                                       "find_package(DsmcCodegen 0.1 CONFIG REQUIRED)\n"
                                       "dsmc_codegen_add(ctl CONFIG piezo.toml ARGS --T 4e-3)\n"
                                       "add_executable(fw.elf fw.c)\ntarget_link_libraries(fw.elf PRIVATE ctl)\n")
    (src / "fw.c").write_text('#include "dsmc.h"\nstatic dsmc_state_t st;\nvolatile int16_t adc, dac;\n'
                              "int main(void) { dsmc_init(&st, 0, 0); for (;;) { dac = dsmc_step(&st, adc, 1000); } }\n")
    build = tmp_path / "build"
    _run(["cmake", "-S", str(src), "-B", str(build), f"-DCMAKE_TOOLCHAIN_FILE={src / 'avr.cmake'}",
          f"-DDsmcCodegen_DIR={_cmake_dir()}"])
    _run(["cmake", "--build", str(build)])
    head = _run(["avr-objdump", "-f", str(build / "fw.elf")]).stdout
    assert "elf32-avr" in head


@pytest.mark.parametrize("body, message", [
    ("dsmc_codegen_add(c)", "dsmc_codegen_add(c): CONFIG <file.toml> is required"),
    ("dsmc_codegen_add(c CONFIG nope.toml)", "dsmc_codegen_add(c): CONFIG"),
    ('file(WRITE ${CMAKE_CURRENT_SOURCE_DIR}/b.toml "[sampling]\\nT = -1\\n")\ndsmc_codegen_add(c CONFIG b.toml)',
     "sampling.T: must be positive"),
    ("dsmc_codegen_add_test(c)", "dsmc_codegen_add_test(c): no target c"),
])
def test_errors_are_one_message(tmp_path, body, message):
    src = tmp_path / "src"
    src.mkdir()
    (src / "CMakeLists.txt").write_text("cmake_minimum_required(VERSION 3.16)\nproject(e C)\n"
                                       f"find_package(DsmcCodegen CONFIG REQUIRED)\n{body}\n")
    r = _run(["cmake", "-S", str(src), "-B", str(tmp_path / "b"), f"-DDsmcCodegen_DIR={_cmake_dir()}"], check=False)
    assert r.returncode != 0 and message in r.stderr.replace("\n  ", " "), r.stderr

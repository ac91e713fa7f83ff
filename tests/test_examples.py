"""The example firmware builds, through the CMake package, warning-free under its cross
toolchain: examples/avr-atmega328p (integer I/O, no float code) and examples/cortex-m0, which
runs on QEMU and prints its outputs, compared here with the Python integer reference."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from dsmc_codegen.api import Options, generate
from dsmc_codegen.design.config import design_from_mapping, load_toml

from conftest import REPO, have

pytestmark = [pytest.mark.slow, pytest.mark.skipif(not have("cmake"), reason="cmake not installed (CI installs it)")]
ENV = {**os.environ, "PATH": str(Path(sys.executable).parent) + os.pathsep + os.environ.get("PATH", "")}


def _build(example: str, toolchain: str, tmp_path: Path) -> tuple[Path, str]:
    src = tmp_path / "examples" / example
    shutil.copytree(REPO / "examples", tmp_path / "examples")
    build = tmp_path / "build"
    cmake_dir = subprocess.run([sys.executable, "-m", "dsmc_codegen.cli", "--cmake-dir"], capture_output=True,
                               text=True, check=True).stdout.strip()
    subprocess.run(["cmake", "-S", str(src), "-B", str(build), f"-DCMAKE_TOOLCHAIN_FILE={src / toolchain}",
                    f"-DDsmcCodegen_DIR={cmake_dir}"], env=ENV, capture_output=True, text=True, check=True)
    out = subprocess.run(["cmake", "--build", str(build)], env=ENV, capture_output=True, text=True)
    assert out.returncode == 0 and "warning" not in out.stdout + out.stderr, out.stdout + out.stderr
    return build / "firmware.elf", out.stdout


def test_avr_atmega328p(tmp_path):
    if not have("avr-gcc"):
        pytest.skip("avr-gcc not installed (CI installs it)")
    elf, _ = _build("avr-atmega328p", "avr-gcc.cmake", tmp_path)
    size = subprocess.run(["avr-size", str(elf)], capture_output=True, text=True, check=True).stdout
    text, data, bss = (int(v) for v in size.splitlines()[1].split()[:3])
    print(f"avr-atmega328p: flash {text + data} B, RAM {data + bss} B")  # the example's cost, in the test log
    syms = subprocess.run(["avr-nm", str(elf)], capture_output=True, text=True, check=True).stdout
    assert "__vector_11" in syms and "dsmc_step" in syms  # the Timer1 compare ISR steps the controller
    assert not any(f in syms for f in ("__addsf3", "__mulsf3", "__fixsfsi"))  # integer I/O: no float code
    assert text + data < 2048


def test_cortex_m0_runs_as_the_reference(tmp_path):
    if not (have("arm-none-eabi-gcc") and have("qemu-system-arm")):
        pytest.skip("arm-none-eabi-gcc or qemu-system-arm not installed (CI installs them)")
    elf, _ = _build("cortex-m0", "arm-none-eabi.cmake", tmp_path)
    run = subprocess.run(["qemu-system-arm", "-M", "microbit", "-display", "none", "-serial", "null", "-monitor",
                          "none", "-nodefaults", "-semihosting-config", "enable=on,target=native", "-kernel",
                          str(elf)], capture_output=True, text=True, timeout=60)
    got = [int(v) for v in (run.stdout + run.stderr).split()]  # QEMU writes semihosting output to stderr
    design = design_from_mapping({k: v for k, v in load_toml(REPO / "examples" / "cmake" / "piezo.toml").items()
                                  if k != "output"})
    gen = generate(design, Options("q15", law="zoh", prefix="piezo"))
    ref = gen.kind.integer_reference(gen.plan)
    ref.init(0, 0)
    want = []
    for n in range(64):  # main.c's inputs
        x_ref = 10000 if n >= 8 else 0
        x_meas = min((n - 10) * 400, 10000) if n >= 10 else 0
        want.append(int(ref.step(x_meas, x_ref)))
    assert got == want and len(set(got)) > 10, (got, want)


def _build_sketch(sketch: Path, library_src: Path, out: Path) -> str:
    """The sketch built as the Arduino AVR core would: the .ino as C++ with Arduino.h first, the
    library's .c as C, one link for the ATmega328P; returns avr-nm's symbols."""
    stub = REPO / "tests" / "arduino_stub"
    out.mkdir(parents=True, exist_ok=True)
    cpp = out / "sketch.cpp"
    cpp.write_text('#include <Arduino.h>\n' + sketch.read_text())
    mcu = ["-mmcu=atmega328p", "-DF_CPU=16000000UL", "-Os"]
    objs = []
    for src in library_src.glob("*.c"):
        obj = out / (src.stem + ".o")
        subprocess.run(["avr-gcc", *mcu, "-std=gnu11", "-Wall", "-Wextra", "-Werror", "-c", str(src), "-o", str(obj)],
                       check=True)
        objs.append(obj)
    for src in (cpp, stub / "core.cpp"):
        obj = out / (src.stem + ".o")
        subprocess.run(["avr-g++", *mcu, "-std=gnu++11", "-fno-exceptions", "-Wall", "-Wextra", "-Werror", "-I",
                        str(stub), "-I", str(library_src), "-c", str(src), "-o", str(obj)], check=True)
        objs.append(obj)
    elf = out / "sketch.elf"
    subprocess.run(["avr-gcc", *mcu, *map(str, objs), "-o", str(elf)], check=True)
    size = subprocess.run(["avr-size", str(elf)], capture_output=True, text=True, check=True).stdout
    print(f"{sketch.name}: {size.splitlines()[1]}")
    return subprocess.run(["avr-nm", str(elf)], capture_output=True, text=True, check=True).stdout


def test_arduino_library(tmp_path):
    if not (have("avr-gcc") and have("avr-g++")):
        pytest.skip("avr-gcc/avr-g++ not installed (CI installs them)")
    lib = tmp_path / "DsmcController"
    shutil.copytree(REPO / "examples" / "arduino" / "DsmcController", lib)
    props = dict(line.split("=", 1) for line in (lib / "library.properties").read_text().splitlines() if "=" in line)
    assert props["name"] == "DsmcController" and props["architectures"] == "avr" and props["includes"] == "dsmc.h"
    subprocess.run([sys.executable, "-m", "dsmc_codegen.cli", "--config",
                    str(REPO / "examples" / "avr-atmega328p" / "controller.toml"), "--out", str(lib / "src"), "-q"],
                   check=True, env=ENV)
    syms = _build_sketch(lib / "examples" / "StepResponse" / "StepResponse.ino", lib / "src", tmp_path / "b")
    assert "dsmc_step" in syms and not any(f in syms for f in ("__addsf3", "__mulsf3", "__fixsfsi"))


def test_platformio_project(tmp_path):
    """The layout PlatformIO reads, and its pre-build script run by hand: the files land in
    lib/dsmc/ and a second run rewrites none; then the build PlatformIO would make."""
    import configparser
    if not (have("avr-gcc") and have("avr-g++")):
        pytest.skip("avr-gcc/avr-g++ not installed (CI installs them)")
    proj = tmp_path / "pio"
    shutil.copytree(REPO / "examples" / "platformio", proj)
    ini = configparser.ConfigParser()
    ini.read(proj / "platformio.ini")
    env = ini["env:uno"]
    assert env["platform"] == "atmelavr" and env["framework"] == "arduino" and env["extra_scripts"] == "pre:generate.py"
    subprocess.run([sys.executable, str(proj / "generate.py")], check=True, env=ENV)
    lib = proj / "lib" / "dsmc"
    mtimes = {p.name: p.stat().st_mtime_ns for p in lib.iterdir()}
    assert {"dsmc.c", "dsmc.h", "dsmc_fixed.h", "dsmc_runtime.h"} <= set(mtimes)
    subprocess.run([sys.executable, str(proj / "generate.py")], check=True, env=ENV)
    assert {p.name: p.stat().st_mtime_ns for p in lib.iterdir()} == mtimes  # a no-op rewrites nothing
    syms = _build_sketch(proj / "src" / "main.cpp", lib, tmp_path / "b")
    assert "dsmc_step" in syms

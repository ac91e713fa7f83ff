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

"""The state struct's layout (issue 23, point 12): the fields of every generated ``P_state_t``
(the paper's DSMC in every format and code shape, the PID, the ZOH law's regimes A and B,
float and fixed) are ordered by size, largest first, so that no target pads between them:
``sizeof`` is the sum of the fields' sizes rounded up to the struct's alignment, the least a
C compiler can give, on a 32-bit target (gcc -m32, arm-none-eabi-gcc), on the host and on
the AVR; ``-Wpadded -Werror`` holds wherever the fields' sizes allow no tail padding (where
they do not, e.g. 3 int16 and 2 int32 on a 32-bit target, -Wpadded's only word is the tail's).
The order is part of the runtime ABI: its number is the one the runtime header and every
generated ``.c`` carry."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

from dsmc_codegen.api import Options, emit
from dsmc_codegen.contract import RUNTIME_ABI
from dsmc_codegen.design.model import Design
from dsmc_codegen.errors import DsmcError
from dsmc_codegen.prove.build import read_state_fields

from conftest import REPO, have, write

REGIME_A, REGIME_B = 1e-4, 4e-3  # the ZOH law on the paper's plant: omega_n T = 0.24 and 9.75

# (id, T, Options keywords): every kind, format and code shape whose state differs
CASES = [
    ("dsmc-f32", 4e-3, dict(format="f32")),
    ("dsmc-f64", 4e-3, dict(format="f64")),
    ("pid-f32", 4e-3, dict(format="f32", controller="pid")),
    ("pid-f64", 4e-3, dict(format="f64", controller="pid")),
    ("zohA-f32", REGIME_A, dict(format="f32", law="zoh")),
    ("zohB-f64", REGIME_B, dict(format="f64", law="zoh")),
    ("dsmc-q15", 4e-3, dict(format="q15")),
    ("dsmc-q15-ed", 4e-3, dict(format="q15", grouping="ed")),
    ("dsmc-q15-di", 4e-3, dict(format="q15", grouping="di")),
    ("dsmc-q15-wide", 4e-3, dict(format="q15", grouping="wide")),
    ("dsmc-q15-acc64", 4e-3, dict(format="q15", acc_bits=64)),
    ("dsmc-q15-acc64-sig", 4e-3, dict(format="q15", acc_bits=64, grouping="sig")),
    ("dsmc-Q2.13", 4e-3, dict(format="Q2.13")),
    ("dsmc-q31", 4e-3, dict(format="q31")),
    ("dsmc-q31-sig", 4e-3, dict(format="q31", grouping="sig")),
    ("dsmc-Q0.7", 4e-3, dict(format="Q0.7")),
    ("dsmc-Q0.7-acc64", 4e-3, dict(format="Q0.7", acc_bits=64)),
    ("dsmc-Q0.7-acc64-sig", 4e-3, dict(format="Q0.7", acc_bits=64, grouping="sig")),
    ("pid-q15", 4e-3, dict(format="q15", controller="pid")),
    ("pid-q15-acc64", 4e-3, dict(format="q15", controller="pid", acc_bits=64)),
    ("pid-q31", 4e-3, dict(format="q31", controller="pid")),
    ("pid-Q0.7-acc64", 4e-3, dict(format="Q0.7", controller="pid", acc_bits=64)),
    ("zohB-q15", REGIME_B, dict(format="q15", law="zoh")),
    ("zohB-q15-acc64", REGIME_B, dict(format="q15", law="zoh", acc_bits=64)),
    ("zohB-q31", REGIME_B, dict(format="q31", law="zoh")),
    ("zohB-Q0.7", REGIME_B, dict(format="Q0.7", law="zoh")),
    ("zohA-q15", REGIME_A, dict(format="q15", law="zoh")),
    ("zohA-q31", REGIME_A, dict(format="q31", law="zoh")),
    ("zohA-Q0.7", REGIME_A, dict(format="Q0.7", law="zoh")),
]
IDS = [c[0] for c in CASES]
BYTES = {"int8_t": 1, "int16_t": 2, "uint16_t": 2, "int32_t": 4, "float": 4, "int64_t": 8, "double": 8}


def files_of(T: float, kw: dict) -> dict[str, str]:
    return dict(emit(Design(T=T), Options(**kw)))


def state_of(files: dict[str, str]) -> tuple[str, list[tuple[str, str, int]]]:
    """The prefix and ``(C type, name, nominal bytes)`` of every field of its state, in struct order."""
    header = next(n for n in files if n.endswith(".h") and not n.startswith("dsmc_"))
    P = header[:-2]
    text = files[header]
    io = {name: ctype for ctype, name in re.findall(rf"typedef (\w+) ({P}_[xu]_t);", text)}
    return P, [(t, n, BYTES[io.get(t, t)]) for t, n in read_state_fields(text, P)]


@pytest.mark.parametrize("T, kw", [c[1:] for c in CASES], ids=IDS)
def test_fields_are_ordered_by_size(T, kw):
    """Largest first, the kind's own order kept among fields of one size; the field names
    (the C API) are the kind's as before; the header says so."""
    files = files_of(T, kw)
    P, fields = state_of(files)
    sizes = [b for _, _, b in fields]
    assert sizes == sorted(sizes, reverse=True), fields
    assert "ordered by size" in files[f"{P}.h"]


def test_field_names_and_order_within_a_size_are_the_kinds():
    """The C API's names do not change with the order; a stable sort keeps x2, x3, xd_prev."""
    _, q15 = state_of(files_of(4e-3, dict(format="q15")))
    assert [n for _, n, _ in q15] == ["u_prev", "eps_i", "x2", "x3", "xd_prev"]
    _, f32 = state_of(files_of(4e-3, dict(format="f32")))
    assert [n for _, n, _ in f32] == ["x2", "x3", "xd_prev", "u_prev", "eps"]
    _, zoh = state_of(files_of(REGIME_A, dict(format="q15", law="zoh")))
    assert [n for _, n, _ in zoh] == ["dc_prev", "psi", "iota", "s", "x2", "x3", "xd_prev", "u_prev", "u_prev2"]


def test_the_runtime_abi_number_moved_with_the_layout():
    """ABI 2: the state's fields by size. The runtime header, the Python contract and every
    generated .c's check carry the same number."""
    runtime = (REPO / "c_runtime" / "dsmc_runtime.h").read_text(encoding="utf-8")
    assert re.search(r"^#define DSMC_RUNTIME_ABI (\d+)$", runtime, re.M).group(1) == str(RUNTIME_ABI) == "2"
    for T, kw in ((4e-3, dict(format="q15")), (4e-3, dict(format="f32", controller="pid")),
                  (REGIME_A, dict(format="q31", law="zoh"))):
        files = files_of(T, kw)
        c = next(text for name, text in files.items() if name.endswith(".c"))
        assert f"#if DSMC_RUNTIME_ABI != {RUNTIME_ABI}\n" in c
        assert files["dsmc_runtime.h"] == runtime


# The compilers: (name, command); the 32-bit ones are what the issue measured. gcc -m32 needs
# no 32-bit libc for a header with -ffreestanding (<stdint.h> is then gcc's own).
COMPILERS = {
    "host": ["gcc"],
    "i386": ["gcc", "-m32", "-ffreestanding"],
    "cortex-m0": ["arm-none-eabi-gcc", "-mcpu=cortex-m0", "-mthumb"],
    "avr": ["avr-gcc", "-mmcu=atmega328p"],
}
FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wpadded", "-fsyntax-only"]
TAIL = "padding struct size to alignment boundary"


def probe(P: str, fields) -> str:
    """Static assertions (a negative array size fails the build): sizeof is the sum of the
    fields' sizes rounded up to the struct's alignment; and that sum, so the test knows
    whether the target leaves tail padding at all."""
    total = " + ".join(f"sizeof(((const {P}_state_t *)0)->{n})" for _, n, _ in fields)
    align = f"__alignof__({P}_state_t)"
    return (f'#include "{P}.h"\n'
            f"#define SUM ({total})\n"
            f"#define ALIGN {align}\n"
            f"typedef char least_size[sizeof({P}_state_t) == (SUM + ALIGN - 1) / ALIGN * ALIGN ? 1 : -1];\n"
            f"typedef char no_tail_padding[(SUM % ALIGN == 0) == NO_TAIL ? 1 : -1];\n")


def padded_diagnostics(cmd, d: Path, P: str, fields, no_tail: bool, werror: bool, extra: str = ""):
    src = d / "layout.c"
    src.write_text(probe(P, fields) + extra, encoding="utf-8")
    return subprocess.run([*cmd, *FLAGS, *(["-Werror"] if werror else []), f"-DNO_TAIL={int(no_tail)}",
                           "-I", str(d), str(src)], capture_output=True, text=True)


def expected_no_tail(fields, target: str) -> bool:
    """Whether the fields' sizes fill the struct's alignment on ``target``: an int64 or a
    double aligns to 4 on i386, to 8 on the host and the Cortex-M0, to 1 on the AVR (whose
    double is a float, 4 bytes)."""
    if target == "avr":
        return True
    cap = 4 if target == "i386" else 8
    total = sum(b for _, _, b in fields)
    align = min(max(b for _, _, b in fields), cap)
    return total % align == 0


@pytest.mark.slow
@pytest.mark.parametrize("target", list(COMPILERS))
def test_no_padding_where_the_sizes_allow(target, tmp_path):
    """Every case on ``target``: -Wpadded -Werror where the fields' sizes leave no tail
    padding; elsewhere -Wpadded's one warning is the tail's (none between fields), and
    sizeof is still the least a C struct of these fields can be."""
    cmd = COMPILERS[target]
    if not have(cmd[0]):
        pytest.skip(f"{cmd[0]} not installed")
    tails = []
    for name, T, kw in CASES:
        try:
            files = files_of(T, kw)
        except DsmcError as e:  # pragma: no cover - every case is a design the tool generates
            raise AssertionError(f"{name}: {e}") from e
        P, fields = state_of(files)
        d = write(files, tmp_path / name)
        no_tail = expected_no_tail(fields, target)
        proc = padded_diagnostics(cmd, d, P, fields, no_tail, werror=no_tail)
        assert proc.returncode == 0, f"{name} on {target}: {proc.stderr}"
        warned = [line for line in proc.stderr.splitlines() if "-Wpadded" in line]
        if no_tail:
            assert not warned, f"{name} on {target}: {warned}"
        else:
            assert len(warned) == 1 and TAIL in warned[0], f"{name} on {target}: {proc.stderr}"
            tails.append(name)
    if target == "avr":
        assert not tails
    if target in ("i386", "cortex-m0"):
        assert "dsmc-q15" in tails and "dsmc-q15-wide" not in tails  # 3 int16 + 2 int32; wide's uint16 fills it


@pytest.mark.skipif(not have("gcc"), reason="gcc not installed")
def test_default_q15_on_i386_pads_only_its_tail(tmp_path):
    """The default files as the issue measured them (gcc -Wpadded, a 32-bit target): no
    padding between fields; the 2 B at the end of 16 are the 32-bit alignment's."""
    files = files_of(4e-3, dict(format="q15"))
    P, fields = state_of(files)
    d = write(files, tmp_path / "q15")
    sizes = (f"typedef char fields_14[SUM == 14 ? 1 : -1];\n"
             f"typedef char struct_16[sizeof({P}_state_t) == 16 ? 1 : -1];\n")
    proc = padded_diagnostics(COMPILERS["i386"], d, P, fields, no_tail=False, werror=False, extra=sizes)
    assert proc.returncode == 0, proc.stderr
    warned = [line for line in proc.stderr.splitlines() if "-Wpadded" in line]
    assert len(warned) == 1 and TAIL in warned[0], proc.stderr

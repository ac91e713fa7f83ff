"""The state struct's layout (issue 23, point 12): the fields of every generated ``P_state_t``
(the paper's DSMC in every format and code shape, the PID, the ZOH law's regimes A and B,
float and fixed) are ordered by size, largest first, so that no target pads between them:
``sizeof`` is the sum of the fields' sizes rounded up to the struct's alignment, the least a
C compiler can give, on a 32-bit target (gcc -m32, arm-none-eabi-gcc), on the host and on
the AVR; ``-Wpadded -Werror`` holds wherever the fields' sizes allow no tail padding. Where
the kind's fields would leave 2 bytes of tail under 4-byte alignment (the default q15's 3 int16
and 2 int32) the state ends in ``uint16_t tag`` (``P_STATE_TAG``, which init writes and step
never touches), so that it is one size with no padding on the AVR and on 32-bit cores; the
tails that remain are named (int8 fields, and int64 on targets that align it to 8), where
-Wpadded's only word is the tail's. The order and the tag are part of the runtime ABI: its
number is the one the runtime header and every generated ``.c`` carry."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

import numpy as np

from dsmc_codegen.api import Options, emit
from dsmc_codegen.contract import RUNTIME_ABI, carried_digest, state_tag
from dsmc_codegen.design.model import Design
from dsmc_codegen.errors import DsmcError
from dsmc_codegen.prove.build import build_files, read_state_fields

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
    """Largest first, the kind's own order kept among fields of one size (the tag after the
    kind's 2-byte fields); the field names (the C API) are the kind's as before; the header
    says so."""
    files = files_of(T, kw)
    P, fields = state_of(files)
    sizes = [b for _, _, b in fields]
    assert sizes == sorted(sizes, reverse=True), fields
    assert "ordered by size" in files[f"{P}.h"]


def test_field_names_and_order_within_a_size_are_the_kinds():
    """The C API's names do not change with the order; a stable sort keeps x2, x3, xd_prev."""
    _, q15 = state_of(files_of(4e-3, dict(format="q15")))
    assert [n for _, n, _ in q15] == ["u_prev", "eps_i", "x2", "x3", "xd_prev", "tag"]
    _, f32 = state_of(files_of(4e-3, dict(format="f32")))
    assert [n for _, n, _ in f32] == ["x2", "x3", "xd_prev", "u_prev", "eps"]
    _, zoh = state_of(files_of(REGIME_A, dict(format="q15", law="zoh")))
    assert [n for _, n, _ in zoh] == ["dc_prev", "psi", "iota", "s", "x2", "x3", "xd_prev", "u_prev", "u_prev2",
                                      "tag"]


def test_the_runtime_abi_number_moved_with_the_layout():
    """ABI 3: the tail tag (ABI 2: the state's fields by size). The runtime header, the Python
    contract and every generated .c's check carry the same number."""
    runtime = (REPO / "c_runtime" / "dsmc_runtime.h").read_text(encoding="utf-8")
    assert re.search(r"^#define DSMC_RUNTIME_ABI (\d+)$", runtime, re.M).group(1) == str(RUNTIME_ABI) == "3"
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
    assert sorted(tails) == sorted(TAILS[target]), f"{target}: {tails}"


# The tails no 2-byte field fills, named: an odd sum of sizes (the int8 words of Q0.7) leaves 1
# or 3 bytes on every target that aligns the struct to 4; where int64 aligns to 8 (the host, the
# Cortex-M0) a sum of 4 mod 8 leaves 4 (q31's 28 bytes; 18 + the tag's 2 in q15 with --acc 64).
# Every other tail under 4-byte alignment was 2 bytes, and the tag fills it.
INT8_TAILS = ["dsmc-Q0.7", "dsmc-Q0.7-acc64", "dsmc-Q0.7-acc64-sig", "pid-Q0.7-acc64", "zohB-Q0.7", "zohA-Q0.7"]
ALIGN8_TAILS = ["dsmc-q15-acc64", "dsmc-q31", "dsmc-q31-sig", "pid-q31", "zohB-q15-acc64", "zohB-q31", "zohA-q31"]
TAILS = {"host": INT8_TAILS + ALIGN8_TAILS, "i386": INT8_TAILS, "cortex-m0": INT8_TAILS + ALIGN8_TAILS, "avr": []}
# The cases whose state ends in the tag: the kind's fields sum to 2 mod 4, the largest 4 or 8 bytes
TAGGED = ["dsmc-q15", "dsmc-q15-ed", "dsmc-q15-di", "dsmc-q15-acc64", "dsmc-q15-acc64-sig", "dsmc-Q2.13", "pid-q15",
          "pid-q15-acc64", "zohB-q15", "zohB-q15-acc64", "zohA-q15"]


def test_the_tag_is_where_the_kinds_fields_leave_two_bytes():
    """``uint16_t tag``, last, exactly where the kind's fields sum to 2 mod 4 with a field of 4
    bytes or more; ``P_STATE_TAG`` is defined where it is (and nowhere else), 16 bits of the
    inputs digest, not 0; a state without the tag is as it was."""
    tagged = []
    for name, T, kw in CASES:
        files = files_of(T, kw)
        P, fields = state_of(files)
        header, PU = files[f"{P}.h"], P.upper()
        own = [f for f in fields if f[1] != "tag"]
        sizes = [b for _, _, b in own]
        has = len(own) < len(fields)
        assert has == (sum(sizes) % 4 == 2 and max(sizes) >= 4), name
        define = re.search(rf"^#define {PU}_STATE_TAG \(\(uint16_t\)0x([0-9A-F]{{4}})u\)$", header, re.M)
        assert bool(define) == has and (f"{PU}_STATE_TAG" in header) == has, name
        if has:
            tagged.append(name)
            assert fields[-1][:2] == ("uint16_t", "tag"), name
            value = int(define.group(1), 16)
            assert value == state_tag(carried_digest(header)) != 0, name
            assert define.group(1) in carried_digest(header).upper() or value == 1, name  # 16 of its 32 bits
            c = next(text for n, text in files.items() if n.endswith(".c"))
            assert c.count(f"st->tag = {PU}_STATE_TAG;") == 1 and c.count("st->tag") == 1, name  # init only
    assert tagged == TAGGED


def test_state_tag_is_never_zero():
    assert state_tag("0000abcd") == 0xABCD and state_tag("12340000") == 0x1234 and state_tag("00000000") == 1


@pytest.mark.parametrize("target", ["i386", "cortex-m0", "avr"])
def test_default_q15_has_no_padding(target, tmp_path):
    """The default files as the issue measured them (gcc -Wpadded): -Wpadded -Werror holds on
    32-bit targets and the AVR alike, the 16 bytes of fields (the tag's 2 with them) are the
    struct's 16 everywhere."""
    cmd = COMPILERS[target]
    if not have(cmd[0]):
        pytest.skip(f"{cmd[0]} not installed")
    files = files_of(4e-3, dict(format="q15"))
    P, fields = state_of(files)
    d = write(files, tmp_path / "q15")
    sizes = (f"typedef char fields_16[SUM == 16 ? 1 : -1];\n"
             f"typedef char struct_16[sizeof({P}_state_t) == 16 ? 1 : -1];\n")
    proc = padded_diagnostics(cmd, d, P, fields, no_tail=True, werror=True, extra=sizes)
    assert proc.returncode == 0, proc.stderr
    assert "-Wpadded" not in proc.stderr, proc.stderr


@pytest.mark.parametrize("T, kw", [(4e-3, dict(format="q15")), (4e-3, dict(format="q15", controller="pid")),
                                   (REGIME_A, dict(format="q15", law="zoh"))], ids=["dsmc", "pid", "zohA"])
def test_init_sets_the_tag_and_steps_leave_it(T, kw):
    """Through cffi: a zeroed state (a .bss one) does not carry P_STATE_TAG; P_init writes it,
    and 100 steps of random inputs leave it, on the C's own state struct."""
    files = files_of(T, kw)
    P, _ = state_of(files)
    tag = state_tag(carried_digest(files[f"{P}.h"]))
    ctrl = build_files(files, P)
    st = ctrl.new_state()  # cffi zeroes it
    assert st.tag == 0 != tag
    ctrl.init(st, 100, -200)
    assert st.tag == tag
    rng = np.random.default_rng(1)
    for xm, xr in rng.integers(-32768, 32768, size=(100, 2)).tolist():
        ctrl.step(st, xm, xr)
        assert st.tag == tag


def test_a_tagged_reference_has_lanes_only_where_the_reference_has():
    """prove.verify.Tagged adds the tag to ``c_state`` and keeps the rest of the reference: a
    reference without ``over_lanes`` (a float emulation) still has none, so run_traced_runs
    steps it run by run; one with lanes gives lanes whose state carries the tag too."""
    from dsmc_codegen.api import generate
    from dsmc_codegen.controllers.base import run_traced_runs
    from dsmc_codegen.prove.verify import Tagged
    gen = generate(Design(), Options(format="q15"))
    emu = Tagged(gen.kind.float_emulation(Design(), 32), 0x1234)
    assert not hasattr(emu, "over_lanes")
    ref = Tagged(gen.kind.integer_reference(gen.plan), 0x1234)
    assert hasattr(ref, "over_lanes")
    runs = [([1, 2, 3], [4, 5, 6], 0, 0), ([7, 8], [9, 10], 5, -5)]
    traced = run_traced_runs(ref, runs)  # over its lanes
    assert [s["tag"] for _, s in traced] == [[0x1234] * 4, [0x1234] * 3]

"""The state struct's layout (issue 23, point 12): the fields of every generated ``P_state_t``
(the paper's DSMC in every format and code shape, the PID, the ZOH law's regimes A and B,
float and fixed) are ordered by size, largest first, so that no target pads between them,
and the tail tags after them, smallest first, fill the struct to a multiple of its largest
field's size: a ``uint8_t tag8`` where the fields' sizes sum to an odd number, a ``uint16_t
tag`` where 2 bytes remain under 4-byte alignment (the default q15's 3 int16 and 2 int32), a
``uint32_t tag32`` where 4 remain under 8-byte alignment (q31's int64). Each holds bits of the
inputs digest (``P_STATE_TAG8``, ``P_STATE_TAG``, ``P_STATE_TAG32``, never 0), init writes it
and step never touches it. So every state is one size with no padding on every target: the
host (x86-64), gcc -m32, the Cortex-M0, RV32 and the AVR, where ``-Wpadded -Werror`` holds and
``sizeof`` is the sum of the fields (the AVR's double is 4 bytes, its one difference). The
order and the tags are part of the runtime ABI: its number is the one the runtime header and
every generated ``.c`` carry."""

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
# The matrix, each format under each law: what the cases above do not already hold
MATRIX_FORMATS = {"q15": dict(format="q15"), "q31": dict(format="q31"), "Q0.7": dict(format="Q0.7"),
                  "Q3.12": dict(format="Q3.12"), "q15-acc64": dict(format="q15", acc_bits=64), "f32": dict(format="f32"),
                  "f64": dict(format="f64")}
MATRIX_LAWS = {"dsmc": (4e-3, {}), "zohA": (REGIME_A, dict(law="zoh")), "zohB": (REGIME_B, dict(law="zoh")),
               "pid": (4e-3, dict(controller="pid"))}
CASES += [(f"{law}-{fmt}", T, {**fkw, **lkw}) for fmt, fkw in MATRIX_FORMATS.items()
          for law, (T, lkw) in MATRIX_LAWS.items() if f"{law}-{fmt}" not in {c[0] for c in CASES}]
IDS = [c[0] for c in CASES]
BYTES = {"int8_t": 1, "uint8_t": 1, "int16_t": 2, "uint16_t": 2, "int32_t": 4, "uint32_t": 4, "float": 4, "int64_t": 8,
         "double": 8}
# The tail tags, smallest first: (field, C type, macro without the prefix)
TAGS = [("tag8", "uint8_t", "STATE_TAG8"), ("tag", "uint16_t", "STATE_TAG"), ("tag32", "uint32_t", "STATE_TAG32")]
TAG_NAMES = {name for name, _, _ in TAGS}


def files_of(T: float, kw: dict) -> dict[str, str]:
    return dict(emit(Design(T=T), Options(**kw)))


def state_of(files: dict[str, str]) -> tuple[str, list[tuple[str, str, int]]]:
    """The prefix and ``(C type, name, nominal bytes)`` of every field of its state, in struct order."""
    header = next(n for n in files if n.endswith(".h") and not n.startswith("dsmc_"))
    P = header[:-2]
    text = files[header]
    io = {name: ctype for ctype, name in re.findall(rf"typedef (\w+) ({P}_[xu]_t);", text)}
    return P, [(t, n, BYTES[io.get(t, t)]) for t, n in read_state_fields(text, P)]


def split_tags(fields):
    """The kind's fields and the tail tags (the fields from the first tag on)."""
    k = next((i for i, f in enumerate(fields) if f[1] in TAG_NAMES), len(fields))
    return fields[:k], fields[k:]


@pytest.mark.parametrize("T, kw", [c[1:] for c in CASES], ids=IDS)
def test_fields_are_ordered_by_size(T, kw):
    """The kind's fields largest first, its own order kept among fields of one size; the tags
    after them, smallest first, none among the kind's; the field names (the C API) are the
    kind's as before; the header says so."""
    files = files_of(T, kw)
    P, fields = state_of(files)
    own, tags = split_tags(fields)
    sizes = [b for _, _, b in own]
    assert sizes == sorted(sizes, reverse=True), fields
    assert [b for _, _, b in tags] == sorted({b for _, _, b in tags}), fields  # increasing, each size once
    assert not TAG_NAMES & {n for _, n, _ in own}, fields
    header = files[f"{P}.h"]
    assert "ordered by size" in header
    assert ("the tags after them, smallest first, fill the tail" in header) == (
        [b for _, _, b in fields] != sorted((b for _, _, b in fields), reverse=True))


def test_field_names_and_order_within_a_size_are_the_kinds():
    """The C API's names do not change with the order; a stable sort keeps x2, x3, xd_prev."""
    _, q15 = state_of(files_of(4e-3, dict(format="q15")))
    assert [n for _, n, _ in q15] == ["u_prev", "eps_i", "x2", "x3", "xd_prev", "tag"]
    _, f32 = state_of(files_of(4e-3, dict(format="f32")))
    assert [n for _, n, _ in f32] == ["x2", "x3", "xd_prev", "u_prev", "eps"]
    _, zoh = state_of(files_of(REGIME_A, dict(format="q15", law="zoh")))
    assert [n for _, n, _ in zoh] == ["dc_prev", "psi", "iota", "s", "x2", "x3", "xd_prev", "u_prev", "u_prev2",
                                      "tag"]
    _, zoh7 = state_of(files_of(REGIME_A, dict(format="Q0.7", law="zoh")))
    assert [n for _, n, _ in zoh7][-3:] == ["u_prev2", "tag8", "tag"]


def test_the_runtime_abi_number_moved_with_the_layout():
    """ABI 4: the tail tags fill every state to its largest field's size (ABI 3: the 2-byte tag
    alone; ABI 2: the state's fields by size). The runtime header, the Python contract and
    every generated .c's check carry the same number."""
    runtime = (REPO / "c_runtime" / "dsmc_runtime.h").read_text(encoding="utf-8")
    assert re.search(r"^#define DSMC_RUNTIME_ABI (\d+)$", runtime, re.M).group(1) == str(RUNTIME_ABI) == "4"
    for T, kw in ((4e-3, dict(format="q15")), (4e-3, dict(format="f32", controller="pid")),
                  (REGIME_A, dict(format="q31", law="zoh"))):
        files = files_of(T, kw)
        c = next(text for name, text in files.items() if name.endswith(".c"))
        assert f"#if DSMC_RUNTIME_ABI != {RUNTIME_ABI}\n" in c
        assert files["dsmc_runtime.h"] == runtime
        assert f"(DSMC_RUNTIME_ABI {RUNTIME_ABI})" in files[f"{state_of(files)[0]}.h"]


# The compilers: (name, command); the 32-bit ones are what the issue measured. gcc -m32 and
# RV32 need no libc for a header with -ffreestanding (<stdint.h> is then gcc's own). An int64_t
# or a double aligns to 8 on the host, the Cortex-M0 and RV32, to 4 on i386, to 1 on the AVR.
COMPILERS = {
    "host": ["gcc"],
    "i386": ["gcc", "-m32", "-ffreestanding"],
    "cortex-m0": ["arm-none-eabi-gcc", "-mcpu=cortex-m0", "-mthumb"],
    "rv32": ["riscv64-unknown-elf-gcc", "-march=rv32imc", "-mabi=ilp32", "-ffreestanding"],
    "avr": ["avr-gcc", "-mmcu=atmega328p"],
}
FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wpadded", "-Werror", "-fsyntax-only"]


def nominal_size(fields, target: str) -> int:
    """The sum of the fields' sizes: the struct's size on every target, with no padding. The
    AVR's double is a float (avr-gcc 5 has no -mdouble=64): its f64 states are smaller there."""
    return sum(4 if target == "avr" and b == 8 and t != "int64_t" else b for t, _, b in fields)  # 8 bytes: a double


def probe(P: str, fields, size: int) -> str:
    """Static assertions (a negative array size fails the build): sizeof is the sum of the
    fields' sizes on this target (no padding between them or after them), and that sum is
    ``size`` (the same struct everywhere)."""
    total = " + ".join(f"sizeof(((const {P}_state_t *)0)->{n})" for _, n, _ in fields)
    return (f'#include "{P}.h"\n'
            f"#define SUM ({total})\n"
            f"typedef char no_padding[sizeof({P}_state_t) == SUM ? 1 : -1];\n"
            f"typedef char the_same_size_everywhere[SUM == {size} ? 1 : -1];\n")


def compile_probe(cmd, d: Path, P: str, fields, size: int, extra: str = ""):
    src = d / "layout.c"
    src.write_text(probe(P, fields, size) + extra, encoding="utf-8")
    return subprocess.run([*cmd, *FLAGS, "-I", str(d), str(src)], capture_output=True, text=True)


@pytest.mark.slow
@pytest.mark.parametrize("target", list(COMPILERS))
def test_no_padding_and_one_size_on_every_target(target, tmp_path):
    """Every case on ``target``: -Wpadded -Werror (with -Wall -Wextra -Wpedantic -Wconversion)
    says nothing, and sizeof is the sum of the fields' sizes, the same sum on every target
    (the AVR's 4-byte double aside)."""
    cmd = COMPILERS[target]
    if not have(cmd[0]):
        pytest.skip(f"{cmd[0]} not installed")
    failed = []
    for name, T, kw in CASES:
        try:
            files = files_of(T, kw)
        except DsmcError as e:  # pragma: no cover - every case is a design the tool generates
            raise AssertionError(f"{name}: {e}") from e
        P, fields = state_of(files)
        d = write(files, tmp_path / name)
        proc = compile_probe(cmd, d, P, fields, nominal_size(fields, target))
        if proc.returncode != 0 or proc.stderr:
            failed.append(f"{name}: " + " | ".join(line for line in proc.stderr.splitlines()
                                                   if "warning" in line or "error" in line))
    assert not failed, f"{target}: {len(failed)} of {len(CASES)} states padded or of another size:\n" + "\n".join(failed)


def expected_tags(own_sizes: list[int]) -> list[str]:
    """The contract, written again: the tags that fill the kind's fields to a multiple of the
    largest one's size, smallest first, each at a multiple of its own size."""
    align, end, tags = max(own_sizes), sum(own_sizes), []
    for name, ctype, _ in TAGS:
        size = BYTES[ctype]
        if size < align and end % (2 * size) == size:
            tags.append(name)
            end += size
    assert end % align == 0
    return tags


# The tags of every case (the record of which states moved in ABI 4): the ABI 3 tag of
# q15 and Q2.13/Q3.12 stays alone (14, 10 or 26 bytes of int32 and int16; grouping wide's 16 need
# none); q31 takes a tag32 (28, 20, 52 bytes with int64), q15 with --acc 64 a tag32 after its tag
# (18 or 42 bytes: 6 to fill), Q0.7 a tag8 (11, 15 bytes) and a tag or a tag32 after it (9, 13,
# 21; 19 bytes).
TAGGED = {
    "dsmc-q15": ["tag"], "dsmc-q15-ed": ["tag"], "dsmc-q15-di": ["tag"], "dsmc-Q2.13": ["tag"],
    "dsmc-Q3.12": ["tag"], "pid-q15": ["tag"], "pid-Q3.12": ["tag"], "pid-q15-acc64": ["tag"],
    "dsmc-q15-acc64-sig": ["tag"], "zohA-q15": ["tag"], "zohB-q15": ["tag"], "zohA-Q3.12": ["tag"],
    "zohB-Q3.12": ["tag"],
    "dsmc-q15-acc64": ["tag", "tag32"], "zohA-q15-acc64": ["tag", "tag32"], "zohB-q15-acc64": ["tag", "tag32"],
    "dsmc-q31": ["tag32"], "dsmc-q31-sig": ["tag32"], "pid-q31": ["tag32"], "zohA-q31": ["tag32"],
    "zohB-q31": ["tag32"],
    "dsmc-Q0.7": ["tag8"], "dsmc-Q0.7-acc64": ["tag8"], "dsmc-Q0.7-acc64-sig": ["tag8", "tag32"],
    "pid-Q0.7": ["tag8", "tag"], "pid-Q0.7-acc64": ["tag8", "tag"], "zohA-Q0.7": ["tag8", "tag"],
    "zohB-Q0.7": ["tag8", "tag"],
}


def test_the_tags_fill_the_tail():
    """The tags are exactly those the kind's fields need, smallest first, each at a multiple of
    its size; ``P_STATE_TAG...`` is defined for each (and for no other), with its field's type,
    its width of the inputs digest (``contract.state_tag``), not 0; init writes each once and
    nothing else in the .c touches them; a state without tags has no macro."""
    tagged = {}
    for name, T, kw in CASES:
        files = files_of(T, kw)
        P, fields = state_of(files)
        header, PU = files[f"{P}.h"], P.upper()
        own, tags = split_tags(fields)
        names = [n for _, n, _ in tags]
        assert names == expected_tags([b for _, _, b in own]), name
        offset = sum(b for _, _, b in own)
        for ctype, n, b in tags:
            assert offset % b == 0, name
            offset += b
        c = next(text for n, text in files.items() if n.endswith(".c"))
        digest = carried_digest(header)
        for field, ctype, macro in TAGS:
            define = re.search(rf"^#define {PU}_{macro} \(\(({ctype})\)0x([0-9A-F]+)u?l?\)$", header, re.M)
            assert bool(define) == (field in names) and bool(re.search(rf"\b{PU}_{macro}\b", header)) == (
                field in names), (name, field)
            assert c.count(f"st->{field} ") == (field in names), (name, field)  # init only, once
            if define:
                value, bits = int(define.group(2), 16), 8 * BYTES[ctype]
                assert len(define.group(2)) == bits // 4, (name, field)
                assert value == state_tag(digest, bits) != 0, (name, field)
                assert define.group(2) in digest.upper() or value == 1, (name, field)  # bits of the digest
                assert c.count(f"st->{field} = {PU}_{macro};") == 1, (name, field)
        if names:
            tagged[name] = names
    assert tagged == TAGGED


def test_state_tag_is_never_zero():
    assert state_tag("0000abcd") == 0xABCD and state_tag("12340000") == 0x1234 and state_tag("00000000") == 1
    assert state_tag("00ab00cd", 8) == 0xAB and state_tag("000000cd", 8) == 0xCD and state_tag("00000000", 8) == 1
    assert state_tag("0000abcd", 32) == 0xABCD and state_tag("00000000", 32) == 1


@pytest.mark.parametrize("target", list(COMPILERS))
def test_default_q15_has_no_padding(target, tmp_path):
    """The default files as the issue measured them (gcc -Wpadded): -Wpadded -Werror holds on
    every target, the 16 bytes of fields (the tag's 2 with them) are the struct's 16 everywhere."""
    cmd = COMPILERS[target]
    if not have(cmd[0]):
        pytest.skip(f"{cmd[0]} not installed")
    files = files_of(4e-3, dict(format="q15"))
    P, fields = state_of(files)
    d = write(files, tmp_path / "q15")
    proc = compile_probe(cmd, d, P, fields, 16, extra=f"typedef char struct_16[sizeof({P}_state_t) == 16 ? 1 : -1];\n")
    assert proc.returncode == 0 and not proc.stderr, proc.stderr


@pytest.mark.parametrize("T, kw", [(4e-3, dict(format="q15")), (4e-3, dict(format="q15", controller="pid")),
                                   (REGIME_A, dict(format="q15", law="zoh")), (4e-3, dict(format="q31")),
                                   (4e-3, dict(format="q15", acc_bits=64)), (REGIME_A, dict(format="Q0.7", law="zoh"))],
                         ids=["dsmc", "pid", "zohA", "dsmc-q31", "dsmc-q15-acc64", "zohA-Q0.7"])
def test_init_sets_the_tags_and_steps_leave_them(T, kw):
    """Through cffi: a zeroed state (a .bss one) carries no P_STATE_TAG...; P_init writes each,
    and 100 steps of random inputs leave them, on the C's own state struct."""
    files = files_of(T, kw)
    P, fields = state_of(files)
    digest = carried_digest(files[f"{P}.h"])
    want = {n: state_tag(digest, 8 * b) for _, n, b in split_tags(fields)[1]}
    assert want
    ctrl = build_files(files, P)
    st = ctrl.new_state()  # cffi zeroes it
    assert all(getattr(st, n) == 0 for n in want)
    ctrl.init(st, 10, -20)
    assert {n: getattr(st, n) for n in want} == want
    info = np.iinfo(ctrl.x_dtype)
    rng = np.random.default_rng(1)
    for xm, xr in rng.integers(info.min, int(info.max) + 1, size=(100, 2)).tolist():
        ctrl.step(st, xm, xr)
        assert {n: getattr(st, n) for n in want} == want


def test_a_tagged_reference_has_lanes_only_where_the_reference_has():
    """prove.verify.Tagged adds the tags to ``c_state`` and keeps the rest of the reference: a
    reference without ``over_lanes`` (a float emulation) still has none, so run_traced_runs
    steps it run by run; one with lanes gives lanes whose state carries the tags too."""
    from dsmc_codegen.api import generate
    from dsmc_codegen.controllers.base import run_traced_runs
    from dsmc_codegen.prove.verify import Tagged
    gen = generate(Design(), Options(format="q15"))
    emu = Tagged(gen.kind.float_emulation(Design(), 32), {"tag": 0x1234})
    assert not hasattr(emu, "over_lanes")
    ref = Tagged(gen.kind.integer_reference(gen.plan), {"tag8": 0x12, "tag": 0x1234})
    assert hasattr(ref, "over_lanes")
    runs = [([1, 2, 3], [4, 5, 6], 0, 0), ([7, 8], [9, 10], 5, -5)]
    traced = run_traced_runs(ref, runs)  # over its lanes
    assert [s["tag"] for _, s in traced] == [[0x1234] * 4, [0x1234] * 3]
    assert [s["tag8"] for _, s in traced] == [[0x12] * 4, [0x12] * 3]


def test_the_proofs_know_every_tag():
    """verify.state_tags_of reads the tags of a generation from its header and digest, the
    values init writes: what the host, PIL and formal proofs add to the references' state."""
    from dsmc_codegen.prove.verify import state_tags_of
    for T, kw in ((4e-3, dict(format="q15")), (4e-3, dict(format="q15", acc_bits=64)),
                  (REGIME_A, dict(format="Q0.7", law="zoh")), (4e-3, dict(format="f32"))):
        files = files_of(T, kw)
        P, fields = state_of(files)
        digest = carried_digest(files[f"{P}.h"])
        assert state_tags_of(files, P) == {n: state_tag(digest, 8 * b) for _, n, b in split_tags(fields)[1]}

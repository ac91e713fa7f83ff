"""Processor-in-the-loop tests: toy controllers with the generated-code
contract (P.h / P.c, P_init / P_step) run on simulated MCUs through
dsmc_codegen.prove.pil and are compared bit-exactly with a Python model.

With ``state_fields`` and ``inits`` the harness also dumps the state after every
init and step (test_state_after_every_init_and_step).

A target is skipped only when its toolchain is absent; under CI=true the
targets in PIL_REQUIRE (default "avr cortex-m0") must be present.
"""

from __future__ import annotations

import os
import random
import struct
from pathlib import Path

import pytest

from dsmc_codegen.prove.pil import (PilError, PilTimeout, TARGETS, decode, encode,
                              run_on_target)

pytestmark = pytest.mark.slow  # simulated processors (simavr, qemu, ucsim)

ALL = ["host", "avr", "cortex-m0", "cortex-m4", "cortex-m4f", "rv32", "stm8"]
INT16_BIT = {"avr", "stm8"}           # targets where `int` is 16 bits
# sdcc's float library is not correctly rounded (a few ULP per operation,
# accumulating through the controller state): no bit-exact float on stm8.
INEXACT_FLOAT = {"stm8"}
_REQUIRED = set(os.environ.get(
    "PIL_REQUIRE", "avr cortex-m0" if os.environ.get("CI") else "").split())


def need(target: str) -> None:
    miss = TARGETS[target].missing()
    if miss:
        msg = (f"{target}: toolchain absent ({', '.join(miss)}); "
               f"run .ci/install-pil-toolchains")
        if target in _REQUIRED:
            pytest.fail(msg + " (required: PIL_REQUIRE / CI)")
        pytest.skip(msg)


# --------------------------------------------------------------------------
# toy controllers (same contract as the generator's output)

HEADER = """#ifndef {P}_H
#define {P}_H
#include <stdint.h>
#include <stdbool.h>
typedef {X} {P}_x_t;
typedef {X} {P}_u_t;
typedef struct {{ {STATE} }} {P}_state_t;
void {P}_init({P}_state_t *st, {P}_x_t x0, {P}_u_t u0);
{P}_u_t {P}_step({P}_state_t *st, {P}_x_t x_meas, {P}_x_t x_ref);
#endif
"""

# int16 I/O, Q8 gains, int32 accumulation.  WIDEN selects the correct
# `(int32_t)K * e` or the buggy `K * e` (int16 * int16 -> int: 16 bits on AVR)
I16_C = """#include "{P}.h"
static const int16_t K1 = 300, K2 = 200, ETA = 3;
void {P}_init({P}_state_t *st, {P}_x_t x0, {P}_u_t u0)
{{ (void)x0; st->u = u0; st->e_prev = 0; }}
{P}_u_t {P}_step({P}_state_t *st, {P}_x_t x_meas, {P}_x_t x_ref)
{{
    int32_t e32 = (int32_t)x_ref - (int32_t)x_meas;
    int16_t e = (int16_t)(e32 > 32767 ? 32767 : (e32 < -32768 ? -32768 : e32));
    int32_t acc = {W}K1 * e - {W}K2 * st->e_prev;
    int32_t u = (int32_t)st->u + (acc >> 8) + (e > 0 ? ETA : (e < 0 ? -ETA : 0));
    if (u > 20000) u = 20000;
    if (u < -20000) u = -20000;
    st->e_prev = e;
    st->u = (int16_t)u;
    return st->u;
}}
"""
I16_STATE = "int16_t u; int16_t e_prev;"

# float / double I/O with a boundary-layer saturation (division, compares)
FLT_C = """#include "{P}.h"
void {P}_init({P}_state_t *st, {P}_x_t x0, {P}_u_t u0)
{{ (void)x0; st->u = u0; st->s_prev = 0; }}
{P}_u_t {P}_step({P}_state_t *st, {P}_x_t x_meas, {P}_x_t x_ref)
{{
    {X} s = x_ref - x_meas;
    {X} sat = s / 0.3{F};
    {X} u;
    if (sat > 1.0{F}) sat = 1.0{F}; else if (sat < -1.0{F}) sat = -1.0{F};
    u = st->u + 0.7{F} * s - 0.45{F} * st->s_prev - 0.125{F} * sat;
    if (u > 10.0{F}) u = 10.0{F};
    if (u < -10.0{F}) u = -10.0{F};
    st->s_prev = s;
    st->u = u;
    return u;
}}
"""
FLT_STATE = "{X} u; {X} s_prev;"

# int32 I/O with int64 multiply, shift and division (libgcc / sdcc helpers)
I64_C = """#include "{P}.h"
void {P}_init({P}_state_t *st, {P}_x_t x0, {P}_u_t u0)
{{ (void)x0; st->u = u0; }}
{P}_u_t {P}_step({P}_state_t *st, {P}_x_t x_meas, {P}_x_t x_ref)
{{
    int64_t e = (int64_t)x_ref - (int64_t)x_meas;
    int64_t acc = (e * 46341) >> 12;
    int64_t u = (int64_t)st->u + acc / 3;
    if (u > 1000000000) u = 1000000000;
    if (u < -1000000000) u = -1000000000;
    st->u = (int32_t)u;
    return st->u;
}}
"""
I64_STATE = "int32_t u;"


def write_toy(d: Path, prefix: str, x: str, state: str, body: str,
              **kw) -> Path:
    d.mkdir(parents=True, exist_ok=True)
    fmt = dict(P=prefix, X=x, **kw)
    (d / f"{prefix}.h").write_text(
        HEADER.format(STATE=state.format(**fmt), **fmt))
    (d / f"{prefix}.c").write_text(body.format(**fmt))
    return d


# --------------------------------------------------------------------------
# Python models

def _clamp(v, lo, hi):
    return lo if v < lo else hi if v > hi else v


def ref_i16(vectors, u0=0):
    u, ep, out = u0, 0, []
    for xm, xr in vectors:
        e = _clamp(xr - xm, -32768, 32767)
        acc = 300 * e - 200 * ep
        u = _clamp(u + (acc >> 8) + (3 if e > 0 else -3 if e < 0 else 0),
                   -20000, 20000)
        ep = e
        out.append(u)
    return out


def f32(v: float) -> float:
    return struct.unpack("<f", struct.pack("<f", v))[0]


def ref_flt(vectors, single: bool, u0=0.0, s_prev=0.0):
    r = f32 if single else (lambda v: v)
    c = {k: r(k) for k in (0.3, 0.7, 0.45, 0.125)}
    u, sp, out = r(u0), s_prev, []
    for xm, xr in vectors:
        s = r(r(xr) - r(xm))
        sat = r(s / c[0.3])
        sat = 1.0 if sat > 1.0 else -1.0 if sat < -1.0 else sat
        u = r(r(r(u + r(c[0.7] * s)) - r(c[0.45] * sp)) - r(c[0.125] * sat))
        u = _clamp(u, -10.0, 10.0)
        sp = s
        out.append(u)
    return out


def ref_i64(vectors, u0=0):
    u, out = u0, []
    for xm, xr in vectors:
        acc = ((xr - xm) * 46341) >> 12
        q = abs(acc) // 3 * (1 if acc >= 0 else -1)    # C truncation
        u = _clamp(u + q, -1000000000, 1000000000)
        out.append(u)
    return out


def bits(vals, nbytes):
    fmt = "<f" if nbytes == 4 else "<d"
    return [struct.pack(fmt, v) for v in vals]


# --------------------------------------------------------------------------
# vectors (fixed seed)

N = 400
_rng = random.Random(20240611)
V_I16 = [(_rng.randint(-32768, 32767), _rng.randint(-32768, 32767))
         for _ in range(N // 2)] + [
        (_rng.randint(-1500, 1500), _rng.randint(-1500, 1500))
         for _ in range(N // 2)]
V_FLT = [(_rng.uniform(-2, 2), _rng.uniform(-2, 2)) for _ in range(N)]
V_I64 = [(_rng.randint(-2**31, 2**31 - 1), _rng.randint(-2**31, 2**31 - 1))
         for _ in range(N // 2)] + [
        (_rng.randint(-50000, 50000), _rng.randint(-50000, 50000))
         for _ in range(N // 2)]


@pytest.fixture(scope="module")
def toys(tmp_path_factory):
    root = tmp_path_factory.mktemp("toys")
    return {
        "i16": write_toy(root / "i16", "dsmc", "int16_t", I16_STATE, I16_C,
                         W="(int32_t)"),
        "i16_wrong": write_toy(root / "i16w", "dsmc", "int16_t", I16_STATE,
                               I16_C, W=""),
        "f32": write_toy(root / "f32", "ctl", "float", FLT_STATE, FLT_C,
                         F="f"),
        "f64": write_toy(root / "f64", "ctl", "double", FLT_STATE, FLT_C,
                         F=""),
        "i64": write_toy(root / "i64", "dsmc", "int32_t", I64_STATE, I64_C),
    }


def _check_metrics(res, target, state_bytes):
    assert res.target == target
    assert len(res.cycles) == len(res.outputs)
    assert res.count_kind == {"host": "tsc", "avr": "cycles",
                              "stm8": "cycles"}.get(target, "instructions")
    assert res.state_ram_bytes == state_bytes
    assert res.step_code_bytes and res.step_code_bytes > 0
    assert res.flash_bytes and res.flash_bytes > res.step_code_bytes
    if target != "host":          # simulated: deterministic, positive
        assert all(c is not None and c > 0 for c in res.cycles)
        assert 0 < res.call_overhead < min(res.cycles)
        assert res.stack_bytes is not None


# --------------------------------------------------------------------------
# tests

@pytest.mark.parametrize("target", ALL)
def test_int16_fixed_point_bit_exact(target, toys, tmp_path):
    need(target)
    res = run_on_target(target, toys["i16"], prefix="dsmc", x_type="int16_t",
                        u_type="int16_t", x0=0, u0=0, vectors=V_I16,
                        build_dir=tmp_path / "b", timeout=60)
    assert res.outputs == ref_i16(V_I16)
    _check_metrics(res, target, 4)


@pytest.mark.parametrize("target", ALL)
def test_missing_widening_caught_only_where_int_is_16_bit(target, toys,
                                                          tmp_path):
    need(target)
    res = run_on_target(target, toys["i16_wrong"], prefix="dsmc",
                        x_type="int16_t", u_type="int16_t", x0=0, u0=0,
                        vectors=V_I16, build_dir=tmp_path / "b", timeout=60)
    ref = ref_i16(V_I16)
    if target in INT16_BIT:
        bad = sum(a != b for a, b in zip(res.outputs, ref))
        assert bad > len(ref) // 4, "PIL should expose the int16 overflow"
    else:
        assert res.outputs == ref


@pytest.mark.parametrize("target", ALL)
def test_float_bit_exact(target, toys, tmp_path):
    need(target)
    res = run_on_target(target, toys["f32"], prefix="ctl", x_type="float",
                        u_type="float", x0=0.0, u0=0.0, vectors=V_FLT,
                        build_dir=tmp_path / "b", timeout=60)
    assert res.sizeof_u == 4
    ref = ref_flt(V_FLT, single=True)
    if target in INEXACT_FLOAT:
        assert res.outputs[0] == ref[0]
        assert max(abs(a - b) for a, b in zip(res.outputs, ref)) < 2e-2
    else:
        assert bits(res.outputs, 4) == bits(ref, 4)
    _check_metrics(res, target, 8)


class I16Model:
    """ref_i16 as a stepper with its state, for the state dump."""

    def init(self, x0, u0):
        self.u, self.ep = u0, 0

    def step(self, xm, xr):
        e = _clamp(xr - xm, -32768, 32767)
        acc = 300 * e - 200 * self.ep
        self.u = _clamp(self.u + (acc >> 8) + (3 if e > 0 else -3 if e < 0 else 0), -20000, 20000)
        self.ep = e
        return self.u

    def state(self):
        return {"u": self.u, "e_prev": self.ep}


class FltModel:
    """ref_flt (single) as a stepper with its state."""

    def init(self, x0, u0):
        self.u, self.sp = f32(u0), 0.0

    def step(self, xm, xr):
        self.u = ref_flt([(xm, xr)], single=True, u0=self.u, s_prev=self.sp)[0]
        self.sp = f32(f32(xr) - f32(xm))
        return self.u

    def state(self):
        return {"u": self.u, "s_prev": self.sp}


def run_model(model, vectors, x0, u0, inits):
    """Outputs, the state after every init (the first, then ``inits``) and after every step."""
    starts = [(0, x0, u0), *inits]
    out, after_init, after = [], [], []
    for i, v in enumerate(vectors + [None]):
        for k, a, b in starts:
            if k == i:
                model.init(a, b)
                after_init.append(model.state())
        if v is not None:
            out.append(model.step(*v))
            after.append(model.state())
    return out, after_init, {f: [s[f] for s in after] for f in after[0]}


INITS_I16 = [(0, 0, 7), (37, 0, -19999), (37, 0, 1234), (250, 0, 20000), (399, 0, -3)]
INITS_FLT = [(90, 0.5, -9.0), (91, -0.25, 3.0), (300, 1.0, 0.0)]


@pytest.mark.parametrize("target", ALL)
def test_state_after_every_init_and_step(target, toys, tmp_path):
    """The harness's T records: every field of the state in the target's byte order (STM8
    is big-endian), after the first init, each init of the table (two at one step, one
    at step 0, one before the last step) and every step; the timing is unchanged."""
    need(target)
    kw = dict(prefix="dsmc", x_type="int16_t", u_type="int16_t", x0=0, u0=5, vectors=V_I16, timeout=60)
    res = run_on_target(target, toys["i16"], build_dir=tmp_path / "b", inits=INITS_I16,
                        state_fields=[("int16_t", "u"), ("dsmc_x_t", "e_prev")], **kw)
    out, after_init, after = run_model(I16Model(), V_I16, 0, 5, INITS_I16)
    assert res.outputs == out and res.init_states == after_init and res.states == after
    assert res.inits == [(0, 0, 5), *INITS_I16] and res.byte_order == ("big" if target == "stm8" else "little")
    assert res.raw_states["u"] == [v & 0xFFFF for v in after["u"]]
    if target in ("avr", "cortex-m0", "cortex-m4", "rv32"):  # deterministic counts: printing is outside the window
        plain = run_on_target(target, toys["i16"], build_dir=tmp_path / "p", **kw)
        again = run_on_target(target, toys["i16"], build_dir=tmp_path / "s",
                              state_fields=[("int16_t", "u"), ("dsmc_x_t", "e_prev")], **kw)
        assert plain.cycles == again.cycles and plain.states is None
    fres = run_on_target(target, toys["f32"], prefix="ctl", x_type="float", u_type="float", x0=0.0, u0=0.0,
                         vectors=V_FLT, build_dir=tmp_path / "f", inits=INITS_FLT, timeout=60,
                         state_fields=[("ctl_u_t", "u"), ("float", "s_prev")])
    out, after_init, after = run_model(FltModel(), V_FLT, 0.0, 0.0, INITS_FLT)
    assert fres.init_states == after_init  # copies: exact even where the float library is not
    if target not in INEXACT_FLOAT:
        assert bits(fres.outputs, 4) == bits(out, 4)
        assert all(bits(fres.states[f], 4) == bits(after[f], 4) for f in after)


@pytest.mark.parametrize("target", ALL)
def test_double_is_float_on_8_bit_targets(target, toys, tmp_path):
    need(target)
    res = run_on_target(target, toys["f64"], prefix="ctl", x_type="double",
                        u_type="double", x0=0.0, u0=0.0, vectors=V_FLT,
                        build_dir=tmp_path / "b", timeout=60)
    single = TARGETS[target].sizeof_double == 4
    assert res.sizeof_u == (4 if single else 8)
    ref = ref_flt(V_FLT, single=single)
    if target in INEXACT_FLOAT:
        assert max(abs(a - b) for a, b in zip(res.outputs, ref)) < 2e-2
    else:
        assert bits(res.outputs, res.sizeof_u) == bits(ref, res.sizeof_u)
    if single:      # a double model would not match an 8-bit target
        assert bits(res.outputs, 4) != bits(ref_flt(V_FLT, single=False), 4)


@pytest.mark.parametrize("target", ALL)
def test_int64_arithmetic(target, toys, tmp_path):
    need(target)
    # sdcc's long long helpers cost ~44k cycles per step on STM8 (ucsim
    # runs them at ~2 M cycles/s): fewer vectors there
    vec = V_I64[:40] + V_I64[-40:] if target == "stm8" else V_I64
    res = run_on_target(target, toys["i64"], prefix="dsmc", x_type="int32_t",
                        u_type="int32_t", x0=0, u0=0, vectors=vec,
                        build_dir=tmp_path / "b", timeout=60)
    assert res.outputs == ref_i64(vec)
    _check_metrics(res, target, 4)


def test_cortex_m0_cycle_model(toys, tmp_path):
    need("cortex-m0")
    vec = V_I16[:60] + V_I16[-60:]
    res = run_on_target("cortex-m0", toys["i16"], prefix="dsmc",
                        x_type="int16_t", u_type="int16_t", vectors=vec,
                        build_dir=tmp_path / "b", timeout=60,
                        cycle_model=True)
    assert res.outputs == ref_i16(vec)
    assert len(res.model_cycles) == len(vec)
    # the trace window and the SysTick/icount window differ by a constant
    assert len({a - b for a, b in zip(res.cycles,
                                      res.model_instructions)}) == 1
    assert all(c > n for c, n in zip(res.model_cycles,
                                     res.model_instructions))


@pytest.mark.parametrize("target", ["avr", "cortex-m0"])
def test_hung_step_times_out(target, tmp_path):
    need(target)
    d = write_toy(tmp_path / "hang", "dsmc", "int16_t", "int16_t u;", """
#include "{P}.h"
void {P}_init({P}_state_t *st, {P}_x_t x0, {P}_u_t u0) {{ (void)x0; st->u = u0; }}
{P}_u_t {P}_step({P}_state_t *st, {P}_x_t m, {P}_x_t r)
{{ volatile int k = 1; (void)m; (void)r; while (k) {{ }} return st->u; }}
""")
    with pytest.raises(PilTimeout):
        run_on_target(target, d, prefix="dsmc", x_type="int16_t",
                      u_type="int16_t", vectors=[(1, 2)], timeout=2.5,
                      build_dir=tmp_path / "b")


def test_encode_decode_roundtrip():
    assert encode(-1, "int16_t", 2) == 0xFFFF
    assert decode(0xFFFF, "int16_t", 2) == -1
    assert decode(0x8000, "int16_t", 2) == -32768
    assert encode(1.5, "float", 4) == 0x3FC00000
    assert decode(0x3FC00000, "float", 4) == 1.5
    assert decode(encode(0.1, "double", 8), "double", 8) == 0.1
    assert decode(encode(0.1, "double", 4), "double", 4) == f32(0.1)
    with pytest.raises(ValueError):
        encode(40000, "int16_t", 2)


def test_bad_code_reports_compiler_error(tmp_path):
    need("host")
    d = tmp_path / "bad"
    write_toy(d, "dsmc", "int16_t", "int16_t u;", "#include \"{P}.h\"\nsyntax error;\n")
    with pytest.raises(PilError, match="compile"):
        run_on_target("host", d, prefix="dsmc", x_type="int16_t",
                      u_type="int16_t", vectors=[(0, 0)],
                      build_dir=tmp_path / "b")


def test_sdcc_map_sizes_end_a_function_at_a_library_routine():
    """sdcc's map lists a library routine without its module; it still ends the function
    before it (the step's size was once measured to the end of CODE, libraries included)."""
    from dsmc_codegen.prove.pil.runner import sdcc_map_sizes
    text = """Area                                    Addr        Size        Decimal Bytes (Attributes)
--------------------------------        ----        ----        ------- ----- ------------
CODE                                00008572    00001447 =        5191. bytes (REL,CON)

      Value  Global                              Global Defined In Module
      -----  --------------------------------   ------------------------
     0000884B  _main                              pil_main
     00009423  _dsmc_init                         dsmc
     000094F4  _dsmc_step                         dsmc
     000098C9  ___muluint2ulong                   
     0000993D  __mullong                          
"""
    areas, sizes = sdcc_map_sizes(text)
    assert areas["CODE"] == (0x8572, 5191)
    assert sizes["_dsmc_step"] == 0x98C9 - 0x94F4 == 981 and sizes["_dsmc_init"] == 0x94F4 - 0x9423
    assert sizes["__mullong"] == 0x8572 + 5191 - 0x993D

"""NaN and infinities (issue 15, item 8): what the generated files do with them.

* The fixed-point conversions (``P_X_FROM_PHYS``, ``P_x_from_double``, ``P_x_from_float``)
  are total: +-inf and huge values saturate, NaN gives 0, and no input reaches a
  conversion of NaN or of an out-of-range value to an integer (undefined behaviour: checked
  under UBSan with float-cast-overflow, which catches the macro as it was).
* The float steps (DSMC and PID): a step whose unclamped u (or, for the PID, x_ref) is not
  finite leaves the state exactly as it was and returns u_prev, the last output, inside
  the limits; init takes a non-finite x0 or u0 as 0. So a run with non-finite samples
  equals the run with those samples left out, and no output is ever NaN.
* The proof's vectors carry NaN and +-inf for the float formats, so the emulation is
  proved bit for bit on them too.
"""

from __future__ import annotations

import math
import re
import subprocess

import numpy as np
import pytest

from dsmc_codegen.api import Options, emit
from dsmc_codegen.controllers.generate import generate
from dsmc_codegen.design.model import Design
from dsmc_codegen.fixed.formats import parse_format
from dsmc_codegen.fixed.io import phys_to_q
from dsmc_codegen.prove.build import build_files
from dsmc_codegen.prove.vectors import proof_vectors
from dsmc_codegen.prove.verify import prove

from conftest import have, write

NAN, INF = math.nan, math.inf
HOSTILE = [NAN, -NAN, INF, -INF, 1e300, -1e300, 3.4e38, -3.4e38, 1e30, -1e30, 0.0, -0.0, 5.0, -5.0]

PROBE_MAIN = """\
#include <stdio.h>
#include "dsmc.h"
static volatile double zero = 0.0;
int main(void)
{
    const double v[] = { 0.0 / 0.0, -(0.0 / 0.0), 1.0 / 0.0, -1.0 / 0.0, 1e300, -1e300, 3.4e38, -3.4e38, 1e30,
                         -1e30, 0.0, -0.0, 5.0, -5.0 };
    unsigned i;
    for (i = 0; i < sizeof v / sizeof v[0]; ++i) {
        const double x = i < 4 ? (i == 0 ? zero / zero : i == 1 ? -(zero / zero) : i == 2 ? 1.0 / zero : -1.0 / zero)
                               : v[i];
        printf("%ld %ld %ld\\n", (long)DSMC_X_FROM_PHYS(x), (long)dsmc_x_from_double(x),
               (long)dsmc_x_from_float((float)x));
    }
    return 0;
}
"""
# gcc with its runtime (it names the error); clang in trap mode, which needs no sanitizer
# runtime (not every clang install has it): the probe then dies on SIGILL.
UBSAN = {"gcc": ("-fsanitize=undefined,float-cast-overflow", "-fno-sanitize-recover=all"),
         "clang": ("-fsanitize=undefined,float-cast-overflow", "-fsanitize-trap=all")}
OLD_MACRO = ("((v) * 512.0 >= 32767.0 ? (dsmc_x_t)((int16_t)32767) : (v) * 512.0 <= -32768.0 ? "
             "(dsmc_x_t)((int16_t)(-32768)) : (dsmc_x_t)((v) * 512.0 + ((v) >= 0.0 ? 0.5 : -0.5)))")


def _run_probe(tmp_path, cc: str, header_edit=None) -> subprocess.CompletedProcess:
    files = emit(Design(), Options(parse_format("q15")))
    if header_edit is not None:
        files = dict(files, **{"dsmc.h": header_edit(files["dsmc.h"])})
    d = write(files, tmp_path)
    (d / "main.c").write_text(PROBE_MAIN)
    exe = d / "probe"
    subprocess.run([cc, "-std=c99", "-O1", *UBSAN[cc], "-I", str(d), str(d / "main.c"), "-o", str(exe)],
                   check=True, capture_output=True, text=True)
    return subprocess.run([str(exe)], capture_output=True, text=True)


@pytest.mark.parametrize("cc", ["gcc", "clang"])
def test_fixed_point_conversions_are_total_under_ubsan(tmp_path, cc):
    if not have(cc):
        pytest.skip(f"{cc} not installed (CI installs it)")
    r = _run_probe(tmp_path, cc)
    assert r.returncode == 0 and "runtime error" not in r.stderr, r.stderr
    rows = [tuple(map(int, line.split())) for line in r.stdout.split("\n") if line]
    want = [phys_to_q(v, 512.0, -32768, 32767) for v in HOSTILE]
    assert want[:4] == [0, 0, 32767, -32768]  # NaN -> 0, +-inf saturate
    assert [m for m, _, _ in rows] == [d for _, d, _ in rows] == want
    assert [f for _, _, f in rows] == want  # the float path: the same on these values


@pytest.mark.parametrize("cc", ["gcc", "clang"])
def test_ubsan_catches_the_macro_as_it_was(tmp_path, cc):
    """The check above can fail: with the macro of before (NaN reached the cast) UBSan stops
    the probe on its first value."""
    if not have(cc):
        pytest.skip(f"{cc} not installed (CI installs it)")

    def old(h: str) -> str:
        lines = [ln for ln in h.split("\n") if ln.startswith("#define DSMC_X_FROM_PHYS(v) ")]
        assert len(lines) == 1
        return h.replace(lines[0], f"#define DSMC_X_FROM_PHYS(v) {OLD_MACRO}")

    r = _run_probe(tmp_path, cc, old)
    assert r.returncode != 0
    if cc == "gcc":
        assert "outside the range of representable values" in r.stderr


def test_phys_to_q_is_total():
    assert [phys_to_q(v, 512.0, -32768, 32767) for v in (NAN, INF, -INF, 1e300, -1e300)] == \
        [0, 32767, -32768, 32767, -32768]


# --- the float steps -----------------------------------------------------------------------

CASES = [("f32", "dsmc"), ("f64", "dsmc"), ("f32", "pid"), ("f64", "pid")]


def _inputs(n: int, seed: int):
    """A finite run of the proof's kind, and where to put non-finite samples into it."""
    rng = np.random.default_rng(seed)
    fs = Design().scaling.x_fullscale
    xm = rng.uniform(-fs, fs, n)
    xr = np.repeat(rng.uniform(-0.8 * fs, 0.8 * fs, n // 40 + 1), 40)[:n]
    xm[n // 3: n // 3 + 200] = fs  # a push that holds u at a limit, with non-finite samples in it
    xr[n // 3: n // 3 + 200] = -fs
    bad = np.sort(rng.choice(np.arange(1, n), n // 10, replace=False))
    return xm, xr, bad


@pytest.mark.parametrize("fmt, controller", CASES)
def test_a_non_finite_sample_is_as_if_it_had_not_come(fmt, controller):
    """Each non-finite step returns the output before it and leaves the state as it was,
    so the outputs of the other steps equal a run without those samples; none is NaN and
    all are inside the limits. Under UBSan."""
    c = build_files(emit(Design(), Options(parse_format(fmt), controller, controller)), controller, sanitize=True)
    xm, xr, bad = _inputs(3000, 5)
    rng = np.random.default_rng(6)
    hm, hr = xm.copy(), xr.copy()
    kinds = rng.integers(0, 3, len(bad))
    poison = rng.choice([NAN, INF, -INF], len(bad))
    hm[bad[kinds != 1]] = poison[kinds != 1]
    hr[bad[kinds != 0]] = poison[kinds != 0]
    u, states = c.run_traced(hm, hr)
    keep = np.ones(len(xm), bool)
    keep[bad] = False
    clean, clean_states = c.run_traced(xm[keep], xr[keep])
    lim = Design().limits
    assert np.all(np.isfinite(u)) and u.min() >= lim.u_min and u.max() <= lim.u_max
    np.testing.assert_array_equal(u[keep], clean)
    np.testing.assert_array_equal(u[bad], u[bad - 1])  # the last output (bad has no two neighbours at 0)
    for name, v in states.items():  # the state after a held step is the state before it
        np.testing.assert_array_equal(v[bad + 1], v[bad], err_msg=name)
        np.testing.assert_array_equal(v[1:][keep], clean_states[name][1:], err_msg=name)


@pytest.mark.parametrize("fmt, controller", CASES)
def test_init_takes_non_finite_values_as_zero(fmt, controller):
    c = build_files(emit(Design(), Options(parse_format(fmt), controller, controller)), controller, sanitize=True)
    xm, xr, _ = _inputs(50, 1)
    want = c.run(xm, xr, 0.0, 0.0)
    for x0, u0 in ((NAN, NAN), (INF, -INF), (-INF, INF), (NAN, 0.0), (0.0, NAN)):
        np.testing.assert_array_equal(c.run(xm, xr, x0, u0), want)
    assert c.run(xm[:1] * NAN, xr[:1], 0.0, 1e9)[0] == Design().limits.u_max  # u0 is clamped into the limits


@pytest.mark.parametrize("fmt, controller", CASES)
def test_without_the_hold_one_nan_makes_every_later_output_nan(fmt, controller):
    """The mutant the tests above exist for: the float step without its hold."""
    files = emit(Design(), Options(parse_format(fmt), controller, controller))
    body = files[f"{controller}.c"]
    start = body.index("    if (!((u - u) == ")
    end = body.index("    }\n", start) + len("    }\n")
    c = build_files(dict(files, **{f"{controller}.c": body[:start] + body[end:]}), controller)
    xm, xr, _ = _inputs(100, 2)
    xm[10] = NAN
    u = c.run(xm, xr)
    assert np.all(np.isnan(u[10:])) or (controller == "pid" and np.all(np.isnan(u[11:])))


@pytest.mark.parametrize("fmt, controller", CASES)
def test_the_proof_runs_non_finite_inputs_for_float_formats_only(fmt, controller):
    gen = generate(Design(), Options(parse_format(fmt), controller))
    vs = proof_vectors(gen.design, gen.options.format, n=600,
                       probes=gen.options.kind.probes(gen.design, gen.options.format, gen.plan))
    for arr in (vs.x_meas, vs.x_ref):
        assert np.isnan(arr).any() and np.isposinf(arr).any() and np.isneginf(arr).any()
    assert any(not math.isfinite(x0) for _, x0, _ in vs.inits) and any(not math.isfinite(u0) for _, _, u0 in vs.inits)
    res = prove(gen, n=600)
    assert res.exact and res.n_steps == len(vs)
    q = generate(Design(), Options(parse_format("q15"), controller))
    qv = proof_vectors(q.design, q.options.format, n=600)
    assert np.all(np.isfinite(qv.x_meas)) and np.all(np.isfinite(qv.x_ref))


def _without_sdcc_blocks(text: str) -> str:
    """The text where __SDCC is not defined: each #if defined(__SDCC) block gone, its #else kept."""
    text = re.sub(r"#if defined\(__SDCC\)\n(?:(?!#else|#endif).)*?#else\n(.*?)#endif\n", r"\1", text, flags=re.S)
    return re.sub(r"#if defined\(__SDCC\)\n.*?#endif\n", "", text, flags=re.S)


@pytest.mark.parametrize("fmt, controller", [c for c in CASES if c[0] == "f32"])
def test_the_sdcc_bit_test_holds_on_the_host(fmt, controller):
    """sdcc's float library does not see NaN or inf in (v - v) == 0, so under __SDCC the
    float files test the inputs' exponent bits instead (#else: the (v - v) tests). Built on
    the host with __SDCC defined, the bit tests alone give the contract: the run with
    non-finite samples is the run without them, init takes them as 0. Strict flags: the
    union and the mask compile warning-free. (An f64 file there is the next test.)"""
    files = emit(Design(), Options(parse_format(fmt), controller, controller))
    body = files[f"{controller}.c"]
    assert body.count("#if defined(__SDCC)") == 3 and body.count("\n#else\n") == 2
    c = build_files(files, controller, extra_cflags=("-D__SDCC=1",))
    xm, xr, bad = _inputs(2000, 7)
    hm, hr = xm.copy(), xr.copy()
    hm[bad[::2]] = NAN
    hr[bad[1::2]] = -INF
    keep = np.ones(len(xm), bool)
    keep[bad] = False
    u = c.run(hm, hr)
    np.testing.assert_array_equal(u[keep], c.run(xm[keep], xr[keep]))
    np.testing.assert_array_equal(u[bad], u[bad - 1])
    for x0, u0 in ((NAN, INF), (-INF, NAN)):
        np.testing.assert_array_equal(c.run(xm[:50], xr[:50], x0, u0), c.run(xm[:50], xr[:50], 0.0, 0.0))
    # the mutants: the mantissa's bits instead of the exponent's let NaN and inf through, and
    # they poison the run; a mask one bit short holds finite steps too (|v| >= 2 has those
    # bits), so the run moves
    mask = "UINT32_C(0x7F800000)) != UINT32_C(0x7F800000)"
    assert body.count(mask) == 1
    for mutant, poisoned in (("UINT32_C(0x007FFFFF)) != UINT32_C(0x007FFFFF)", True),
                             ("UINT32_C(0x3F800000)) != UINT32_C(0x3F800000)", False)):
        m = build_files(dict(files, **{f"{controller}.c": body.replace(mask, mutant)}), controller,
                        extra_cflags=("-D__SDCC=1",))
        got = m.run(hm, hr)
        assert np.isnan(got[-1]) if poisoned else not np.array_equal(got[keep], u[keep]), mutant


@pytest.mark.parametrize("fmt, controller", CASES)
def test_outside_sdcc_the_float_files_are_the_ieee_ones(fmt, controller):
    """The __SDCC blocks are additions only: without them the file is the one the host has
    proved all along, the (v - v) == 0 tests in place."""
    files = emit(Design(), Options(parse_format(fmt), controller, controller))
    text = _without_sdcc_blocks(files[f"{controller}.c"])
    assert "__SDCC" not in text and "finite_bits" not in text
    assert text.count(" - u) == ") == 1 and text.count("(x0 - x0) == ") == 1 and text.count("(u0 - u0) == ") == 1
    assert "\n#else\n" not in text and text.count("\n#if") == text.count("\n#endif")


@pytest.mark.parametrize("controller", ["dsmc", "pid"])
def test_under_sdcc_a_64_bit_double_does_not_compile(controller):
    """sdcc's double is binary32, and the bit test reads 32 bits; where double has 64 (the
    host with __SDCC defined) the f64 file refuses to compile instead of testing the low
    half of the mantissa."""
    files = emit(Design(), Options(parse_format("f64"), controller, controller))
    build_files(files, controller)  # the host's own build is fine
    with pytest.raises(Exception, match="sdcc_float_is_binary32"):
        build_files(files, controller, extra_cflags=("-D__SDCC=1",))

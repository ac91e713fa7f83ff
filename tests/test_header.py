"""The generated header as firmware uses it: the run-time conversions P_x_from_double,
P_x_from_float, P_u_to_double, P_u_to_float (the values, one evaluation of the argument, no
double arithmetic on the float path), and C++ (the header from a C++ file, the .c as C++98)."""

from __future__ import annotations

import math
import subprocess

import cffi
import numpy as np
import pytest

from dsmc_codegen.api import Options, emit
from dsmc_codegen.design.model import Design, Scaling
from dsmc_codegen.fixed.formats import parse_format
from dsmc_codegen.fixed.io import phys_to_q
from dsmc_codegen.render.c_text import exact_float_conversion
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import have, write

USER_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wsign-conversion",
              "-Wdouble-promotion", "-Wshadow", "-Werror")
CXX98 = ("-std=c++98", "-pedantic", "-Wall", "-Wextra", "-Werror", "-x", "c++", "-fsyntax-only")

# Firmware as the README shows it: a static initialiser through the macro, run-time values
# through the functions, a float sensor value and a float output.
USER_C = """\
#include "{P}.h"
static {P}_state_t ctl;
static const {P}_x_t x_zero = {PU}_X_FROM_PHYS(0.0);
float control(float pos, float ref);
double control_d(double pos, double ref);
void control_init(void);
void control_init(void) {{ {P}_init(&ctl, x_zero, 0); }}
float control(float pos, float ref)
{{
    return {P}_u_to_float({P}_step(&ctl, {P}_x_from_float(pos), {P}_x_from_float(ref)));
}}
double control_d(double pos, double ref)
{{
    return {P}_u_to_double({P}_step(&ctl, {P}_x_from_double(pos), {P}_x_from_double(ref)));
}}
"""

# The float path alone, for a core without a double FPU.
FLOAT_USER_C = """\
#include "dsmc.h"
static dsmc_state_t ctl;
float control(float pos, float ref);
float control(float pos, float ref)
{
    return dsmc_u_to_float(dsmc_step(&ctl, dsmc_x_from_float(pos), dsmc_x_from_float(ref)));
}
"""

# Wrappers for the value tests, and a counter in the argument expression.
PROBE_C = """\
#include "dsmc.h"
double w_x_from_double(double v) { return (double)dsmc_x_from_double(v); }
double w_x_from_float(float v) { return (double)dsmc_x_from_float(v); }
double w_x_macro(double v) { return (double)DSMC_X_FROM_PHYS(v); }
double w_u_to_double(int64_t q) { return dsmc_u_to_double((dsmc_u_t)q); }
float w_u_to_float(int64_t q) { return dsmc_u_to_float((dsmc_u_t)q); }
double w_u_macro(int64_t q) { return DSMC_U_TO_PHYS((dsmc_u_t)q); }
static int calls;
static double next_d(void) { ++calls; return 3.25; }
static float next_f(void) { ++calls; return -3.25f; }
static dsmc_u_t next_u(void) { ++calls; return (dsmc_u_t)7; }
int w_calls(void)
{
    calls = 0;
    (void)dsmc_x_from_double(next_d() * 1000.0);
    (void)dsmc_x_from_float(next_f() * 1000.0f);
    (void)dsmc_u_to_double(next_u());
    (void)dsmc_u_to_float(next_u());
    return calls;
}
"""
PROBE_CDEF = """\
double w_x_from_double(double v); double w_x_from_float(float v); double w_x_macro(double v);
double w_u_to_double(int64_t q); float w_u_to_float(int64_t q); double w_u_macro(int64_t q); int w_calls(void);
"""

FIXED = ["q15", "q31", "Q0.7", "Q2.13"]


def files_for(fmt: str, controller: str = "dsmc", prefix: str = "dsmc", xfs: float = 64.0):
    design = Design(scaling=Scaling(xfs, 10.0))
    return emit(design, Options(parse_format(fmt), controller, prefix))


@pytest.fixture(scope="module")
def probes(tmp_path_factory):
    """probes(fmt, xfs) -> the compiled wrappers of a header (cffi, ABI mode)."""
    cache = {}

    def _get(fmt: str, xfs: float):
        if (fmt, xfs) not in cache:
            d = write(files_for(fmt, xfs=xfs), tmp_path_factory.mktemp("probe"))
            (d / "probe.c").write_text(PROBE_C)
            so = d / "probe.so"
            subprocess.run(["cc", *USER_FLAGS, "-Wno-missing-prototypes", "-O2", "-fPIC", "-shared",
                            "-ffp-contract=off", "-fno-fast-math", "-I", str(d), str(d / "probe.c"), "-o", str(so)],
                           check=True, capture_output=True, text=True)
            ffi = cffi.FFI()
            ffi.cdef(PROBE_CDEF)
            cache[fmt, xfs] = ffi.dlopen(str(so))
        return cache[fmt, xfs]

    return _get


def float_emulation(v: float, scale: float, lo: int, hi: int) -> int:
    """P_x_from_float in binary32, operation by operation: y = v * scale rounded to float,
    saturate against the bounds rounded to float, else round y half away from zero (y minus
    its truncation is exact in float)."""
    y = np.float32(np.float32(v) * np.float32(scale))
    if y >= np.float32(hi):
        return hi
    if y > np.float32(lo):
        t = int(y)  # toward zero
        f = np.float32(y - np.float32(t))
        assert float(f) == float(y) - t  # exact
        return t + 1 if f >= 0.5 else t - 1 if f <= -0.5 else t
    return lo if y <= np.float32(lo) else 0


def sample_values(fmt: str, xfs: float) -> list[float]:
    """Ties (k + 1/2 LSB) and their neighbours across the range, saturation, both signs, zero."""
    f = parse_format(fmt)
    scale = 2.0**f.frac_bits / xfs
    lsb = 1.0 / scale
    rng = np.random.default_rng(7)
    ks = set(range(-300, 300)) | {f.max_int - i for i in range(4)} | {f.min_int + i for i in range(4)}
    ks |= {int(k) for k in rng.integers(f.min_int, f.max_int, 400)}
    if f.word == 32:
        ks |= {(1 << 23) + i for i in range(-3, 4)} | {-(1 << 23) + i for i in range(-3, 4)}
        ks |= {(1 << 24) + i for i in range(-3, 4)}
    vals = []
    for k in sorted(ks):
        for v in ((k + 0.5) * lsb, (k - 0.5) * lsb, k * lsb):
            vals += [v, math.nextafter(v, math.inf), math.nextafter(v, -math.inf)]
            v32 = float(np.float32(v))
            vals += [v32, float(np.nextafter(np.float32(v32), np.float32(np.inf))),
                     float(np.nextafter(np.float32(v32), np.float32(-np.inf)))]
    vals += list(rng.uniform(-1.2 * xfs, 1.2 * xfs, 3000))
    vals += [0.0, -0.0, xfs, -xfs, 2 * xfs, -2 * xfs, 1e30, -1e30, math.inf, -math.inf, 0.49999999999999994 * lsb,
             -0.49999999999999994 * lsb, float(np.float32(0.49999997)) * lsb]
    return vals


@pytest.mark.parametrize("fmt", FIXED)
@pytest.mark.parametrize("xfs", [64.0, 60.0])
def test_x_from_double_is_the_python_rule_and_the_macro(probes, fmt, xfs):
    f = parse_format(fmt)
    lib = probes(fmt, xfs)
    scale = 2.0**f.frac_bits / xfs
    bad = [(v, lib.w_x_from_double(v), phys_to_q(v, scale, f.min_int, f.max_int))
           for v in sample_values(fmt, xfs) if lib.w_x_from_double(v) != phys_to_q(v, scale, f.min_int, f.max_int)]
    assert bad == []
    assert all(lib.w_x_macro(v) == lib.w_x_from_double(v) for v in sample_values(fmt, xfs))
    assert lib.w_x_from_double(math.nan) == 0


@pytest.mark.parametrize("fmt", [f for f in FIXED if parse_format(f).word < 32])
@pytest.mark.parametrize("xfs", [64.0, 60.0, 123.456])
def test_x_from_float_is_its_float_arithmetic(probes, fmt, xfs):
    """8- and 16-bit words: the float product rounded once, then rounded to the word (within
    one LSB of P_x_from_double, at a half-LSB boundary); 32-bit words are exact (below)."""
    f = parse_format(fmt)
    lib = probes(fmt, xfs)
    scale = 2.0**f.frac_bits / xfs
    vals = [v for v in sample_values(fmt, xfs) if abs(v) < 3e38]
    bad = [(v, lib.w_x_from_float(v), float_emulation(v, scale, f.min_int, f.max_int))
           for v in vals if lib.w_x_from_float(v) != float_emulation(v, scale, f.min_int, f.max_int)]
    assert bad == []
    assert max(abs(lib.w_x_from_float(v) - lib.w_x_from_double(float(np.float32(v)))) for v in vals) <= 1  # the bound
    assert lib.w_x_from_float(math.nan) == 0
    assert lib.w_x_from_float(math.inf) == f.max_int and lib.w_x_from_float(-math.inf) == f.min_int
    # Exactly on a float tie it rounds away from zero, and it agrees with the double
    # version wherever the float product is exact (a power-of-two scale, short values).
    if xfs == 64.0:
        for k in range(-200, 200):
            v = (k + 0.5) / scale
            assert lib.w_x_from_float(v) == lib.w_x_from_double(v) == min(max(k + 1 if k >= 0 else k, f.min_int), f.max_int)


@pytest.mark.parametrize("fmt", FIXED)
def test_u_to_double_and_float(probes, fmt):
    f = parse_format(fmt)
    lib = probes(fmt, 64.0)
    lsb = 10.0 * 2.0**-f.frac_bits
    qs = range(f.min_int, f.max_int + 1) if f.word <= 16 else \
        [f.min_int, f.min_int + 1, -1, 0, 1, f.max_int - 1, f.max_int,
         *np.random.default_rng(3).integers(f.min_int, f.max_int, 5000).tolist()]
    for q in qs:
        assert lib.w_u_to_double(q) == q * lsb == lib.w_u_macro(q)
        assert lib.w_u_to_float(q) == float(np.float32(np.float32(q) * np.float32(lsb)))


@pytest.mark.parametrize("fmt", FIXED + ["f32", "f64"])
def test_each_function_evaluates_its_argument_once(probes, fmt):
    assert probes(fmt, 64.0).w_calls() == 4


@pytest.mark.parametrize("fmt", ["f32", "f64"])
def test_float_headers_convert_by_casting(probes, fmt):
    lib = probes(fmt, 64.0)
    for v in (0.0, -1.5, 12.345678901234567, 1e-3):
        want = float(np.float32(v)) if fmt == "f32" else v
        assert lib.w_x_from_double(v) == want and lib.w_x_from_float(v) == float(np.float32(v))
        assert lib.w_u_to_double(3) == 3.0 == lib.w_u_to_float(3)
    h = files_for(fmt)["dsmc.h"]
    assert "static inline dsmc_x_t dsmc_x_from_float(float v) { return (dsmc_x_t)v; }" in h
    assert "static inline float dsmc_u_to_float(dsmc_u_t q) { return (float)q; }" in h


@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("fmt, controller", [(f, "dsmc") for f in FIXED + ["f32", "f64"]] + [("q15", "pid"),
                                                                                             ("f32", "pid")])
def test_firmware_using_the_conversions_is_warning_free(tmp_path, cc, fmt, controller):
    """The README's flags, -Wdouble-promotion included, on a file that passes floats."""
    if not have(cc):
        pytest.skip(f"{cc} not installed (CI installs it)")
    P = controller
    d = write(files_for(fmt, controller, P), tmp_path)
    (d / "user.c").write_text(USER_C.format(P=P, PU=P.upper()))
    r = subprocess.run([cc, *USER_FLAGS, "-ffreestanding", "-c", str(d / "user.c"), "-o", str(d / "user.o")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("fmt", ["q15", "q31", "Q0.7", "f32"])
def test_float_path_pulls_no_double_routines_on_cortex_m0(tmp_path, fmt):
    if not (have("arm-none-eabi-gcc") and have("arm-none-eabi-nm")):
        pytest.skip("arm-none-eabi-gcc not installed (.ci/install-pil-toolchains installs it)")
    d = write(files_for(fmt), tmp_path)
    user = FLOAT_USER_C
    (d / "user.c").write_text(user)
    obj = d / "user.o"
    r = subprocess.run(["arm-none-eabi-gcc", "-mcpu=cortex-m0", "-mthumb", "-O2", *USER_FLAGS, "-c",
                        str(d / "user.c"), "-o", str(obj)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    undefined = subprocess.run(["arm-none-eabi-nm", "-u", str(obj)], capture_output=True, text=True,
                               check=True).stdout.split()
    assert "dsmc_step" in undefined
    doubles = [s for s in undefined if s.startswith("__aeabi_d") or s in ("__aeabi_f2d", "__aeabi_i2d")]
    assert doubles == []
    if fmt != "f32":
        assert "__aeabi_fmul" in undefined  # the float path is there, in float


def test_sdcc_compiles_the_conversions_only_on_request():
    """sdcc emits unused static functions: the header hides the conversions from it unless
    P_WANT_CONVERSIONS is defined, so the controller's .c links no float library."""
    h = files_for("q15")["dsmc.h"]
    assert "#if !defined(__SDCC) || defined(DSMC_WANT_CONVERSIONS)" in h
    assert h.index("#if !defined(__SDCC)") < h.index("static inline dsmc_x_t dsmc_x_from_double") < h.index("dsmc_u_to_float(dsmc_u_t q)\n")


# --- C++ ------------------------------------------------------------------------------------

CXX_CASES = [("q15", "dsmc"), ("q31", "dsmc"), ("Q0.7", "dsmc"), ("f32", "dsmc"), ("q15", "pid")]


def cxx_compilers():
    out = [("g++", ()), ("clang++", ())]
    out.append(("avr-g++", ("-mmcu=atmega328p",)))  # avr-libc: no limit macros unless asked
    return out


@pytest.mark.parametrize("cxx, extra", cxx_compilers(), ids=lambda v: v if isinstance(v, str) else "")
@pytest.mark.parametrize("fmt, controller", CXX_CASES)
def test_the_c_files_compile_as_cxx98(tmp_path, cxx, extra, fmt, controller):
    if not have(cxx):
        pytest.skip(f"{cxx} not installed")
    d = write(files_for(fmt, controller, controller), tmp_path)
    flags = list(CXX98)
    if cxx == "avr-g++" and fmt == "q31":
        # C++98 has no 64-bit integer type (long long is C++11): where long has 32 bits a
        # 64-bit accumulator needs C++11 under -pedantic.
        flags[0] = "-std=c++11"
    r = subprocess.run([cxx, *extra, *flags, str(d / f"{controller}.c")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    # The header, from a C++ file that uses the conversions.
    (d / "user.cpp").write_text(USER_C.format(P=controller, PU=controller.upper()))
    r = subprocess.run([cxx, *extra, *CXX98, str(d / "user.cpp")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_cxx_macros_come_before_any_include():
    for fmt, controller in CXX_CASES + [("f64", "dsmc"), ("f32", "pid")]:
        c = files_for(fmt, controller, controller)[f"{controller}.c"]
        assert c.index("#define __STDC_LIMIT_MACROS") < c.index("#define __STDC_CONSTANT_MACROS") < c.index("#include")


# --- P_x_from_float for 32-bit words: exactly P_x_from_double of the float --------------------

WORDS32 = [("q31", 60.0), ("q31", 64.0), ("q31", 1e-3), ("Q1.30", 3000.0), ("Q8.23", 123.456), ("Q8.23", 1e6),
           ("Q16.15", 0.1), ("Q30.1", 60.0), ("Q30.1", 1e-12), ("Q31.0", 1.0),
           # a scale where v = 12345 makes the double product 0.5 - 2^-54, which the double
           # version's + 0.5 rounds up to 1 (its one exception to half away from zero)
           ("Q31.0", 24690.000000000004), ("Q30.1", 49380.00000000001)]


def python_rule(fmt: str, xfs: float):
    f = parse_format(fmt)
    scale = 2.0**f.frac_bits / xfs
    return lambda v: phys_to_q(float(np.float32(v)), scale, f.min_int, f.max_int)


def edge_floats(fmt: str, xfs: float) -> list[float]:
    """Ties and their float neighbours, +-full scale and the saturation bounds, the window's
    ends (|v * scale| at 1/8 and 2^32), zero of both signs, denormals, the largest float, inf."""
    f = parse_format(fmt)
    scale = 2.0**f.frac_bits / xfs
    f32 = np.float32
    out = [v for v in sample_values(fmt, xfs) if abs(v) < 3e38]
    for y in (0.125, 0.25, 0.5, 1.5, 2.0**23 + 0.5, 2.0**24 + 0.5, 2.0**31 - 1.5, 2.0**31 - 0.5, 2.0**31, 2.0**31 + 0.5,
              2.0**32):
        for sign in (1.0, -1.0):
            v = f32(sign * y / scale)
            out += [float(v), float(np.nextafter(v, f32(np.inf))), float(np.nextafter(v, f32(-np.inf)))]
    tiny = np.array([1, 2, 3, 0x7FFFFF, 0x800000], dtype=np.uint32).view(np.float32)  # denormals, the least normal
    out += [float(t) for t in tiny] + [-float(t) for t in tiny]
    out += [0.0, -0.0, xfs, -xfs, float(np.finfo(np.float32).max), -float(np.finfo(np.float32).max), math.inf,
            -math.inf, 12345.0, -12345.0]
    return out


@pytest.mark.parametrize("fmt, xfs", WORDS32)
def test_x_from_float_is_exactly_the_double_rule_on_32_bit_words(probes, fmt, xfs):
    """Exact, not within an LSB: the float rule had about half of 20 000 values more than one
    LSB from P_x_from_double on q31 (up to 171 LSB, where the scale is no power of two)."""
    lib, want = probes(fmt, xfs), python_rule(fmt, xfs)
    rng = np.random.default_rng(11)
    every_float = rng.integers(0, 2**32, 60_000, dtype=np.uint64).astype(np.uint32).view(np.float32)  # all exponents
    in_range = rng.uniform(-1.2 * xfs, 1.2 * xfs, 60_000).astype(np.float32)
    vals = [float(v) for v in (*every_float, *in_range) if not math.isnan(v)] + edge_floats(fmt, xfs)
    bad = [(v, lib.w_x_from_float(v), want(v)) for v in vals if lib.w_x_from_float(v) != want(v)]
    assert bad == [], (len(bad), bad[:5])
    assert lib.w_x_from_float(math.nan) == 0 == lib.w_x_from_float(-math.nan)
    assert all(lib.w_x_from_float(v) == lib.w_x_from_double(float(np.float32(v))) for v in vals[:5000])


def test_the_exception_of_the_double_rule_is_kept():
    """0.5 - 2^-54 rounds half away from zero to 0, but the double version's y + 0.5 rounds to 1:
    the float version says 1 as well (the case is reachable: the scale of WORDS32 above)."""
    scale = 2.0**0 / 24690.000000000004
    assert 12345.0 * scale == 0.5 - 2.0**-54 and phys_to_q(12345.0, scale, -2**31, 2**31 - 1) == 1


@pytest.mark.slow  # 3000 draws on each of four words
@pytest.mark.parametrize("fmt, xfs", WORDS32[:4])
@settings(max_examples=3000)
@given(v=st.floats(width=32, allow_nan=True, allow_infinity=True))
def test_x_from_float_on_32_bit_words_hypothesis(probes, fmt, xfs, v):
    assert probes(fmt, xfs).w_x_from_float(v) == python_rule(fmt, xfs)(v)


@pytest.mark.parametrize("n", [0, 1, 15, 23, 30, 31])
def test_the_exact_conversion_has_its_shift_counts_in_range_for_every_scale(n):
    """Its constants (render.c_text.exact_float_conversion) assert every shift count of the
    window within 1..63 and every power of two a normal float, over the full-scale range."""
    for xfs in np.geomspace(1e-12, 1e12, 400):
        e = exact_float_conversion(2.0**n / float(xfs))
        assert e["b"] - e["a"] <= 40

"""The float C's clamp constants (the output limits, the anti-windup bound) are binary32
values, so a literal means the same in float and in double, and on a target whose double has
32 bits (AVR, STM8) the same as on the host. Written as the binary64 inward value, an f64
limit of -10.3 V became -10.3000002 V on the AVR, outside the limit, and its proof failed
("C gave -10.300000190734863, reference -10.299999237060547")."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, strategies as st

import dsmc_codegen as dc
from dsmc_codegen.fixed.floats import bound_at_least, limits
from dsmc_codegen.prove.pil import TARGETS
from dsmc_codegen.prove.on_target import verify_on_target

from conftest import write

values = st.floats(1e-6, 1e6, allow_nan=False, allow_infinity=False)


@given(lo=values, hi=values)
def test_limits_are_the_tightest_binary32_inside_in_every_width(lo, hi):
    u_min, u_max = -lo, hi
    l32, h32 = limits(u_min, u_max, 32)
    l64, h64 = limits(u_min, u_max, 64)
    assert float(l32) == float(l64) and float(h32) == float(h64)  # one value, exact in both widths
    assert Fraction(float(l32)) >= Fraction(u_min) and Fraction(float(h32)) <= Fraction(u_max)  # inside
    assert Fraction(float(np.nextafter(l32, np.float32(-np.inf)))) < Fraction(u_min)  # and the tightest
    assert Fraction(float(np.nextafter(h32, np.float32(np.inf)))) > Fraction(u_max)


@given(v=values)
def test_the_anti_windup_bound_is_the_smallest_binary32_not_below(v):
    b32, b64 = bound_at_least(v, 32), bound_at_least(v, 64)
    assert float(b32) == float(b64) and Fraction(float(b32)) >= Fraction(v)
    assert Fraction(float(np.nextafter(b32, np.float32(-np.inf)))) < Fraction(v)


def test_f64_limit_off_the_binary32_grid_is_bit_exact_and_inside_on_avr(tmp_path):
    if not TARGETS["avr"].available():
        pytest.skip("simavr/avr-gcc not installed (.ci/install-pil-toolchains installs them)")
    design = dc.Design(limits=dc.Limits(-10.3, 10.3))
    d = write(dc.emit(design, dc.Options("f64")), tmp_path)
    res = verify_on_target(d, "avr", n=300)
    assert res.exact and res.against == "the emulation of its float operations in binary32"

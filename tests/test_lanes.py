"""The twins over lanes (fixed.lanes) are the twins: every primitive, element by element,
on the edges of its operand types and on random values; an operand outside a contract is
caught by the trace check; the integer references stepped over lanes give the same
outputs and states as stepped one run at a time; and the array conversion of physical
values (fixed.io.x_from_phys) is phys_to_q's rule."""

from __future__ import annotations

import itertools
import random

import numpy as np
import pytest

from dsmc_codegen.api import Options
from dsmc_codegen.controllers.base import run_traced, run_traced_runs
from dsmc_codegen.controllers.generate import plan
from dsmc_codegen.design.model import Design, Gains
from dsmc_codegen.fixed import primitives as fp
from dsmc_codegen.fixed.formats import parse_fixed, parse_format
from dsmc_codegen.fixed.io import phys_to_q, to_words, x_from_phys
from dsmc_codegen.fixed.lanes import Lanes, PreconditionError
from dsmc_codegen.prove.vectors import proof_vectors

RANGE = {8: (fp.INT8_MIN, fp.INT8_MAX), 16: (fp.INT16_MIN, fp.INT16_MAX), 32: (fp.INT32_MIN, fp.INT32_MAX),
         64: (fp.INT64_MIN, fp.INT64_MAX), "u16": (0, fp.UINT16_MAX), "u32": (0, fp.UINT32_MAX)}


def values(width, rng: random.Random, k: int = 24) -> list[int]:
    lo, hi = RANGE[width]
    edge = {lo, lo + 1, hi - 1, hi, 0, 1, -1, 2, -2, (lo + hi) // 2, (lo + hi) // 2 + 1}
    bits = (hi - lo).bit_length()
    rand = {lo + rng.randrange(1 << rng.randint(0, bits - 1)) for _ in range(k)} | {
        hi - rng.randrange(1 << rng.randint(0, bits - 1)) for _ in range(k)}
    return sorted(v for v in edge | rand if lo <= v <= hi)


def valid_rows(name: str, seed: int = 3, limit: int = 3000) -> list[tuple[int, ...]]:
    """Up to ``limit`` operand tuples the twin accepts: every tuple of edge values where
    there are few, else random draws from the edge and random sets of each operand."""
    spec, twin = fp.LANE_SPECS[name], getattr(fp, name)
    rng = random.Random(seed)
    sets = [values(w, rng) for w in spec.widths]
    if spec.shift:
        sets.append(list(range(spec.shift[0], spec.shift[1] + 1)))
    total = 1
    for s_ in sets:
        total *= len(s_)
    rows = (list(itertools.product(*sets)) if total <= 4 * limit else
            [tuple(rng.choice(s_) for s_ in sets) for _ in range(20 * limit)])
    rng.shuffle(rows)
    out = []
    for r in rows:
        try:
            twin(*r)
        except AssertionError:
            continue
        out.append(r)
        if len(out) == limit:
            break
    return out


@pytest.mark.parametrize("name", sorted(fp.PRIMITIVES))
def test_lane_equals_twin(name):
    """Every primitive over lanes equals its twin on each element (operands as int64
    arrays, the shift count a plain int as the references pass it), and its trace checks."""
    spec, twin = fp.LANE_SPECS[name], getattr(fp, name)
    rows = valid_rows(name)
    assert len(rows) >= 40, (name, len(rows))
    groups: dict[int | None, list] = {}
    for r in rows:
        groups.setdefault(r[-1] if spec.shift else None, []).append(r)
    lanes = Lanes()
    for n, rs in groups.items():
        cols = [np.array(c, dtype=np.int64) for c in zip(*(r[:len(spec.widths)] for r in rs))]
        got = getattr(lanes, name)(*cols, *([n] if spec.shift else []))
        want = [twin(*r) for r in rs]
        assert got.dtype == np.int64 and got.tolist() == want, name
    assert lanes.check() > 0


@pytest.mark.parametrize("name", sorted(fp.PRIMITIVES))
def test_lane_check_catches_contract_violations(name):
    """An operand one past its type, in one lane among valid ones, fails the trace check
    (the twin's assert, deferred); so does a shift count outside its range."""
    spec = fp.LANE_SPECS[name]
    base = valid_rows(name, limit=8)
    for i, w in enumerate(spec.widths):
        lo, hi = RANGE[w]
        for bad in (lo - 1, hi + 1):
            if w == 64:
                continue  # not an int64 element: lanes cannot even hold it (the reference never makes one)
            cols = [np.array(c, dtype=np.int64) for c in zip(*(r[:len(spec.widths)] for r in base))]
            cols[i] = cols[i].copy()
            cols[i][len(base) // 2] = bad
            lanes = Lanes()
            try:
                getattr(lanes, name)(*cols, *([base[0][-1]] if spec.shift else []))
            except (OverflowError, ValueError):
                continue  # refused at once
            with pytest.raises(PreconditionError, match=name):
                lanes.check()
    if spec.shift:
        cols = [np.array(c, dtype=np.int64) for c in zip(*(r[:len(spec.widths)] for r in base))]
        lanes = Lanes()
        try:
            getattr(lanes, name)(*cols, spec.shift[1] + 1)
        except (ValueError, OverflowError):
            return
        with pytest.raises(PreconditionError, match="shift count"):
            lanes.check()


def test_lane_check_catches_a_precondition():
    """The preconditions beyond the ranges: a sum that leaves int32, a product that leaves
    int32 in the fitted multiply, a clamp with lo > hi."""
    a = np.array([0, fp.INT32_MAX, 5], np.int64)
    for call in (lambda L: L.dsmc_add_i32(a, np.array([1, 1, 1], np.int64)),
                 lambda L: L.dsmc_mul_fit_i32_i16(np.array([1, 1 << 20, 3], np.int64), 1 << 12),
                 lambda L: L.dsmc_clamp_i32(a, 5, np.array([6, 4, 6], np.int64))):
        lanes = Lanes()
        call(lanes)
        with pytest.raises(PreconditionError, match="precondition"):
            lanes.check()


def test_a_64_bit_precondition_is_seen_though_int64_wraps():
    """The 64-bit sum, product and clamp compute in int64 over lanes (exact wherever the
    contract holds); where it does not, the wrapped value must not hide it: the check
    evaluates their preconditions in Python ints."""
    big = np.array([0, fp.INT64_MAX, 5], np.int64)
    for call in (lambda L: L.dsmc_add_i64(big, np.array([1, 1, 1], np.int64)),
                 lambda L: L.dsmc_mul_fit_i64_i32(np.array([1, 1 << 40, 3], np.int64), 1 << 30),
                 lambda L: L.dsmc_clamp_i64(big, 5, np.array([6, 4, 6], np.int64))):
        lanes = Lanes()
        with np.errstate(over="ignore"):
            call(lanes)
        with pytest.raises(PreconditionError, match="precondition"):
            lanes.check()


def test_lanes_refuse_float_inputs():
    with pytest.raises(TypeError):
        Lanes.ints(np.array([0.5]))


DESIGNS = {
    "paper q15 (sig)": (Design(), "q15", {}),
    "q15 wide at 50 us": (Design().with_(T=5e-5), "q15", {}),
    "q15 ed": (Design(), "q15", {"grouping": "ed"}),
    "q15 di": (Design(), "q15", {"grouping": "di"}),
    "q31 (64-bit acc)": (Design(), "q31", {}),
    "Q3.12 floor": (Design(), "Q3.12", {"rounding": "floor"}),
    "q15 lambda_i = 0": (Design().with_(gains=Gains(lambda_p=1.0, lambda_i=0.0, lambda_s=1e4,
                                                     phi=20000.0)), "q15", {"grouping": "sig"}),
    "pid q15": (Design(), "q15", {"controller": "pid"}),
    "pid q31": (Design(), "q31", {"controller": "pid"}),
}


@pytest.mark.parametrize("label", sorted(DESIGNS))
def test_references_over_lanes_equal_one_run_at_a_time(label):
    """Outputs and every state field, after init and every step, of every run of a vector
    set (inits across the output range, the extremes, the rests at the limits)."""
    design, fmt, extra = DESIGNS[label]
    opts = Options(parse_format(fmt), **extra)
    p = plan(design, opts)
    ref = opts.kind.integer_reference(p)
    words = to_words(design, opts.format, proof_vectors(design, opts.format, n=3000, seed=5,
                                                        probes=opts.kind.probes(design, opts.format, p)))
    runs = [(words.x_meas[a:b], words.x_ref[a:b], x0, u0) for a, b, x0, u0 in words.segments()]
    assert len(runs) > 5
    got = run_traced_runs(ref, runs)
    for (xm, xr, x0, u0), (u, states) in zip(runs, got):
        want_u, want_states = run_traced(opts.kind.integer_reference(p), xm.tolist(), xr.tolist(), x0, u0)
        assert u == want_u
        assert states == want_states


@pytest.mark.parametrize("name", ["q15", "q31", "q7", "Q3.12", "Q30.1", "Q8.23"])
def test_x_from_phys_is_phys_to_q(name):
    """The array conversion takes the scalar rule's branches: saturation (+-inf too), round
    half away from zero at every half-LSB tie, NaN to 0, -0.0."""
    f, fs = parse_fixed(name), 64.0
    scale = 2.0**f.frac_bits / fs
    k = np.arange(-2**11, 2**11)
    near = np.array([-1, -0.5, -0.4999, 0, 0.4999, 0.5, 1])
    vals = np.concatenate([np.random.default_rng(1).uniform(-3 * fs, 3 * fs, 20000), (k + 0.5) / scale, k / scale,
                           [np.nan, np.inf, -np.inf, -0.0, 0.0, 1e300, -1e300],
                           (f.max_int + near) / scale, (f.min_int + near) / scale])
    got = x_from_phys(vals, f, fs)
    assert got.tolist() == [phys_to_q(v, scale, f.min_int, f.max_int) for v in vals.tolist()]

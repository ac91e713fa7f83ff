"""Proving generated C against the Python reference (stage five, with ``build``).

``verify(c_dir)`` compiles the files in ``c_dir`` with cffi, runs a vector set through
them and through the reference, and compares every output of every step:

* fixed point: bit for bit against the integer-only reference (``fixed_reference``);
* float: against the float64 reference of eq. (20), within a bound derived per step by a
  running first-order error analysis of both computations (see :func:`float_error_bound`).

A PID directory (``--controller pid``, ``"controller": "pid"`` in the config line) is
proved the same way against the PID's references (:func:`integer_reference`,
:func:`float_reference`; the PID's float bound is in :mod:`dsmc_codegen.pid_verify`).

The design is read back from the ``config:`` line that every generated header carries,
so the files alone are enough (or pass ``design=`` explicitly).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .build import Controller, build
from .config import design_from_mapping
from .discretise import law_coefficients
from .emit import CONFIG_TAG
from .errors import DsmcError, VerificationError
from .formats import FloatFormat, parse_format
from .model import Design
from .reference import run_traced
from .vectors import VectorSet, proof_vectors


@dataclass(frozen=True)
class VerifyResult:
    """Outcome of a verification. ``worst_error`` is in output units of the C type
    (LSB for fixed point, V for float); ``worst_ratio`` is error/tolerance for float."""

    format: str
    n_steps: int
    exact: bool  # bit-exact comparison (fixed point) or tolerance (float)
    worst_error: float
    worst_step: int
    worst_ratio: float
    tolerance_at_worst: float

    def summary(self) -> str:
        if self.exact:
            return f"{self.format}: {self.n_steps} steps bit-exact against the integer reference"
        return (f"{self.format}: {self.n_steps} steps within the derived float bound; worst |error| "
                f"{self.worst_error:.3g} V; closest to its bound at step {self.worst_step} "
                f"({self.worst_ratio:.1%} of {self.tolerance_at_worst:.3g} V)")


def read_config(c_dir: str | Path, prefix: str) -> tuple[Design, dict]:
    """The design and output options embedded in ``c_dir/P.h`` by the generator."""
    header = Path(c_dir) / f"{prefix}.h"
    try:
        text = header.read_text(encoding="utf-8")
    except OSError as exc:
        raise DsmcError(f"verify: cannot read {str(header)!r}; got {exc.strerror}; expected a directory "
                        f"written by dsmc-codegen --prefix {prefix}") from None
    for line in text.splitlines():
        if line.startswith(CONFIG_TAG):
            data = json.loads(line[len(CONFIG_TAG):])
            output = data.pop("output", {})
            return design_from_mapping(data, header.name), output
    raise DsmcError(f"verify: {header.name} has no '{CONFIG_TAG.strip()}' line; got a header not written by "
                    "dsmc-codegen (or edited); expected generated files. hint: regenerate them")


def find_prefix(c_dir: str | Path) -> str:
    """The prefix of the single controller in ``c_dir`` (found by its generated header)."""
    found = sorted(p.stem for p in Path(c_dir).glob("*.h")
                   if p.stem not in ("dsmc_runtime", "dsmc_fixed") and CONFIG_TAG in p.read_text(errors="replace"))
    if len(found) != 1:
        raise DsmcError(f"verify: cannot tell which controller to verify in {str(c_dir)!r}; got "
                        f"{found or 'no generated header'}; expected exactly one. hint: pass --prefix")
    return found[0]


def float_error_bound(design: Design, fmt: FloatFormat, vs: VectorSet, trace) -> np.ndarray:
    """Per-step bound on |u_C - u_ref| for a float C step against the float64 reference.

    A running first-order analysis (Wilkinson) with unit roundoff u_f of the C format:
    every rounded operation contributes u_f times the magnitude of its result, each
    coefficient is off by u_f relative, and errors carried by the states (eps, u_prev)
    accumulate; sat() is 1/phi-Lipschitz and bounded by 1, the clamp is 1-Lipschitz, so
    the output error of step k is at most the sum of the per-step terms up to k. The
    reference's own error is gamma_12 (float64) times the sum of the magnitudes of the
    terms of eq. (20) before they cancel. The result is doubled to cover the neglected
    second-order terms.
    """
    uf, u64 = fmt.unit_roundoff, 2.0**-53
    g = design.gains
    c = law_coefficients(design)
    xm, xr = np.asarray(vs.x_meas, float), np.asarray(vs.x_ref, float)
    x2 = np.concatenate(([vs.x0], xm[:-1]))
    x3 = np.concatenate(([vs.x0, vs.x0], xm[:-2]))[: len(xm)]
    e, eps = np.asarray(trace.e), np.asarray(trace.eps)
    u = np.asarray(trace.u)
    u_prev = np.concatenate(([vs.u0], u[:-1]))
    d_e = uf * np.abs(e)
    d_eps = np.cumsum(d_e + uf * np.abs(eps))
    d_s = g.lambda_p * d_e + g.lambda_i * d_eps + 3 * uf * (g.lambda_p * np.abs(e) + g.lambda_i * np.abs(eps))
    d_sw = np.minimum(d_s / g.phi + 3 * uf, 2.0)
    diffs = (xr - xm, x2 - xm, x3 - x2)
    terms = [abs(c.c_e) * np.abs(e)] + [abs(k) * np.abs(d) for k, d in zip((c.c_d, c.c_b, c.c_m), diffs)]
    terms.append(np.full(len(xm), abs(c.c_s)))
    d_inc = (abs(c.c_e) * d_e + sum(abs(k) * uf * np.abs(d) for k, d in zip((c.c_d, c.c_b, c.c_m), diffs))
             + abs(c.c_s) * d_sw + 2 * uf * sum(terms) + 6 * uf * (np.abs(u_prev) + sum(terms)))
    d_ref = 12 * u64 * np.asarray(trace.literal_magnitude)
    return 2.0 * np.cumsum(d_inc + d_ref)


def verify(c_dir: str | Path, prefix: str | None = None, *, design: Design | None = None,
           vectors: VectorSet | None = None, n: int = 20_000, seed: int = 0, sanitize: bool = False,
           controller: Controller | None = None) -> VerifyResult:
    """Compile ``c_dir`` (unless ``controller`` is given), run the vectors through it and the
    reference, compare every output; raise :class:`VerificationError` at the first step that
    disagrees (bit-exact for fixed point, the derived bound for float)."""
    prefix = prefix or find_prefix(c_dir)
    file_design, output = read_config(c_dir, prefix)
    design = design or file_design
    fmt = parse_format(output.get("format", "f32"))
    vs = vectors or proof_vectors(design, fmt, n=n, seed=seed)
    ctrl = controller or build(c_dir, prefix, sanitize=sanitize)
    kind = output.get("controller", "dsmc")
    if kind not in ("dsmc", "pid"):
        raise DsmcError(f"verify: {prefix}.h names an unknown controller; got {kind!r}; expected dsmc or pid. "
                        "hint: regenerate the files")
    what = f"{prefix}.c ({'PID, ' if kind == 'pid' else ''}{fmt.name})"
    if fmt.is_fixed:
        from .fixed_reference import fixed_inputs

        xm, xr, x0, u0 = fixed_inputs(design, fmt, vs)
        want = integer_reference(design, fmt, output).run(xm.tolist(), xr.tolist(), x0, u0)
        return check_bit_exact(what, fmt.name, xm, xr, ctrl.run(xm, xr, x0, u0), want)
    dt = ctrl.x_dtype
    xm, xr = np.asarray(vs.x_meas, dt), np.asarray(vs.x_ref, dt)  # the inputs as the C sees them
    x0, u0 = dt(vs.x0), ctrl.u_dtype(vs.u0)
    got = ctrl.run(xm, xr, x0, u0).astype(float)
    seen = VectorSet(xm.astype(float), xr.astype(float), float(x0), float(u0))
    want, bound = float_reference(design, fmt, seen, kind)
    return check_within_bound(what, fmt.name, seen, got, want, bound)


def integer_reference(design: Design, fmt, output: dict):
    """The integer-only reference of a fixed-point directory's controller, planned from
    its config line (``run(x_meas, x_ref, x0, u0)`` gives every output)."""
    if output.get("controller", "dsmc") == "pid":
        from .pid_fixed import PidFixedReference, plan_pid_fixed

        return PidFixedReference(plan_pid_fixed(design, fmt, acc_bits=output.get("acc"),
                                                rounding=output.get("rounding", "nearest")))
    from .fixed_reference import FixedReference, plan_from_output

    return FixedReference(plan_from_output(design, fmt, output))


def float_reference(design: Design, fmt, seen: VectorSet, controller: str = "dsmc") -> tuple[np.ndarray, np.ndarray]:
    """(float64 reference outputs, derived per-step bound) for float C fed ``seen``.
    ``fmt`` needs only ``unit_roundoff`` (a target's own float may pass its own)."""
    if controller == "pid":
        from .pid_verify import pid_float_error_bound, run_pid_traced

        tr = run_pid_traced(design, seen.x_meas, seen.x_ref, seen.x0, seen.u0)
        return np.asarray(tr.u), pid_float_error_bound(design, fmt, seen, tr)
    trace = run_traced(design, seen.x_meas, seen.x_ref, seen.x0, seen.u0)
    return np.asarray(trace.u), float_error_bound(design, fmt, seen, trace)


def check_within_bound(what: str, fmt_name: str, seen: VectorSet, got, want, bound) -> VerifyResult:
    """Float C against a reference: every step within its derived bound (DSMC and PID)."""
    err = np.abs(np.asarray(got, float) - np.asarray(want, float))
    bad = np.flatnonzero(~(err <= bound))
    if bad.size:
        k = int(bad[0])
        raise VerificationError(
            f"{what} disagrees with the reference at step {k}: x_meas={seen.x_meas[k]!r} um, "
            f"x_ref={seen.x_ref[k]!r} um; C gave {got[k]!r} V, reference {want[k]!r} V; |error| {err[k]:.3g} V "
            f"exceeds the derived bound {bound[k]:.3g} V")
    ratio = np.divide(err, bound, out=np.zeros_like(err), where=bound > 0)
    k = int(np.argmax(ratio)) if len(ratio) else 0
    return VerifyResult(fmt_name, len(err), False, float(err.max(initial=0.0)), k,
                        float(ratio[k]) if len(ratio) else 0.0, float(bound[k]) if len(bound) else 0.0)


def check_bit_exact(what: str, fmt_name: str, xm, xr, got, want) -> VerifyResult:
    """Fixed-point C against an integer reference: every output of every step equal."""
    got, want = np.asarray(got, np.int64), np.asarray(want, np.int64)
    bad = np.flatnonzero(got != want)
    if bad.size:
        k = int(bad[0])
        raise VerificationError(
            f"{what} differs from the integer reference at step {k}: x_meas={int(xm[k])}, x_ref={int(xr[k])}; "
            f"C gave {int(got[k])}, reference {int(want[k])} ({bad.size} of {len(got)} steps differ)")
    return VerifyResult(fmt_name, len(got), True, 0.0, 0, 0.0, 0.0)

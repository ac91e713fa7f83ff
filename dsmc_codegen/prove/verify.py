"""Proving generated C against the Python reference of its controller kind.

:func:`prove` takes what ``controllers.generate`` just made (the files in memory and the
plan they were rendered from), compiles the files with cffi, runs a vector set through
them and through the kind's reference, and compares every output of every step:

* fixed point: bit for bit against the kind's integer-only reference of that plan;
* float: against the kind's float64 reference, within the per-step bound it derives.

:func:`verify` does the same for a directory of files on disk: it rebuilds the design
and the options from the ``config:`` line every generated header carries, plans again,
and takes the same path, so the files alone are enough.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..contract import CONFIG_TAG, RUNTIME_HEADERS, config_json
from ..controllers.generate import Generated, plan
from ..controllers.options import Options
from ..design.config import design_from_mapping
from ..design.model import Design
from ..errors import DsmcError, VerificationError
from ..fixed.io import fixed_inputs
from .build import Controller, build, build_files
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


def read_config(c_dir: str | Path, prefix: str) -> tuple[Design, Options]:
    """The design and the options embedded in ``c_dir/P.h`` by the generator."""
    header = Path(c_dir) / f"{prefix}.h"
    try:
        text = header.read_text(encoding="utf-8")
    except OSError as exc:
        raise DsmcError(f"verify: cannot read {str(header)!r}; got {exc.strerror}; expected a directory "
                        f"written by dsmc-codegen --prefix {prefix}") from None
    found = config_json(text)
    if found is None:
        raise DsmcError(f"verify: {header.name} has no '{CONFIG_TAG.strip()}' line; got a header not written by "
                        "dsmc-codegen (or edited); expected generated files. hint: regenerate them")
    data = json.loads(found)
    output = data.pop("output", {})
    return design_from_mapping(data, header.name), Options.from_output(output)


def find_prefix(c_dir: str | Path) -> str:
    """The prefix of the single controller in ``c_dir`` (found by its generated header)."""
    found = sorted(p.stem for p in Path(c_dir).glob("*.h")
                   if p.stem not in RUNTIME_HEADERS and CONFIG_TAG in p.read_text(errors="replace"))
    if len(found) != 1:
        raise DsmcError(f"verify: cannot tell which controller to verify in {str(c_dir)!r}; got "
                        f"{found or 'no generated header'}; expected exactly one. hint: pass --prefix")
    return found[0]


def prove(gen: Generated, *, n: int = 20_000, seed: int = 0, vectors: VectorSet | None = None,
          sanitize: bool = False, controller: Controller | None = None) -> VerifyResult:
    """Compile ``gen.files`` (unless ``controller`` is given), run the vectors through them
    and the reference, compare every output; raise :class:`VerificationError` at the first
    step that disagrees (bit-exact for fixed point, the derived bound for float)."""
    o = gen.options
    ctrl = controller or build_files(gen.files, o.prefix, sanitize=sanitize)
    return _compare(gen.design, o, gen.plan, ctrl, vectors or proof_vectors(gen.design, o.format, n=n, seed=seed))


def verify(c_dir: str | Path, prefix: str | None = None, *, design: Design | None = None,
           vectors: VectorSet | None = None, n: int = 20_000, seed: int = 0, sanitize: bool = False,
           controller: Controller | None = None) -> VerifyResult:
    """:func:`prove` for the files in ``c_dir``: the design and options from the header's
    config line (or ``design=``), the plan made again from them."""
    prefix = prefix or find_prefix(c_dir)
    file_design, options = read_config(c_dir, prefix)
    design = design or file_design
    ctrl = controller or build(c_dir, prefix, sanitize=sanitize)
    vs = vectors or proof_vectors(design, options.format, n=n, seed=seed)
    return _compare(design, options, plan(design, options), ctrl, vs)


def _compare(design: Design, options: Options, fixed_plan, ctrl: Controller, vs: VectorSet) -> VerifyResult:
    fmt, k = options.format, options.kind
    what = f"{options.prefix}.c ({k.name.upper()}, {fmt.name})"
    if fmt.is_fixed:
        xm, xr, x0, u0 = fixed_inputs(design, fmt, vs)
        want = k.integer_reference(fixed_plan).run(xm.tolist(), xr.tolist(), x0, u0)
        return check_bit_exact(what, fmt.name, xm, xr, ctrl.run(xm, xr, x0, u0), want)
    dt = ctrl.x_dtype
    xm, xr = np.asarray(vs.x_meas, dt), np.asarray(vs.x_ref, dt)  # the inputs as the C sees them
    x0, u0 = dt(vs.x0), ctrl.u_dtype(vs.u0)
    got = ctrl.run(xm, xr, x0, u0).astype(float)
    seen = VectorSet(xm.astype(float), xr.astype(float), float(x0), float(u0))
    want, bound = k.float_reference(design, fmt.unit_roundoff, seen)
    return check_within_bound(what, fmt.name, seen, got, want, bound)


def check_within_bound(what: str, fmt_name: str, seen: VectorSet, got, want, bound) -> VerifyResult:
    """Float C against a reference: every step within its derived bound (every kind)."""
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

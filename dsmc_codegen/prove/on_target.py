"""Processor-in-the-loop proof of generated files: the host's proof (``prove.verify``) on a
simulated target, plus what the target pays: cycles or instructions per step, code, RAM
and stack.

The target runs the host's vector set (``prove.vectors.proof_vectors``: init again at its
``inits``, u0 across the output range and beyond the limits) and prints every output and
every field of the state after every init and every step (``pil/support/pil_main.c``,
outside the timed window). They are compared

* fixed point: bit for bit against the kind's integer reference of the plan;
* float where the target's float operations round correctly (avr-libc, libgcc's soft
  float on Cortex-M0/M4 and RV32, the M4F's FPU: measured, every step of the proof vectors
  bit for bit): bit for bit against the kind's emulation of the C's float operations in
  the width the target gives the C type (a ``double`` has 32 bits on AVR and STM8), then
  the C's outputs against the float64 law, per step from the C's own state, within the
  kind's one-step bound with that width's unit roundoff;
* float where they do not (sdcc's float library on STM8): the outputs against the float64
  law, per step from the C's own state before the step, within the one-step bound with a
  unit roundoff of ``Target.float_ulps`` units in the last place per operation (measured).
  The bound is from the same state every step, so it never grows with the run.
"""

from __future__ import annotations

import json
import statistics
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from ..controllers.base import run_traced_runs
from ..controllers.generate import generate, plan
from ..errors import VerificationError
from ..fixed.io import to_words
from .build import read_io_types, read_state_fields
from .pil.runner import TARGETS, PilResult, encode, resolve, run_on_target
from .verify import (as_seen, check_one_generation, check_state_fields, check_within_bound, find_prefix, plain,
                     read_config, state_tags_of, with_state_tags)
from .vectors import TARGET_VECTORS, VectorSet, proof_vectors

_FLOAT_DTYPES = {4: np.float32, 8: np.float64}
_UNIT_ROUNDOFF = {4: 2.0**-24, 8: 2.0**-53}


@dataclass(frozen=True)
class TargetResult:
    target: str
    format: str
    n_steps: int
    exact: bool  # every output and state field bit-exact against ``against``
    worst_error: float  # float: the C's worst |u - u_law| (V), per step from its own state
    count_kind: str
    count_min: int | None  # None: every step overflowed the target's 16-bit timer (> 65535)
    count_median: float | None
    count_max: int | None
    call_overhead: int | None
    step_code_bytes: int | None
    flash_bytes: int | None
    state_ram_bytes: int
    stack_bytes: int | None
    count_note: str
    n_inits: int = 1  # calls of init (the first and the vector set's re-inits)
    n_fields: int = 0  # state fields compared after every init and step
    against: str = ""  # the bit-exact reference, or "" where there is none (sdcc's float)
    worst_step: int = 0
    worst_ratio: float = 0.0  # float: worst |u - u_law| / bound
    tolerance_at_worst: float = 0.0
    unit_roundoff: float = 0.0  # float: u_f of the law check
    n_differ: int = 0  # float without correct rounding: steps whose output or state differs from the emulation

    def summary(self) -> str:
        head = f"{self.target} {self.format}: {self.n_steps} steps ({self.n_inits} inits), "
        if self.exact:
            what = f"outputs and {self.n_fields} state fields bit-exact against {self.against}"
        else:
            what = (f"outputs within the per-step bound of the float64 law started from the C's own state "
                    f"({self.n_fields} fields) before every step, u_f {self.unit_roundoff:.3g} (its float does not "
                    f"round correctly: {self.n_differ} steps differ from the bit-exact emulation)")
        if self.unit_roundoff:
            what += (f"; {'the law ' if self.exact else ''}worst |error| {self.worst_error:.3g} V, closest to its "
                     f"bound at step {self.worst_step} ({self.worst_ratio:.1%} of {self.tolerance_at_worst:.3g} V)")
        return (f"{head}{what}; {self.count_kind} per step min/median/max {self.count_min}/{self.count_median}/"
                f"{self.count_max}; step code {self.step_code_bytes} B, flash {self.flash_bytes} B, state "
                f"{self.state_ram_bytes} B, stack {self.stack_bytes} B")

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)


def verify_on_target(c_dir, target: str, prefix: str | None = None, *, n: int = TARGET_VECTORS, seed: int = 0,
                     timeout: float = 120.0, fpu: bool = False, extra_cflags: Sequence[str] = ()) -> TargetResult:
    """Run the files in ``c_dir`` on ``target`` over the proof vectors and compare every
    output and every state field after every init and step (see the module); raise
    :class:`VerificationError` at the first difference. ``extra_cflags`` are added to the
    target's compile of the files (e.g. ``-DDSMC_AVR_ASM=0``: avr-gcc's portable C)."""
    c_dir = Path(c_dir)
    prefix = prefix or find_prefix(c_dir)
    design, options = read_config(c_dir, prefix)
    # what runs on the target is one whole generation, as verify requires (the set from the config just read)
    files = generate(design, options).files
    check_one_generation(c_dir, prefix, names=files)
    tags = state_tags_of(files, prefix)  # the tail tags of the generation the config line makes
    fmt, k = options.format, options.kind
    t = resolve(target, fpu)
    header = (c_dir / f"{prefix}.h").read_text(encoding="utf-8")
    x_type, u_type = read_io_types(header, prefix)
    fields = read_state_fields(header, prefix)
    # Every target takes the non-finite runs; under sdcc, whose float library takes the bits
    # of NaN and +-inf as huge numbers, the float files test the inputs' bits (__SDCC).
    vs = proof_vectors(design, fmt, n=n, seed=seed)
    if fmt.is_fixed:
        seen = to_words(design, fmt, vs)
    else:
        seen = as_seen(vs, _FLOAT_DTYPES[t.sizeof(x_type)], _FLOAT_DTYPES[t.sizeof(u_type)])
    res = run_on_target(target, c_dir, prefix=prefix, x_type=x_type, u_type=u_type, x0=seen.x0, u0=seen.u0,
                        inits=seen.inits, vectors=list(zip(seen.x_meas.tolist(), seen.x_ref.tolist())),
                        state_fields=fields, timeout=timeout, fpu=fpu, extra_cflags=extra_cflags)
    what = f"{t.name}: {prefix}_step ({fmt.name})"
    alias = {f"{prefix}_x_t": x_type, f"{prefix}_u_t": u_type}
    types = {"output": u_type, **{name: alias.get(c, c) for c, name in fields}}
    extra: dict = {}
    if fmt.is_fixed:
        against = "the integer reference"
        _check_trace(what, against, res, with_state_tags(k.integer_reference(plan(design, options)), tags), seen, types)
    else:
        bits = 8 * t.sizeof(x_type)
        emu = with_state_tags(k.float_emulation(design, bits), tags)
        if t.float_rounds_correctly:
            against = f"the emulation of its float operations in binary{bits}"
            _check_trace(what, f"the reference ({against})", res, emu, seen, types)
            uf = _UNIT_ROUNDOFF[bits // 8]
        else:
            against = ""
            extra["n_differ"] = _check_trace(what, "", res, emu, seen, types, count=True)
            _check_held(what, res, seen)  # the law's bound is 0 there, but it sees only the output
            uf = 2.0 * t.float_ulps * _UNIT_ROUNDOFF[bits // 8]
        before = _before(res, seen)
        law, bound = k.law_check(design, uf, seen.x_meas, seen.x_ref, before)
        law_res = check_within_bound(what, fmt.name, seen, np.asarray(res.outputs, float), law, bound)
        extra.update(worst_error=law_res.worst_error, worst_step=law_res.worst_step,
                     worst_ratio=law_res.worst_ratio, tolerance_at_worst=law_res.tolerance_at_worst, unit_roundoff=uf)
    counts = [c for c in res.cycles if c is not None]
    return TargetResult(t.name, fmt.name, len(res.outputs), bool(against), extra.pop("worst_error", 0.0),
                        res.count_kind, min(counts, default=None),
                        statistics.median(counts) if counts else None, max(counts, default=None),
                        res.call_overhead, res.step_code_bytes, res.flash_bytes, res.state_ram_bytes,
                        res.stack_bytes, res.count_note, n_inits=len(res.inits), n_fields=len(fields),
                        against=against, **extra)


def _check_trace(what: str, against: str, res: PilResult, ref, seen: VectorSet, types: dict[str, str],
                 count: bool = False) -> int:
    """Every output and every state field of the target after every init and step equal,
    bit for bit, to ``ref``'s, segment by segment (as ``prove.verify.check_traced``);
    raise :class:`VerificationError` at the first difference, or with ``count`` return
    how many steps differ (in the output or the state after it, each run from its init).
    ``types``: the C type of the output (key ``output``) and of every state field."""
    t = TARGETS[res.target]
    differ = 0

    def raw(values, ctype):
        return [encode(plain(v), ctype, t.sizeof(ctype)) for v in values]

    runs = list(seen.runs())
    traces = run_traced_runs(ref, [(seen.x_meas[a:b], seen.x_ref[a:b], x0, u0) for a, b, x0, u0 in runs])
    check_state_fields(what, against or "the reference", [f for _, f in res.state_fields], traces)
    for j, ((a, b, x0, u0), (want_u, want_s)) in enumerate(zip(runs, traces)):  # j: the harness's init record
        xm, xr = seen.x_meas[a:b].tolist(), seen.x_ref[a:b].tolist()
        # (name, C's bits, reference's bits, C's values, reference's values, index of step 0)
        rows = [("output", res.raw_outputs[a:b], raw(want_u, types["output"]), res.outputs[a:b], want_u, 0)]
        rows += [(f"state {f}", [res.raw_init_states[j][f], *res.raw_states[f][a:b]], raw(want_s[f], types[f]),
                  [res.init_states[j][f], *res.states[f][a:b]], want_s[f], 1) for _, f in res.state_fields]
        # (step, name, index) of every difference; step -1 is the state init left
        bad = [(i - z, name, i) for name, got, want, _, _, z in rows for i, (g, w) in enumerate(zip(got, want))
               if g != w]
        if not bad:
            continue
        if count:
            differ += len({step for step, _, _ in bad if step >= 0})
            continue
        step, name, i = min(bad, key=lambda r: r[0])
        got_v, want_v = next((g, w) for nm, _, _, g, w, _ in rows if nm == name)
        at = (f"after init(x0={plain(x0)!r}, u0={plain(u0)!r}) before step {a}" if step < 0 else
              f"at step {a + step}: x_meas={plain(xm[step])!r}, x_ref={plain(xr[step])!r}")
        raise VerificationError(f"{what} differs from {against} {at}; {name}: C gave {plain(got_v[i])!r}, "
                                f"reference {plain(want_v[i])!r} ({len(bad)} values differ in this run of "
                                f"{b - a} steps)")
    return differ


def _check_held(what: str, res: PilResult, seen: VectorSet) -> None:
    """A step with a NaN or infinite input holds: every state field after it has the bits
    it had before, and the output has the bits of ``u_prev`` before (the float step's
    contract). Where the float library does not round correctly there is no bit-exact
    emulation to say so; the law check from the C's own state covers the output only."""
    for j, (a, b, _, _) in enumerate(seen.runs()):
        for i in range(a, b):
            if np.isfinite(seen.x_meas[i]) and np.isfinite(seen.x_ref[i]):
                continue
            before = {f: res.raw_init_states[j][f] if i == a else res.raw_states[f][i - 1] for _, f in res.state_fields}
            after = {f: res.raw_states[f][i] for _, f in res.state_fields}
            moved = sorted(f for f in before if before[f] != after[f])
            if "u_prev" in before and res.raw_outputs[i] != before["u_prev"]:
                moved.insert(0, "output (not u_prev)")
            if moved:
                raise VerificationError(f"{what} does not hold at step {i}: x_meas={plain(seen.x_meas[i])!r}, "
                                        f"x_ref={plain(seen.x_ref[i])!r}; {', '.join(moved)} changed (a non-finite "
                                        f"input must leave the state as it was and return the last output)")


def _before(res: PilResult, seen: VectorSet) -> dict[str, np.ndarray]:
    """The target's state before every step (``{field: n values}``): after the init that
    starts a segment, else after the step before."""
    out = {name: np.empty(len(res.outputs)) for _, name in res.state_fields}
    for j, (a, b, _, _) in enumerate(seen.runs()):
        for name in out:
            out[name][a:b] = [res.init_states[j][name], *res.states[name][a:b - 1]][: b - a]
    return out

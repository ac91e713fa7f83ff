"""Processor-in-the-loop proof of generated files: the same vectors on a simulated
target, every output compared with the Python reference (bit for bit in fixed point),
plus what the target pays: cycles or instructions per step, code, RAM and stack."""

from __future__ import annotations

import json
import statistics
from dataclasses import asdict, dataclass
from pathlib import Path
import numpy as np

from ..controllers.generate import plan
from ..fixed.io import fixed_inputs
from .build import read_io_types
from .pil.runner import run_on_target
from .verify import check_bit_exact, check_within_bound, find_prefix, read_config
from .vectors import VectorSet, proof_vectors


@dataclass(frozen=True)
class TargetResult:
    target: str
    format: str
    n_steps: int
    exact: bool
    worst_error: float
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

    def summary(self) -> str:
        how = "bit-exact" if self.exact else f"within the derived float bound (worst {self.worst_error:.3g} V)"
        return (f"{self.target} {self.format}: {self.n_steps} steps {how}; {self.count_kind} per step "
                f"min/median/max {self.count_min}/{self.count_median}/{self.count_max}; step code "
                f"{self.step_code_bytes} B, flash {self.flash_bytes} B, state {self.state_ram_bytes} B, stack "
                f"{self.stack_bytes} B")

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)


def verify_on_target(c_dir, target: str, prefix: str | None = None, *, n: int = 2000, seed: int = 0,
                     timeout: float = 120.0, fpu: bool = False) -> TargetResult:
    c_dir = Path(c_dir)
    prefix = prefix or find_prefix(c_dir)
    design, options = read_config(c_dir, prefix)
    fmt, k = options.format, options.kind
    x_type, u_type = read_io_types((c_dir / f"{prefix}.h").read_text(), prefix)
    vs = proof_vectors(design, fmt, n=n, seed=seed)
    if fmt.is_fixed:
        xm, xr = (a.tolist() for a in fixed_inputs(design, fmt, vs)[:2])
    else:
        xm, xr = vs.x_meas.tolist(), vs.x_ref.tolist()
    res = run_on_target(target, c_dir, prefix=prefix, x_type=x_type, u_type=u_type, x0=0, u0=0,
                        vectors=list(zip(xm, xr)), timeout=timeout, fpu=fpu)
    got = np.asarray(res.outputs)
    what = f"{target}: {prefix}_step ({fmt.name})"
    if fmt.is_fixed:
        check_bit_exact(what, fmt.name, xm, xr, got, k.integer_reference(plan(design, options)).run(xm, xr))
        worst = 0.0
    else:
        # Float on targets: the same derived per-step bound as on the host, with the unit
        # roundoff of the target's float: binary32 where the type has 4 bytes (AVR's double
        # too). avr-libc, libgcc and the ARM/RISC-V soft float round correctly (test_pil
        # checks a float step bit for bit there); sdcc's float library does not, so on stm8
        # each operation is allowed 4 units in the last place, 8 times IEEE's half unit.
        single = fmt.name == "f32" or res.sizeof_x == 4
        dt = np.float32 if single else np.float64
        seen = VectorSet(np.asarray(xm, dt).astype(float), np.asarray(xr, dt).astype(float), 0.0, 0.0)
        uf = (2.0**-24 if single else 2.0**-53) * (8.0 if target == "stm8" else 1.0)
        want, bound = k.float_reference(design, uf, seen)
        worst = check_within_bound(what, fmt.name, seen, got, want, bound).worst_error
    counts = [c for c in res.cycles if c is not None]
    return TargetResult(target, fmt.name, len(got), fmt.is_fixed, worst, res.count_kind, min(counts, default=None),
                        statistics.median(counts) if counts else None, max(counts, default=None),
                        res.call_overhead, res.step_code_bytes,
                        res.flash_bytes, res.state_ram_bytes, res.stack_bytes, res.count_note)

"""The paper's law against the ZOH-aware law on the exact sampled plant, T = 4 ms .. 20 us.

Run: ``python bench/law_table.py [--plant paper|resonance100] [--bandwidth HZ] [--cycles]`` (a minute or two:
float64 laws in closed loop, no C). Per T and law, on the ZOH model of the continuous plant with
a 16-bit sensor over +-x_fullscale, a 16-bit DAC and the design's +-10 V:

- a 20 um set-point step at 10 ms (0.2 s where the ZOH law is in regime A, else 0.6 s):
  overshoot, 2 % settling time, steady-state RMSE over the last fifth, and "LC" where u still
  reaches both limits in the last half (a +-10 V limit cycle) or the run diverges;
- the worst over the 8 corners k +-20 %, d +-20 %, b +-50 % of the same (the law designed on the
  nominal plant): the largest overshoot, the longest settling, any limit cycle;
- RMSE tracking a 3 um sine at 5 Hz and at 20 Hz (the last of three periods), nominal plant.

The paper's law runs with DSMC #1's gains (the tool's default); the ZOH law with the gains its
rule derives (``controllers.zoh.law.gain_rule``), whose regime and f1 are printed. With
``--cycles``, a second table: each law's generated q15 step on the simulated ATmega328P (cycles)
and Cortex-M0 (instructions), medians over 300 proof vectors, bit-exact to its integer reference.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from dsmc_codegen.controllers.dsmc.reference import DsmcReference  # noqa: E402
from dsmc_codegen.controllers.zoh.law import ZohLawReference, gain_rule  # noqa: E402
from dsmc_codegen.design.model import DEFAULT_BANDWIDTH_HZ, Design, Plant  # noqa: E402
from dsmc_codegen.sim import law_runs as L  # noqa: E402

TS = (4e-3, 1e-3, 2e-4, 1e-4, 5e-5, 2e-5)
PLANTS = {"paper": Plant(b=126.8, k=5.943e6, d=1.141e8), "resonance100": Plant.from_tf([4e6], [1, 50, 4e5])}


def _ms(v: float) -> str:
    return "inf" if not math.isfinite(v) else f"{v * 1e3:.1f}"


def _nm(v: float) -> str:
    return "inf" if not math.isfinite(v) else (f"{v * 1e3:.1f}" if v < 1.0 else f"{v * 1e3:.3g}")


def _pct(v: float) -> str:
    return "inf" if not math.isfinite(v) else f"{v:.2f}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plant", choices=sorted(PLANTS), default="paper")
    ap.add_argument("--bandwidth", type=float, default=DEFAULT_BANDWIDTH_HZ, help="the ZOH law's knob, Hz")
    ap.add_argument("--cycles", action="store_true", help="also the q15 step's cycles on the simulated AVR and "
                    "Cortex-M0 at each T (needs avr-gcc/simavr and arm-none-eabi-gcc/qemu)")
    a = ap.parse_args()
    t0 = time.perf_counter()
    print(f"plant {a.plant}; ZOH law bandwidth {a.bandwidth:g} Hz; 16-bit sensor and DAC, +-10 V")
    print("| T | law | regime, f1 | overshoot % | 2 % settling ms | SS RMSE nm | LC | corners: worst overshoot % "
          "| worst settling ms | any LC | 5 Hz RMSE nm | 20 Hz RMSE nm |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for T in TS:
        design = Design(T=T, plant=PLANTS[a.plant])
        gains = gain_rule(design, a.bandwidth)
        seconds = 0.2 if gains.regime == "A" else 0.6
        laws = {"paper": (DsmcReference, "-"),
                "zoh": (lambda d: ZohLawReference(d, gain_rule(d, a.bandwidth)), f"{gains.regime}, {gains.f1:.1f} Hz")}
        for name, (make, regime) in laws.items():
            nom = L.step_response(make, design, design.plant, seconds)
            corner = [L.step_response(make, design, p, seconds) for p in L.corners(design.plant)]
            s5 = L.sine_rmse(make, design, design.plant, 5.0)
            s20 = L.sine_rmse(make, design, design.plant, 20.0)
            print(f"| {T * 1e6:g} us | {name} | {regime} | {_pct(nom.overshoot_pct)} | {_ms(nom.settling_s)} | "
                  f"{_nm(nom.ss_rmse_um)} | {'yes' if nom.limit_cycle else 'no'} | "
                  f"{_pct(max(c.overshoot_pct for c in corner))} | {_ms(max(c.settling_s for c in corner))} | "
                  f"{'yes' if any(c.limit_cycle for c in corner) else 'no'} | {_nm(s5)} | {_nm(s20)} |", flush=True)
    if a.cycles:
        cycles_table(a.plant)
    print(f"\n{time.perf_counter() - t0:.0f} s")
    return 0


def cycles_table(plant: str, n: int = 300) -> None:
    """The q15 step of each law on the simulated ATmega328P (cycles) and Cortex-M0 (instructions),
    medians over ``n`` proof vectors, bit-exact to the integer reference (verify --target)."""
    import tempfile
    import warnings

    from dsmc_codegen.api import Options, generate, write
    from dsmc_codegen.errors import DsmcError
    from dsmc_codegen.prove.on_target import verify_on_target

    print("\n| T | law | q15 grouping / accumulator | AVR cycles | Cortex-M0 instructions |")
    print("|---|---|---|---|---|")
    for T in TS:
        for law in ("paper", "zoh"):
            design = Design(T=T, plant=PLANTS[plant])
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # the paper's law warns it is unstable at fast T
                    gen = generate(design, Options("q15", law=law))
            except DsmcError as exc:
                print(f"| {T * 1e6:g} us | {law} | refused: {str(exc).split(';')[0]} | - | - |", flush=True)
                continue
            keys = gen.kind.output(gen.options.request(), gen.plan)
            shape = f"{keys.get('grouping', 'psi form')} / acc{keys['acc']}"
            counts = []
            with tempfile.TemporaryDirectory() as tmp:
                write(gen, tmp)
                for target in ("avr", "cortex-m0"):
                    try:
                        counts.append(f"{verify_on_target(tmp, target, n=n).count_median:.0f}")
                    except DsmcError as exc:  # a toolchain missing: say so, keep the row
                        counts.append(f"n/a ({str(exc)[:40]})")
            print(f"| {T * 1e6:g} us | {law} | {shape} | {counts[0]} | {counts[1]} |", flush=True)


if __name__ == "__main__":
    sys.exit(main())

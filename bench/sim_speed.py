"""Time per closed-loop step of the simulation: float reference vs the compiled C.

Run: ``python bench/sim_speed.py [--runs N]``. One run = the 4 s set-point experiment
(1001 steps, DSMC #1, plant (5), 25 nm sensor, 16-bit DAC) through
``plant_sim.run_closed_loop``; printed: median over N runs (default 7) of the time per
step, for the float64 DsmcReference, the PID reference, and the generated C in each
format that builds (f32, f64, q31, q15). Then the time of the full study
(``simulate.run_study``: all experiments, PID, formats f64,f32 + the fixed ones).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from dsmc_codegen.sim import study as S  # noqa: E402
from dsmc_codegen.controllers.pid.reference import PidReference  # noqa: E402
from dsmc_codegen.sim.plants import DiscretePlant, run_closed_loop  # noqa: E402
from dsmc_codegen.controllers.dsmc.reference import DsmcReference  # noqa: E402
from dsmc_codegen.sim.trajectories import setpoint_step  # noqa: E402


def per_step(ctl, design, ref, runs: int) -> float:
    times = []
    io = S.HARDWARE_IO
    for _ in range(runs):
        plant = DiscretePlant(design)
        t0 = time.perf_counter()
        run_closed_loop(ctl, plant, ref, sensor=io.sensor(), dac=io.dac())
        times.append((time.perf_counter() - t0) / len(ref))
    return statistics.median(times)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7)
    a = ap.parse_args()
    design = S.design_for("dsmc1")
    ref = setpoint_step(design.T)
    print(f"closed-loop step time, median of {a.runs} runs of {len(ref)} steps (plant (5), sensor + DAC)")
    print(f"  {'float64 DsmcReference':<24} {per_step(DsmcReference(design), design, ref, a.runs) * 1e6:7.2f} us")
    print(f"  {'float64 PidReference':<24} {per_step(PidReference(design), design, ref, a.runs) * 1e6:7.2f} us")
    available = []
    for fmt in ("f32", "f64", "q31", "q15"):
        try:
            ctl = S.CController(design, fmt)
        except Exception as exc:  # noqa: BLE001 -- a format that does not build yet
            print(f"  {'C ' + fmt:<24} unavailable: {type(exc).__name__}: {exc}")
            continue
        available.append(fmt)
        print(f"  {'C ' + fmt:<24} {per_step(ctl, design, ref, a.runs) * 1e6:7.2f} us")
    fmts = ["f64", "f32"] + [f for f in available if f.startswith("q")]
    st = S.run_study(S.EXPERIMENTS, "discrete", fmts)
    print(f"full study (experiments {','.join(S.EXPERIMENTS)}, PID, formats {','.join(fmts)}): "
          f"{st.seconds:.2f} s (limit 30 s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

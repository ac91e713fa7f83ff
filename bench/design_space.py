"""The design space beyond the paper's point: T x plant x format.

Run: ``python bench/design_space.py`` (a few minutes: it compiles a q15 and an f64 file set per
T and plant through cffi; the build cache makes a rerun faster). ``--quick`` runs three T only.

Per row, with the paper's DSMC #1 gains, +-10 V, 64 um / 10 V full scale:

- program: what ``generate`` picks by default (grouping/accumulator; the float format itself);
- bound: the plan's predicted per-step |u_fixed - u_float|, in output LSB, output rounding
  included (the default must reach <= 1.1 where the format can);
- loop: the stability verdict on the exact ZOH model of (2) (design/stability.py): stable,
  UNSTABLE (a pole outside the unit circle) and/or "limit cycle" (a 20 um step ends with u
  banging between the limits);
- replay (q15 rows): the open-loop replay of the issue: the same quantised inputs into the
  compiled q15 and f64 files (x_ref a 20 um step at 50 ms, then from 100 ms a 10 um 5 Hz sine
  about it, 0.5 s; x_meas = x_ref of the previous call, perfect tracking), max and mean of
  |u_q15 - u_f64| in q15 output LSB;
- long replay (q15 rows): the same comparison on 0.3 s of inputs recorded from the float64 law
  in closed loop on the paper's model (5) (a 20 um step, then a 3 um 5 Hz sine), where e and
  the integral move every step, so the switching term's integral coefficient K_SI's
  quantisation accumulates (``long_replay_inputs``; the goal is 1.5 LSB at 50 and 20 us).

With ``--cycles``, the q15 rows gain the default program's step measured on simulated
processors (``prove.on_target.verify_on_target``, as bench/pil_table.py does, which also proves
the files bit-exact there): AVR cycles (simavr, the 8-bit shape) and Cortex-M0 instructions
(qemu), medians with the call over 600 proof vectors, and their ratio to the paper point's
step (T = 4 ms, the paper's plant), the cost goal of issue 12 being at most 2x. ``--plants
paper`` keeps the paper's plant only.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from dsmc_codegen.api import Options, generate  # noqa: E402
from dsmc_codegen.controllers.dsmc.plan import bound_lsb  # noqa: E402
from dsmc_codegen.controllers.dsmc.reference import DsmcReference  # noqa: E402
from dsmc_codegen.design.discretise import discretise  # noqa: E402
from dsmc_codegen.controllers.registry import kind  # noqa: E402
from dsmc_codegen.design.model import Design, Plant  # noqa: E402
from dsmc_codegen.fixed.formats import parse_format  # noqa: E402
from dsmc_codegen.fixed.io import x_from_phys  # noqa: E402
from dsmc_codegen.prove.build import build_files  # noqa: E402
from dsmc_codegen.prove.on_target import verify_on_target  # noqa: E402

TS = (1e-2, 4e-3, 1e-3, 2e-4, 1e-4, 5e-5, 2e-5)
PAPER = Plant(b=126.8, k=5.943e6, d=1.141e8)
PLANTS = {"paper": PAPER,
          "k x10": Plant(b=PAPER.b, k=PAPER.k * 10, d=PAPER.d), "k /10": Plant(b=PAPER.b, k=PAPER.k / 10, d=PAPER.d),
          "d x10": Plant(b=PAPER.b, k=PAPER.k, d=PAPER.d * 10), "d /10": Plant(b=PAPER.b, k=PAPER.k, d=PAPER.d / 10)}
FORMATS = ("q15", "q31", "f32")


def replay_inputs(design: Design) -> tuple[np.ndarray, np.ndarray]:
    T = design.T
    t = np.arange(round(0.5 / T)) * T
    x_ref = np.where(t >= 0.05, 20.0, 0.0) + np.where(t >= 0.1, 10.0 * np.sin(2 * math.pi * 5.0 * (t - 0.1)), 0.0)
    x_meas = np.concatenate([[0.0], x_ref[:-1]])
    return x_meas, x_ref


def long_replay_inputs(design: Design, seconds: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """The long replay's inputs: the float64 law in closed loop on the paper's model (5) (its
    own discretisation, where the law is designed), x_ref a 20 um step at 10 ms, then from
    100 ms a 3 um 5 Hz sine about it; x_meas as the loop measured it. Open loop, the
    integral state eps moves every step (e != 0), so K_SI's quantisation shows."""
    dm = discretise(design)
    t = np.arange(round(seconds / design.T)) * design.T
    x_ref = np.where(t >= 0.01, 20.0, 0.0) + np.where(t >= 0.1, 3.0 * np.sin(2 * math.pi * 5.0 * (t - 0.1)), 0.0)
    ctrl = DsmcReference(design)
    ctrl.init(0.0, 0.0)
    x = [0.0, 0.0, 0.0]  # x_k-3, x_k-2, x_k-1
    x_meas = np.empty_like(x_ref)
    for k, r in enumerate(x_ref.tolist()):
        x_meas[k] = x[-1]
        u = ctrl.step(x[-1], r)
        x = [x[1], x[2], (dm.dbar * u - dm.mbar * x[-2] - dm.bbar * x[-1]) / dm.kbar]
    return x_meas, x_ref


def replay_error(design: Design, inputs=replay_inputs) -> tuple[float, float]:
    """max and mean |u_q15 - u_f64| in q15 output LSB, the same quantised inputs into both."""
    q15, f64 = parse_format("q15"), parse_format("f64")
    x_meas, x_ref = inputs(design)
    wm, wr = (x_from_phys(v, q15, design.scaling.x_fullscale) for v in (x_meas, x_ref))
    x_lsb = design.scaling.x_fullscale * 2.0**-q15.frac_bits
    u_lsb = design.scaling.u_fullscale * 2.0**-q15.frac_bits
    cq = build_files(generate(design, Options(q15)).files, "dsmc")
    cf = build_files(generate(design, Options(f64)).files, "dsmc")
    uq = cq.run(wm, wr).astype(float) * u_lsb
    uf = cf.run(wm * x_lsb, wr * x_lsb)
    d = np.abs(uq - uf) / u_lsb
    return float(d.max()), float(d.mean())


def verdict(design: Design) -> str:
    a = kind("dsmc").closed_loop(design)
    parts = (["UNSTABLE (|z| %.3f)" % a.zoh.radius] if a.unstable else []) + (["limit cycle"] if a.chatters else [])
    return ", ".join(parts) or "stable (overshoot %.0f %%)" % a.step.overshoot_pct


CYCLE_TARGETS = ("avr", "cortex-m0")


def step_cost(design: Design) -> dict[str, float]:
    """Median count with the call of the default q15 step on each of CYCLE_TARGETS (proved
    bit-exact there on the way)."""
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, text in generate(design, Options(parse_format("q15"))).files.items():
            Path(tmp, name).write_text(text, encoding="utf-8")
        for t in CYCLE_TARGETS:
            r = verify_on_target(tmp, t, "dsmc", n=600, timeout=900)
            if not r.exact:
                raise SystemExit(f"{t}: the q15 step is not bit-exact at T = {design.T:g}")
            out[t] = r.count_median
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="T = 4 ms, 100 us, 20 us only")
    ap.add_argument("--cycles", action="store_true", help="measure the q15 step on AVR and Cortex-M0 (slower)")
    ap.add_argument("--plants", default=",".join(PLANTS), help="comma-separated, of: " + ", ".join(PLANTS))
    args = ap.parse_args()
    ts = (4e-3, 1e-4, 2e-5) if args.quick else TS
    plants = {n: PLANTS[n] for n in args.plants.split(",")}
    t0 = time.perf_counter()
    paper = step_cost(Design(T=4e-3, plant=PAPER)) if args.cycles else {}
    cyc_head = " AVR cycles (x 4 ms) | M0 instructions (x 4 ms) |" if args.cycles else ""
    print("| T | plant | format | program | bound (LSB) | loop on ZOH | replay q15 vs f64 max / mean (LSB) | "
          "long replay max / mean (LSB) |" + cyc_head)
    print("|---|---|---|---|---|---|---|---|" + ("---|---|" if args.cycles else ""))
    for T in ts:
        for pname, plant in plants.items():
            design = Design(T=T, plant=plant)
            loop = verdict(design)
            for fname in FORMATS:
                g = generate(design, Options(parse_format(fname)))
                if g.plan is None:
                    program, bound = fname, "-"
                else:
                    program, bound = f"{g.plan.grouping}/acc{g.plan.acc_bits}", f"{bound_lsb(g.plan):.2f}"
                rep, longrep, cyc = "-", "-", (" - | - |" if args.cycles else "")
                if fname == "q15":
                    mx, mean = replay_error(design)
                    rep = f"{mx:.1f} / {mean:.2f}"
                    mx, mean = replay_error(design, long_replay_inputs)
                    longrep = f"{mx:.1f} / {mean:.2f}"
                    if args.cycles:
                        c = step_cost(design)
                        cyc = "".join(f" {c[t]:g} ({c[t] / paper[t]:.2f}x) |" for t in CYCLE_TARGETS)
                print(f"| {T * 1e6:g} us | {pname} | {fname} | {program} | {bound} | {loop} | {rep} | {longrep} |{cyc}",
                      flush=True)
    print(f"\n{time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()

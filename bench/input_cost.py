"""What one proof vector and one simulated sample cost, in memory and time: the figures
behind the CLI's bounds (``--vectors`` at most cli.main.MAX_VECTORS; a simulation's
reference at most sim.trajectories.MAX_SAMPLES samples).

Run: ``python bench/input_cost.py [--sizes 10000,100000,400000]``. Each size runs in a
fresh process (``dsmc-codegen verify DIR --vectors N`` on the default q15 files, and
``dsmc-codegen simulate --experiments setpoint --formats f64`` with T = 4 s / N); printed:
wall time and peak resident memory, and per unit the slope against the smallest size
(so the interpreter's and the build's fixed cost drop out), and what the bound costs at
that slope.
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from dsmc_codegen.cli.main import MAX_VECTORS  # noqa: E402
from dsmc_codegen.sim.trajectories import MAX_SAMPLES  # noqa: E402

CLI = [sys.executable, "-m", "dsmc_codegen.cli"]


def measure(args: list[str]) -> tuple[float, float]:
    """Wall seconds and peak RSS in MB of one child process."""
    code = ("import resource, subprocess, sys, time; t = time.perf_counter(); "
            "r = subprocess.run(sys.argv[1:], stdout=subprocess.DEVNULL); "
            "sys.exit(r.returncode) if r.returncode else "
            "print(time.perf_counter() - t, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")
    out = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, check=True).stdout
    secs, kb = out.split()
    return float(secs), float(kb) / 1024.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="10000,100000,400000")
    sizes = [int(v) for v in ap.parse_args().sizes.split(",")]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([*CLI, "--no-verify", "-q", "--out", tmp], check=True)
        measure([*CLI, "verify", tmp, "--vectors", "10"])  # warm the build cache
        for what, bound, cmd in (
                ("verify vectors", MAX_VECTORS, lambda n: [*CLI, "verify", tmp, "--vectors", str(n)]),
                ("simulate samples", MAX_SAMPLES, lambda n: [*CLI, "simulate", "-q", "--no-plots", "--experiments",
                                                              "setpoint", "--formats", "f64", "--ideal-io",
                                                              "--out", f"{tmp}/sim", "--T", repr(4.0 / n)])):
            got = [(n, *measure(cmd(n))) for n in sizes]
            n0, t0, m0 = got[0]
            for n, t, m in got:
                per_t = (t - t0) / (n - n0) if n != n0 else float("nan")
                per_m = (m - m0) * 2**20 / (n - n0) if n != n0 else float("nan")
                rows.append((what, n, t, m, per_t * 1e6, per_m, per_t * bound, per_m * bound / 2**30))
    print(f"{'what':17} {'N':>8} {'wall s':>7} {'peak MB':>8} {'us/unit':>8} {'B/unit':>7} "
          f"{'at bound s':>10} {'at bound GB':>11}")
    for what, n, t, m, ut, um, bt, bm in rows:
        print(f"{what:17} {n:>8} {t:>7.2f} {m:>8.0f} {ut:>8.1f} {um:>7.0f} {bt:>10.0f} {bm:>11.2f}")
    print(f"bounds: --vectors <= {MAX_VECTORS}, simulation samples <= {MAX_SAMPLES} (per controller run)")


if __name__ == "__main__":
    main()

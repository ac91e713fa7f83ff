"""Wall time of the two commands a user's CI runs per controller: ``generate`` and ``verify``.

Run: ``python bench/cli_speed.py [--runs N] [--format q15] [EXTRA GENERATE FLAGS...]``.
Each command runs as the user runs it, ``python -m dsmc_codegen.cli ...`` in a fresh
process (interpreter start and imports included), N times (default 5) after one warm-up
that fills the build cache (``DSMC_CODEGEN_CACHE``, as a user's second run finds it).
Printed: the median, the fastest and the slowest, in seconds, and the goals
(generate <= 1.5 s, verify of 100 000 vectors <= 3 s on the 2-core reference machine).
A cold-cache row times the same commands with an empty cache (compiling included).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GOALS = {"generate": 1.5, "verify": 3.0}


def timed(argv: list[str], env: dict) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "dsmc_codegen.cli", *argv], check=True, env=env, cwd=ROOT,
                   stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--format", default="q15", help="the --fixed or --float format (default q15)")
    a, extra = ap.parse_known_args()
    fmt_flag = ["--float", a.format] if a.format.startswith("f") else ["--fixed", a.format]
    with tempfile.TemporaryDirectory() as tmp:
        out = str(Path(tmp) / "gen")
        env = {**os.environ, "DSMC_CODEGEN_CACHE": str(Path(tmp) / "cache")}
        commands = {"generate": ["generate", *fmt_flag, *extra, "-q", "--out", out], "verify": ["verify", out]}
        cold = {name: timed(argv, env) for name, argv in commands.items()}  # the warm-up: an empty cache
        times = {name: [timed(argv, env) for _ in range(a.runs)] for name, argv in commands.items()}
    print(f"dsmc-codegen {' '.join(fmt_flag + extra)}: wall time per command, {a.runs} runs after a warm-up, "
          f"{os.cpu_count()} cores")
    print(f"{'command':<10} {'median s':>9} {'min s':>7} {'max s':>7} {'cold s':>7} {'goal s':>7}  met")
    for name, ts in times.items():
        med = statistics.median(ts)
        print(f"{name:<10} {med:9.2f} {min(ts):7.2f} {max(ts):7.2f} {cold[name]:7.2f} {GOALS[name]:7.1f}  "
              f"{'yes' if med <= GOALS[name] else 'NO'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

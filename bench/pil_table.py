"""Cycles, instructions, bytes and stack of the generated step on every simulated target.

    python bench/pil_table.py [--vectors N] [--targets avr,cortex-m0,...] [--json FILE]

Prints a table for q15/q31/f32 with 32- and 64-bit accumulators (default configuration:
the paper's model, DSMC #1, 64 um / 10 V) beside the expert hand-written q15 reference
figures quoted in the PIL issue. Medians are over the vector set of one run.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from dsmc_codegen.emit import emit  # noqa: E402
from dsmc_codegen.formats import parse_format  # noqa: E402
from dsmc_codegen.model import Design  # noqa: E402
from dsmc_codegen.pil import TARGETS  # noqa: E402
from dsmc_codegen.pil_verify import verify_on_target  # noqa: E402

EXPERT_Q15 = {"avr": 461, "cortex-m0": 113, "cortex-m4": 98, "rv32": 102}
CONFIGS = [("q15", 32), ("q15", 64), ("q31", 64), ("f32", None)]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--vectors", type=int, default=1000)
    ap.add_argument("--targets", default="avr,cortex-m0,cortex-m4,cortex-m4f,rv32,stm8")
    ap.add_argument("--json")
    a = ap.parse_args()
    rows = []
    print(f"{'target':10} {'format':9} {'count':12} {'min':>6} {'median':>7} {'max':>6} {'vs expert':>9} "
          f"{'code B':>7} {'flash B':>8} {'state B':>7} {'stack B':>7}")
    for target in a.targets.split(","):
        name = "cortex-m4" if target == "cortex-m4f" else target
        if not TARGETS[target].available():
            print(f"{target:10} skipped: {TARGETS[target].missing()}")
            continue
        for fmt, acc in CONFIGS:
            if target == "cortex-m4f" and fmt != "f32":
                continue
            with tempfile.TemporaryDirectory() as tmp:
                opts = {"acc_bits": acc} if acc else {}
                for n, text in emit(Design(), parse_format(fmt), "dsmc", **opts).items():
                    Path(tmp, n).write_text(text)
                r = verify_on_target(tmp, name, n=a.vectors, fpu=(target == "cortex-m4f"), timeout=300)
            label = f"{fmt}/{acc}" if acc else fmt
            ratio = (f"{r.count_median / EXPERT_Q15[target]:.2f}x" if fmt == "q15" and acc == 32
                     and target in EXPERT_Q15 else "")
            if r.count_median is None:
                print(f"{target:10} {label:9} {r.count_kind:12} > 65535 per step (16-bit timer overflow)")
                continue
            print(f"{target:10} {label:9} {r.count_kind:12} {r.count_min:6} {r.count_median:7g} {r.count_max:6} "
                  f"{ratio:>9} {r.step_code_bytes or 0:7} {r.flash_bytes or 0:8} {r.state_ram_bytes:7} "
                  f"{r.stack_bytes or 0:7}")
            rows.append({"target": target, "config": label, **json.loads(r.to_json())})
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Cycles, instructions, bytes and stack of the generated step on every simulated target.

    python bench/pil_table.py [--vectors N] [--targets avr,cortex-m0,...] [--json FILE]

Prints a table for q15/q31/f32 with 32- and 64-bit accumulators (default configuration:
the paper's model, DSMC #1, 64 um / 10 V), the q15 step with per-coefficient shifts
(--grouping di) and the PID baseline in q15, beside the expert hand-written q15 step, and
the f32/q15 ratio. Every run is also a proof: a step that differs from the Python
reference fails the bench. Medians are over the proof vectors of one run; on STM8 the
64-bit steps run on at most 100 vectors (each takes ~275 000 simulated cycles).

Two counts per row, measured the same way for the generated step and the reference:
"call" is the PIL harness's count, from loading the arguments through the call, the
body, the return and the move of the result (the timer read itself excluded); "body" is
that less the harness's count for an empty function with the step's signature, i.e. from
the step's first instruction to its return. We do not have the expert's source: its
figures are the ones quoted in the issues (EXPERT_Q15 says which and how they were
counted), and its "body" figure is its "call" figure less our harness's empty call.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from dsmc_codegen.api import Options, emit  # noqa: E402
from dsmc_codegen.fixed.formats import parse_format  # noqa: E402
from dsmc_codegen.design.model import Design  # noqa: E402
from dsmc_codegen.prove.pil import TARGETS  # noqa: E402
from dsmc_codegen.prove.on_target import verify_on_target  # noqa: E402

# target: (count with the call, where it comes from). Issue 11 measured the expert's q15 step
# like for like in this harness on these vectors (AVR 440; its README figure of 461 was entry
# to RET on the expert's own vectors, an unlike count); the STM8 figure is the expert's step
# built with sdcc, in this harness. The 32-bit figures are those quoted in the PIL issue.
EXPERT_Q15 = {"avr": (440, "issue 11, like for like"), "stm8": (1260, "issue 11, sdcc build"),
              "cortex-m0": (113, "PIL issue"), "cortex-m4": (98, "PIL issue"), "rv32": (102, "PIL issue")}
# (label, format, emit options)
CONFIGS = [("q15/32", "q15", {"acc_bits": 32}), ("q15/32 di", "q15", {"acc_bits": 32, "grouping": "di"}),
           ("q15/64", "q15", {"acc_bits": 64}), ("q31/64", "q31", {"acc_bits": 64}), ("f32", "f32", {}),
           ("pid q15", "q15", {"controller": "pid"})]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--vectors", type=int, default=1000)
    ap.add_argument("--targets", default="avr,cortex-m0,cortex-m4,cortex-m4f,rv32,stm8")
    ap.add_argument("--json")
    a = ap.parse_args()
    rows = []
    print(f"{'target':10} {'config':10} {'count':12} {'min':>6} {'median':>7} {'max':>6} {'body':>6} "
          f"{'expert':>6} {'body':>6} {'ratio':>6} {'code B':>7} {'flash B':>8} {'state B':>7} {'stack B':>7}")
    print(f"{'':10} {'':10} {'':12} {'(with the call)':>21} {'':>6} {'(call)':>6} {'':>6} {'':>6}")
    for target in a.targets.split(","):
        name = "cortex-m4" if target == "cortex-m4f" else target
        if not TARGETS[target].available():
            print(f"{target:10} skipped: {TARGETS[target].missing()}")
            continue
        medians = {}
        for label, fmt, opts in CONFIGS:
            if target == "cortex-m4f" and fmt != "f32":
                continue
            n = min(a.vectors, 100) if target == "stm8" and opts.get("acc_bits") == 64 else a.vectors
            with tempfile.TemporaryDirectory() as tmp:
                prefix = Options(parse_format(fmt), **opts).prefix  # the kind's default
                for fname, text in emit(Design(), Options(parse_format(fmt), prefix=prefix, **opts)).items():
                    Path(tmp, fname).write_text(text)
                r = verify_on_target(tmp, name, prefix, n=n, fpu=(target == "cortex-m4f"), timeout=900)
            call = r.call_overhead or 0
            expert = EXPERT_Q15.get(target) if label == "q15/32" else None
            ex_call, ex_body, ratio = ("", "", "")
            if expert:
                ex_call, ex_body = str(expert[0]), str(expert[0] - call)
                ratio = f"{r.count_median / expert[0]:.2f}x"
            medians[label] = r.count_median
            print(f"{target:10} {label:10} {r.count_kind:12} {r.count_min:6} {r.count_median:7g} {r.count_max:6} "
                  f"{r.count_median - call:6g} {ex_call:>6} {ex_body:>6} {ratio:>6} {r.step_code_bytes or 0:7} "
                  f"{r.flash_bytes or 0:8} {r.state_ram_bytes:7} {r.stack_bytes or 0:7}")
            rows.append({"target": target, "config": label, "vectors": n, "body_median": r.count_median - call,
                         **({"expert_call": expert[0], "expert_body": expert[0] - call, "expert_source": expert[1]}
                            if expert else {}), **json.loads(r.to_json())})
        if medians.get("f32") and medians.get("q15/32"):
            print(f"{target:10} f32 / q15 = {medians['f32'] / medians['q15/32']:.2f}")
    print("body: the count less the harness's empty call (the step's first instruction to its return); "
          "expert: " + "; ".join(f"{t} {v[0]} ({v[1]})" for t, v in EXPERT_Q15.items()))
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())

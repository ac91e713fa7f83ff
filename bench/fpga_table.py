"""Resources and speed of the generated Verilog on the open FPGA flow (Debian 12 packages).

For each configuration: the module from ``dsmc-codegen --backend verilog`` synthesised by
yosys ``synth_ice40 -dsp`` (LUT4, flip-flops, SB_MAC16 blocks, carry cells) and
``synth_ecp5`` (LUT4, MULT18X18D), then placed and routed by ``nextpnr-ice40 --up5k``
for the achieved Fmax. The module has 4 W + 5 data and control ports, more than an UP5K
package has pins, so place and route sees it inside a bench harness: a serial shift
chain in (u0, x_meas, x_ref, init, start) and the output word shifted out, six pins. The
harness adds a few dozen flip-flops and LUTs and no logic on the module's own paths; the
synthesis columns are the module alone. Prints a markdown table:

    python bench/fpga_table.py                       # q15 DSMC, q31 DSMC, q15 PID
    python bench/fpga_table.py --configs q15 --seed 3

Latency in cycles is the module's (start to done, also the step period); the minimum
step time is latency / Fmax. nextpnr's Fmax depends on its placement seed (--seed).
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from dsmc_codegen.api import Design, Options, generate  # noqa: E402

CONFIGS = {
    "q15": ("DSMC q15 (sig)", Options("q15", backend="verilog")),
    "q31": ("DSMC q31 (di, 64-bit)", Options("q31", backend="verilog")),
    "pid-q15": ("PID q15", Options("q15", controller="pid", backend="verilog")),
    "q15-di": ("DSMC q15 (di)", Options("q15", grouping="di", backend="verilog")),
    "pid-q31": ("PID q31", Options("q31", controller="pid", backend="verilog")),
}
TOOLS = ("yosys", "nextpnr-ice40")

HARNESS = """
module bench_top (input wire clk, input wire rst, input wire sin, output wire sout, output wire done,
                  output wire busy);
    reg [{n}:0] chain;  // {{u0, x_meas, x_ref, init, start}}, shifted in one bit per cycle
    reg [{w1}:0] out;
    wire signed [{w1}:0] u;
    always @(posedge clk) chain <= {{chain[{n1}:0], sin}};
    {name} dut (.clk(clk), .rst(rst), .init(chain[1]), .u0(chain[{n}:{a}]), .start(chain[0]),
                .x_meas(chain[{a1}:{b}]), .x_ref(chain[{b1}:2]), .u(u), .done(done), .busy(busy));
    always @(posedge clk) out <= done ? u : {{out[{w2}:0], 1'b0}};
    assign sout = out[{w1}];
endmodule
"""


def _run(cmd: list[str], cwd: Path) -> str:
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"{cmd[0]} failed:\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
    return proc.stdout + proc.stderr


def _cells(stat: str, pattern: str) -> int:
    return sum(int(n) for name, n in re.findall(r"^\s+(\S+)\s+(\d+)\s*$", stat, re.M) if re.fullmatch(pattern, name))


def measure(key: str, seed: int) -> dict:
    label, options = CONFIGS[key]
    gen = generate(Design(), options)
    prefix, W = options.prefix, options.format.word
    latency = json.loads(gen.files[f"{prefix}_report.json"])["verilog"]["latency_cycles"]
    with tempfile.TemporaryDirectory(prefix="dsmc-fpga-") as tmp:
        d = Path(tmp)
        (d / f"{prefix}.v").write_text(gen.files[f"{prefix}.v"])
        n = 3 * W + 1
        (d / "bench_top.v").write_text(HARNESS.format(n=n, n1=n - 1, w1=W - 1, w2=W - 2, name=prefix, a=2 * W + 2,
                                                      a1=2 * W + 1, b=W + 2, b1=W + 1))
        _run(["yosys", "-p", f"read_verilog {prefix}.v; synth_ice40 -dsp -top {prefix}; tee -o ice.txt stat"], d)
        ice = (d / "ice.txt").read_text()
        row = {"label": label, "latency": latency,
               "lut": _cells(ice, "SB_LUT4"), "ff": _cells(ice, r"SB_DFF\w*"), "mac": _cells(ice, "SB_MAC16"),
               "carry": _cells(ice, "SB_CARRY")}
        _run(["yosys", "-p", f"read_verilog {prefix}.v; synth_ecp5 -top {prefix}; tee -o ecp5.txt stat"], d)
        ecp = (d / "ecp5.txt").read_text()
        row["ecp5_lut"], row["ecp5_dsp"] = _cells(ecp, "LUT4"), _cells(ecp, r"MULT18X18D")
        _run(["yosys", "-q", "-p", f"read_verilog {prefix}.v bench_top.v; synth_ice40 -dsp -top bench_top "
              "-json top.json"], d)
        pnr = _run(["nextpnr-ice40", "--up5k", "--package", "sg48", "--json", "top.json", "--pcf-allow-unconstrained",
                    "--seed", str(seed), "--freq", "12"], d)
        fmax = [float(v) for v in re.findall(r"Max frequency for clock '[^']*clk[^']*': ([\d.]+) MHz", pnr)]
        row["fmax"] = fmax[-1] if fmax else float("nan")
        row["step_ns"] = latency * 1000.0 / row["fmax"]
    return row


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--configs", default="q15,q31,pid-q15", help=f"comma-separated, of {', '.join(CONFIGS)}")
    ap.add_argument("--seed", type=int, default=1, help="nextpnr placement seed")
    a = ap.parse_args()
    missing = [t for t in TOOLS if shutil.which(t) is None]
    if missing:
        print(f"fpga_table: {', '.join(missing)} not installed (Debian 12: apt-get install yosys nextpnr-ice40 "
              "fpga-icestorm)", file=sys.stderr)
        return 1
    rows = [measure(k, a.seed) for k in a.configs.split(",")]
    print(f"| module | latency (cycles) | iCE40 LUT4 | iCE40 FF | SB_MAC16 | SB_CARRY | UP5K Fmax (MHz, seed {a.seed}) "
          "| min step time (ns) | ECP5 LUT4 | ECP5 MULT18X18D |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['label']} | {r['latency']} | {r['lut']} | {r['ff']} | {r['mac']} | {r['carry']} | {r['fmax']:.1f} "
              f"| {r['step_ns']:.0f} | {r.get('ecp5_lut', '-')} | {r.get('ecp5_dsp', '-')} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())

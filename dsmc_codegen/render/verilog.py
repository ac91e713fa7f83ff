"""Verilog text every controller kind shares: a multi-cycle datapath around one shared
signed multiplier, scheduled at generation time, and the co-simulation testbench.

A kind writes its fixed-point step as a short program of :class:`Action` s (one register
assignment each, an expression over the plan's constants, optionally fed by the shared
multiplier) in the order of its C step; :func:`schedule` places every action on a clock
cycle and :func:`render_module` renders ``templates/datapath.v.j2``. The constants are the
plan's mantissas, shifts and bounds, written as ``localparam`` s: nothing is recomputed here.

Timing of the datapath (a cycle is the interval before a rising edge; an action
"in cycle c" takes effect at the edge that ends cycle c and is readable from cycle c + 1):

* cycle 0 is the cycle in which ``start`` is sampled high; the inputs are read only then;
* a multiplier action issued in cycle c loads ``mul_a``/``mul_b`` in c, ``prod`` is formed
  in c + 1 (a registered multiply: the SB_MAC16's own pipeline registers on iCE40), and the
  action's expression reads ``prod`` in c + 2; one issue per cycle, in program order;
* the cycle after the last action, L - 1, writes ``u``, shifts the state and raises ``done``:
  ``done`` is high in cycle L (the latency), which is also the first cycle in which the
  next ``start`` is taken, so a step takes L cycles, start to start.

Arithmetic: every expression is evaluated in ``IW``-bit signed arithmetic (wide enough
for the exact value of every intermediate the plan's range proof bounds), so a sum the C
proves not to overflow is the same integer here; the primitives' rounding and
saturation are the helpers below (:func:`shr`, :func:`clamp`), written from the same
definitions as ``fixed.primitives``. Every operand of an expression is a signed vector of
exactly ``IW`` bits (``<name>_x``, sign-extended by concatenation), so no operand is
unsigned and no width is left to Verilog's context rules.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field

from ..contract import DIGEST_TEXT, carried_digest
from .c_text import environment


@dataclass(frozen=True)
class Reg:
    """A register of the datapath: ``state`` registers are the C's ``P_state_t`` fields
    (same names and values, at the widths their range proof gives them), the others are the step's working
    registers."""

    name: str
    width: int
    doc: str
    state: bool = False
    read: bool = True  # False: written for the state's sake only (telemetry), read by no step

@dataclass(frozen=True)
class Action:
    """``dest <= expr`` in one cycle. ``expr`` is IW bits wide and may read ``prod_x`` (the
    product of ``mul = (operand register, constant name)``, issued two cycles before).
    ``deps``: the registers ``expr`` reads; the operand register is read at issue."""

    dest: str
    expr: str
    deps: tuple[str, ...] = ()
    mul: tuple[str, str] | None = None
    doc: str = ""


@dataclass(frozen=True)
class Scheduled:
    action: Action
    cycle: int  # the cycle of the assignment
    issue: int | None = None  # the multiplier's issue cycle


@dataclass(frozen=True)
class HdlModule:
    """Everything the module text and its testbench are rendered from."""

    name: str  # the module name (the prefix)
    word: int  # W: the width of x_meas, x_ref, u0 and u
    iw: int  # width of the internal arithmetic
    ma: int  # width of the multiplier's operand a (registers)
    mb: int  # width of operand b (the mantissas)
    pw: int  # width of the product (every product the plan forms fits it exactly)
    regs: tuple[Reg, ...]
    params: tuple[tuple[str, int, int, str], ...]  # (name, width, value, doc)
    steps: tuple[Scheduled, ...]
    latency: int  # done is high this many cycles after the cycle start is sampled in (also the step period)
    init_actions: tuple[tuple[str, str], ...]  # (register, expression of x_meas_x/u0_x) for init and reset
    out_expr: str  # u from the updated u_prev, IW bits
    final: tuple[tuple[str, str], ...]  # (register, source register) shifted in the last cycle
    header: str = ""  # the banner comment
    notes: tuple[str, ...] = field(default=())

    @property
    def state(self) -> tuple[Reg, ...]:
        return tuple(r for r in self.regs if r.state)

    @property
    def n_products(self) -> int:
        return sum(1 for s in self.steps if s.action.mul)


def bits_for(bound: int) -> int:
    """The width of a signed register that holds every integer in [-bound, bound]."""
    return max(int(bound).bit_length() + 1, 2)


def lit(value: int, width: int) -> str:
    """A sized signed literal of exactly ``width`` bits, as its two's complement bit pattern
    (hex), so that no literal is out of range, negative or unsigned."""
    lo, hi = -(1 << (width - 1)), (1 << (width - 1)) - 1
    if not lo <= value <= hi:
        raise AssertionError(f"verilog literal {value} does not fit {width} bits")  # a bug in the plan's widths
    digits = -(-width // 4)
    return f"{width}'sh{value & ((1 << width) - 1):0{digits}x}"


def shr(v: str, n: int, rounding: str, iw: int) -> str:
    """``v / 2^n`` rounded as ``fixed.primitives`` defines it: floor(v / 2^n) (``floor``) or
    floor(v / 2^n + 1/2) (``nearest``), by an arithmetic shift of a signed IW-bit value."""
    if n == 0:
        return v
    if rounding == "floor":
        return f"({v} >>> {n})"
    return f"(({v} + {lit(1 << (n - 1), iw)}) >>> {n})"


def rounding_half(n: int, rounding: str, iw: int) -> str | None:
    """The literal 2^(n-1) that a ``nearest`` shift by ``n`` adds before it shifts, or None."""
    return lit(1 << (n - 1), iw) if rounding == "nearest" and n > 0 else None


def plus_half(v: str, n: int, rounding: str, iw: int) -> str:
    """``v`` plus the rounding half of a shift by ``n`` (if it has one): the first half of
    :func:`shr`, so that the add and the shift can sit in different cycles
    (shr(v, n) == plus_half(v, n) >>> n, and the half may join any exact sum that v is)."""
    h = rounding_half(n, rounding, iw)
    return f"({v} + {h})" if h else v


def floor_shr(v: str, n: int) -> str:
    """The second half of :func:`shr`: an arithmetic shift (floor), of a signed value."""
    return f"({v} >>> {n})" if n else v


def clamp(v: str, lo: str, hi: str) -> str:
    """lo if v < lo, hi if v > hi, else v (``dsmc_clamp_i*``; lo <= hi)."""
    return f"clamp({v}, {lo}, {hi})"


def schedule(actions: list[Action], inputs_ready: dict[str, int]) -> tuple[list[Scheduled], int]:
    """Place every action on the earliest cycle its operands allow, in program order for
    the multiplier (one issue per cycle), never writing a register before an earlier
    action has read its old value. ``inputs_ready``: the cycle from which each register
    not written by the program (state, latched inputs) may be read. Returns the schedule
    and the last cycle used."""
    ready = dict(inputs_ready)  # register -> first cycle its newest value is readable
    last_read: dict[str, int] = {}
    out: list[Scheduled] = []
    next_issue = 0
    for a in actions:
        war = last_read.get(a.dest, 0)  # an earlier reader of the old value
        need = max([ready[d] for d in a.deps] + [war, 0])
        if a.mul:
            issue = max(next_issue, ready[a.mul[0]], need - 2)
            cycle = issue + 2
            next_issue = issue + 1
            last_read[a.mul[0]] = max(last_read.get(a.mul[0], 0), issue)
            out.append(Scheduled(a, cycle, issue))
        else:
            cycle = need
            out.append(Scheduled(a, cycle))
        for d in a.deps:
            last_read[d] = max(last_read.get(d, 0), cycle)
        ready[a.dest] = cycle + 1
    return out, max((s.cycle for s in out), default=0)


def render_module(m: HdlModule) -> str:
    """The module's text (``templates/datapath.v.j2``)."""
    by_cycle: dict[int, list[str]] = {}
    wires = []
    for i, s in enumerate(m.steps):
        a = s.action
        reg = next(r for r in m.regs if r.name == a.dest)
        wire = f"a{i}_nx"
        wires.append({"name": wire, "expr": a.expr, "doc": a.doc, "cycle": s.cycle})
        by_cycle.setdefault(s.cycle, []).append(f"{a.dest} <= {wire}{_slice(reg.width, m.iw)};")
        if a.mul:
            src = next(r for r in m.regs if r.name == a.mul[0])
            by_cycle.setdefault(s.issue, []).append(f"mul_a <= {_extend(src.name, src.width, m.ma)}; "
                                                    f"mul_b <= {a.mul[1]};")
    width = {r.name: r.width for r in m.regs}
    text = " ".join([a.expr for a in (s.action for s in m.steps)] + [e for _, e in m.init_actions] + [m.out_expr])
    # the sign-extended view of every narrow register and input read by an expression
    views = [Reg(name, w, "") for name, w in [(r.name, r.width) for r in m.regs if r.width < m.iw]
             + [("prod", m.pw), ("x_meas", m.word), ("x_ref", m.word), ("u0", m.word)]
             if re.search(rf"\b{name}_x\b", text)]
    zero = lit(0, m.iw)
    inits = [{"reg": reg, "init": expr, "rst": expr.replace("x_meas_x", zero).replace("u0_x", zero),
              "slice": _slice(width[reg], m.iw)} for reg, expr in m.init_actions]
    return environment().get_template("datapath.v.j2").render(
        m=m, wires=wires, cycles=sorted(by_cycle.items()), views=views, inits=inits,
        cw=max((m.latency - 1).bit_length(), 1), lit=lit, ext=_extend)


def _slice(width: int, iw: int) -> str:
    return "" if width == iw else f"[{width - 1}:0]"


def _extend(name: str, width: int, to: int) -> str:
    """``name`` (signed, ``width`` bits) sign-extended to ``to`` bits by concatenation."""
    if width == to:
        return name
    return f"{{{{{to - width}{{{name}[{width - 1}]}}}}, {name}}}"


def render_testbench(m: HdlModule, max_steps: int) -> str:
    """A testbench for co-simulation (``templates/testbench.v.j2``): it reads commands from
    the file given as ``+vectors=PATH`` with ``$readmemh`` (one per line, hex
    ``{op, a, b}``: op 0 is ``init(a, b)``, op 1 is ``step(a, b)``), drives the ports as the
    module's timing asks (the inputs are valid in the start cycle only, and inverted after
    it, so a module that reads them late fails), and writes one line per command to
    ``+out=PATH``: the output word (steps) and every state register, in decimal, and the
    cycles from start to done. ``max_steps``: the depth of the command memory."""
    return environment().get_template("testbench.v.j2").render(m=m, depth=max_steps, cmd_w=4 + 2 * m.word)


# The proof of a module, as its report states it (the C's, with the co-simulation for the
# compiled C and no Frama-C: EVA reads C, not Verilog).
PROOF = {
    "render_check": "verify DIR first renders the files again from the module's config line and requires the "
                    "same text (--skip-render-check proves the files as they stand, with the vectors alone)",
    "vectors": "the C's vector sets: random over the whole input range, set-point steps, sinusoids, full-scale "
               "extremes with sign flips, long pushes against each limit held and unwound, a closed-loop "
               "trajectory, init again with u0 across the output range and beyond its limits; 20 000 at "
               "generation, 100 000 for verify DIR",
    "comparison": "co-simulation with Icarus Verilog (a generated testbench reads the vectors with $readmemh): "
                  "every output and every state register after init and after every step, bit for bit against "
                  "the integer-only reference of the plan, and the cycles from start to done equal to the stated "
                  "latency at every step",
    "lint": "verilator --lint-only -Wall: no warning (dsmc-codegen's own tests lint every module it can write)",
}


def module_report(m: HdlModule) -> dict:
    """What a report says of the module: its architecture, from the schedule (the
    resources and Fmax are measured by bench/fpga_table.py, not here: generated files
    depend on their inputs only)."""
    return {
        "module": m.name, "latency_cycles": m.latency, "step_period_cycles": m.latency,
        "multiplier": f"one shared {m.ma} x {m.mb}-bit signed multiplier, registered ({m.pw}-bit product)",
        "products_per_step": m.n_products, "internal_width_bits": m.iw,
        "state_registers": {r.name: r.width for r in m.state},
        "ports": {"clk": 1, "rst": 1, "init": 1, "u0": m.word, "start": 1, "x_meas": m.word, "x_ref": m.word,
                  "u": m.word, "done": 1, "busy": 1},
        "resources": "by synthesis, e.g. yosys synth_ice40 -dsp or synth_ecp5 and nextpnr-ice40 --up5k; the README "
                     "gives dsmc-codegen's figures",
    }


def module_report_markdown(h: dict) -> str:
    """The report's section on the module, from :func:`module_report`."""
    why = ("both operands fit 16 bits, so the multiplier is one iCE40 UP5K SB_MAC16 (16 x 16) or one ECP5 "
           "MULT18X18D" if h["multiplier"].startswith("one shared 16 x 16") else
           "the plan's products are wider than one 16 x 16 MAC block, so the synthesiser spreads the one "
           "multiplier over several (yosys synth_ice40 -dsp counts them)")
    return "\n".join([
        "", "## Verilog module", "",
        f"`{h['module']}.v`: the plan above as one synthesizable Verilog-2005 module, with the same mantissas, "
        "shifts, clamps and rounding as the C, proved bit-exact (every output and every state register, every "
        "step) against the same integer reference by co-simulation with Icarus Verilog.", "",
        f"- Architecture: a multi-cycle datapath around {h['multiplier']}; {h['products_per_step']} products per "
        f"step, issued one per cycle and scheduled at generation time; {why}.",
        f"- Latency: {h['latency_cycles']} cycles from the cycle `start` is sampled in to the `done` pulse; the next "
        f"`start` is taken in the `done` cycle, so one step every {h['step_period_cycles']} cycles.",
        f"- Arithmetic: {h['internal_width_bits']}-bit signed inside (every partial sum exact); the state "
        "registers at the widths of their range proof: "
        + ", ".join(f"`{n}` {w} bits" for n, w in h["state_registers"].items()) + ".",
        "- Ports: " + ", ".join(f"`{n}`" + (f" [{w - 1}:0]" if w > 1 else "") for n, w in h["ports"].items())
        + " (data ports signed two's complement).",
        f"- Resources and Fmax: measured by {h['resources']}.", ""])


def module_files(m: HdlModule, banner_text: str, prefix: str, title: str, plan_lines: list[str],
                 keys: dict) -> dict[str, str]:
    """``{P.v, P_report.md, P_report.json}`` of a kind's module ``m`` rendered under
    ``banner_text``: the module, and its report (``title``, the plan's summary lines, how the
    files are proved, the module's architecture; ``keys``: the plan's choices for the JSON)."""
    h = module_report(m)
    first = banner_text.splitlines()[0][3:]
    first = first[:-1] if first.endswith(".") else first
    digest = carried_digest(banner_text)  # the reports are of this generation too
    md = "\n".join([f"<!-- {first} -->", f"<!-- {DIGEST_TEXT.format(digest=digest)} -->", f"# `{prefix}`: {title}", "",
                    "## Plan", "", *[f"- {x}" for x in plan_lines], "", "## How these files are proved", "",
                    *[f"- {k.replace('_', ' ')}: {v}." for k, v in PROOF.items()], ""]) + module_report_markdown(h)
    js = {"_generator": first, "prefix": prefix, **keys, "plan": plan_lines, "proof": PROOF, "verilog": h,
          "inputs_digest": digest}
    return {f"{prefix}.v": render_module(m), f"{prefix}_report.md": md,
            f"{prefix}_report.json": json.dumps(js, indent=2, sort_keys=True) + "\n"}

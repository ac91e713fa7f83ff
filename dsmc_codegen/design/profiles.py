"""Target profiles: what a processor does cheaply, and what that means for the generated step.

``dsmc-codegen --target T`` (generate) reads the profile to

* pick defaults that avoid what the core does slowly (a 32-bit accumulator on 8-bit
  cores; the 64-bit one only where the format needs it or the user asks);
* force the runtime's shift path (``DSMC_SHIFT_BY_WORDS``) for cores without a barrel
  shifter, so that a compiler the header does not recognise still takes it;
* say in the report and the summary which number format is the faster choice on that
  core, with the figures measured by ``bench/pil_table.py`` (``MEASURED`` below).

The profiles describe the simulated processors of ``dsmc-codegen verify --target``, so
every claim here can be re-measured (``python bench/pil_table.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import DsmcError


@dataclass(frozen=True)
class TargetProfile:
    name: str
    description: str
    int_bits: int  # width of C's int
    barrel_shifter: bool  # a 32-bit shift by n costs one instruction
    mul32: bool  # a 32 x 32 -> 32 multiply instruction
    fpu: tuple[str, ...]  # float formats done in hardware
    count_kind: str  # what MEASURED counts: cycles or instructions


PROFILES = {
    "host": TargetProfile("host", "the build machine (x86-64 or AArch64)", 32, True, True, ("f32", "f64"),
                          "instructions"),
    "avr": TargetProfile("avr", "ATmega328P: 8-bit AVR, 16-bit int, 8 x 8 multiplier, one-bit shifts, no FPU",
                         16, False, False, (), "cycles"),
    "stm8": TargetProfile("stm8", "STM8S208: 8-bit STM8 (SDCC), 16-bit int, 8 x 8 multiplier, one-bit shifts, "
                          "no FPU", 16, False, False, (), "cycles"),
    "cortex-m0": TargetProfile("cortex-m0", "Cortex-M0 (ARMv6-M): 32-bit, 32 x 32 -> 32 multiply, no FPU",
                               32, True, True, (), "instructions"),
    "cortex-m4": TargetProfile("cortex-m4", "Cortex-M4 (ARMv7E-M) without FPU: 32-bit, 32 x 32 -> 64 multiply",
                               32, True, True, (), "instructions"),
    "cortex-m4f": TargetProfile("cortex-m4f", "Cortex-M4F (ARMv7E-M) with the single-precision FPU", 32, True,
                                True, ("f32",), "instructions"),
    "rv32": TargetProfile("rv32", "RV32IMC (FPGA soft cores): 32-bit, M extension, no FPU", 32, True, True, (),
                          "instructions"),
}

# Medians per step of the default design (paper model, DSMC #1, 64 um / 10 V), measured by
# bench/pil_table.py with dsmc-codegen 0.1.0 on 2026-12-20 (one run, 1000 proof vectors; 100
# for STM8's 64-bit steps; the AVR's q15/acc32 again on 2026-12-21, after its step changed):
# (format, accumulator bits or None) -> median count. A slow test measures the q15/acc32 rows
# again and holds them to 5 %.
MEASURED = {
    "avr": {("q15", 32): 335, ("q15", 64): 4163, ("q31", 64): 5413, ("f32", None): 2741},
    "stm8": {("q15", 32): 1111, ("q15", 64): 265984, ("q31", 64): 268288, ("f32", None): 9194},
    "cortex-m0": {("q15", 32): 86, ("q15", 64): 541, ("q31", 64): 592, ("f32", None): 1698.5},
    "cortex-m4": {("q15", 32): 71, ("q15", 64): 136, ("q31", 64): 180, ("f32", None): 943},
    "cortex-m4f": {("q15", 32): 71, ("f32", None): 68},
    "rv32": {("q15", 32): 77, ("q15", 64): 166, ("q31", 64): 216, ("f32", None): 1619},
}
# What the files and messages say of these figures: nothing the user does not have (the bench is
# the repository's; `verify --target` measures the user's own step the same way).
MEASURED_BY = ("measured on the simulated processor by dsmc-codegen 0.1.0, 2026-12-20/21; "
               "dsmc-codegen verify DIR --target T measures yours")


def profile(name: str | None) -> TargetProfile | None:
    if name is None:
        return None
    try:
        return PROFILES[name]
    except KeyError:
        raise DsmcError(f"--target: unknown target; got {name!r}; expected one of {', '.join(PROFILES)}") from None


def _label(fmt: str, acc: int | None) -> str:
    return f"{fmt}/acc{acc}" if acc else fmt


def advice(p: TargetProfile, fmt_name: str, acc_bits: int | None) -> list[str]:
    """What the chosen format costs on this core and whether another is the faster choice."""
    out = []
    m = MEASURED.get(p.name, {})
    key = (fmt_name, acc_bits)
    here = m.get(key) if fmt_name in ("q15", "q31", "f32") else None
    fastest = min(m.items(), key=lambda kv: kv[1]) if m else None
    if fastest and here is not None and fastest[0] != key:
        out.append(f"on {p.name} {_label(*fastest[0])} is the faster choice: {fastest[1]} {p.count_kind} per step "
                   f"against {here} for {_label(fmt_name, acc_bits)} ({MEASURED_BY})")
    elif fastest and here is not None:
        others = ", ".join(f"{_label(*k)} {v}" for k, v in sorted(m.items(), key=lambda kv: kv[1]) if k != key)
        out.append(f"on {p.name} {_label(fmt_name, acc_bits)} is the fastest measured: {here} {p.count_kind} per step"
                   + (f" (then {others})" if others else "") + f" ({MEASURED_BY})")
    if fmt_name.startswith("f") and fmt_name not in p.fpu:
        out.append(f"{p.name} has no {fmt_name} hardware: every operation is a software-float library call")
    if fmt_name.startswith("f") and fmt_name == "f64" and p.int_bits == 16:
        out.append("avr-gcc's double is 32 bits; f64 there is f32")
    if acc_bits == 64 and not p.mul32:
        out.append(f"64-bit arithmetic on a {p.int_bits}-bit-int core goes through 64-bit library helpers"
                   + (f" ({m[key]} against {m[('q15', 32)]} {p.count_kind} for q15/acc32)" if key in m
                      and ("q15", 32) in m else "")
                   + "; keep --acc 32 unless the error bound needs 64")
    if not p.barrel_shifter:
        out.append("no barrel shifter: the runtime shifts by 16-bit words (DSMC_SHIFT_BY_WORDS 1), and grouping "
                   "sig keeps three shifts per step")
    return out

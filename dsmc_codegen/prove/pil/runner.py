"""Processor-in-the-loop runner: build generated C for a simulated MCU, run it
over a vector table and return outputs (bit-exact), per-step counts and sizes.

Every target uses the same harness (``support/pil_main.c``) with a small port
header (``support/port_<target>.h``).  The harness keeps the vectors in flash,
calls ``P_init`` (again before the steps of an init table) and ``P_step`` once
per vector, and prints each output as raw hex bits plus the timer delta around
the call; asked to, it prints the state after every init and step too, field
by field as the bytes in memory (decoded here in the byte order the target
reports), outside the timed window.  Counts reported in
:attr:`PilResult.cycles` are

    delta(P_step call) - delta(two back-to-back timer reads)

i.e. they *include* loading the two arguments from volatile locals, the
call/branch, the whole body, the return and the move of the result, and
*exclude* the timer read itself.  :attr:`PilResult.call_overhead` is the same
quantity for an empty (non-inlined, separate TU) function with P_step's
signature, so ``cycles - call_overhead`` ~ cost of the body proper.
"""

from __future__ import annotations

import dataclasses
import os
import re
import shutil
import struct
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Tuple

from . import m0cycles
from .stepcache import run_cached

SUPPORT = Path(__file__).resolve().parent / "support"

INT_TYPES = {"int8_t": 1, "int16_t": 2, "int32_t": 4, "int64_t": 8,
             "uint8_t": 1, "uint16_t": 2, "uint32_t": 4, "uint64_t": 8}
FLOAT_TYPES = ("float", "double")


class PilError(RuntimeError):
    """Build or simulation failure (message carries the tool output)."""


class PilTimeout(PilError):
    """Simulator or compiler exceeded its time budget."""


@dataclasses.dataclass
class PilResult:
    target: str
    outputs: list                    # P_step results (int, or float bit-exact)
    raw_outputs: List[int]           # the same as unsigned raw bit patterns
    cycles: List[Optional[int]]      # per-step counts (None: timer overflow)
    count_kind: str                  # "cycles" | "instructions" | "tsc"
    count_note: str                  # how counts were obtained
    call_overhead: Optional[int]     # same measure for an empty function
    step_code_bytes: Optional[int]   # size of P_step (nm)
    init_code_bytes: Optional[int]   # size of P_init (nm)
    flash_bytes: Optional[int]       # whole harness image: text + data
    state_ram_bytes: int             # sizeof(P_state_t) on the target
    static_ram_bytes: Optional[int]  # .data+.bss of P.c itself (besides state)
    stack_bytes: Optional[int]       # -fstack-usage frame of P_step
    stack_qualifier: Optional[str]   # "static" / "dynamic" / "dynamic,bounded"
    compile_warnings: str            # compiler diagnostics for the code under test
    timer_overhead_ticks: int        # raw delta of two back-to-back timer reads
    sizeof_x: int
    sizeof_u: int
    build_dir: str
    elf: str
    sim_seconds: float
    build_seconds: float
    # cortex-m0 with cycle_model=True: TRM-table cycles of P_step from its
    # first instruction through its return (callees included, caller's BL
    # and argument set-up excluded), and instructions in that same window
    model_cycles: Optional[List[int]] = None
    model_instructions: Optional[List[int]] = None
    model_note: Optional[str] = None
    byte_order: Optional[str] = None  # "little" | "big", as the target reports it
    # every call of init: (step it came before, x0, u0), the first at step 0
    inits: List[Tuple[int, object, object]] = dataclasses.field(default_factory=list)
    # with state_fields: (C type, name) dumped; the state after each init (one
    # {field: value} per entry of inits) and after every step ({field: [n]});
    # raw_*: the same as unsigned bit patterns
    state_fields: Optional[List[Tuple[str, str]]] = None
    init_states: Optional[List[Dict[str, object]]] = None
    states: Optional[Dict[str, list]] = None
    raw_init_states: Optional[List[Dict[str, int]]] = None
    raw_states: Optional[Dict[str, List[int]]] = None


# --------------------------------------------------------------------------
# target descriptions

@dataclasses.dataclass
class Target:
    name: str
    description: str
    cc: str
    tool_prefix: str                  # for nm / size ("" = host)
    cflags: List[str]
    ldflags: List[str]
    port: str                         # port header in support/
    extra_sources: List[str]          # support files compiled in
    sizeof_double: int
    count_kind: str
    count_note: str
    simulator: Optional[List[str]]    # argv prefix, ELF appended ({elf} subst.)
    needs: List[str]                  # executables that must exist
    apt: List[str]                    # Debian packages providing them
    tick_scale: Optional[float] = None  # ticks per counted unit (QEMU SysTick)
    harness_std: str = "-std=gnu99"
    link_libgcc: Callable[["Target"], List[str]] = lambda t: ["-lgcc"]
    max_table_bytes: Optional[int] = None   # flash budget of the vectors
    kind: str = "gcc"                 # "gcc" | "sdcc"
    sim_output: Optional[str] = None  # harness output file (else stdout/err)
    # (the define that divides the step timer, the divisor): a run whose every step
    # overflows the 16-bit timer is timed again with it instead of reported as overflow
    slow_timer: Optional[Tuple[str, int]] = None
    # whether the C float/double operations round correctly (IEEE round to
    # nearest even, as the host's emulation of them does): measured, see
    # prove.on_target; False for sdcc's float library
    float_rounds_correctly: bool = True
    # the worst error of one float operation, in units in the last place of
    # its result (0.5: correctly rounded); the float proof's unit roundoff is
    # 2 * float_ulps * 2^-p where the operations do not round correctly
    float_ulps: float = 0.5

    def sizeof(self, typ: str) -> int:
        """Bytes of a C type (exact-width int, float, double) on this target."""
        return _type_size(typ, self)

    def missing(self) -> List[str]:
        return [n for n in self.needs if shutil.which(n) is None]

    def available(self) -> bool:
        return not self.missing()


def _rv32_libgcc(t: Target) -> List[str]:
    # Debian's gcc-riscv64-unknown-elf has no rv32imc multilib; libgcc of
    # rv32imac/ilp32 contains no atomics in the helpers we need.
    try:
        p = subprocess.run([t.cc, "-march=rv32imac", "-mabi=ilp32",
                            "-print-libgcc-file-name"], capture_output=True,
                           text=True, timeout=30).stdout.strip()
    except (OSError, subprocess.TimeoutExpired):
        p = ""
    return [p] if p and os.path.exists(p) else ["-lgcc"]


_ICOUNT_SHIFT_ARM = 10
_COMMON_CFLAGS = ["-Os", "-ffunction-sections", "-fdata-sections"]
_ARM_LD = ["-nostdlib", "-nostartfiles", "-Wl,--gc-sections",
           "-T", str(SUPPORT / "arm.ld")]


def _arm(name, desc, machine, mcpu_flags, clk_hz):
    scale = clk_hz * (2 ** _ICOUNT_SHIFT_ARM) / 1e9
    return Target(
        name=name, description=desc, cc="arm-none-eabi-gcc",
        tool_prefix="arm-none-eabi-",
        cflags=mcpu_flags + _COMMON_CFLAGS + ["-ffreestanding"],
        ldflags=mcpu_flags + _ARM_LD,
        port="port_arm.h", extra_sources=["arm_startup.c", "freestanding.c"],
        sizeof_double=8, count_kind="instructions",
        count_note=(f"QEMU {machine} with -icount shift={_ICOUNT_SHIFT_ARM}: "
                    f"SysTick on the {clk_hz/1e6:g} MHz core clock advances "
                    f"{scale:g} ticks per retired instruction; ticks are "
                    "converted back to exact instruction counts (not cycles)"),
        simulator=["qemu-system-arm", "-M", machine, "-display", "none",
                   "-serial", "null", "-monitor", "none", "-nodefaults",
                   "-semihosting-config", "enable=on,target=native",
                   "-icount", f"shift={_ICOUNT_SHIFT_ARM},align=off,sleep=off",
                   "-kernel", "{elf}"],
        needs=["arm-none-eabi-gcc", "qemu-system-arm"],
        apt=["gcc-arm-none-eabi", "qemu-system-arm"],
        tick_scale=scale,
    )


TARGETS: Dict[str, Target] = {
    "host": Target(
        name="host", description="native gcc (x86-64), for symmetry",
        cc="gcc", tool_prefix="", cflags=_COMMON_CFLAGS, ldflags=[],
        port="port_host.h", extra_sources=[], sizeof_double=8,
        count_kind="tsc",
        count_note="rdtsc around the call; not deterministic, indicative only",
        simulator=None, needs=["gcc"], apt=["gcc"],
        link_libgcc=lambda t: [],
    ),
    "avr": Target(
        name="avr", description="ATmega328P @16 MHz in simavr (avr-gcc)",
        cc="avr-gcc", tool_prefix="avr-",
        cflags=["-mmcu=atmega328p"] + _COMMON_CFLAGS,
        ldflags=["-mmcu=atmega328p", "-Wl,--gc-sections"],
        port="port_avr.h", extra_sources=[], sizeof_double=4,
        count_kind="cycles",
        count_note=("exact CPU cycles: Timer1 at prescaler 1 (TCNT1) read "
                    "around the call, 16-bit (a step >= 65536 cycles is "
                    "reported as None)"),
        simulator=["simavr", "-m", "atmega328p", "-f", "16000000", "{elf}"],
        needs=["avr-gcc", "simavr"],
        apt=["gcc-avr", "avr-libc", "simavr"],
        link_libgcc=lambda t: ["-lm", "-lgcc"],
        max_table_bytes=24000,
    ),
    "stm8": Target(
        name="stm8", description="STM8S208 @16 MHz in ucsim (sstm8), sdcc",
        cc="sdcc", tool_prefix="",
        cflags=["-mstm8", "--opt-code-size"],
        ldflags=["-mstm8", "--out-fmt-ihx"],
        port="port_stm8.h", extra_sources=[], sizeof_double=4,
        count_kind="cycles",
        count_note=("CPU cycles as modelled by ucsim: TIM1 at prescaler 1 "
                    "on fMASTER = fCPU (16 MHz HSI), 16-bit (>= 65536 "
                    "reported as None)"),
        simulator=["sstm8", "-t", "STM8S208", "-q", "-G",
                   "-I", "if=rom[0x7fff],out={out}", "{elf}"],
        needs=["sdcc", "sstm8"], apt=["sdcc", "sdcc-ucsim"],
        link_libgcc=lambda t: [], max_table_bytes=24000, kind="sdcc",
        slow_timer=("PIL_TIM1_PSC=255u", 256),
        # sdcc 4.2's float library, measured on ucsim over ~11 000 random
        # operands per operation: + and - chop (round toward zero; worst
        # 0.9998 ulp, a third of the results differ from round-to-nearest),
        # * is within 0.51 ulp, / rounded correctly on every sample
        float_rounds_correctly=False, float_ulps=1.0,
        sim_output="sif.out", harness_std="--std-c99",
    ),
    "cortex-m0": _arm("cortex-m0", "Cortex-M0 (nRF51, QEMU microbit)",
                      "microbit", ["-mcpu=cortex-m0", "-mthumb",
                                   "-mfloat-abi=soft"], 16e6),
    "cortex-m4": _arm("cortex-m4", "Cortex-M4 soft-float (QEMU mps2-an386)",
                      "mps2-an386", ["-mcpu=cortex-m4", "-mthumb",
                                     "-mfloat-abi=soft"], 25e6),
    "cortex-m4f": _arm("cortex-m4f",
                       "Cortex-M4F, FPv4-SP hard float (QEMU mps2-an386)",
                       "mps2-an386", ["-mcpu=cortex-m4", "-mthumb",
                                      "-mfpu=fpv4-sp-d16",
                                      "-mfloat-abi=hard"], 25e6),
    "rv32": Target(
        name="rv32", description="RV32IMC (QEMU virt)",
        cc="riscv64-unknown-elf-gcc", tool_prefix="riscv64-unknown-elf-",
        cflags=["-march=rv32imc", "-mabi=ilp32", "-mcmodel=medany"]
        + _COMMON_CFLAGS + ["-ffreestanding"],
        ldflags=["-march=rv32imc", "-mabi=ilp32", "-nostdlib", "-nostartfiles",
                 "-Wl,--gc-sections", "-T", str(SUPPORT / "rv32.ld")],
        port="port_rv32.h", extra_sources=["rv32_start.S", "freestanding.c"],
        sizeof_double=8, count_kind="instructions",
        count_note=("exact retired instructions: minstret under QEMU "
                    "-icount shift=0 (not cycles)"),
        simulator=["qemu-system-riscv32", "-M", "virt", "-bios", "none",
                   "-display", "none", "-serial", "stdio", "-monitor", "none",
                   "-icount", "shift=0,align=off,sleep=off",
                   "-kernel", "{elf}"],
        needs=["riscv64-unknown-elf-gcc", "qemu-system-riscv32"],
        apt=["gcc-riscv64-unknown-elf", "qemu-system-misc"],
        link_libgcc=_rv32_libgcc,
    ),
}

# cortex-m4 with fpu=True is cortex-m4f
_ALIASES = {"m0": "cortex-m0", "m4": "cortex-m4", "m4f": "cortex-m4f",
            "riscv32": "rv32", "atmega328p": "avr"}


def resolve(target: str, fpu: bool = False) -> Target:
    """The :class:`Target` a name (or alias) means; ``fpu=True`` on cortex-m4
    is cortex-m4f, as in :func:`run_on_target`."""
    name = _ALIASES.get(target, target)
    if fpu:
        if name != "cortex-m4":
            raise ValueError("fpu=True only applies to cortex-m4")
        name = "cortex-m4f"
    if name not in TARGETS:
        raise ValueError(f"unknown target {target!r}; have {sorted(TARGETS)}")
    return TARGETS[name]


def available_targets() -> List[str]:
    return [n for n, t in TARGETS.items() if t.available()]


# --------------------------------------------------------------------------
# value encoding

def _type_size(typ: str, target: Target) -> int:
    if typ in INT_TYPES:
        return INT_TYPES[typ]
    if typ == "float":
        return 4
    if typ == "double":
        return target.sizeof_double
    raise ValueError(f"unsupported type {typ!r}")


def _is_float(typ: str) -> bool:
    return typ in FLOAT_TYPES


def encode(value, typ: str, nbytes: int) -> int:
    """Python value -> raw bit pattern (unsigned int) for the target type.
    Floats are rounded to the target format (round-to-nearest-even, as a C
    conversion would); ints are range-checked."""
    if _is_float(typ):
        fmt = "<f" if nbytes == 4 else "<d"
        return int.from_bytes(struct.pack(fmt, float(value)), "little")
    v = int(value)
    signed = not typ.startswith("u")
    lo, hi = ((-(1 << (8 * nbytes - 1)), (1 << (8 * nbytes - 1)) - 1) if signed
              else (0, (1 << (8 * nbytes)) - 1))
    if not lo <= v <= hi:
        raise ValueError(f"{v} out of range for {typ}")
    return v & ((1 << (8 * nbytes)) - 1)


def decode(raw: int, typ: str, nbytes: int):
    if _is_float(typ):
        fmt = "<f" if nbytes == 4 else "<d"
        return struct.unpack(fmt, raw.to_bytes(nbytes, "little"))[0]
    if not typ.startswith("u") and raw >= 1 << (8 * nbytes - 1):
        return raw - (1 << (8 * nbytes))
    return raw


def _raw_ctype(nbytes: int) -> str:
    return {1: "uint8_t", 2: "uint16_t", 4: "uint32_t", 8: "uint64_t"}[nbytes]


def _lit(raw: int, nbytes: int) -> str:
    suf = {1: "u", 2: "u", 4: "ul", 8: "ull"}[nbytes]
    return f"0x{raw:x}{suf}"


# --------------------------------------------------------------------------
# build

def _step(cmd, cwd, timeout, what, out):
    """_run for a compile or link step writing ``out``: from the step cache where it was
    run before (:mod:`.stepcache`). A wait for another process's run of the same step is
    part of the ``timeout``: the step gets what is left of it."""
    end = time.monotonic() + timeout
    return run_cached(lambda: _run(cmd, cwd, max(1.0, end - time.monotonic()), what), cmd, Path(cwd), Path(out),
                      wait=timeout)


def _run(cmd, cwd, timeout, what):
    try:
        p = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True,
                           timeout=timeout, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired as e:
        raise PilTimeout(f"{what} timed out after {timeout:.0f} s: "
                         f"{' '.join(map(str, cmd))}") from e
    if p.returncode != 0:
        raise PilError(f"{what} failed ({p.returncode}): "
                       f"{' '.join(map(str, cmd))}\n{p.stdout}{p.stderr}")
    return p


def _write_cfg(bdir: Path, prefix: str, header: str, x_type: str, u_type: str,
               xb: int, ub: int, inits, vectors, fields) -> None:
    """pil_cfg_types.h (names, raw types) and pil_cfg.h: the vector table, the init
    table ``inits`` = [(step, x0, u0)] ascending (entry 0 at step 0) and, when
    ``fields`` names the state's fields, ``PIL_DUMP_STATE``."""
    types = [
        "/* generated by dsmc_codegen.pil */",
        "#ifndef PIL_CFG_TYPES_H", "#define PIL_CFG_TYPES_H",
        "#include <stdint.h>",
        f'#include "{header}"',
        f"#define PIL_X_T {prefix}_x_t",
        f"#define PIL_U_T {prefix}_u_t",
        f"#define PIL_STATE_T {prefix}_state_t",
        f"#define PIL_STEP {prefix}_step",
        f"#define PIL_INIT {prefix}_init",
        f"typedef {_raw_ctype(xb)} pil_xraw_t;",
        f"typedef {_raw_ctype(ub)} pil_uraw_t;",
        f"#define PIL_XBYTES {xb}",
        f"#define PIL_UBYTES {ub}",
        "#endif", "",
    ]
    (bdir / "pil_cfg_types.h").write_text("\n".join(types))

    def table(ctype, name, lits):
        rows = [", ".join(lits[i:i + 8]) for i in range(0, len(lits), 8)]
        return [f"static const PIL_ROM {ctype} {name}[{max(1, len(lits))}] = {{",
                ",\n".join(rows) if rows else "0", "};"]

    flat = []
    for i, v in enumerate(vectors):
        if len(v) != 2:
            raise ValueError(f"vector {i} is not (x_meas, x_ref): {v!r}")
        flat.append(_lit(encode(v[0], x_type, xb), xb))
        flat.append(_lit(encode(v[1], x_type, xb), xb))
    (_, x0, u0), more = inits[0], inits[1:]
    cfg = ['#include "pil_cfg_types.h"', f"#define PIL_NV {len(vectors)}ul",
           f"#define PIL_X0_RAW {_lit(encode(x0, x_type, xb), xb)}",
           f"#define PIL_U0_RAW {_lit(encode(u0, u_type, ub), ub)}",
           f"#define PIL_NI {len(more)}ul"]
    cfg += table("pil_xraw_t", "pil_vec", flat)
    cfg += table("uint32_t", "pil_ini_k", [f"{int(k)}ul" for k, _, _ in more])
    cfg += table("pil_xraw_t", "pil_ini_x", [_lit(encode(x0, x_type, xb), xb) for _, x0, _ in more])
    cfg += table("pil_uraw_t", "pil_ini_u", [_lit(encode(u0, u_type, ub), ub) for _, _, u0 in more])
    if fields:
        cfg += ["#define PIL_DUMP_STATE(st) do { pil_putc('T'); \\"]
        cfg += [f"    PIL_FIELD(st, {name}); \\" for _, name in fields]
        cfg += ['    pil_puts(";\\n"); } while (0)']
    cfg.append("")
    (bdir / "pil_cfg.h").write_text("\n".join(cfg))


def _sym_sizes(t: Target, elf: Path, cwd: Path) -> Dict[str, int]:
    nm = t.tool_prefix + "nm"
    if shutil.which(nm) is None:
        return {}
    p = _run([nm, "-S", "--size-sort", str(elf)], cwd, 30, "nm")
    out = {}
    for line in p.stdout.splitlines():
        parts = line.split()
        if len(parts) == 4:
            out[parts[3]] = int(parts[1], 16)
    return out


def _size_row(t: Target, path: Path, cwd: Path) -> Optional[List[int]]:
    """text, data, bss of ``path`` from the toolchain's ``size -B`` (None without it)."""
    size = t.tool_prefix + "size"
    if shutil.which(size) is None:
        return None
    lines = _run([size, "-B", str(path)], cwd, 30, "size").stdout.strip().splitlines()
    if len(lines) < 2:
        return None
    return [int(v) for v in lines[1].split()[:3]]


def _flash_bytes(t: Target, elf: Path, cwd: Path) -> Optional[int]:
    row = _size_row(t, elf, cwd)
    return None if row is None else row[0] + row[1]  # text + initialised data


def _obj_ram(t: Target, obj: Path, cwd: Path) -> Optional[int]:
    row = _size_row(t, obj, cwd)
    return None if row is None else row[1] + row[2]  # data + bss


def _stack_usage(su: Path, func: str) -> Tuple[Optional[int], Optional[str]]:
    if not su.exists():
        return None, None
    for line in su.read_text().splitlines():
        parts = line.split("\t")
        if len(parts) >= 3 and parts[0].rsplit(":", 1)[-1] == func:
            return int(parts[1]), parts[2].strip()
    return None, None


def build(target: str, c_dir, *, prefix: str = "dsmc", x_type: str,
          u_type: str, x0=0, u0=0, vectors: Sequence = (),
          build_dir=None, sources: Optional[Sequence[str]] = None,
          extra_cflags: Sequence[str] = (), timeout: float = 120.0,
          inits: Sequence = (), state_fields=None, harness_cflags: Sequence[str] = ()):
    """Compile + link the harness; returns (Target, build_dir, elf, info).
    ``inits``: further ``(step, x0, u0)`` calls of init (ascending);
    ``state_fields``: (C type, name) of the state's fields, to dump;
    ``harness_cflags``: flags for the harness's own sources only (the timer's prescaler), so
    that the code under test is the same compile step whatever they are."""
    t = TARGETS[_ALIASES.get(target, target)]
    miss = t.missing()
    if miss:
        raise PilError(f"target {t.name}: missing tools {miss} "
                       f"(apt: {' '.join(t.apt)})")
    c_dir = Path(c_dir).resolve()
    header = f"{prefix}.h"
    if not (c_dir / header).exists():
        raise PilError(f"{c_dir / header} not found")
    srcs = [c_dir / s for s in (sources or [f"{prefix}.c"])]
    bdir = Path(build_dir) if build_dir else Path(
        tempfile.mkdtemp(prefix=f"pil-{t.name}-"))
    bdir.mkdir(parents=True, exist_ok=True)
    xb, ub = _type_size(x_type, t), _type_size(u_type, t)
    table = [(0, x0, u0), *_check_inits(inits, len(vectors))]
    need = 2 * xb * len(vectors) + (4 + xb + ub) * len(table)
    if t.max_table_bytes is not None and need > t.max_table_bytes:
        raise PilError(f"{t.name}: {len(vectors)} vectors and {len(table)} "
                       f"inits need {need} bytes of flash, budget is "
                       f"{t.max_table_bytes}; split the run")
    _write_cfg(bdir, prefix, header, x_type, u_type, xb, ub, table, vectors,
               state_fields)
    shutil.copy(SUPPORT / t.port, bdir / "pil_port.h")

    deadline = time.monotonic() + timeout
    if t.kind == "sdcc":
        return _build_sdcc(t, bdir, c_dir, srcs, prefix, xb, ub,
                           extra_cflags, deadline, harness_cflags)
    inc = ["-I", str(bdir), "-I", str(c_dir)]
    objs = []
    t0 = time.monotonic()
    diags = []
    for s in srcs:
        o, said = _compile_code(t, s, bdir, extra_cflags, deadline)
        diags.append(said)
        objs.append(o)
    harness = [SUPPORT / "pil_main.c", SUPPORT / "pil_empty.c"] + [
        SUPPORT / e for e in t.extra_sources]
    for s in harness:
        o = bdir / ("pil_" + s.stem + ".o") if not s.stem.startswith("pil_") \
            else bdir / (s.stem + ".o")
        _step([t.cc, *t.cflags, t.harness_std, *extra_cflags, *harness_cflags, *inc, "-c",
               str(s), "-o", str(o)], bdir,
              max(1.0, deadline - time.monotonic()), f"compile {s.name}", o)
        objs.append(o)
    elf = bdir / "pil.elf"
    _step([t.cc, *t.ldflags, *map(str, objs), *t.link_libgcc(t), "-o",
           str(elf)], bdir, max(1.0, deadline - time.monotonic()), "link", elf)
    syms = _sym_sizes(t, elf, bdir)
    stack, qual = _stack_usage(bdir / (srcs[0].stem + ".su"), f"{prefix}_step")
    info = dict(
        step_code_bytes=syms.get(f"{prefix}_step"),
        init_code_bytes=syms.get(f"{prefix}_init"),
        flash_bytes=_flash_bytes(t, elf, bdir),
        static_ram_bytes=_obj_ram(t, objs[0], bdir),
        stack_bytes=stack, stack_qualifier=qual,
        build_seconds=time.monotonic() - t0, xb=xb, ub=ub,
        compile_warnings="".join(diags),
    )
    return t, bdir, elf, info


_MAP_AREA = re.compile(r"^(\S+)\s+([0-9A-Fa-f]{8})\s+([0-9A-Fa-f]{8})\s+=\s+(\d+)\.\s+bytes")
# a global of the map: its address, its name and the module that defines it, which a library
# routine's line leaves out (those must count too: they end the function before them)
_MAP_SYM = re.compile(r"^\s+([0-9A-Fa-f]{8})\s+(\S+)(?:\s+(\S+))?\s*$")


def _sdcc_frame(asm: Path, func: str) -> Tuple[Optional[int], Optional[str]]:
    """Own stack frame of ``func`` from sdcc's asm: pushes + `sub sp,#n`
    before the body (sdcc has no -fstack-usage).  Return address excluded."""
    if not asm.exists():
        return None, None
    lines = asm.read_text().splitlines()
    try:
        i = lines.index(f"_{func}:")
    except ValueError:
        return None, None
    frame = 0
    for ln in lines[i + 1:]:
        ins = ln.split(";")[0].strip()
        if not ins:
            continue
        op = ins.split()[0]
        if op == "push":
            frame += 1
        elif op == "pushw":
            frame += 2
        elif op == "sub" and re.sub(r"\s", "", ins).startswith("subsp,#"):
            frame += int(ins.split("#")[1].strip(), 0)
        else:
            break
    return frame, "static (sdcc prologue)"


def _compile_code(t: Target, src: Path, bdir: Path, extra_cflags: Sequence[str],
                  deadline: float) -> Tuple[Path, str]:
    """Compile one file of the code under test into ``bdir``: (the object, the compiler's
    diagnostics). It includes only its own set's headers, beside it."""
    if t.kind == "sdcc":
        o = bdir / (src.stem + ".rel")
        cmd = [t.cc, *t.cflags, "--std-c99", *extra_cflags, "-I", str(src.parent), "-c", str(src), "-o", str(o)]
    else:
        o = bdir / (src.stem + ".o")
        # strict C99 and the stack usage; no contraction: the float proof emulates the C's
        # operations one by one (prove.build compiles the host side the same way)
        cmd = [t.cc, *t.cflags, "-std=c99", "-pedantic", "-Wall", "-Wextra", "-ffp-contract=off", *extra_cflags,
               "-fstack-usage", "-I", str(src.parent), "-c", str(src), "-o", str(o)]
    p = _step(cmd, bdir, max(1.0, deadline - time.monotonic()), f"compile {src.name}", o)
    return o, p.stderr


def compile_code(target: str, c_dir, prefix: str = "dsmc", *, extra_cflags: Sequence[str] = (),
                 timeout: float = 300.0) -> str:
    """Compile ``c_dir/<prefix>.c`` for ``target`` exactly as a PIL build does (and from the
    same step cache) and return the compiler's diagnostics; PilError where it fails."""
    t = TARGETS[_ALIASES.get(target, target)]
    miss = t.missing()
    if miss:
        raise PilError(f"target {t.name}: missing tools {miss} (apt: {' '.join(t.apt)})")
    with tempfile.TemporaryDirectory(prefix=f"pil-{t.name}-") as bdir:
        return _compile_code(t, Path(c_dir).resolve() / f"{prefix}.c", Path(bdir), extra_cflags,
                             time.monotonic() + timeout)[1]


def sdcc_map_sizes(text: str) -> Tuple[dict, dict]:
    """From an sdcc linker map: every area's (address, bytes), and the size of every global
    of the CODE area, the distance from its address to the next global's (the last one's to
    the end of the area)."""
    areas, syms, cur = {}, [], None
    for line in text.splitlines():
        m = _MAP_AREA.match(line)
        if m:
            cur = m.group(1)
            areas[cur] = (int(m.group(2), 16), int(m.group(4)))
            continue
        m = _MAP_SYM.match(line)
        if m and cur == "CODE":
            syms.append((int(m.group(1), 16), m.group(2)))
    syms.sort()
    code_end = sum(areas.get("CODE", (0, 0)))
    ends = [a for a, _ in syms[1:]] + [code_end]
    return areas, {name: end - a for (a, name), end in zip(syms, ends)}


def _build_sdcc(t, bdir, c_dir, srcs, prefix, xb, ub, extra_cflags, deadline, harness_cflags=()):
    t0 = time.monotonic()
    inc = ["-I", str(bdir), "-I", str(c_dir)]
    rels = []
    diags = []
    for s in [SUPPORT / "pil_main.c", SUPPORT / "pil_empty.c"]:
        o = bdir / (s.stem + ".rel")
        _step([t.cc, *t.cflags, t.harness_std, *extra_cflags, *harness_cflags, *inc, "-c", str(s),
               "-o", str(o)], bdir, max(1.0, deadline - time.monotonic()),
              f"compile {s.name}", o)
        rels.append(o)
    for s in srcs:
        o, said = _compile_code(t, s, bdir, extra_cflags, deadline)
        diags.append(said)
        rels.append(o)
    elf = bdir / "pil.ihx"
    _step([t.cc, *t.ldflags, *map(str, rels), "-o", str(elf)], bdir,
          max(1.0, deadline - time.monotonic()), "link", elf)
    mp = bdir / "pil.map"
    areas, fsize = sdcc_map_sizes(mp.read_text() if mp.exists() else "")
    flash = sum(n for a, n in areas.values() if a >= 0x8000) or None
    stack, qual = _sdcc_frame(bdir / (srcs[0].stem + ".asm"), f"{prefix}_step")
    info = dict(step_code_bytes=fsize.get(f"_{prefix}_step"),
                init_code_bytes=fsize.get(f"_{prefix}_init"), flash_bytes=flash,
                static_ram_bytes=None, stack_bytes=stack,
                stack_qualifier=qual, build_seconds=time.monotonic() - t0,
                xb=xb, ub=ub, compile_warnings="".join(diags))
    return t, bdir, elf, info


# --------------------------------------------------------------------------
# run

_ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")
_REC = re.compile(r"([SBOCIRTE]),?([0-9a-fX,]*);")


@dataclasses.dataclass
class _Log:
    sizes: Optional[Tuple[int, ...]] = None
    order: Optional[str] = None                       # "little" | "big"
    ovh: Optional[int] = None
    call: Optional[int] = None
    rows: List[Tuple[int, Optional[int]]] = dataclasses.field(default_factory=list)
    inits: List[Tuple[int, int, int]] = dataclasses.field(default_factory=list)
    init_states: List[Optional[List[str]]] = dataclasses.field(default_factory=list)
    step_states: List[Optional[List[str]]] = dataclasses.field(default_factory=list)
    ended: bool = False


_ORDER = {"01020304": "little", "04030201": "big"}


def _parse(text: str) -> _Log:
    """The harness's records (grammar in support/pil_main.c); a T record is the
    state after the I or R record before it."""
    clean = re.sub(r"[\s.]", "", _ANSI.sub("", text))
    log = _Log()
    last = None
    for m in _REC.finditer(clean):
        kind, body = m.group(1), m.group(2)
        f = body.split(",") if body else []
        if kind == "S":
            log.sizes = tuple(int(v, 16) for v in f)
        elif kind == "B":
            log.order = _ORDER.get(f[0] if f else "", "unknown")
        elif kind == "O":
            log.ovh = int(f[0], 16)
        elif kind == "C":
            log.call = int(f[0], 16)
        elif kind == "I":
            log.inits.append(tuple(int(v, 16) for v in f[:3]))
            log.init_states.append(None)
            last = log.init_states
        elif kind == "R":
            log.rows.append((int(f[0], 16), None if f[1] == "X" else int(f[1], 16)))
            log.step_states.append(None)
            last = log.step_states
        elif kind == "T":
            if last is not None and last[-1] is None:
                last[-1] = f
        elif kind == "E":
            log.ended = True
    return log


def _check_inits(inits, n: int) -> List[Tuple[int, object, object]]:
    out = [(int(k), x0, u0) for k, x0, u0 in inits]
    if any(not 0 <= k < n for k, _, _ in out) or out != sorted(out, key=lambda r: r[0]):
        raise ValueError(f"inits must be ascending steps in [0, {n}); got {[k for k, _, _ in out]}")
    return out


def _simulate(t: Target, elf: Path, bdir: Path, timeout: float) -> str:
    if t.simulator is None:
        cmd = [str(elf)]
    else:
        outf = bdir / (t.sim_output or "sim.out")
        if outf.exists():
            outf.unlink()
        cmd = [a.replace("{elf}", str(elf)).replace("{out}", str(outf))
               for a in t.simulator]
    # stdout/stderr to files, stdin an open pipe never written: ucsim's
    # console quits on stdin EOF (truncating long runs) and needs no input
    # with -G; the others ignore stdin.
    so, se = bdir / "sim.stdout", bdir / "sim.stderr"
    with open(so, "wb") as fo, open(se, "wb") as fe:
        p = subprocess.Popen(cmd, cwd=bdir, stdout=fo, stderr=fe,
                             stdin=subprocess.PIPE, start_new_session=True)
        try:
            rc = p.wait(timeout=timeout)
        except subprocess.TimeoutExpired as e:
            p.kill()
            p.wait()
            raise PilTimeout(f"{t.name}: simulator timed out after "
                             f"{timeout:.0f} s ({' '.join(cmd)})") from e
        finally:
            if p.stdin:
                p.stdin.close()
    out = (so.read_bytes().decode("latin-1") + "\n"
           + se.read_bytes().decode("latin-1"))
    if t.sim_output:
        f = bdir / t.sim_output
        out = (f.read_text("latin-1") if f.exists() else "") + "\n" + out
    (bdir / "sim.log").write_text(out)
    if rc != 0:
        raise PilError(f"{t.name}: simulator exit {rc}: "
                       f"{' '.join(cmd)}\n{out[-3000:]}")
    return out


def _m0_model(t: Target, elf: Path, bdir: Path, prefix: str,
              timeout: float):
    if t.name != "cortex-m0":
        raise ValueError("cycle_model is only available for cortex-m0")
    syms = {}
    p = _run([t.tool_prefix + "nm", str(elf)], bdir, 30, "nm")
    for line in p.stdout.splitlines():
        f = line.split()
        if len(f) == 3:
            syms[f[2]] = int(f[0], 16) & ~1
    step = syms[f"{prefix}_step"]
    trace = bdir / "exec-trace.log"
    cmd = [a.replace("{elf}", str(elf)) for a in t.simulator]
    i = cmd.index("-icount")
    ver = re.search(r"version (\d+)\.(\d+)", _run(
        [cmd[0], "--version"], bdir, 30, "qemu --version").stdout)
    one = (["-accel", "tcg,one-insn-per-tb=on"]
           if ver and (int(ver.group(1)), int(ver.group(2))) >= (8, 1)
           else ["-singlestep"])
    cmd[i:i + 2] = one + ["-d", "exec,nochain", "-D", str(trace)]
    try:
        subprocess.run(cmd, cwd=bdir, capture_output=True, timeout=timeout,
                       stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired as e:
        raise PilTimeout(f"cortex-m0 trace run timed out after "
                         f"{timeout:.0f} s") from e
    try:
        ins = m0cycles.disassemble(t.tool_prefix + "objdump", elf)
        cyc, cnt = m0cycles.step_cycles(trace, ins, step)
    finally:
        trace.unlink(missing_ok=True)
    note = ("Cortex-M0 TRM table 3-1 model (zero wait states, 1-cycle MULS) "
            "over a QEMU -singlestep exec trace; window = first instruction "
            "of P_step through its return, callees included")
    return cyc, cnt, note


def run_on_target(target: str, c_dir, *, prefix: str = "dsmc",
                  x_type: str, u_type: str, x0=0, u0=0,
                  vectors: Sequence[Tuple[object, object]],
                  timeout: float = 60.0, build_dir=None,
                  sources: Optional[Sequence[str]] = None,
                  extra_cflags: Sequence[str] = (), fpu: bool = False,
                  keep: Optional[bool] = None,
                  cycle_model: bool = False,
                  inits: Sequence[Tuple[int, object, object]] = (),
                  state_fields: Optional[Sequence[Tuple[str, str]]] = None,
                  harness_cflags: Sequence[str] = ()
                  ) -> PilResult:
    """Build ``c_dir`` (``<prefix>.h``/``<prefix>.c``) for ``target`` and run
    ``<prefix>_step`` once per ``(x_meas, x_ref)`` in ``vectors`` after
    ``<prefix>_init(&st, x0, u0)``, calling init again before step ``k`` for
    every ``(k, x0, u0)`` of ``inits`` (ascending, ``0 <= k < n``).  With
    ``state_fields`` ((C type, name) of every field of ``<prefix>_state_t``,
    e.g. from ``prove.build.read_state_fields``) the harness also prints the
    state after every init and every step (outside the timed window):
    :attr:`PilResult.states` and :attr:`PilResult.init_states`.
    ``timeout`` bounds build and simulation together.  ``fpu=True`` on
    cortex-m4 selects cortex-m4f (hard float).
    ``cycle_model=True`` (cortex-m0 only) adds TRM-table cycle counts from a
    second, single-stepped QEMU run (see :mod:`dsmc_codegen.pil.m0cycles`).
    Artifacts (ELF, .su, sim.log, map) stay in ``build_dir`` when given;
    otherwise a temporary directory is used and removed unless ``keep``."""
    name = _ALIASES.get(target, target)
    slow = TARGETS[name].slow_timer if name in TARGETS else None
    if slow and not any(f.startswith("-D" + slow[0].split("=")[0] + "=") for f in (*extra_cflags, *harness_cflags)):
        # The step timer is 16 bits at one tick per cycle; a step beyond 65535 cycles (64-bit
        # arithmetic under sdcc) is timed again with the timer divided. The prescaler is the
        # harness's alone: the code under test is the same compile step both times.
        define, div = slow
        zero = "-D" + define.split("=")[0] + "=0u"
        again = dict(prefix=prefix, x_type=x_type, u_type=u_type, x0=x0, u0=u0, vectors=vectors, timeout=timeout,
                     build_dir=build_dir, sources=sources, fpu=fpu, keep=keep, cycle_model=cycle_model,
                     inits=inits, state_fields=state_fields, extra_cflags=extra_cflags)
        res = run_on_target(target, c_dir, harness_cflags=(*harness_cflags, zero), **again)
        if res.cycles and all(c is None for c in res.cycles):
            res2 = run_on_target(target, c_dir, harness_cflags=(*harness_cflags, "-D" + define), **again)
            if res2.raw_outputs != res.raw_outputs or res2.raw_states != res.raw_states:
                raise PilError(f"{name}: outputs changed with the timer prescaler")
            res.cycles = [None if c is None else c * div for c in res2.cycles]
            res.call_overhead = None if res2.call_overhead is None else res2.call_overhead * div
            res.count_note = (f"{res.count_note}; this step exceeds 65535 cycles, so the timer ran divided by "
                              f"{div}: counts are multiples of {div} cycles (+-{div})")
        return res
    name = resolve(target, fpu).name
    deadline = time.monotonic() + timeout
    vectors = list(vectors)
    table = [(0, x0, u0), *_check_inits(inits, len(vectors))]
    fields = None if state_fields is None else [tuple(f) for f in state_fields]
    if keep is None:
        keep = build_dir is not None
    tmp = None
    if build_dir is None:
        tmp = build_dir = tempfile.mkdtemp(prefix=f"pil-{name}-")
    try:
        t, bdir, elf, info = build(name, c_dir, prefix=prefix, x_type=x_type,
                                   u_type=u_type, x0=x0, u0=u0,
                                   vectors=vectors, build_dir=build_dir,
                                   sources=sources, extra_cflags=extra_cflags,
                                   timeout=timeout, inits=table[1:],
                                   state_fields=fields, harness_cflags=harness_cflags)
        s0 = time.monotonic()
        out = _simulate(t, elf, bdir, max(1.0, deadline - time.monotonic()))
        model = None
        if cycle_model:
            model = _m0_model(t, elf, bdir, prefix,
                              max(1.0, deadline - time.monotonic()))
    except BaseException:
        if tmp and not keep:
            shutil.rmtree(tmp, ignore_errors=True)
        raise
    sim_s = time.monotonic() - s0
    log = _parse(out)
    rows, sizes = log.rows, log.sizes
    if sizes is None or not log.ended or len(rows) != len(vectors) or len(log.inits) != len(table):
        raise PilError(f"{t.name}: incomplete harness output "
                       f"({len(rows)}/{len(vectors)} records, {len(log.inits)}/{len(table)} inits, "
                       f"ended={log.ended})\n{out[-3000:]}")
    xb, ub = info["xb"], info["ub"]
    if sizes[0] != xb or sizes[1] != ub:
        raise PilError(f"{t.name}: size mismatch, target says x={sizes[0]} "
                       f"u={sizes[1]}, host assumed {xb}/{ub}")
    sent = [(k, encode(a, x_type, xb), encode(b, u_type, ub)) for k, a, b in table]
    if log.inits != sent:
        raise PilError(f"{t.name}: the harness called init with {log.inits[:4]}..., the host sent {sent[:4]}...")

    def conv(ticks: Optional[int]) -> Optional[int]:
        if ticks is None:
            return None
        if t.tick_scale is None:
            return ticks
        return int(round(ticks / t.tick_scale))

    base = conv(log.ovh) or 0
    cycles = [None if c is None else conv(c) - base for _, c in rows]
    raw = [r for r, _ in rows]
    res = PilResult(
        target=t.name, outputs=[decode(r, u_type, ub) for r in raw],
        raw_outputs=raw, cycles=cycles, count_kind=t.count_kind,
        count_note=t.count_note,
        call_overhead=None if log.call is None else conv(log.call) - base,
        step_code_bytes=info["step_code_bytes"],
        init_code_bytes=info["init_code_bytes"],
        flash_bytes=info["flash_bytes"], state_ram_bytes=sizes[2],
        static_ram_bytes=info["static_ram_bytes"],
        stack_bytes=info["stack_bytes"],
        stack_qualifier=info["stack_qualifier"],
        compile_warnings=info["compile_warnings"],
        timer_overhead_ticks=log.ovh if log.ovh is not None else 0,
        sizeof_x=xb, sizeof_u=ub,
        build_dir=str(bdir), elf=str(elf), sim_seconds=sim_s,
        build_seconds=info["build_seconds"], byte_order=log.order,
        inits=[(k, decode(a, x_type, xb), decode(b, u_type, ub)) for k, a, b in log.inits])
    if fields is not None:
        _decode_states(res, t, log, fields, prefix, x_type, u_type, out)
    if model is not None:
        res.model_cycles, res.model_instructions, res.model_note = model
        if len(res.model_cycles) != len(vectors):
            raise PilError(f"cycle model saw {len(res.model_cycles)} calls "
                           f"for {len(vectors)} vectors")
    if tmp and not keep:
        shutil.rmtree(tmp, ignore_errors=True)
        res.build_dir = res.elf = ""
    return res


def _decode_states(res: PilResult, t: Target, log: _Log, fields, prefix: str,
                   x_type: str, u_type: str, out: str) -> None:
    """The T records as raw field values (the target's byte order) and decoded."""
    alias = {f"{prefix}_x_t": x_type, f"{prefix}_u_t": u_type}
    types = [alias.get(c, c) for c, _ in fields]
    sizes = [_type_size(c, t) for c in types]
    if log.order not in ("little", "big"):
        raise PilError(f"{t.name}: the harness reported no byte order (B record)")
    if sum(sizes) > res.state_ram_bytes:
        raise PilError(f"{t.name}: the state's fields {fields} need {sum(sizes)} bytes, "
                       f"sizeof({prefix}_state_t) is {res.state_ram_bytes}")

    def one(rec, where):
        if rec is None or len(rec) != len(fields) or any(len(h) != 2 * nb for h, nb in zip(rec, sizes)):
            raise PilError(f"{t.name}: state record {where} is {rec!r}; expected {len(fields)} fields of "
                           f"{sizes} bytes\n{out[-2000:]}")
        return [int.from_bytes(bytes.fromhex(h), log.order) for h in rec]

    names = [n for _, n in fields]
    ini = [one(r, f"after init {j}") for j, r in enumerate(log.init_states)]
    steps = [one(r, f"after step {k}") for k, r in enumerate(log.step_states)]
    res.state_fields = list(fields)
    res.raw_init_states = [dict(zip(names, r)) for r in ini]
    res.init_states = [{n: decode(v, c, nb) for n, v, c, nb in zip(names, r, types, sizes)} for r in ini]
    res.raw_states = {n: [r[i] for r in steps] for i, n in enumerate(names)}
    res.states = {n: [decode(v, types[i], sizes[i]) for v in res.raw_states[n]] for i, n in enumerate(names)}

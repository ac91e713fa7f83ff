"""Cortex-M0 cycle model from a QEMU single-step PC trace.

QEMU counts instructions, not cycles.  For cortex-m0 the PIL runner can run
the same ELF once more under ``-singlestep -d exec,nochain`` (one log line per
executed instruction), disassemble the ELF with objdump and price every
executed instruction with the Cortex-M0 TRM instruction timing table (ARM DDI
0432C, table 3-1; zero flash wait states, single-cycle multiplier as on the
nRF51):

    data processing, MOVS/ADDS/..., MULS, ADR, extend, REV     1
    ADD/MOV with PC as destination, BX, BLX, B (taken)          3
    B<cond> not taken                                          1
    BL                                                         4
    LDR*/STR* (any addressing mode)                            2
    LDM/STM/PUSH/POP  (N registers)                            1+N
    POP {...,PC}                                               3+N (N incl. PC)
    MRS/MSR                                                    4
    DMB/DSB/ISB                                                4

The window is from the first instruction of ``P_step`` through its return
instruction (callees such as __aeabi_fadd included), i.e. it excludes the
caller's BL (4 cycles) and argument marshalling.  The number of instructions
in the same window is returned too and cross-checks the icount measurement.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path
from typing import Dict, List, Tuple

_DIS = re.compile(r"^\s*([0-9a-f]+):\s+([a-z][a-z0-9.]*)\s*(.*)$")
_TRACE = re.compile(rb"\[[0-9a-f]+/([0-9a-f]+)/")

_WIDE = {"bl", "mrs", "msr", "dmb", "dsb", "isb"}   # 32-bit on ARMv6-M
_BRANCH_COND = {"beq", "bne", "bcs", "bhs", "bcc", "blo", "bmi", "bpl",
                "bvs", "bvc", "bhi", "bls", "bge", "blt", "bgt", "ble"}


def _nregs(ops: str) -> int:
    m = re.search(r"\{([^}]*)\}", ops)
    if not m:
        return 1
    n = 0
    for part in m.group(1).split(","):
        part = part.strip()
        if "-" in part:
            a, b = (int(x.strip()[1:]) for x in part.split("-"))
            n += b - a + 1
        elif part:
            n += 1
    return n


def disassemble(objdump: str, elf: Path) -> Dict[int, Tuple[str, str]]:
    out = subprocess.run([objdump, "-d", "--no-show-raw-insn", str(elf)],
                         capture_output=True, text=True, timeout=60).stdout
    ins = {}
    for line in out.splitlines():
        m = _DIS.match(line)
        if m:
            mn = m.group(2).split(".")[0]
            ins[int(m.group(1), 16)] = (mn, m.group(3).split("@")[0].strip())
    return ins


def cost(mn: str, ops: str, taken: bool) -> int:
    if mn in _BRANCH_COND:
        return 3 if taken else 1
    if mn == "b":
        return 3
    if mn == "bl":
        return 4
    if mn in ("bx", "blx"):
        return 3
    if mn.startswith(("ldm", "stm")) or mn in ("push", "pop"):
        n = _nregs(ops)
        return 1 + n + (2 if mn == "pop" and "pc" in ops else 0)
    if mn.startswith(("ldr", "str")):
        return 2
    if mn in ("mrs", "msr", "dmb", "dsb", "isb"):
        return 4
    if mn in ("add", "mov") and ops.split(",")[0].strip() == "pc":
        return 3
    return 1


def step_cycles(trace: Path, ins: Dict[int, Tuple[str, str]],
                step_addr: int) -> Tuple[List[int], List[int]]:
    """Per P_step call: (cycles, instructions) from a QEMU exec trace."""
    pcs = [int(m.group(1), 16) for m in _TRACE.finditer(trace.read_bytes())]
    cycles: List[int] = []
    counts: List[int] = []
    i, n = 0, len(pcs)
    while i < n:
        if pcs[i] != step_addr:
            i += 1
            continue
        ret = pcs[i - 1] + 4 if i > 0 else -1       # after the caller's BL
        cyc = cnt = 0
        while i < n and pcs[i] != ret:
            pc = pcs[i]
            mn, ops = ins.get(pc, ("?", ""))
            nxt = pcs[i + 1] if i + 1 < n else -1
            size = 4 if mn in _WIDE else 2
            cyc += cost(mn, ops, nxt != pc + size)
            cnt += 1
            i += 1
        cycles.append(cyc)
        counts.append(cnt)
    return cycles, counts

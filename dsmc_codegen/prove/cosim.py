"""Co-simulation of a generated Verilog module with Icarus Verilog: the HDL twin of
``prove.build``'s compiled C.

:class:`VerilogController` has the interface ``prove.verify`` compares through
(``run_traced``, ``state_fields``), so the Verilog takes the same path as the C: the same
vector sets, every output and every state register after init and after every step,
bit for bit against the kind's integer reference. A run writes the commands to a file
(``$readmemh``), the generated testbench (``render.verilog.render_testbench``) drives the
ports with the module's timing and prints the output and the state registers (read
hierarchically) after every command, and the cycles from start to done, which must be the
module's stated latency every step.

The testbench and the module are compiled once per distinct text (and memory depth),
cached by content under the build cache like the C (``DSMC_CODEGEN_CACHE`` or
``$TMPDIR/dsmc-codegen-$UID``).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from collections import deque
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import BuildError, DsmcError, VerificationError
from ..render.verilog import HdlModule, render_testbench
from .build import cache_root as build_cache_root, publish
from .build import compiler_summary

TOOLS = ("iverilog", "vvp")


def missing_tools() -> list[str]:
    return [t for t in TOOLS if shutil.which(t) is None]


def _cache_root() -> Path:
    path = build_cache_root() / "verilog"
    path.mkdir(parents=True, exist_ok=True)
    return path


def _depth(n: int) -> int:
    """The testbench's command memory: a power of two >= n, at least 2^10, so that a few
    depths (and compiles) serve every run."""
    return max(1 << 10, 1 << max(n - 1, 1).bit_length())


@dataclass
class VerilogController:
    """A generated module under Icarus Verilog, stepped like the compiled C."""

    module: HdlModule  # the plan's datapath: ports, state registers, latency
    source: str  # the text of P.v being proved (from memory or from disk)
    reset_state: dict  # the reference's state after init(0, 0): what rst must give

    @property
    def prefix(self) -> str:
        return self.module.name

    @property
    def state_fields(self) -> tuple[tuple[str, str], ...]:
        return tuple((f"reg signed [{r.width - 1}:0]", r.name) for r in self.module.state)

    x_dtype = np.int64
    u_dtype = np.int64

    def _simulator(self, depth: int) -> Path:
        tb = render_testbench(self.module, depth)
        key = hashlib.sha256("\0".join((self.source, tb, str(depth))).encode()).hexdigest()[:24]
        work = _cache_root() / key
        exe = work / "sim.vvp"
        missing = missing_tools()  # vvp runs even a cached build
        if missing:
            raise BuildError(f"cosim: {', '.join(missing)} not found; expected Icarus Verilog on PATH. hint: "
                             "apt-get install iverilog (Debian 12: Icarus Verilog 11)")
        if exe.is_file():
            return exe
        tmp = Path(tempfile.mkdtemp(prefix=key + ".", dir=_cache_root()))
        (tmp / f"{self.prefix}.v").write_text(self.source, encoding="utf-8")
        (tmp / "tb.v").write_text(tb, encoding="utf-8")
        proc = subprocess.run(["iverilog", "-g2005", "-Wall", "-o", "sim.vvp", f"{self.prefix}.v", "tb.v"], cwd=tmp,
                              capture_output=True, text=True)
        if proc.returncode != 0:
            shutil.rmtree(tmp, ignore_errors=True)
            said = proc.stderr + proc.stdout
            raise BuildError(f"cosim: iverilog cannot compile {self.prefix}.v (exit status {proc.returncode}): "
                             f"{compiler_summary(said, tmp)}", output=said)
        publish(tmp, work)
        return exe

    def run_traced_runs(self, runs) -> Iterator[tuple[np.ndarray, dict[str, np.ndarray]]]:
        """:meth:`run_traced` of each of ``runs`` (``(x_meas, x_ref, x0, u0)``), yielded in
        order, one simulator process per core at a time: a vector set's runs are independent,
        and Icarus steps one process on one core (the default set's 17 runs: 11 s in a row on a
        2-core machine). Only as many runs as cores go ahead of the one yielded, so a consumer
        that stops at the first difference (``verify.check_traced``: a mutant) does not pay for
        the rest. Each run's simulator is compiled here, in order, before its run is started, so
        that no two threads build the same one."""
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
        with ThreadPoolExecutor(max_workers=max(1, cores)) as pool:
            ahead: deque = deque()
            try:
                for run in runs:
                    self._simulator(_depth(len(run[0]) + 1))
                    ahead.append(pool.submit(self.run_traced, *run))
                    if len(ahead) >= cores:
                        yield ahead.popleft().result()
                while ahead:
                    yield ahead.popleft().result()
            finally:  # the consumer stopped early: the runs not started never start
                for future in ahead:
                    future.cancel()

    def run_traced(self, x_meas, x_ref, x0, u0) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """init(x0, u0), then one step per pair: the outputs, and every state register after
        init and after every step (n + 1 values each), as ``Controller.run_traced``."""
        W = self.module.word
        mask = (1 << W) - 1
        digits = W // 4

        def line(op: int, a: int, b: int) -> str:
            return f"{op:x}{int(a) & mask:0{digits}x}{int(b) & mask:0{digits}x}"

        lines = [line(0, x0, u0)] + [line(1, a, b) for a, b in zip(np.asarray(x_meas).tolist(),
                                                                    np.asarray(x_ref).tolist())]
        exe = self._simulator(_depth(len(lines)))
        with tempfile.TemporaryDirectory(prefix="dsmc-cosim-") as tmp:
            vec, out = Path(tmp, "vectors.hex"), Path(tmp, "out.txt")
            vec.write_text("\n".join(lines) + "\n", encoding="ascii")
            proc = subprocess.run(["vvp", "-n", str(exe), f"+vectors={vec}", f"+out={out}", f"+n={len(lines)}"],
                                  cwd=tmp, capture_output=True, text=True)
            if proc.returncode != 0 or not out.is_file():
                raise BuildError(f"cosim: vvp failed ({proc.returncode}): {(proc.stderr or proc.stdout).strip()[:200]}")
            rows = out.read_text(encoding="ascii").splitlines()
        if len(rows) != len(lines) + 1:
            raise VerificationError(f"cosim: {self.prefix}.v: the testbench answered {len(rows) - 1} of {len(lines)} "
                                    "commands; expected one line per command")
        names = [r.name for r in self.module.state]
        reset, first = rows[0].split(), rows[1].split()
        if reset[0] != "R" or first[0] != "I":
            raise VerificationError(f"cosim: {self.prefix}.v: unexpected testbench lines {rows[:2]!r}")
        after_rst = dict(zip(names, map(int, reset[1:])))
        if after_rst != {n: int(self.reset_state[n]) for n in names}:
            raise VerificationError(f"{self.prefix}.v: rst leaves the state {after_rst}; expected init(0, 0): "
                                    f"{self.reset_state}")
        states = {n: [int(v)] for n, v in zip(names, first[1:])}
        outs = []
        for k, row in enumerate(rows[2:]):
            f = row.split()
            cycles, busy, held = int(f[1]), int(f[2]), int(f[3])
            if cycles != self.module.latency or busy != 1 or held != 1:
                raise VerificationError(
                    f"{self.prefix}.v: step {k} took {cycles} cycles from start to done (busy and done low in "
                    f"cycle 1: {busy}, u held until done: {held}); expected the stated latency of "
                    f"{self.module.latency} cycles, 1, 1")
            outs.append(int(f[4]))
            for n, v in zip(names, f[5:]):
                states[n].append(int(v))
        return np.asarray(outs, dtype=np.int64), {n: np.asarray(v, dtype=np.int64) for n, v in states.items()}


def verilog_controller(files: dict[str, str], module: HdlModule, reference) -> VerilogController:
    """The module of ``files`` (``{filename: text}``; ``P.v`` must be among them); ``reference``:
    the kind's integer reference of the plan (its init(0, 0) is what rst must give)."""
    name = f"{module.name}.v"
    if name not in files:
        raise DsmcError(f"cosim: missing {name}; expected the files written by dsmc-codegen --backend verilog "
                        f"--prefix {module.name}")
    reference.init(0, 0)
    return VerilogController(module, files[name], reference.c_state())

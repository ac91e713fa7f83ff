"""Processor-in-the-loop (PIL) runner for simulated microcontrollers.

    from dsmc_codegen.prove.pil import run_on_target, TARGETS
    res = run_on_target("avr", c_dir, prefix="dsmc", x_type="int16_t",
                        u_type="int16_t", x0=0, u0=0, vectors=[(xm, xr), ...])
    res.outputs, res.cycles, res.count_kind, res.step_code_bytes, ...

With ``inits=[(k, x0, u0), ...]`` init is called again before step k; with
``state_fields=[(ctype, name), ...]`` the state after every init and step
comes back too (``res.init_states``, ``res.states``).

Targets: host, avr (simavr), cortex-m0 / cortex-m4 / cortex-m4f (QEMU),
rv32 (QEMU), stm8 (ucsim).  Toolchains: ``.ci/install-pil-toolchains``.
"""
from .runner import (PilError, PilResult, PilTimeout, Target, TARGETS,
                     available_targets, build, decode, encode, resolve,
                     run_on_target)

__all__ = ["PilError", "PilResult", "PilTimeout", "Target", "TARGETS",
           "available_targets", "build", "decode", "encode", "resolve",
           "run_on_target"]

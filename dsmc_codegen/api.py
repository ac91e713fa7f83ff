"""The Python API: what the CLI calls, for scripts, notebooks and firmware builds.

    import dsmc_codegen as dc
    files = dc.generate()                          # exactly what `dsmc-codegen` writes by default
    print(dc.prove(files).summary())               # the CLI's proof, in memory
    dc.write(files, "generated")                   # with the CLI's safety rules

    files = dc.generate(dc.Design(T=1e-3), format="q31", target="cortex-m4")
"""

from __future__ import annotations

import warnings
from pathlib import Path

from .cli.writer import write_files
from .controllers.generate import Generated, emit, plan
from .controllers.generate import generate as _generate
from .controllers.options import DEFAULT_FORMAT, Options
from .design.model import GAIN_PRESETS, PID_PRESETS, Design, Gains, Limits, PidGains, Plant, Scaling
from .errors import DsmcWarning
from .prove.verify import VerifyResult, prove, verify


def generate(design: Design | None = None, options: Options | None = None, **option_values) -> Generated:
    """Plan and render one controller, nothing written: a mapping ``{filename: text}``
    (with the plan it was rendered from, for :func:`prove`). ``design`` defaults to the
    paper's actuator and gains, ``options`` to the CLI's defaults; ``option_values``
    (``format``, ``controller``, ``prefix``, ``acc_bits``, ``rounding``, ``grouping``,
    ``target``, ``accept_inaccurate``) override fields of ``options``.

    Refuses, as the CLI does, a fixed-point design whose per-step bound is a sizeable part
    of the output range (the one-line :class:`DsmcError` "plausibility: ..."), unless
    ``accept_inaccurate=True``. Every warning the CLI would print (``Generated.warnings()``:
    the loop unstable on the sampled plant, ...) is issued as a :class:`DsmcWarning`
    (``warnings.warn``; ``warnings.simplefilter("error", DsmcWarning)`` makes them errors)."""
    options = options or Options()
    if option_values:
        options = options.replace(**option_values)
    gen = _generate(design or Design(), options)
    for line in gen.warnings() + gen.plausibility():
        warnings.warn(line, DsmcWarning, stacklevel=2)
    return gen


def write(files, out_dir: str | Path = ".", force: bool = False) -> list[Path]:
    """Write ``files`` (``{filename: text}``) into ``out_dir`` as the CLI does: checked
    first (nothing is written if any file may not be), each file replaced atomically, and
    no file that dsmc-codegen did not generate overwritten unless ``force``. A
    :class:`Generated` is held to its plausibility first (as :func:`generate` does: one
    made by the lower-level ``controllers.generate`` is not written past it either)."""
    if isinstance(files, Generated):
        files.plausibility()
    return write_files(out_dir, dict(files), force)


__all__ = ["DEFAULT_FORMAT", "GAIN_PRESETS", "PID_PRESETS", "Design", "DsmcWarning", "Gains", "Generated", "Limits",
           "Options",
           "PidGains", "Plant", "Scaling", "VerifyResult", "emit", "generate", "plan", "prove", "verify", "write"]

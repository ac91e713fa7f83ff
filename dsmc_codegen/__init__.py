"""dsmc-codegen: C code for the discrete-time sliding mode controller of Xu (IET CTA 2013).

The pipeline is the layout, and imports only run down it:
design -> fixed -> render -> controllers (plug-ins: dsmc, pid) -> prove -> sim -> cli;
this package's front door is the Python API (:mod:`dsmc_codegen.api`), re-exported here:

    import dsmc_codegen as dc
    files = dc.generate()              # {filename: text}: what `dsmc-codegen` writes by default
    dc.write(files, "generated")

``dsmc_codegen.verify`` proves a directory of generated files (docs/architecture.md).
"""

import sys as _sys
import types as _types

from .version import __version__
from .api import (DEFAULT_FORMAT, GAIN_PRESETS, PID_PRESETS, Design, DsmcWarning, Gains, Generated, Limits, Options,
                  PidGains, Plant, Scaling, VerifyResult, emit, generate, plan, write)
from .api import prove as _prove_function


class _CallableStage(_types.ModuleType):
    """``dsmc_codegen.prove`` is the prove stage (``dsmc_codegen.prove.formal.prove_formal``,
    ...) and, called, the API's ``prove(generated)``: one name for both, so neither shadows the
    other (the function alone made ``import dsmc_codegen.prove.formal`` fail)."""

    def __call__(self, *args, **kwargs):
        return _prove_function(*args, **kwargs)


prove = _sys.modules[__name__ + ".prove"]
prove.__class__ = _CallableStage

__all__ = ["__version__", "DEFAULT_FORMAT", "GAIN_PRESETS", "PID_PRESETS", "Design", "DsmcWarning", "Gains",
           "Generated", "Limits",
           "Options", "PidGains", "Plant", "Scaling", "VerifyResult", "emit", "generate", "plan", "prove", "write"]

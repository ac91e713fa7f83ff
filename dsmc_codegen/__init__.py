"""dsmc-codegen: C code for the discrete-time sliding mode controller of Xu (IET CTA 2013).

The pipeline is the layout, and imports only run down it:
design -> fixed -> render -> controllers (plug-ins: dsmc, pid) -> prove -> sim -> cli;
this package's front door is the Python API (:mod:`dsmc_codegen.api`), re-exported here:

    import dsmc_codegen as dc
    files = dc.generate()              # {filename: text}: what `dsmc-codegen` writes by default
    dc.write(files, "generated")

``dsmc_codegen.verify`` proves a directory of generated files (docs/architecture.md).
"""

from .version import __version__
from .api import (DEFAULT_FORMAT, GAIN_PRESETS, PID_PRESETS, Design, Gains, Generated, Limits, Options, PidGains,
                  Plant, Scaling, VerifyResult, emit, generate, plan, prove, write)

__all__ = ["__version__", "DEFAULT_FORMAT", "GAIN_PRESETS", "PID_PRESETS", "Design", "Gains", "Generated", "Limits",
           "Options", "PidGains", "Plant", "Scaling", "VerifyResult", "emit", "generate", "plan", "prove", "write"]

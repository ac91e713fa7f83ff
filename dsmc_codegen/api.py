"""The Python API: what the CLI calls, for scripts and notebooks.

    from dsmc_codegen.api import Design, Options, generate, prove
    gen = generate(Design(), Options("q15", target="avr"))
    print(prove(gen).summary())          # cffi, bit-exact against the integer reference
    gen.files                            # {filename: text}; write them where you like
"""

from __future__ import annotations

from .controllers.generate import Generated, emit, generate, plan
from .controllers.options import DEFAULT_FORMAT, Options
from .design.model import GAIN_PRESETS, PID_PRESETS, Design, Gains, Limits, PidGains, Plant, Scaling
from .prove.verify import VerifyResult, prove, verify

__all__ = ["DEFAULT_FORMAT", "GAIN_PRESETS", "PID_PRESETS", "Design", "Gains", "Generated", "Limits", "Options",
           "PidGains", "Plant", "Scaling", "VerifyResult", "emit", "generate", "plan", "prove", "verify"]

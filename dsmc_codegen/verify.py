"""``import dsmc_codegen.verify``: prove a directory of generated files in your own CI.

    import dsmc_codegen.verify as v
    print(v.verify("firmware/generated").summary())   # raises VerificationError at a bad step

The same function as :func:`dsmc_codegen.prove.verify.verify` (kept at this name because
users' test files import it from here; see examples/test_generated_controller.py).
"""

from __future__ import annotations

from .errors import VerificationError
from .prove.verify import VerifyResult, verify

__all__ = ["VerificationError", "VerifyResult", "verify"]

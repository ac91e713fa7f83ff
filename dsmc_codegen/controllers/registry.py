"""The controller kinds the tool knows, by their ``--controller`` name.

A new kind is a new package beside ``dsmc/`` and ``pid/`` with a ``kind.py`` that
subclasses :class:`~dsmc_codegen.controllers.base.ControllerKind`, and one line here.
"""

from __future__ import annotations

from ..errors import DsmcError
from .base import ALTERNATIVES, ControllerKind
from .dsmc.kind import DSMC
from .pid.kind import PID
from .zoh.kind import ZOH

KINDS: dict[str, ControllerKind] = {k.name: k for k in (DSMC, PID)}
# The laws of the sliding-mode controller (--law): the paper's (the DSMC kind) and the one
# designed on the exact sampled plant. The PID has one law.
LAWS: dict[str, ControllerKind] = {"paper": DSMC, "zoh": ZOH}
ALTERNATIVES["dsmc"] = (ZOH,)  # the paper's law, unstable at this T, names the ZOH law when it is stable there


def kind(name: str) -> ControllerKind:
    """The kind named ``name``, or the one-line error naming the valid ones."""
    if isinstance(name, str) and name in KINDS:
        return KINDS[name]
    raise DsmcError(f"--controller: unknown controller; got {name!r}; expected {' or '.join(KINDS)}")


def kind_of(controller: str, law: str) -> ControllerKind:
    """The kind of ``controller`` with ``law`` (``--law``), or the one-line error."""
    k = kind(controller)
    if not isinstance(law, str) or law not in LAWS:
        raise DsmcError(f"--law: unknown law; got {law!r}; expected {' or '.join(LAWS)}")
    if law == "paper":
        return k
    if k is not DSMC:
        raise DsmcError(f"--law: the {law} law is a law of the sliding-mode controller; got --law {law} with "
                        f"--controller {k.name}; expected --controller dsmc, or no --law")
    return LAWS[law]


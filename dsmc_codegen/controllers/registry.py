"""The controller kinds the tool knows, by their ``--controller`` name.

A new kind is a new package beside ``dsmc/`` and ``pid/`` with a ``kind.py`` that
subclasses :class:`~dsmc_codegen.controllers.base.ControllerKind`, and one line here.
"""

from __future__ import annotations

from ..errors import DsmcError
from .base import ControllerKind
from .dsmc.kind import DSMC
from .pid.kind import PID

KINDS: dict[str, ControllerKind] = {k.name: k for k in (DSMC, PID)}


def kind(name: str) -> ControllerKind:
    """The kind named ``name``, or the one-line error naming the valid ones."""
    if isinstance(name, str) and name in KINDS:
        return KINDS[name]
    raise DsmcError(f"--controller: unknown controller; got {name!r}; expected {' or '.join(KINDS)}")

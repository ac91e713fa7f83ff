"""The one small interface between a controller kind and the generic stages.

A kind (the DSMC, the PID baseline) owns everything that is particular to its law: the
float64 reference, the fixed-point plan with its integer-only reference, the templates,
the report and the summary lines, and the per-step bound of its float C. The generic
stages (``controllers.generate``, ``prove``, ``sim``, ``cli``) only ever call these
methods; none of them asks which kind it holds.

Options reach a kind already validated (``controllers.options.Options``); a kind says
which of the optional ones it takes in :attr:`ControllerKind.takes`, and the options
object refuses the others with the one-line error before any kind is called.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, Sequence

import numpy as np

from ..contract import CFunction
from ..design.model import Design
from ..design.profiles import TargetProfile


class Stepper(Protocol):
    """A reference in the C's calling convention (float64 in um and V, or integers in LSB)."""

    def init(self, x0, u0) -> None: ...

    def step(self, x_meas, x_ref): ...


class IntegerReference(Stepper, Protocol):
    def run(self, x_meas, x_ref, x0: int = 0, u0: int = 0) -> np.ndarray: ...


@dataclass(frozen=True)
class Request:
    """What a kind is asked to plan and render: the validated options, resolved to what
    a kind reads (the target as its profile)."""

    fmt: Any  # FloatFormat | FixedFormat
    prefix: str
    acc_bits: int | None
    rounding: str
    grouping: str | None
    target: TargetProfile | None


class ControllerKind:
    """Base of the plug-ins. A subclass sets the class attributes and overrides the methods."""

    name: str = ""  # the --controller value and the [output] controller key
    label: str = ""  # how the summary names it, e.g. "DSMC step"
    functions: Sequence[CFunction] = ()  # the C API with this kind's documentation
    takes: frozenset[str] = frozenset()  # the optional options it accepts: acc_bits, rounding, grouping, target
    groupings: tuple[str, ...] = ()  # the values --grouping may take, if it takes it
    refusal: dict[str, str] = {}  # why it refuses an option it does not take (shown in the error)

    # --- generation -------------------------------------------------------------------
    config_keys: dict = {}  # what the config line's [output] always says of this kind

    def plan(self, design: Design, req: Request):
        """The fixed-point plan (scaling, quantised constants, range proof) for a fixed
        format; None for a float one. Raises RepresentationError where it cannot prove one."""
        return self.plan_fixed(design, req) if req.fmt.is_fixed else None

    def render(self, design: Design, req: Request, plan, output: dict) -> dict[str, str]:
        """``{filename: text}``; ``output`` is the ``[output]`` section for the config line."""
        if plan is None:
            return self.render_float(design, req, output)
        return self.render_fixed(design, req, plan, output)

    def output(self, req: Request, plan) -> dict:
        """The ``[output]`` section the config line records: enough to plan again exactly."""
        out = {"format": req.fmt.name, "prefix": req.prefix, **self.config_keys}
        if plan is not None:
            out.update(self.plan_keys(plan))
        if req.target is not None:
            out["target"] = req.target.name
        return out

    # what a kind implements for the three above
    def plan_fixed(self, design: Design, req: Request):
        raise NotImplementedError

    def plan_keys(self, plan) -> dict:
        """The resolved fixed-point choices of a plan (accumulator, rounding, ...)."""
        raise NotImplementedError

    def render_float(self, design: Design, req: Request, output: dict) -> dict[str, str]:
        raise NotImplementedError

    def render_fixed(self, design: Design, req: Request, plan, output: dict) -> dict[str, str]:
        raise NotImplementedError

    def summary(self, design: Design, req: Request, plan, files: dict[str, str]) -> list[str]:
        """Lines for the CLI: the inputs, what they imply, and what the plan proved."""
        raise NotImplementedError

    # --- proof ------------------------------------------------------------------------
    def state_bounds(self, plan) -> dict[str, tuple[int, int]]:
        """The state invariant of a fixed-point plan: for every field of ``P_state_t``
        (C names, in struct order) the closed integer range it stays in after ``init``
        and after every ``step``, for every input. The range proof guarantees it."""
        raise NotImplementedError

    def integer_reference(self, plan) -> IntegerReference:
        """The bit-exact integer-only reference of the planned fixed-point step."""
        raise NotImplementedError

    def float_reference(self, design: Design, unit_roundoff: float, seen) -> tuple[np.ndarray, np.ndarray]:
        """(float64 reference outputs, per-step bound on |u_C - u_ref|) for a float C whose
        arithmetic has ``unit_roundoff`` and that was fed the vector set ``seen``."""
        raise NotImplementedError

    # --- simulation -------------------------------------------------------------------
    def float_model(self, design: Design) -> Stepper:
        """The float64 reference, stepped beside the compiled C in closed loop."""
        raise NotImplementedError

    def observer(self, design: Design):
        """An object with ``init(x0)`` and ``step(x_meas, x_ref)`` that recomputes internals
        the C keeps private (the DSMC's sliding function), or None."""
        return None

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
from ..design.model import Design, Limits
from ..design.profiles import TargetProfile
from ..design.stability import PAPER_LAW_HINT, LoopAnalysis, LoopStep, analyse


# Refused unless accepted (--accept-inaccurate, Options(accept_inaccurate=True)): a per-step bound
# above 2 % of u_max - u_min, for every kind. At 2 % of +-10 V one step's error alone (0.4 V) moves
# the paper's actuator by 0.4 V x 19.2 um/V = 7.7 um, 12 % of its 64 um full scale: not a
# controller. (The suggested 5 % would pass the 0.93 V of --T 1e-5 on q15's 32-bit programs, 4.7 %
# of the range.)
IMPLAUSIBLE_FRACTION = 0.02


def plausible(bound: float, design: Design) -> bool:
    """Whether a per-step bound ``bound`` (V) is small enough to write the files unforced."""
    return bound <= IMPLAUSIBLE_FRACTION * (design.limits.u_max - design.limits.u_min)


def implausible_line(program: str, bound: float, bound_lsb: float, design: Design, fix: str = "") -> str | None:
    """The one-line refusal of a program whose per-step bound is a sizeable part of the
    output range, or None when :func:`plausible`. ``fix``: a hint that comes first."""
    if plausible(bound, design):
        return None
    span = design.limits.u_max - design.limits.u_min
    return (f"plausibility: {program} has a per-step bound of {bound:.3g} V ({bound_lsb:.0f} output LSB), "
            f"{bound / span:.1%} of the output range u_max - u_min = {span:g} V; got that design; expected at most "
            f"{IMPLAUSIBLE_FRACTION:.0%}. hint: {fix}--accept-inaccurate to write it anyway")


# Filled by the registry: for a kind's name, the other laws of the same controller, whose
# ``way_forward`` a "stability:" warning of that kind names first (a plug-in never imports another).
ALTERNATIVES: dict[str, tuple["ControllerKind", ...]] = {}


def stability_hint(name: str, design: Design, default: str = PAPER_LAW_HINT) -> str:
    """The hint of kind ``name``'s stability warning: the first alternative law that is stable
    at ``design``, with what it measured there, then ``default``."""
    for other in ALTERNATIVES.get(name, ()):
        better = other.way_forward(design)
        if better:
            return f"{better}; or {default}"
    return default


class Stepper(Protocol):
    """A reference in the C's calling convention (float64 in um and V, or integers in LSB)."""

    def init(self, x0, u0) -> None: ...

    def step(self, x_meas, x_ref): ...


class IntegerReference(Stepper, Protocol):
    def run(self, x_meas, x_ref, x0: int = 0, u0: int = 0) -> np.ndarray: ...

    def c_state(self) -> dict:
        """The state as the C's ``P_state_t`` holds it: ``{C field name: value}``."""
        ...

    def over_lanes(self) -> "IntegerReference":
        """The same reference over ``fixed.lanes.Lanes``: ``init``, ``step`` and ``c_state``
        take and give int64 arrays, one element per independent run."""
        ...


def run_traced(ref, x_meas, x_ref, x0, u0) -> tuple[list, dict[str, list]]:
    """init(x0, u0) and one step per pair of a reference with ``c_state()``: every output,
    and the state after init and after every step (n + 1 values per field), as the C
    batch ``P_batch_state`` records them."""
    ref.init(x0, u0)
    first = ref.c_state()
    states = {k: [v] for k, v in first.items()}
    out = []
    for a, b in zip(x_meas, x_ref):
        out.append(ref.step(a, b))
        for k, v in ref.c_state().items():
            states[k].append(v)
    return out, states


def run_traced_runs(ref, runs) -> list[tuple[list, dict[str, list]]]:
    """:func:`run_traced` for each of ``runs`` (``(x_meas, x_ref, x0, u0)`` in words), the
    same lists; a reference with ``over_lanes`` steps every run at once, one lane each (a
    run that ends early goes on with zero inputs, which any word allows, and its lane is
    cut there), and its primitives' preconditions are checked on the whole trace."""
    runs = list(runs)
    if not hasattr(ref, "over_lanes") or len(runs) < 2:
        return [run_traced(ref, np.asarray(xm).tolist(), np.asarray(xr).tolist(), x0, u0) for xm, xr, x0, u0 in runs]
    lanes = ref.over_lanes()
    n = max(len(xm) for xm, _, _, _ in runs)
    xm_all, xr_all = np.zeros((n, len(runs)), np.int64), np.zeros((n, len(runs)), np.int64)
    for j, (xm, xr, _, _) in enumerate(runs):
        xm_all[:len(xm), j], xr_all[:len(xr), j] = xm, xr
    x0s = np.array([int(x0) for _, _, x0, _ in runs], np.int64)
    u0s = np.array([int(u0) for _, _, _, u0 in runs], np.int64)
    out, rows = run_traced(lanes, xm_all, xr_all, x0s, u0s)  # one step of every lane per row
    lanes.ops.check()

    def table(values: list) -> np.ndarray:  # (steps, runs); a value that is a constant in every lane, broadcast
        shape = (len(runs),)
        return np.concatenate([v if np.shape(v) == shape else np.broadcast_to(v, shape) for v in values]
                              ).reshape(len(values), len(runs))

    out_all = table(out) if out else np.zeros((0, len(runs)), np.int64)
    states = {k: table(v) for k, v in rows.items()}
    return [(out_all[:len(xm), j].tolist(), {k: v[:len(xm) + 1, j].tolist() for k, v in states.items()})
            for j, (xm, _, _, _) in enumerate(runs)]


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
    backend: str = "c"  # "c", or "verilog" (fixed point only: the plan's step as an HDL module)


class ControllerKind:
    """Base of the plug-ins. A subclass sets the class attributes and overrides the methods."""

    name: str = ""  # the --controller value and the [output] controller key
    default_prefix: str | None = None  # the prefix when none is given (None: the name)
    label: str = ""  # how the summary names it, e.g. "DSMC step"
    functions: Sequence[CFunction] = ()  # the C API with this kind's documentation
    takes: frozenset[str] = frozenset()  # the optional options it accepts: acc_bits, rounding, grouping, target
    groupings: tuple[str, ...] = ()  # the values --grouping may take, if it takes it
    refusal: dict[str, str] = {}  # why it refuses an option it does not take (shown in the error)
    backends: tuple[str, ...] = ("c",)  # the --backend values it renders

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
        if req.backend == "verilog":
            return self.render_verilog(design, req, plan, output)
        return self.render_fixed(design, req, plan, output)

    def output(self, req: Request, plan) -> dict:
        """The ``[output]`` section the config line records: enough to plan again exactly."""
        out = {"format": req.fmt.name, "prefix": req.prefix, **self.config_keys}
        if req.backend != "c":  # the C's config line stays as it was
            out["backend"] = req.backend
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

    def render_verilog(self, design: Design, req: Request, plan, output: dict) -> dict[str, str]:
        """``{P.v, reports}``: the fixed-point plan's step as one Verilog module (a kind that
        lists "verilog" in :attr:`backends`)."""
        raise NotImplementedError

    def hdl_module(self, design: Design, plan, prefix: str):
        """The ``render.verilog.HdlModule`` that ``render_verilog`` renders: what the
        co-simulation reads (ports, state registers, latency)."""
        raise NotImplementedError

    def summary(self, design: Design, req: Request, plan, files: dict[str, str]) -> list[str]:
        """Lines for the CLI: the inputs, what they imply, and what the plan proved."""
        raise NotImplementedError

    # --- proof ------------------------------------------------------------------------
    def state_bounds(self, plan) -> dict[str, tuple[int, int]]:
        """The state invariant of a fixed-point plan: for every field of ``P_state_t``
        (C names, in the kind's order; the header holds them by size) the closed integer
        range it stays in after ``init`` and after every ``step``, for every input. The
        range proof guarantees it."""
        raise NotImplementedError

    def integer_reference(self, plan) -> IntegerReference:
        """The bit-exact integer-only reference of the planned fixed-point step."""
        raise NotImplementedError

    def probes(self, design: Design, fmt, plan) -> list:
        """Runs ``(x0, u0, [(x_meas, x_ref), ...])`` (um, V) that make a constant visible
        which ordinary vectors cannot see (a term far below the output's resolution, a
        threshold that is only crossed exactly); each run starts with its own init."""
        return []

    def float_emulation(self, design: Design, bits: int):
        """The float C step operation by operation in IEEE binary``bits`` (``init``, ``step``,
        ``c_state``): where the target's float rounds correctly, bit for bit the C."""
        raise NotImplementedError

    def law_check(self, design: Design, unit_roundoff: float, x_meas, x_ref, before: dict
                  ) -> tuple[np.ndarray, np.ndarray]:
        """(outputs of the float64 law started from each state ``before[field][k]``, the
        bound on |u - u_law| for that one step) for a float step with ``unit_roundoff``."""
        raise NotImplementedError

    # --- simulation -------------------------------------------------------------------
    def float_model(self, design: Design) -> Stepper:
        """The float64 reference, stepped beside the compiled C in closed loop."""
        raise NotImplementedError

    def observer(self, design: Design):
        """An object with ``init(x0)`` and ``step(x_meas, x_ref)`` that recomputes internals
        the C keeps private (the DSMC's sliding function), or None."""
        return None

    # --- the loop on the real plant --------------------------------------------------------
    def loop_law(self, design: Design) -> tuple[LoopStep, int, float]:
        """The float64 law as a map (state vector, x_meas) -> (u, next state vector) at
        xd = 0 with the output limits opened (``open_limits``), its state size, and a
        perturbation size inside the region where the law is linear (the DSMC's boundary
        layer): what ``design.stability`` linearises the loop from."""
        raise NotImplementedError

    def closed_loop(self, design: Design) -> LoopAnalysis:
        """The loop linearised on model (5) and on the exact ZOH model of (2), and a set-point
        step through the output limits on the ZOH model with :meth:`float_model`."""
        law, n, scale = self.loop_law(design)
        return analyse(design, law, n, scale, self.float_model(design))


    def warnings(self, design: Design, req: Request, plan, files: dict[str, str]) -> list[str]:
        """One line per warning (``generate`` prints them on stderr and writes the files): here
        the loop unstable, or chattering at the limits, on the ZOH model."""
        w = self.closed_loop(design).warning(f"the {self.name.upper()} with these gains",
                                             hint=lambda: stability_hint(self.name, design))
        return [w] if w else []

    def way_forward(self, design: Design) -> str | None:
        """What this kind measures at ``design`` when another law of the same controller warns
        that its loop is unstable (the hint of that warning), or None when it has nothing better."""
        return None

    def implausible(self, design: Design, plan) -> str | None:
        """The one-line refusal of a plan whose error is a sizeable part of the output range
        (:func:`implausible_line`; ``Generated.plausibility`` refuses it unless accepted), or None."""
        return None


def open_limits(design: Design) -> Design:
    """The design with output limits no linearisation perturbation can reach."""
    return design.with_(limits=Limits(-1e12, 1e12))

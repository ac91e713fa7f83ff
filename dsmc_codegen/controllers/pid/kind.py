"""The PID baseline of eq. (31) as a controller kind (``--controller pid``)."""

from __future__ import annotations

import numpy as np

from ...design.model import Design
from ..base import ControllerKind, Request
from .bound import pid_float_error_bound, run_pid_traced
from .fixed import PidFixedPlan, PidFixedReference, plan_pid_fixed, plan_summary_lines
from .reference import PidReference
from .render import FUNCTIONS_PID, pid_derived_summary, pid_design_summary, render_fixed, render_float, target_lines


class Pid(ControllerKind):
    name = "pid"
    label = "PID step (eq. 31)"
    functions = FUNCTIONS_PID
    takes = frozenset({"acc_bits", "rounding", "target"})
    refusal = {"grouping": "the PID has one grouping"}
    config_keys = {"controller": "pid"}  # the DSMC, the default, says nothing (its files predate the PID)

    def plan_fixed(self, design: Design, req: Request) -> PidFixedPlan:
        return plan_pid_fixed(design, req.fmt, acc_bits=req.acc_bits, rounding=req.rounding)

    def plan_keys(self, plan: PidFixedPlan) -> dict:
        return {"acc": plan.acc_bits, "rounding": plan.rounding}

    def render_float(self, design: Design, req: Request, output: dict) -> dict[str, str]:
        return render_float(design, req.fmt, req.prefix, output, req.target)

    def render_fixed(self, design: Design, req: Request, plan: PidFixedPlan, output: dict) -> dict[str, str]:
        return render_fixed(design, plan, req.prefix, output, req.target)

    def summary(self, design: Design, req: Request, plan: PidFixedPlan | None, files: dict[str, str]) -> list[str]:
        lines = pid_design_summary(design) + pid_derived_summary(design)
        if plan is not None:
            lines += plan_summary_lines(plan)
        return lines + target_lines(req.target, req.fmt.name, plan.acc_bits if plan else None)

    def state_bounds(self, plan: PidFixedPlan) -> dict[str, tuple[int, int]]:
        return {"xd_prev": (plan.fmt.min_int, plan.fmt.max_int), "e_prev": (-plan.dbound, plan.dbound),
                "integral": (-plan.s_max, plan.s_max)}

    def integer_reference(self, plan: PidFixedPlan) -> PidFixedReference:
        return PidFixedReference(plan)

    def float_reference(self, design: Design, unit_roundoff: float, seen) -> tuple[np.ndarray, np.ndarray]:
        tr = run_pid_traced(design, seen.x_meas, seen.x_ref, seen.x0, seen.u0)
        return np.asarray(tr.u), pid_float_error_bound(design, unit_roundoff, seen, tr)

    def float_model(self, design: Design) -> PidReference:
        return PidReference(design)


PID = Pid()

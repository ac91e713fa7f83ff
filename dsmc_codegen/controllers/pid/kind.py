"""The PID baseline of eq. (31) as a controller kind (``--controller pid``)."""

from __future__ import annotations

import numpy as np

from ...design.model import Design
from ..base import ControllerKind, Request, implausible_line, open_limits
from .bound import law_check
from .emulate import PidFloatEmulation
from .probes import threshold_probes
from .fixed import PidFixedPlan, PidFixedReference, plan_pid_fixed, plan_summary_lines, step_error_bound
from .reference import PidReference, PidState
from .verilog import hdl_module, render_verilog
from .render import FUNCTIONS_PID, pid_derived_summary, pid_design_summary, render_fixed, render_float, target_lines


class Pid(ControllerKind):
    name = "pid"
    label = "PID step (eq. 31)"
    functions = FUNCTIONS_PID
    takes = frozenset({"acc_bits", "rounding", "target"})
    refusal = {"grouping": "the PID has one grouping"}
    backends = ("c", "verilog")
    config_keys = {"controller": "pid"}  # the DSMC, the default, says nothing (its files predate the PID)

    def plan_fixed(self, design: Design, req: Request) -> PidFixedPlan:
        return plan_pid_fixed(design, req.fmt, acc_bits=req.acc_bits, rounding=req.rounding)

    def implausible(self, design: Design, plan: PidFixedPlan | None) -> str | None:
        if plan is None:
            return None
        b = step_error_bound(plan)
        return implausible_line(f"the PID in {plan.fmt.name}/acc{plan.acc_bits}", b, b / plan.u_lsb, design)

    def plan_keys(self, plan: PidFixedPlan) -> dict:
        return {"acc": plan.acc_bits, "rounding": plan.rounding}

    def render_float(self, design: Design, req: Request, output: dict) -> dict[str, str]:
        return render_float(design, req.fmt, req.prefix, output, req.target)

    def render_fixed(self, design: Design, req: Request, plan: PidFixedPlan, output: dict) -> dict[str, str]:
        return render_fixed(design, plan, req.prefix, output, req.target, self.state_bounds(plan))

    def render_verilog(self, design: Design, req: Request, plan: PidFixedPlan, output: dict) -> dict[str, str]:
        return render_verilog(design, plan, req.prefix, output)

    def hdl_module(self, design: Design, plan: PidFixedPlan, prefix: str):
        return hdl_module(plan, prefix)

    def summary(self, design: Design, req: Request, plan: PidFixedPlan | None, files: dict[str, str]) -> list[str]:
        lines = pid_design_summary(design) + pid_derived_summary(design)
        if plan is not None:
            lines += plan_summary_lines(plan)
        return (lines + target_lines(req.target, req.fmt.name, plan.acc_bits if plan else None)
                + self.closed_loop(design).lines())

    def state_bounds(self, plan: PidFixedPlan) -> dict[str, tuple[int, int]]:
        return {"xd_prev": (plan.fmt.min_int, plan.fmt.max_int), "e_prev": (-plan.dbound, plan.dbound),
                "integral": (-plan.s_max, plan.s_max)}

    def integer_reference(self, plan: PidFixedPlan) -> PidFixedReference:
        return PidFixedReference(plan)

    def probes(self, design: Design, fmt, plan: PidFixedPlan | None) -> list:
        if plan is None:
            return []
        x, u = plan.x_lsb, plan.u_lsb  # words to um and V: exact, and back again by the I/O rule
        return [(x0 * x, u0 * u, [(a * x, b * x) for a, b in steps]) for x0, u0, steps in threshold_probes(plan)]

    def float_emulation(self, design: Design, bits: int) -> PidFloatEmulation:
        return PidFloatEmulation(design, bits)

    def law_check(self, design: Design, unit_roundoff: float, x_meas, x_ref, before: dict):
        return law_check(design, unit_roundoff, x_meas, x_ref, before)

    def float_model(self, design: Design) -> PidReference:
        return PidReference(design)

    def loop_law(self, design: Design):
        ref = PidReference(open_limits(design))

        def law(z, x_meas):  # the state [integral, e_prev] at xd = 0
            ref.state = PidState(integral=z[0], e_prev=z[1], xd_prev=0.0, u_prev=0.0)
            u = ref.step(x_meas, 0.0)
            return u, np.array([ref.state.integral, ref.state.e_prev])

        return law, 2, 1e-6 * design.scaling.x_fullscale  # linear everywhere once the limits are open


PID = Pid()

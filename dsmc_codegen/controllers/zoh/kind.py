"""The ZOH-aware sliding-mode law as a controller kind (``--law zoh``): the paper's
structure designed on the exact sampled plant, with the gain rule of ``law.py``."""

from __future__ import annotations

from ...design.model import Design
from ...design.stability import SETTLE_BAND
from ...errors import DsmcError
from ..base import ControllerKind, Request, implausible_line
from .bound import law_check
from .emulate import ZohFloatEmulation
from .law import ZohLawReference, gain_rule
from .loop import closed_loop, corner_line, corners_worst, loop_law
from .fixed import (ZohFixedPlan, ZohFixedReference, plan_summary_lines, plan_zoh_fixed, state_bounds,
                    step_error_bound)
from .probes import fixed_probes, float_probes
from .verilog import hdl_module, render_verilog
from .render import FUNCTIONS_ZOH, derived_summary, design_summary, render_fixed, render_float, target_lines


class Zoh(ControllerKind):
    name = "zoh"
    label = "ZOH-law step"
    default_prefix = "dsmc"  # the paper's law's files and symbols: firmware does not change with the law
    functions = FUNCTIONS_ZOH
    takes = frozenset({"acc_bits", "rounding", "target"})
    refusal = {"grouping": "the ZOH law has one grouping"}
    backends = ("c", "verilog")
    config_keys = {"law": "zoh"}

    def plan(self, design: Design, req: Request):
        gain_rule(design)  # a plant the rule cannot design for is refused before anything else
        return super().plan(design, req)

    def plan_fixed(self, design: Design, req: Request) -> ZohFixedPlan:
        return plan_zoh_fixed(design, req.fmt, rounding=req.rounding, acc_bits=req.acc_bits,
                              hdl=req.backend == "verilog")

    def plan_keys(self, plan: ZohFixedPlan) -> dict:
        return {"acc": plan.acc_bits, "rounding": plan.rounding}

    def render_fixed(self, design: Design, req: Request, plan: ZohFixedPlan, output: dict) -> dict[str, str]:
        return render_fixed(design, plan, req.prefix, output, req.target, self.state_bounds(plan),
                            self.warnings(design, req, None, {}))

    def render_verilog(self, design: Design, req: Request, plan: ZohFixedPlan, output: dict) -> dict[str, str]:
        return render_verilog(design, plan, req.prefix, output)

    def hdl_module(self, design: Design, plan: ZohFixedPlan, prefix: str):
        return hdl_module(plan, prefix)

    def state_bounds(self, plan: ZohFixedPlan) -> dict[str, tuple[int, int]]:
        return state_bounds(plan)

    def integer_reference(self, plan: ZohFixedPlan) -> ZohFixedReference:
        return ZohFixedReference(plan)

    def implausible(self, design: Design, plan: ZohFixedPlan | None) -> str | None:
        if plan is None:
            return None
        b = step_error_bound(plan)
        return implausible_line(f"the ZOH law in {plan.fmt.name}/acc{plan.acc_bits}", b, b / plan.u_lsb, design)

    def render_float(self, design: Design, req: Request, output: dict) -> dict[str, str]:
        return render_float(design, req.fmt, req.prefix, output, req.target)

    def summary(self, design: Design, req: Request, plan, files: dict[str, str]) -> list[str]:
        fixed = plan_summary_lines(plan) if plan is not None else []
        return (design_summary(design) + derived_summary(design) + fixed + target_lines(req.target, req.fmt.name)
                + self.closed_loop(design).lines() + [corner_line(design)])

    def probes(self, design: Design, fmt, plan) -> list:
        if fmt.is_fixed:
            return [(x0 * plan.x_lsb, u0 * plan.u_lsb, [(a * plan.x_lsb, b * plan.x_lsb) for a, b in steps])
                    for x0, u0, steps in fixed_probes(plan)]
        return list(float_probes(design, fmt.bits))

    def float_emulation(self, design: Design, bits: int) -> ZohFloatEmulation:
        return ZohFloatEmulation(design, bits)

    def law_check(self, design: Design, unit_roundoff: float, x_meas, x_ref, before: dict):
        return law_check(design, unit_roundoff, x_meas, x_ref, before)

    def float_model(self, design: Design) -> ZohLawReference:
        return ZohLawReference(design)

    def loop_law(self, design: Design):
        return loop_law(design)

    def closed_loop(self, design: Design):
        return closed_loop(design)

    def warnings(self, design: Design, req: Request, plan, files: dict[str, str]) -> list[str]:
        w = self.closed_loop(design).warning("the ZOH law with its derived gains", hint=(
            "lower --bandwidth, or check the model: the rule places the poles on the ZOH model of the given b, k, d"))
        return [w] if w else []

    def way_forward(self, design: Design) -> str | None:
        try:
            loop = self.closed_loop(design)
        except DsmcError:  # a plant the rule cannot design for (no spring): nothing to offer
            return None
        if loop.unstable or loop.chatters:
            return None
        worst, _ = corners_worst(design)
        s = loop.step
        settles = (f"within {SETTLE_BAND:.0%} from {s.settling_s * 1e3:.3g} ms" if s.settling_s is not None
                   else "not settled in the run")
        return (f"--law zoh (the same C API, its gains derived from the model) is stable here: |z|max "
                f"{loop.zoh.radius:.3f} on the ZOH model, {worst:.3f} at the worst of the 8 corners k +-20 %, "
                f"d +-20 %, b +-50 %; a {s.step_um:.3g} um step overshoots {s.overshoot_pct:.1f} % and is {settles}")


ZOH = Zoh()

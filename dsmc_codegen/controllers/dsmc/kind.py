"""The DSMC of Xu (2013) as a controller kind: the one object the generic stages call."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

from ...contract import FUNCTIONS
from ...design.discretise import eps_max
from ...design.model import Design
from ..base import ControllerKind, Request
from .bound import law_check
from .emulate import DsmcFloatEmulation
from .probes import float_probes
from .integer import FixedReference
from .plan import ALL_GROUPINGS, FixedPlan, plan_fixed
from .loop import closed_loop, loop_law
from .reference import DsmcReference
from .verilog import hdl_module, render_verilog
from .render import derived_summary, design_summary, render_fixed, render_float, target_lines
from .report import implausible, report_summary_lines


@dataclass
class SlidingObserver:
    """The sliding function recomputed from the inputs the C saw (the C keeps s internal):
    s = lambda_p e + lambda_i eps with e = x_meas - xd_prev (docs/law.md section 3), in um,
    eps held at +-eps_max as every format holds it (``discretise.eps_max``)."""

    lambda_p: float
    lambda_i: float
    eps_max: float = math.inf
    s: float = 0.0
    eps: float = 0.0
    xd_prev: float = 0.0

    def init(self, x0: float) -> None:
        self.s, self.eps, self.xd_prev = 0.0, 0.0, x0

    def step(self, x_meas: float, x_ref: float) -> None:
        e = x_meas - self.xd_prev
        self.eps = min(max(self.eps + e, -self.eps_max), self.eps_max)
        self.s = self.lambda_p * e + self.lambda_i * self.eps
        self.xd_prev = x_ref


class Dsmc(ControllerKind):
    name = "dsmc"
    label = "DSMC step"
    functions = FUNCTIONS
    takes = frozenset({"acc_bits", "rounding", "grouping", "target"})
    groupings = ALL_GROUPINGS
    backends = ("c", "verilog")

    def plan_fixed(self, design: Design, req: Request) -> FixedPlan:
        return plan_fixed(design, req.fmt, acc_bits=req.acc_bits, rounding=req.rounding, grouping=req.grouping,
                          hdl=req.backend == "verilog")

    def plan_keys(self, plan: FixedPlan) -> dict:
        return {"acc": plan.acc_bits, "rounding": plan.rounding, "grouping": plan.grouping}

    def render_float(self, design: Design, req: Request, output: dict) -> dict[str, str]:
        return render_float(design, req.fmt, req.prefix, output, req.target)

    def render_fixed(self, design: Design, req: Request, plan: FixedPlan, output: dict) -> dict[str, str]:
        return render_fixed(design, plan, req.prefix, output, req.target, self.state_bounds(plan))

    def render_verilog(self, design: Design, req: Request, plan: FixedPlan, output: dict) -> dict[str, str]:
        return render_verilog(design, plan, req.prefix, output)

    def hdl_module(self, design: Design, plan: FixedPlan, prefix: str):
        return hdl_module(plan, prefix)

    def summary(self, design: Design, req: Request, plan: FixedPlan | None, files: dict[str, str]) -> list[str]:
        if plan is None:
            extra = target_lines(req.target, req.fmt.name) + self.closed_loop(design).lines()
        else:
            r = self._report(req, files)  # the report already holds the loop's analysis
            extra = report_summary_lines(plan, r=r) + r["stability"]["lines"]
        return design_summary(design) + derived_summary(design) + extra

    @staticmethod
    def _report(req: Request, files: dict[str, str]) -> dict:
        return json.loads(files[f"{req.prefix}_report.json"])

    def warnings(self, design: Design, req: Request, plan, files: dict[str, str]) -> list[str]:
        if plan is None:
            return super().warnings(design, req, plan, files)
        return self._report(req, files)["warnings"]  # the report's own top block

    def implausible(self, design: Design, plan) -> str | None:
        return implausible(plan) if plan is not None else None

    def state_bounds(self, plan: FixedPlan) -> dict[str, tuple[int, int]]:
        x = (plan.fmt.min_int, plan.fmt.max_int)
        eps = (("eps_i", plan.eps_i_bound) if plan.layout == "signals" else ("eps", plan.eps_bound))
        return {"x2": x, "x3": x, "xd_prev": x, "u_prev": (plan.u_min_acc, plan.u_max_acc),
                eps[0]: (-eps[1], eps[1]), **({"u_frac": (0, (1 << plan.wide_shift) - 1)} if plan.wide else {})}

    def integer_reference(self, plan: FixedPlan) -> FixedReference:
        return FixedReference(plan)

    def probes(self, design: Design, fmt, plan) -> list:
        return [] if fmt.is_fixed else float_probes(design, fmt.bits)

    def float_emulation(self, design: Design, bits: int) -> DsmcFloatEmulation:
        return DsmcFloatEmulation(design, bits)

    def law_check(self, design: Design, unit_roundoff: float, x_meas, x_ref, before: dict):
        return law_check(design, unit_roundoff, x_meas, x_ref, before)

    def float_model(self, design: Design) -> DsmcReference:
        return DsmcReference(design)

    def observer(self, design: Design) -> SlidingObserver:
        return SlidingObserver(design.gains.lambda_p, design.gains.lambda_i, eps_max(design))

    def loop_law(self, design: Design):
        return loop_law(design)

    def closed_loop(self, design: Design):
        return closed_loop(design)  # the same analysis the report shows


DSMC = Dsmc()

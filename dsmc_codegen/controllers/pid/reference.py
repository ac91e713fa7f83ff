"""Float64 PID baseline of eq. (31), in the same call convention as the DSMC.

Eq. (31):  u_k = Kp e_k + Ki sum_{j=0..k} e_j + Kd (e_k - e_k-1),  e = xd - x
(the opposite sign of the DSMC's e = x - xd).

Gain convention (the paper does not say whether Ki and Kd include T). Chosen default,
``PidConvention.KI_T``: Ki is a continuous integral gain in 1/s (V/(um s)), applied as
Ki T sum(e); Kd multiplies the per-sample difference e_k - e_k-1 as printed (V/um). The
alternatives, for showing the comparison:

* ``PidConvention.PER_SAMPLE``: eq. (31) literally, Ki sum(e) and Kd (e_k - e_k-1);
* ``PidConvention.CONTINUOUS``: Ki T sum(e) and (Kd / T)(e_k - e_k-1), i.e. both as
  continuous-time gains (the reading in model.PidGains' docstring).

Timing. ``step(x_meas, x_ref)``: x_meas is the newest measurement x(t_j) (the DSMC's
x_k-1), x_ref the target one sample ahead xd(t_{j+1}) (the DSMC's xd_k). Default
``error_timing="aligned"``: e = xd(t_j) - x(t_j), the error of the newest measurement
against the reference of the same instant -- the error the DSMC puts in its sliding
function (e_k-1 = x_k-1 - xd_k-1); x_ref is stored for the next call. This is what
eq. (31) means on hardware that samples x_k and outputs u_k at the same instant, and it
gives both controllers the same information except the DSMC's feed-forward of xd_k.
``error_timing="lookahead"`` uses e = x_ref - x_meas instead (a one-sample lead).

Output clamp to [u_min, u_max] (design.limits). Anti-windup by conditional integration:
the sum does not take the new error e when the output computed *without* it,
Kp e + Kd' de + Ki' sum, is already at or beyond a limit and e pushes further that way
(Ki' >= 0); otherwise it takes e. The output is then clamped. (Testing the output *with*
e instead would freeze the sum whenever one sample's Ki' e alone crosses the range,
which with the per-sample convention's large Ki' stalls the loop off target.)

``init(x0, u0)``: e_prev = 0, xd_prev = x0, and the integral preset so that the output is
u0 at zero error (bumpless start; no preset possible when the integral gain is 0); u_prev
is u0 clamped into the limits. A non-finite x0 or u0 is taken as 0.

Non-finite inputs (the generated float C does the same): a step whose x_ref or unclamped
u is not finite leaves the state as it was and returns u_prev, the last output.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from ...errors import DsmcError
from ...design.model import Design, PidGains


class PidConvention(str, enum.Enum):
    KI_T = "ki_T"  # Ki*T*sum(e), Kd*(e_k - e_k-1)      (default)
    PER_SAMPLE = "per_sample"  # Ki*sum(e), Kd*(e_k - e_k-1)   (eq. 31 as printed)
    CONTINUOUS = "continuous"  # Ki*T*sum(e), Kd/T*(e_k - e_k-1)


@dataclass
class PidState:
    integral: float  # sum of e (um) -- multiplied by the per-sample integral gain
    e_prev: float
    xd_prev: float
    u_prev: float


class PidReference:
    """The PID of eq. (31) in float64, ``init(x0, u0)`` / ``step(x_meas, x_ref) -> u``."""

    def __init__(self, design: Design, gains: PidGains | None = None,
                 convention: PidConvention | str = PidConvention.KI_T, error_timing: str = "aligned"):
        self.design = design
        self.gains = gains or design.pid
        try:
            self.convention = PidConvention(convention)
        except ValueError:
            raise DsmcError(f"pid.convention: unknown; got {convention!r}; expected one of "
                            f"{', '.join(c.value for c in PidConvention)}") from None
        if error_timing not in ("aligned", "lookahead"):
            raise DsmcError(f"pid.error_timing: unknown; got {error_timing!r}; expected 'aligned' or 'lookahead'")
        self.error_timing = error_timing
        T = design.T
        g = self.gains
        self.kp = g.kp
        self.ki_s = g.ki if self.convention is PidConvention.PER_SAMPLE else g.ki * T  # per-sample integral gain
        self.kd_s = g.kd / T if self.convention is PidConvention.CONTINUOUS else g.kd  # per-sample derivative gain
        self.state = PidState(0.0, 0.0, 0.0, 0.0)

    def init(self, x0: float, u0: float) -> None:
        x0, u0 = (float(v) if math.isfinite(v) else 0.0 for v in (x0, u0))
        integral = u0 / self.ki_s if self.ki_s != 0.0 else 0.0
        lim = self.design.limits
        self.state = PidState(integral=integral, e_prev=0.0, xd_prev=x0, u_prev=min(max(u0, lim.u_min), lim.u_max))

    def step(self, x_meas: float, x_ref: float) -> float:
        st = self.state
        xd = st.xd_prev if self.error_timing == "aligned" else float(x_ref)
        e = xd - float(x_meas)  # eq. (31): e = xd - x
        lim = self.design.limits
        pd = self.kp * e + self.kd_s * (e - st.e_prev)
        u_held = pd + self.ki_s * st.integral  # the output if the integral does not take e
        if (u_held >= lim.u_max and e > 0.0) or (u_held <= lim.u_min and e < 0.0):
            integral = st.integral  # conditional integration: already at the limit, e pushes further
        else:
            integral = st.integral + e
        u = pd + self.ki_s * integral
        if not (math.isfinite(u) and math.isfinite(x_ref)):
            return st.u_prev  # a non-finite input: the state as it was, the last output
        u = min(max(u, lim.u_min), lim.u_max)
        st.integral, st.e_prev, st.xd_prev, st.u_prev = integral, e, float(x_ref), u
        return u

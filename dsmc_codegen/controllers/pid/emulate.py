"""The float C step of the PID (``templates/pid_float.c.j2``), operation by operation, in
the C's IEEE type (see ``controllers/dsmc/emulate.py`` for the rules)."""

from __future__ import annotations

from ...design.model import Design
from ...fixed.floats import TYPES, limits, number
from .fixed import per_sample_gains


class PidFloatEmulation:
    def __init__(self, design: Design, bits: int):
        self.t = TYPES[bits]
        kp, ki_s, kd_s = per_sample_gains(design)
        self.has_i = ki_s != 0.0
        self.kp, self.ki, self.kd = number(kp, bits), number(ki_s, bits), number(kd_s, bits)
        self.u_min, self.u_max = limits(design.limits.u_min, design.limits.u_max, bits)
        self.zero = self.t(0.0)
        self.init(0.0, 0.0)

    def init(self, x0, u0) -> None:
        self.xd_prev = self.t(x0)
        self.e_prev = self.zero
        self.integral = self.t(u0) / self.ki if self.has_i else self.zero

    def step(self, x_meas, x_ref):
        xm, xr = self.t(x_meas), self.t(x_ref)
        e = self.xd_prev - xm
        pd = self.kp * e + self.kd * (e - self.e_prev)
        u = pd + self.ki * self.integral
        if not ((u >= self.u_max and e > self.zero) or (u <= self.u_min and e < self.zero)):
            self.integral = self.integral + e
            u = pd + self.ki * self.integral
        if u > self.u_max:
            u = self.u_max
        elif u < self.u_min:
            u = self.u_min
        self.e_prev, self.xd_prev = e, xr
        return u

    def c_state(self) -> dict:
        return {"xd_prev": self.xd_prev, "e_prev": self.e_prev, "integral": self.integral}

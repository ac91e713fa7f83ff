"""The inputs: the identified plant, the sampling time, the gains, the limits, the scaling.

Stage one of the pipeline (model -> discretise -> quantise -> emit -> build/verify ->
simulate). Everything here is a frozen dataclass validated on construction, so a
:class:`Design` that exists is one the rest of the pipeline can trust.

Units throughout: position in um, voltage in V, time in s (the paper's units).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Sequence

from ..errors import DsmcError


# Every magnitude of the design is 0 (where 0 is allowed) or within [MIN_MAGNITUDE, MAX_MAGNITUDE]
# of its unit: what the arithmetic downstream carries with room to spare (1/T^2 up to 1e24,
# the law's coefficients between about 1e-100 and 1e36, all far inside binary64 and the
# quantiser's exponent range), and wide enough for any physical actuator in um, V and s.
MIN_MAGNITUDE = 1e-12
MAX_MAGNITUDE = 1e12
_RANGE = f"{MIN_MAGNITUDE:g} <= |v| <= {MAX_MAGNITUDE:g}"


def _finite(where: str, value: float) -> float:
    """A real number: an int or a float (a bool or a string is not a number), finite."""
    if isinstance(value, (bool, str, bytes)) or value is None:
        kind = "a boolean" if isinstance(value, bool) else "a string" if isinstance(value, (str, bytes)) \
            else "nothing"
        raise DsmcError(f"{where}: not a number but {kind}; got {value!r}; expected a finite real number "
                        "(an integer or a float)")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise DsmcError(f"{where}: not a number; got {_short(value)}; expected a finite real number") from None
    except OverflowError:
        raise DsmcError(f"{where}: too large for a float; got {_short(value)}; expected a finite real number, "
                        f"|v| <= {MAX_MAGNITUDE:g}") from None
    if not math.isfinite(v):
        raise DsmcError(f"{where}: not finite; got {value!r}; expected a finite real number")
    return v


def _short(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 40 else f"{text[:20]}...{text[-8:]} ({len(text)} characters)"


def _in_range(where: str, value: float, unit: str = "", zero_ok: bool = True, signed: bool = True) -> float:
    """A finite number that is 0 (if ``zero_ok``) or of magnitude within [1e-12, 1e12] ``unit``."""
    v = _finite(where, value)
    rng = _RANGE if signed else f"{MIN_MAGNITUDE:g} <= v <= {MAX_MAGNITUDE:g}"
    if v == 0.0:
        if zero_ok:
            return 0.0  # -0.0 is 0
        raise DsmcError(f"{where}: must not be zero; got {v:g}{unit}; expected {rng}{unit}")
    if not MIN_MAGNITUDE <= abs(v) <= MAX_MAGNITUDE:
        raise DsmcError(f"{where}: out of range; got {v:g}{unit}; expected "
                        f"{'0 or ' if zero_ok else ''}{rng}{unit}")
    return v


def _positive(where: str, value: float, unit: str = "") -> float:
    v = _finite(where, value)
    if v <= 0.0:
        raise DsmcError(f"{where}: must be positive; got {v:g}{unit}; expected "
                        f"{MIN_MAGNITUDE:g} <= v <= {MAX_MAGNITUDE:g}{unit}")
    if not MIN_MAGNITUDE <= v <= MAX_MAGNITUDE:
        raise DsmcError(f"{where}: out of range; got {v:g}{unit}; expected "
                        f"{MIN_MAGNITUDE:g} <= v <= {MAX_MAGNITUDE:g}{unit}")
    return v


def _non_negative(where: str, value: float, unit: str = "") -> float:
    v = _finite(where, value)
    if v < 0.0:
        raise DsmcError(f"{where}: must not be negative; got {v:g}{unit}; expected 0 or "
                        f"{MIN_MAGNITUDE:g} <= v <= {MAX_MAGNITUDE:g}{unit}")
    return _in_range(where, v, unit, signed=False)


@dataclass(frozen=True)
class Plant:
    """The normalised second-order model of eq. (2): x'' + b x' + k x = d u + p(t).

    b in 1/s, k in 1/s^2, d in um/(V s^2).
    """

    b: float
    k: float
    d: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "b", _in_range("plant.b", self.b, " 1/s"))
        object.__setattr__(self, "k", _in_range("plant.k", self.k, " 1/s^2"))
        d = _finite("plant.d", self.d)
        if d == 0.0:
            raise DsmcError("plant.d: the input gain is zero, so the controller cannot act; got 0; "
                            f"expected d != 0, {_RANGE} um/(V s^2)")
        object.__setattr__(self, "d", _in_range("plant.d", d, " um/(V s^2)", zero_ok=False))

    @classmethod
    def from_mbkd(cls, M: float, B: float, K: float, D: float) -> "Plant":
        """From eq. (1): M x'' + B x' + K x = D u + P(t)."""
        M = _finite("plant.M", M)
        if M == 0.0:
            raise DsmcError("plant.M: the mass is zero; got 0; expected M != 0")
        return cls(b=_finite("plant.B", B) / M, k=_finite("plant.K", K) / M, d=_finite("plant.D", D) / M)

    @classmethod
    def from_tf(cls, num: Sequence[float], den: Sequence[float]) -> "Plant":
        """From G(s) = num/den with num = [d] and den = [a2, a1, a0] (highest power first).

        Leading zeros are ignored (``num = [0, 0, d]`` is accepted); anything else that is
        not d / (a2 s^2 + a1 s + a0) is refused, since the control law of the paper is
        derived for exactly that structure.
        """
        n = _strip_leading_zeros("plant.num", num)
        m = _strip_leading_zeros("plant.den", den)
        if len(n) != 1:
            raise DsmcError(f"plant.num: the numerator must be a constant d (no s terms); got {list(num)!r}; "
                            "expected [d]. hint: the paper's model is d/(s^2 + b s + k)")
        if len(m) != 3:
            raise DsmcError(f"plant.den: the denominator must be of second order; got {list(den)!r} "
                            f"(order {len(m) - 1}); expected [a2, a1, a0] with a2 != 0")
        a2, a1, a0 = m
        return cls(b=a1 / a2, k=a0 / a2, d=n[0] / a2)

    @classmethod
    def from_control(cls, tf: object) -> "Plant":
        """From a ``python-control`` SISO ``TransferFunction`` (optional dependency)."""
        try:
            num = tf.num[0][0]  # type: ignore[attr-defined]
            den = tf.den[0][0]  # type: ignore[attr-defined]
        except (AttributeError, IndexError, TypeError):
            raise DsmcError(f"plant: not a SISO control.TransferFunction; got {type(tf).__name__}; "
                            "expected control.tf([d], [1, b, k])") from None
        if getattr(tf, "dt", 0) not in (0, None):
            raise DsmcError(f"plant: a discrete-time transfer function; got dt={tf.dt!r}; "  # type: ignore[attr-defined]
                            "expected a continuous-time model (dt=0)")
        return cls.from_tf([float(v) for v in num], [float(v) for v in den])


def _strip_leading_zeros(where: str, coeffs: Sequence[float]) -> list[float]:
    if isinstance(coeffs, (str, bytes)) or not hasattr(coeffs, "__len__"):
        raise DsmcError(f"{where}: not a list of coefficients; got {coeffs!r}; expected e.g. [1, 126.8, 5.943e6]")
    values = [_finite(f"{where}[{i}]", c) for i, c in enumerate(coeffs)]
    while values and values[0] == 0.0:
        values.pop(0)
    if not values:
        raise DsmcError(f"{where}: all coefficients are zero; got {list(coeffs)!r}; expected a non-zero polynomial")
    return values


@dataclass(frozen=True)
class Gains:
    """DSMC gains: sliding function s = lambda_p e + lambda_i eps, switching gain
    lambda_s (um/s^2 after division by dbar it is volts), boundary layer phi (um)."""

    lambda_p: float
    lambda_i: float
    lambda_s: float
    phi: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "lambda_p", _non_negative("gains.lambda_p", self.lambda_p))
        object.__setattr__(self, "lambda_i", _non_negative("gains.lambda_i", self.lambda_i))
        object.__setattr__(self, "lambda_s", _non_negative("gains.lambda_s", self.lambda_s, " um"))
        object.__setattr__(self, "phi", _positive("gains.phi", self.phi, " um"))
        if self.lambda_p + self.lambda_i <= 0.0:
            raise DsmcError("gains.lambda_p: lambda_p + lambda_i must be positive; got "
                            f"{self.lambda_p:g} + {self.lambda_i:g}; expected lambda_p + lambda_i > 0")

    @property
    def lambda_a(self) -> float:
        return self.lambda_p + self.lambda_i


@dataclass(frozen=True)
class PidGains:
    """PID of eq. (31), u = Kp e + Ki sum(e) + Kd (e_k - e_k-1), e = xd - x.

    Convention chosen here (the paper does not state one): the integral term is
    Ki*T*sum(e) (Ki in 1/s) and the derivative term Kd*(e_k - e_k-1) per sample; the
    alternatives are selectable in ``pid_reference.PidReference`` (Ki per sample as
    printed diverges on every plant simulated, see bench/investigate_closed_loop.py).
    """

    kp: float
    ki: float
    kd: float

    def __post_init__(self) -> None:
        for name, unit in (("kp", " V/um"), ("ki", " V/(um s)"), ("kd", " V/um")):
            object.__setattr__(self, name, _non_negative(f"pid.{name}", getattr(self, name), unit))


@dataclass(frozen=True)
class Limits:
    """Output limits of the controller, V. The clamped value is what is stored as u_k-1."""

    u_min: float
    u_max: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "u_min", _in_range("limits.u_min", self.u_min, " V"))
        object.__setattr__(self, "u_max", _in_range("limits.u_max", self.u_max, " V"))
        if not self.u_min < self.u_max:
            raise DsmcError(f"limits.u_min: must be below limits.u_max; got u_min={self.u_min:g} V, "
                            f"u_max={self.u_max:g} V; expected u_min < u_max")


@dataclass(frozen=True)
class Scaling:
    """Physical full scale of the I/O signals: a fixed-point input of +1.0 means
    x_fullscale um, an output of +1.0 means u_fullscale V."""

    x_fullscale: float
    u_fullscale: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "x_fullscale", _positive("scaling.x_fullscale", self.x_fullscale, " um"))
        object.__setattr__(self, "u_fullscale", _positive("scaling.u_fullscale", self.u_fullscale, " V"))


# The paper's identified actuator, eq. (30), and its set-point controller DSMC #1.
PAPER_PLANT = Plant(b=126.8, k=5.943e6, d=1.141e8)
PAPER_T = 0.004
GAIN_PRESETS: dict[str, Gains] = {
    "dsmc1": Gains(lambda_p=30.0, lambda_i=1.0, lambda_s=1e4, phi=100.0),
    "dsmc2": Gains(lambda_p=0.5, lambda_i=1.0, lambda_s=8e5, phi=10.0),
}
PID_PRESETS: dict[str, PidGains] = {
    "pid1": PidGains(kp=0.017, ki=0.534, kd=0.0002),
    "pid2": PidGains(kp=0.032, ki=1.011, kd=8e-5),
}


# The one knob of the ZOH law's gain rule (--law zoh): its slow sliding pole, Hz.
DEFAULT_BANDWIDTH_HZ = 150.0


CODINGS = ("offset", "twos")  # offset binary (codes 0 .. 2^b - 1) or two's complement


@dataclass(frozen=True)
class IoConverters:
    """The converters at the controller's I/O, for integer conversions in the header
    (``P_x_from_adc``, ``P_u_to_dac``): bits, coding, and the physical value at the positive
    full-scale code (um for the ADC, V for the DAC; default: the design's full scales)."""

    adc_bits: int
    dac_bits: int
    adc_coding: str = "offset"
    dac_coding: str = "offset"
    adc_fullscale: float | None = None
    dac_fullscale: float | None = None

    def __post_init__(self) -> None:
        for name in ("adc_bits", "dac_bits"):
            v = getattr(self, name)
            if type(v) is not int or not 2 <= v <= 32:
                raise DsmcError(f"io.{name}: the converter's width; got {v!r}; expected an integer 2 .. 32")
        for name in ("adc_coding", "dac_coding"):
            if getattr(self, name) not in CODINGS:
                raise DsmcError(f"io.{name}: unknown coding; got {getattr(self, name)!r}; expected offset (offset "
                                "binary, codes 0 .. 2^b - 1) or twos (two's complement)")
        for name, unit in (("adc_fullscale", " um"), ("dac_fullscale", " V")):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, _positive(f"io.{name}", getattr(self, name), unit))


@dataclass(frozen=True)
class ZohGainOverrides:
    """Gains of the ZOH law given by hand, each replacing the one its rule derives (None: the
    rule's). Units as the rule's: lambda_v in s, eta, phi and kappa in um; sigma (the reaching
    pole) in [0, 1); gamma_f (the perturbation low-pass) in (0, 1]."""

    lambda_v: float | None = None
    lambda_p: float | None = None
    lambda_i: float | None = None
    sigma: float | None = None
    gamma_f: float | None = None
    eta: float | None = None
    phi: float | None = None
    kappa: float | None = None

    def __post_init__(self) -> None:
        for name in ("lambda_v", "lambda_p", "lambda_i"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, _non_negative(f"zoh.{name}", getattr(self, name)))
        for name, unit in (("eta", " um"), ("phi", " um")):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, _positive(f"zoh.{name}", getattr(self, name), unit))
        if self.kappa is not None:
            object.__setattr__(self, "kappa", _non_negative("zoh.kappa", self.kappa, " um"))
        if self.sigma is not None:
            v = _finite("zoh.sigma", self.sigma)
            if not 0.0 <= v < 1.0:
                raise DsmcError(f"zoh.sigma: the reaching pole must be in [0, 1); got {v:g}; expected 0 <= sigma < 1")
            object.__setattr__(self, "sigma", v)
        if self.gamma_f is not None:
            v = _finite("zoh.gamma_f", self.gamma_f)
            if not 0.0 < v <= 1.0:
                raise DsmcError(f"zoh.gamma_f: the perturbation low-pass must be in (0, 1]; got {v:g}; expected "
                                "0 < gamma_f <= 1")
            object.__setattr__(self, "gamma_f", v)

    def given(self) -> dict[str, float]:
        return {k: v for k, v in vars(self).items() if v is not None}


@dataclass(frozen=True)
class Design:
    """Everything the generator needs: the validated inputs of one controller."""

    plant: Plant = PAPER_PLANT
    T: float = PAPER_T
    gains: Gains = field(default_factory=lambda: GAIN_PRESETS["dsmc1"])
    limits: Limits = field(default_factory=lambda: Limits(-10.0, 10.0))
    scaling: Scaling = field(default_factory=lambda: Scaling(64.0, 10.0))
    delta_p: float | None = None
    pid: PidGains = field(default_factory=lambda: PID_PRESETS["pid1"])
    bandwidth: float = DEFAULT_BANDWIDTH_HZ  # Hz: what the ZOH law's gain rule reads (the paper's law does not)
    zoh: ZohGainOverrides = field(default_factory=ZohGainOverrides)  # the ZOH law's gains given by hand
    io: IoConverters | None = None  # the converters, for integer I/O in the header

    def __post_init__(self) -> None:
        object.__setattr__(self, "T", _positive("sampling.T", self.T, " s"))
        object.__setattr__(self, "bandwidth", _positive("gains.bandwidth", self.bandwidth, " Hz"))
        if self.delta_p is not None:
            object.__setattr__(self, "delta_p", _non_negative("gains.delta_p", self.delta_p, " um"))

    def with_(self, **changes: object) -> "Design":
        return replace(self, **changes)


DEFAULT_DESIGN = Design()

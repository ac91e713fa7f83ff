"""Closed-loop simulation of the *generated, compiled* C controller (paper section 4.3).

``CController(design, fmt_name)`` emits the C for one number format into a temporary
directory, compiles it with :func:`dsmc_codegen.build.build` and exposes the interface
:func:`dsmc_codegen.plant_sim.run_closed_loop` expects, in physical units:
``init(x0_um, u0_V)`` and ``step(x_meas_um, x_ref_um) -> u_V``. Every step is one call of
the compiled ``P_step``; Python only converts the I/O:

* float formats: x is passed as a C float/double, u is returned as a Python float;
* fixed point (q15, q31, ...): x_q = X_FROM_PHYS(x) of the generated header, i.e.
  y = x / x_fullscale * 2^n, saturated to [min_int, max_int] first (y >= max -> max,
  y <= min -> min), otherwise round half away from zero; u = u_q u_fullscale 2^-n.
  init's u0 is converted with the same rule on the u side.

Beside the C the controller keeps a small observer (``.state.s``), the sliding
function recomputed from the inputs the C actually saw (after the I/O conversion),
s = lambda_p e + lambda_i eps with e = x_meas - xd_prev (DSMC-SPEC), since the C does
not expose s. Optionally (``reference=True``) a float64 :class:`DsmcReference` is
stepped on the same inputs, its outputs kept in ``.u_reference``.

Experiments (``run_study``): set-point (DSMC #1 vs PID #1), 1.25 Hz sinusoid (DSMC #2 vs
PID #2), arbitrary motion (DSMC #2 vs PID #2), 25 mN force step at 1.7 s during the
sinusoid (DSMC #2 vs PID #2), on the plant (5) ("discrete"), the exact ZOH model of (30)
("zoh") or ZOH with the default Bouc-Wen hysteresis ("hysteresis"). The PID is the
float64 :class:`PidReference` (convention Ki*T, Kd per sample, aligned error); a C PID
is not generated. Metric windows:

* settling time: 5 % band of the 20 um step at 1 s, time after which x stays inside;
* steady-state RMSE: the last second (3-4 s);
* sinusoid MAXE %, RMSE % (eqs. 32, 33): one cycle, 2.4-3.2 s (Table 1);
* arbitrary motion MAXE %, RMSE %: 1-4 s (the motion starts at 1 s);
* disturbance: E_max = max |e| over 1.7-4 s; recovery time to 1.1 x the controller's
  own max |e| over 0.9-1.7 s (metrics.disturbance_response).

Format study (``format_study``): set-point, DSMC #1, for each format: tracking RMSE
(1-4 s), its ratio to f64, the measured QSD band (max |s| from the first sample after
the step at which |s| is inside the predicted band) against the predicted band: eq. (26)
sampling part lambda_a lambda_s / kbar, widened by the I/O quantisation (sensor
resolution, DAC LSB) as a perturbation bound, and for fixed point by
``report.qsd_analysis(plan_fixed(design, fmt))['qsd_quantised_um']`` (plus the DAC term).
"""

from __future__ import annotations

import argparse
import csv
import math
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from . import metrics as M
from .build import build
from .discretise import discretise, qsd_width
from .emit import emit
from .errors import DsmcError
from .fixed_reference import phys_to_q
from .formats import parse_format
from .model import GAIN_PRESETS, PID_PRESETS, Design
from .pid_reference import PidReference
from .plant_sim import BoucWen, Dac, DiscretePlant, ForceStep, Sensor, ZohPlant, run_closed_loop
from .reference import DsmcReference
from .trajectories import Reference, arbitrary_motion, load_csv, setpoint_step, sinusoid

EXPERIMENTS = ("setpoint", "sinusoid", "arbitrary", "disturbance")
PLANTS = ("discrete", "zoh", "hysteresis")
PID_CAPTION = "PID: float64 reference (Ki*T, Kd per sample, aligned error); DSMC: generated C"


# ----------------------------------------------------------------------------------------
# The compiled controller in physical units
# ----------------------------------------------------------------------------------------

@dataclass
class SObserver:
    """The sliding function recomputed from the C's inputs (the C keeps s internal)."""

    s: float = 0.0
    eps: float = 0.0
    xd_prev: float = 0.0


class CController:
    """The generated C step for ``design`` in ``fmt_name`` (f32, f64, q15, q31, ...)."""

    _dirs: dict = {}

    def __init__(self, design: Design, fmt_name: str, prefix: str = "sim", *, reference: bool = False):
        self.design = design
        self.fmt = parse_format(fmt_name)
        self.fmt_name = self.fmt.name
        self.prefix = prefix
        files = emit(design, self.fmt, prefix)
        with tempfile.TemporaryDirectory(prefix="dsmc-sim-") as tmp:
            for name, text in files.items():
                (Path(tmp) / name).write_text(text, encoding="utf-8")
            self.c = build(tmp, prefix)  # cached by content hash; the .so outlives tmp
        self._st = self.c.new_state()
        self._step = getattr(self.c.lib, f"{prefix}_step")
        self._init = getattr(self.c.lib, f"{prefix}_init")
        g = design.gains
        self._lp, self._li = g.lambda_p, g.lambda_i
        if self.fmt.is_fixed:
            n = self.fmt.frac_bits
            sc = design.scaling
            self.x_scale = 2.0**n / sc.x_fullscale  # LSB per um
            self.u_scale = 2.0**n / sc.u_fullscale  # LSB per V
            self.x_lsb = 1.0 / self.x_scale
            self.u_lsb = 1.0 / self.u_scale
            self._lo, self._hi = self.fmt.min_int, self.fmt.max_int
        else:
            self.x_lsb = self.u_lsb = 0.0
        self.state = SObserver()
        self.ref: Optional[DsmcReference] = DsmcReference(design) if reference else None
        self.u_reference: list[float] = []

    # conversions ---------------------------------------------------------------------
    def x_to_c(self, x_um: float):
        if self.fmt.is_fixed:
            return phys_to_q(x_um, self.x_scale, self._lo, self._hi)
        return float(x_um)

    def x_seen(self, x_c) -> float:
        """The position the C saw, back in um."""
        return x_c * self.x_lsb if self.fmt.is_fixed else float(x_c)

    def u_to_c(self, u_V: float):
        if self.fmt.is_fixed:
            return phys_to_q(u_V, self.u_scale, self._lo, self._hi)
        return float(u_V)

    def u_from_c(self, u_c) -> float:
        return u_c * self.u_lsb if self.fmt.is_fixed else float(u_c)

    # controller interface ---------------------------------------------------------------
    def init(self, x0_um: float, u0_V: float) -> None:
        xc = self.x_to_c(x0_um)
        self._init(self._st, xc, self.u_to_c(u0_V))
        self.state = SObserver(0.0, 0.0, self.x_seen(xc))
        if self.ref is not None:
            self.ref.init(x0_um, u0_V)
            self.u_reference = []

    def step(self, x_meas_um: float, x_ref_um: float) -> float:
        xm, xr = self.x_to_c(x_meas_um), self.x_to_c(x_ref_um)
        u = self._step(self._st, xm, xr)
        ob = self.state
        xm_s = self.x_seen(xm)
        e = xm_s - ob.xd_prev
        ob.eps += e
        ob.s = self._lp * e + self._li * ob.eps
        ob.xd_prev = self.x_seen(xr)
        if self.ref is not None:
            self.u_reference.append(self.ref.step(x_meas_um, x_ref_um))
        return u * self.u_lsb if self.fmt.is_fixed else u


# ----------------------------------------------------------------------------------------
# Experiments
# ----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Io:
    """Sensor (resolution um, 0 = ideal; noise std um) and DAC (bits, 0 = ideal)."""

    sensor_resolution: float = 0.025
    sensor_noise: float = 0.0
    dac_bits: int = 16

    def sensor(self) -> Optional[Sensor]:
        if self.sensor_resolution == 0.0 and self.sensor_noise == 0.0:
            return None
        return Sensor(resolution=self.sensor_resolution, noise_std=self.sensor_noise)

    def dac(self) -> Optional[Dac]:
        return Dac(bits=self.dac_bits) if self.dac_bits else None


IDEAL_IO = Io(0.0, 0.0, 0)
HARDWARE_IO = Io()


def design_for(gains: str, base: Design | None = None) -> Design:
    base = base or Design()
    pid = "pid1" if gains == "dsmc1" else "pid2"
    return base.with_(gains=GAIN_PRESETS[gains], pid=PID_PRESETS[pid])


def make_plant(kind: str, design: Design, perturbation=None):
    if kind == "discrete":
        return DiscretePlant(design, perturbation)
    if kind == "zoh":
        return ZohPlant(design, perturbation)
    if kind == "hysteresis":
        return ZohPlant(design, perturbation, hysteresis=BoucWen())
    raise DsmcError(f"--plant: unknown plant; got {kind!r}; expected one of {', '.join(PLANTS)}")


@dataclass
class ExperimentResult:
    name: str
    gains: str
    reference: Reference
    pid: object  # Trace
    dsmc: object  # Trace
    rows: list = field(default_factory=list)  # (metric, unit, pid, dsmc)


def _finite_or_inf(v: float) -> float:
    return v if math.isfinite(v) else math.inf


def _tracking_rows(label: str, ref: Reference, tr, window) -> dict:
    t, e = tr.t, tr.e
    return {f"{label} MAXE % ({window[0]:g}-{window[1]:g} s)": ("%", M.maxe_pct(t, e, ref.x, window)),
            f"{label} RMSE % ({window[0]:g}-{window[1]:g} s)": ("%", M.rmse_pct(t, e, ref.x, window))}


def _metrics(name: str, ref: Reference, tr) -> dict:
    """metric -> (unit, value) for one trace."""
    t, e = tr.t, tr.e
    if name == "setpoint":
        ev = ref.events
        return {"Settling time (5 %)": ("s", M.settling_time(t, tr.x, t_step=ev["step"], x_start=ev["x_start"],
                                                                 x_final=ev["x_final"])),
                "Steady-state RMSE (last 1 s)": ("um", M.steady_state_rmse(t, e))}
    if name == "sinusoid":
        return _tracking_rows("Sinusoid", ref, tr, ref.events["window"])
    if name == "arbitrary":
        return _tracking_rows("Arbitrary", ref, tr, ref.events["window"])
    if name == "disturbance":
        e_max, t_r, band = M.disturbance_response(t, e, t_d=1.7)
        return {"Disturbance max error (1.7-4 s)": ("um", e_max),
                "Recovery time (to 1.1 x own pre-disturbance max|e|)": ("s", t_r)}
    # a CSV trajectory: the whole record after the first second
    w = (min(1.0, float(t[-1]) / 2), float(t[-1]))
    return _tracking_rows(name, ref, tr, w)


def run_experiment(name: str, plant_kind: str = "discrete", fmt_name: str = "f32", *, io: Io = HARDWARE_IO,
                   base: Design | None = None, csv_ref: Reference | None = None,
                   controllers: dict | None = None) -> ExperimentResult:
    """One experiment of section 4.3: PID (float64 reference) and the C DSMC on one plant."""
    gains = "dsmc1" if name == "setpoint" else "dsmc2"
    design = design_for(gains, base)
    T = design.T
    perturbation = None
    if name == "setpoint":
        ref = setpoint_step(T)
    elif name == "sinusoid":
        ref = sinusoid(T)
    elif name == "arbitrary":
        ref = arbitrary_motion(T)
    elif name == "disturbance":
        ref = sinusoid(T)
        perturbation = ForceStep().perturbation(design.plant)
    elif name == "csv":
        if csv_ref is None:
            raise DsmcError("simulate: experiment csv needs --csv FILE; expected a time,position CSV")
        ref = csv_ref
    else:
        raise DsmcError(f"--experiments: unknown experiment; got {name!r}; expected one of {', '.join(EXPERIMENTS)}")
    key = (gains, fmt_name, id(base))
    ctl = (controllers or {}).get(key)
    if ctl is None:
        ctl = CController(design, fmt_name)
        if controllers is not None:
            controllers[key] = ctl
    sensor, dac = io.sensor(), io.dac()
    tr_d = run_closed_loop(ctl, make_plant(plant_kind, design, perturbation), ref, sensor=sensor, dac=dac)
    tr_p = run_closed_loop(PidReference(design), make_plant(plant_kind, design, perturbation), ref,
                           sensor=sensor, dac=dac)
    md, mp = _metrics(name if name != "csv" else ref.name, ref, tr_d), _metrics(name if name != "csv" else ref.name,
                                                                               ref, tr_p)
    res = ExperimentResult(name, gains, ref, tr_p, tr_d)
    for k, (unit, vd) in md.items():
        res.rows.append((k, unit, mp[k][1], vd))
    return res


def diverged(tr, limit_um: float = 1e3) -> bool:
    """A run that left the plausible range (|x| > limit) or ended on the output clamp."""
    x = np.asarray(tr.x)
    return bool(not np.all(np.isfinite(x)) or np.max(np.abs(x)) > limit_um
                or np.mean(np.abs(tr.u_cmd[-50:]) >= 9.99) > 0.5)


# ----------------------------------------------------------------------------------------
# Format study
# ----------------------------------------------------------------------------------------

def predicted_band(design: Design, fmt_name: str, io: Io) -> tuple[float, float, str]:
    """(eq. 26 sampling part, prediction including quantisation, what it includes)."""
    dm = discretise(design)
    la = design.gains.lambda_a
    base = qsd_width(design, dm, 0.0)
    ksum = abs(dm.mbar) + abs(dm.bbar) + abs(dm.kbar)
    dac_lsb = Dac(bits=io.dac_bits).lsb if io.dac_bits else 0.0
    fmt = parse_format(fmt_name)
    if fmt.is_fixed:
        try:
            from .quantise import plan_fixed
            from .report import qsd_analysis

            qa = qsd_analysis(plan_fixed(design, fmt), sensor_resolution=io.sensor_resolution or None)
            pred = qa["qsd_quantised_um"] + la / abs(dm.kbar) * abs(dm.dbar) * dac_lsb / 2
            return base, pred, "qsd_quantised (report.qsd_analysis) + DAC"
        except Exception as exc:  # noqa: BLE001 -- prediction unavailable: say so, keep the row
            return base, math.nan, f"no quantised prediction ({type(exc).__name__})"
    dp = ksum * io.sensor_resolution / 2 + abs(dm.dbar) * dac_lsb / 2
    return base, base + la / abs(dm.kbar) * dp, "eq. 26 + sensor/DAC as delta_p" if dp else "eq. 26"


def measured_band(tr, band: float, t_from: float) -> float:
    """max |s| from the first sample at or after t_from at which |s| <= band."""
    s = np.abs(np.asarray(tr.s))
    idx = np.nonzero((tr.t >= t_from - 1e-12) & (s <= band))[0] if math.isfinite(band) else \
        np.nonzero(tr.t >= t_from - 1e-12)[0]
    if idx.size == 0:
        return math.inf
    return float(np.max(s[idx[0]:]))


@dataclass
class FormatRow:
    fmt: str
    rmse_um: float
    ratio_f64: float
    band_measured_um: float
    band_eq26_um: float
    band_predicted_um: float
    prediction: str
    max_du_vs_f64_V: float


def format_study(formats, plant_kind: str = "discrete", io: Io = IDEAL_IO, base: Design | None = None,
                 controllers: dict | None = None) -> tuple[list[FormatRow], dict]:
    """Set-point, DSMC #1, one run per format; returns the rows and {fmt: Trace}."""
    design = design_for("dsmc1", base)
    ref = setpoint_step(design.T)
    traces = {}
    for f in formats:
        key = ("dsmc1", f, id(base))
        ctl = (controllers or {}).get(key)
        if ctl is None:
            ctl = CController(design, f)
            if controllers is not None:
                controllers[key] = ctl
        traces[f] = run_closed_loop(ctl, make_plant(plant_kind, design), ref, sensor=io.sensor(), dac=io.dac())
    if "f64" not in traces:
        ctl = CController(design, "f64")
        traces_f64 = run_closed_loop(ctl, make_plant(plant_kind, design), ref, sensor=io.sensor(), dac=io.dac())
    else:
        traces_f64 = traces["f64"]
    r64 = M.rmse(traces_f64.t, traces_f64.e, (1.0, float(ref.t[-1])))
    rows = []
    for f, tr in traces.items():
        r = M.rmse(tr.t, tr.e, (1.0, float(ref.t[-1])))
        base_w, pred, what = predicted_band(design, f, io)
        rows.append(FormatRow(parse_format(f).name, r, r / r64 if r64 > 0 else (1.0 if r == 0 else math.inf),
                              measured_band(tr, pred, ref.events["step"]), base_w, pred, what,
                              float(np.max(np.abs(tr.u_cmd - traces_f64.u_cmd)))))
    return rows, traces


# ----------------------------------------------------------------------------------------
# Output
# ----------------------------------------------------------------------------------------

def _fmt(v: float) -> str:
    if isinstance(v, str):
        return v
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "n/a"
    if math.isinf(v):
        return "inf"
    if v == 0:
        return "0"
    return f"{v:.4g}"


def table_rows(results: list[ExperimentResult]) -> list[tuple]:
    """(metric, PID, DSMC, improvement %); a diverged run shows 'diverged' instead of numbers."""
    out = []
    for r in results:
        pdiv, ddiv = diverged(r.pid), diverged(r.dsmc)
        for metric, unit, p, d in r.rows:
            imp = M.improvement_pct(p, d) if (math.isfinite(d) and not (pdiv or ddiv)) else math.nan
            p = "diverged" if pdiv else p
            d = "diverged" if ddiv else d
            out.append((f"{metric} [{unit}] ({'DSMC #1/PID #1' if r.gains == 'dsmc1' else 'DSMC #2/PID #2'})",
                        p, d, imp))
    return out


def table_text(rows, caption: str) -> str:
    w = max([len(r[0]) for r in rows] + [6])
    lines = [caption, f"{'metric':<{w}}  {'PID':>10}  {'DSMC':>10}  {'improv. %':>10}"]
    for m, p, d, i in rows:
        lines.append(f"{m:<{w}}  {_fmt(p):>10}  {_fmt(d):>10}  {_fmt(i):>10}")
    return "\n".join(lines)


def table_markdown(rows, caption: str) -> str:
    lines = [f"*{caption}*", "", "| metric | PID | DSMC | improvement % |", "|---|---:|---:|---:|"]
    for m, p, d, i in rows:
        lines.append(f"| {m} | {_fmt(p)} | {_fmt(d)} | {_fmt(i)} |")
    return "\n".join(lines) + "\n"


def write_csv(path: Path, header, rows) -> None:
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for r in rows:
            w.writerow([("" if (isinstance(v, float) and math.isnan(v)) else v) for v in r])


def format_text(rows: list[FormatRow]) -> str:
    head = (f"{'format':<7} {'RMSE um':>10} {'/f64':>8} {'|s| meas':>10} {'eq26':>10} {'predicted':>10}  "
            f"{'max|du| vs f64 V':>16}  prediction")
    lines = [head]
    for r in rows:
        lines.append(f"{r.fmt:<7} {_fmt(r.rmse_um):>10} {_fmt(r.ratio_f64):>8} {_fmt(r.band_measured_um):>10} "
                     f"{_fmt(r.band_eq26_um):>10} {_fmt(r.band_predicted_um):>10}  {_fmt(r.max_du_vs_f64_V):>16}  "
                     f"{r.prediction}")
    return "\n".join(lines)


def format_markdown(rows: list[FormatRow], caption: str) -> str:
    lines = [f"*{caption}*", "", "| format | RMSE (1-4 s) um | ratio to f64 | measured max abs(s) um | "
             "eq. 26 band um | predicted band um | max abs(du) vs f64 V | prediction |",
             "|---|---:|---:|---:|---:|---:|---:|---|"]
    for r in rows:
        lines.append(f"| {r.fmt} | {_fmt(r.rmse_um)} | {_fmt(r.ratio_f64)} | {_fmt(r.band_measured_um)} | "
                     f"{_fmt(r.band_eq26_um)} | {_fmt(r.band_predicted_um)} | {_fmt(r.max_du_vs_f64_V)} | "
                     f"{r.prediction} |")
    return "\n".join(lines) + "\n"


def plot(results: list[ExperimentResult], out: Path) -> list[Path]:
    """PNG per experiment: reference & position, error, control, s with the QSD band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    for r in results:
        design = design_for(r.gains)
        band = qsd_width(design, None, 0.0)
        fig, ax = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
        t = r.dsmc.t
        ax[0].plot(t, r.reference.x, "k--", label="reference")
        ax[0].plot(t, r.pid.x, label="PID")
        ax[0].plot(t, r.dsmc.x, label="DSMC")
        ax[0].set_ylabel("x (um)")
        ax[0].legend()
        ax[1].plot(t, r.pid.e, label="PID")
        ax[1].plot(t, r.dsmc.e, label="DSMC")
        ax[1].set_ylabel("e (um)")
        ax[2].plot(t, r.pid.u, label="PID")
        ax[2].plot(t, r.dsmc.u, label="DSMC")
        ax[2].set_ylabel("u (V)")
        if r.dsmc.s is not None:
            ax[3].plot(t, r.dsmc.s, label="s (DSMC)")
        ax[3].axhline(band, color="r", ls=":", label="QSD +-lambda_a lambda_s/kbar")
        ax[3].axhline(-band, color="r", ls=":")
        ax[3].set_ylabel("s (um)")
        ax[3].set_xlabel("t (s)")
        ax[3].legend()
        fig.suptitle(f"{r.name}: {PID_CAPTION}")
        p = out / f"{r.name}.png"
        fig.savefig(p, dpi=90)
        plt.close(fig)
        paths.append(p)
    return paths


# ----------------------------------------------------------------------------------------
# Study and CLI
# ----------------------------------------------------------------------------------------

@dataclass
class Study:
    results: list
    table: list
    caption: str
    format_rows: list
    format_caption: str
    seconds: float


def run_study(experiments=EXPERIMENTS, plant_kind: str = "discrete", formats=("f32",), *, io: Io = HARDWARE_IO,
              csv_ref: Reference | None = None, format_io: Io | None = None) -> Study:
    t0 = time.perf_counter()
    controllers: dict = {}
    formats = [parse_format(f).name for f in formats]
    if not formats:
        raise DsmcError("--formats: empty; expected e.g. f32 or f64,f32,q31,q15")
    exps = list(experiments) + (["csv"] if csv_ref is not None else [])
    results = [run_experiment(e, plant_kind, formats[0], io=io, csv_ref=csv_ref, controllers=controllers)
               for e in exps]
    io_txt = (f"sensor {io.sensor_resolution * 1e3:g} nm" if io.sensor_resolution else "ideal sensor") + \
        (f" + noise {io.sensor_noise:g} um" if io.sensor_noise else "") + \
        (f", {io.dac_bits}-bit +-10 V DAC" if io.dac_bits else ", ideal DAC")
    caption = (f"Table 1 (simulated): plant {plant_kind}, {io_txt}, DSMC in {formats[0]} C. {PID_CAPTION}. "
               "Improvement = 100 (PID - DSMC) / PID.")
    fio = format_io if format_io is not None else IDEAL_IO
    frows, _ = format_study(formats, "discrete" if fio == IDEAL_IO else plant_kind, fio, controllers=controllers)
    fcap = ("Format study: set-point 20 um at 1 s, DSMC #1, plant (5) (discrete), ideal I/O (only the "
            "format quantises); 'inf' = |s| never inside the predicted band after the step; the ratio to "
            "f64 is against f64's rounding-level RMSE" if fio == IDEAL_IO else
            f"Format study: set-point 20 um at 1 s, DSMC #1, plant {plant_kind}, {io_txt}")
    return Study(results, table_rows(results), caption, frows, fcap, time.perf_counter() - t0)


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("simulate", help="closed-loop simulation of the generated C against the PID "
                              "(paper section 4.3, Table 1) and the number-format study")
    p.add_argument("--experiments", default=",".join(EXPERIMENTS),
                   help=f"comma-separated subset of {','.join(EXPERIMENTS)} (default all)")
    p.add_argument("--plant", default="discrete", choices=PLANTS,
                   help="discrete: eq. (5); zoh: exact ZOH of (30); hysteresis: ZOH + Bouc-Wen (default discrete)")
    p.add_argument("--formats", default="f32",
                   help="comma-separated number formats, e.g. f64,f32,q31,q15; the first is the DSMC of the "
                        "table, all go into the format study (default f32)")
    p.add_argument("--out", default="simulation", metavar="DIR", help="output directory (default simulation/)")
    p.add_argument("--sensor-noise", type=float, default=0.0, metavar="STD",
                   help="Gaussian sensor noise, um standard deviation (default 0)")
    p.add_argument("--ideal-io", action="store_true",
                   help="no sensor quantisation (default 25 nm) and no DAC (default 16 bit +-10 V)")
    p.add_argument("--no-plots", action="store_true", help="do not write PNG plots")
    p.add_argument("--csv", metavar="FILE", help="also run a reference trajectory from a time,position CSV")
    p.set_defaults(command="simulate")
    return p


def cmd_simulate(args) -> int:
    exps = [e.strip() for e in str(args.experiments).split(",") if e.strip()]
    for e in exps:
        if e not in EXPERIMENTS:
            raise DsmcError(f"--experiments: unknown experiment; got {e!r}; expected a subset of "
                            f"{','.join(EXPERIMENTS)}")
    if args.plant not in PLANTS:
        raise DsmcError(f"--plant: unknown plant; got {args.plant!r}; expected one of {', '.join(PLANTS)}")
    formats = [f.strip() for f in str(args.formats).split(",") if f.strip()]
    noise = float(getattr(args, "sensor_noise", 0.0) or 0.0)
    if not (math.isfinite(noise) and noise >= 0.0):
        raise DsmcError(f"--sensor-noise: must be >= 0; got {noise!r}; expected a standard deviation in um")
    io = Io(0.0, noise, 0) if args.ideal_io else Io(0.025, noise, 16)
    csv_ref = load_csv(args.csv, Design().T) if getattr(args, "csv", None) else None
    if not exps and csv_ref is None:
        raise DsmcError("--experiments: empty; expected e.g. setpoint,sinusoid")
    st = run_study(exps, args.plant, formats, io=io, csv_ref=csv_ref)
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise DsmcError(f"--out: cannot create the directory; got {exc}; expected a writable path") from None
    print(table_text(st.table, st.caption))
    print()
    print(st.format_caption)
    print(format_text(st.format_rows))
    (out / "table1.md").write_text(table_markdown(st.table, st.caption), encoding="utf-8")
    write_csv(out / "table1.csv", ("metric", "pid", "dsmc", "improvement_pct"), st.table)
    (out / "formats.md").write_text(format_markdown(st.format_rows, st.format_caption), encoding="utf-8")
    write_csv(out / "formats.csv", ("format", "rmse_um", "ratio_f64", "band_measured_um", "band_eq26_um",
                                    "band_predicted_um", "prediction", "max_du_vs_f64_V"),
              [tuple(vars(r).values()) for r in st.format_rows])
    for r in st.results:
        for tag, tr in (("pid", r.pid), ("dsmc", r.dsmc)):
            if diverged(tr):
                print(f"note: {r.name}: {tag.upper()} diverges on plant {args.plant} (|x| or u on the clamp)")
    if not args.no_plots:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            print("plots skipped: pip install matplotlib (or '.[plot]')")
        else:
            for p in plot(st.results, out):
                print(f"wrote {p}")
    print(f"wrote {out / 'table1.md'}, {out / 'table1.csv'}, {out / 'formats.md'}, {out / 'formats.csv'} "
          f"({st.seconds:.1f} s)")
    return 0

"""Closed-loop simulation of the *generated, compiled* C controllers (paper section 4.3).

The controllers are :class:`~dsmc_codegen.sim.compiled.CController`: the DSMC and the PID
as generated C, in the same number format, so the table compares C against C.

Experiments (``run_study``): set-point (DSMC #1 vs PID #1), 1.25 Hz sinusoid (DSMC #2 vs
PID #2), arbitrary motion (DSMC #2 vs PID #2), 25 mN force step at 1.7 s during the
sinusoid (DSMC #2 vs PID #2), on the plant (5) ("discrete"), the exact ZOH model of (30)
("zoh") or ZOH with the default Bouc-Wen hysteresis ("hysteresis"). The PID is the
generated, compiled C PID (convention Ki*T, Kd per sample, aligned error, conditional
integration) in the same number format as the DSMC, so the table compares C against C.
Metric windows:

* settling time: 5 % band of the 20 um step at 1 s, time after which x stays inside;
* steady-state RMSE: the last second (3-4 s);
* sinusoid MAXE %, RMSE % (eqs. 32, 33): one cycle, 2.4-3.2 s (Table 1);
* arbitrary motion MAXE %, RMSE %: 1-4 s (the motion starts at 1 s);
* disturbance: E_max = max |e| over 1.7-4 s; recovery time to 1.1 x the controller's
  own max |e| over 0.9-1.7 s (metrics.disturbance_response).

Format study (``format_study``): set-point, DSMC #1, on the study's plant, for each format:
tracking RMSE (1-4 s), the RMS over 1-4 s of x - x_f64 (the position's difference from the
same run with the f64 C, in um: what the format costs), the measured QSD band (max |s| from the first sample after
the step at which |s| is inside the predicted band) against the predicted band: eq. (26)
sampling part lambda_a lambda_s / kbar, widened by the I/O quantisation (sensor
resolution, DAC LSB) as a perturbation bound, and for fixed point by
the DSMC report's ``qsd_analysis(plan)['qsd_quantised_um']`` (plus the DAC term). The
predictions are eq. (26)'s, i.e. for plant (5); on the ZOH plants they are for comparison.

Time metrics of 0 s (the run is inside the band from the first sample after the event) are
:class:`WithinFirstSample`: the number 0 in the CSV, "< T = 4 ms" in the text tables.
"""

from __future__ import annotations

import csv
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from ..controllers.dsmc.report import qsd_analysis
from ..controllers.generate import plan
from ..controllers.options import DEFAULT_FORMAT, Options
from ..design.discretise import discretise, qsd_width
from ..design.model import GAIN_PRESETS, PID_PRESETS, Design
from ..errors import DsmcError, RepresentationError
from ..render import markdown as md
from . import metrics as M
from .compiled import CController, parse_format_spec
from .plants import BoucWen, Creep, Dac, DiscretePlant, ForceStep, Sensor, ZohPlant, run_closed_loop
from .trajectories import Reference, setpoint_step, sinusoid, arbitrary_motion

EXPERIMENTS = ("setpoint", "sinusoid", "arbitrary", "disturbance")
# One default for generate and simulate: the study runs the format `generate` writes.
DEFAULT_FORMATS = DEFAULT_FORMAT
PLANTS = ("discrete", "zoh", "hysteresis")
# what each --plant is, for captions and plot titles
PLANT_NAMES = {"discrete": "discrete (model (5))", "zoh": "zoh (exact ZOH of (30))",
               "hysteresis": "hysteresis (exact ZOH of (30) + Bouc-Wen)"}
PID_CAPTION = "PID: generated C (--controller pid; Ki*T, Kd per sample, aligned error); DSMC: generated C"
# The study's two roles, as simulate --controllers names them: the sliding-mode controller
# under study (its law from --law: the paper's or the ZOH law) and the PID baseline. Roles of
# the study, not controller kinds (whose differences live in their plug-ins); the tables show
# the baseline's column first, as the paper's Table 1 does.
CONTROLLERS = ("dsmc", "pid")
UNDER_STUDY, BASELINE = CONTROLLERS


# ----------------------------------------------------------------------------------------
# The compiled controller in physical units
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


def design_for(gains: str, base: Design | None = None, own: tuple[bool, bool] = (False, False)) -> Design:
    """The design of one experiment: the paper's pairing (DSMC #1 with PID #1 for the
    set-point, #2 with #2 for tracking) on ``base``'s plant, sampling, limits and scaling,
    unless ``own`` = (DSMC gains given, PID gains given) says to keep the user's."""
    base = base or Design()
    pid = "pid1" if gains == "dsmc1" else "pid2"
    return base.with_(gains=base.gains if own[0] else GAIN_PRESETS[gains],
                      pid=base.pid if own[1] else PID_PRESETS[pid])


@dataclass(frozen=True)
class PlantOptions:
    """The simulator's [hysteresis] and [creep] (config sections): Bouc-Wen parameters for
    --plant hysteresis, and creep (off unless fraction > 0) for the ZOH plants."""

    hysteresis: dict = field(default_factory=dict)
    creep: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        for section, body in (("hysteresis", self.hysteresis), ("creep", self.creep)):
            for k, v in body.items():
                want_bool = k == "normalise_gain"
                if (isinstance(v, bool) != want_bool) or not isinstance(v, (int, float)):
                    raise DsmcError(f"{section}.{k}: wrong type; got {v!r}; expected "
                                    + ("true or false" if want_bool else "a number"))
        self.bouc_wen(), self.creep_element()  # out-of-range values fail here, before any run

    def bouc_wen(self) -> BoucWen:
        return BoucWen(**self.hysteresis)

    def creep_element(self) -> Optional[Creep]:
        return Creep(**self.creep) if self.creep.get("fraction", 0.0) else None


def make_plant(kind: str, design: Design, perturbation=None, options: PlantOptions | None = None):
    opts = options or PlantOptions()
    if kind == "discrete":
        return DiscretePlant(design, perturbation)
    if kind == "zoh":
        return ZohPlant(design, perturbation, creep=opts.creep_element())
    if kind == "hysteresis":
        return ZohPlant(design, perturbation, hysteresis=opts.bouc_wen(), creep=opts.creep_element())
    raise DsmcError(f"--plant: unknown plant; got {kind!r}; expected one of {', '.join(PLANTS)}")


@dataclass
class ExperimentResult:
    name: str
    gains: str
    reference: Reference
    pid: object  # Trace, or None where the study runs no PID
    dsmc: object  # Trace, or None where it runs no DSMC
    rows: list = field(default_factory=list)  # (metric, unit, pid, dsmc)
    design: Design | None = None  # the experiment's design (gains included)
    fmt_name: str = DEFAULT_FORMAT
    io: object = None  # Io
    plant: str = "discrete"  # the --plant it ran on
    law: str = "paper"  # the DSMC's law
    pid_gains: str = "pid1"  # pid1, pid2 (the paper's pairing) or own

    @property
    def t(self):
        return (self.dsmc if self.dsmc is not None else self.pid).t

    def runs(self) -> list[tuple[str, object]]:
        """(label, Trace) of the controllers that ran: the PID's first, as the tables show them."""
        return [(k, tr) for k, tr in (("PID", self.pid), ("DSMC", self.dsmc)) if tr is not None]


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
    # a CSV trajectory: the whole record after the first second (or after half of it, if shorter)
    w = (min(1.0, float(t[-1]) / 2), float(t[-1]))
    try:
        return _tracking_rows(name, ref, tr, w)
    except DsmcError as exc:
        src = ref.events.get("source", name)
        raise DsmcError(f"--csv {src}: {exc} (the CSV reference's metrics use {w[0]:g}-{w[1]:g} s)") from None


def run_experiment(name: str, plant_kind: str = "discrete", fmt_name: str = DEFAULT_FORMAT, *, io: Io = HARDWARE_IO,
                   base: Design | None = None, csv_ref: Reference | None = None,
                   controllers: dict | None = None, own: tuple[bool, bool] = (False, False),
                   plant_options: PlantOptions | None = None, law: str = "paper",
                   which: tuple[str, ...] = CONTROLLERS) -> ExperimentResult:
    """One experiment of section 4.3: the C PID and the C DSMC (with ``law``), same format, on one
    plant; ``which``: the controllers to run (of :data:`CONTROLLERS`), the others' traces None."""
    if not which or any(w not in CONTROLLERS for w in which):
        raise DsmcError(f"--controllers: unknown controller; got {','.join(which)!r}; expected dsmc, pid or dsmc,pid")
    gains = "dsmc1" if name == "setpoint" else "dsmc2"
    design = design_for(gains, base, own)
    pid_gains = "own" if own[1] else ("pid1" if gains == "dsmc1" else "pid2")
    if own[0]:
        gains = "own"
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
    sensor, dac = io.sensor(), io.dac()

    def cached(key, make):
        ctl = (controllers or {}).get(key)
        if ctl is None:
            ctl = make()
            if controllers is not None:
                controllers[key] = ctl
        return ctl

    def closed_loop(ctl):
        return run_closed_loop(ctl, make_plant(plant_kind, design, perturbation, plant_options), ref, sensor=sensor,
                               dac=dac)

    # only what was asked is built: a PID whose C this format cannot carry stops no DSMC-only study
    tr_d = (closed_loop(cached((gains, fmt_name, id(base), law), lambda: CController(design, fmt_name, law=law)))
            if UNDER_STUDY in which else None)
    tr_p = (closed_loop(cached(("pid", gains, fmt_name, id(base)), lambda: pid_controller(design, fmt_name)))
            if BASELINE in which else None)
    label = name if name != "csv" else ref.name
    md = _metrics(label, ref, tr_d) if tr_d is not None else None
    mp = _metrics(label, ref, tr_p) if tr_p is not None else None
    res = ExperimentResult(name, gains, ref, tr_p, tr_d, design=design, fmt_name=fmt_name, io=io,
                           plant=plant_kind, law=law, pid_gains=pid_gains)
    for k, (unit, _) in (md or mp).items():
        res.rows.append((k, unit, mp[k][1] if mp else None, md[k][1] if md else None))
    return res


def pid_controller(design: Design, fmt_name: str) -> CController:
    """The PID baseline's C in ``fmt_name``; where its integral gain does not fit a 32-bit
    accumulator (Ki T far below the proportional gain at fast T) and the spec names no
    accumulator, in the same word with a 64-bit one (``.fmt_name`` says which): the baseline is
    a reference, not the format under study."""
    try:
        return CController(design, fmt_name, controller="pid")
    except RepresentationError:
        fmt, opts, _ = parse_format_spec(fmt_name)
        if not fmt.is_fixed or "acc_bits" in opts:
            raise
        return CController(design, f"{fmt_name}/acc64", controller="pid")


def diverged(tr, limit_um: float = 1e3) -> bool:
    """A run that left the plausible range (|x| > limit) or ended on the output clamp."""
    x = np.asarray(tr.x)
    return bool(not np.all(np.isfinite(x)) or np.max(np.abs(x)) > limit_um
                or np.mean(np.abs(tr.u_cmd[-50:]) >= 9.99) > 0.5)


OSCILLATION_OF_FULLSCALE = 0.05  # |e| beyond this part of the full scale, swinging both ways, at the end
OSCILLATION_CROSSINGS = 6  # sign changes of e in the last quarter of the run that make it a swing


def oscillation(tr, x_fullscale: float) -> float | None:
    """The amplitude (um) of a sustained oscillation of a run that did not diverge: in its last
    quarter the error swings both ways (OSCILLATION_CROSSINGS sign changes at least) beyond
    OSCILLATION_OF_FULLSCALE of the full scale (3.2 um of 64); else None. Such a loop has no
    settling or recovery time to report."""
    e = np.asarray(tr.e, dtype=float)
    tail = e[len(e) * 3 // 4:]
    if tail.size < 8 or not np.all(np.isfinite(tail)):
        return None
    big = np.abs(tail) > OSCILLATION_OF_FULLSCALE * x_fullscale
    signs = np.sign(tail[big])
    if signs.size == 0 or int(np.count_nonzero(np.diff(signs))) < OSCILLATION_CROSSINGS:
        return None
    return float(np.max(np.abs(tail)))


def status(tr, design: Design | None) -> str | None:
    """'diverged', 'oscillates' or None: what the tables print instead of a run's numbers."""
    if diverged(tr):
        return "diverged"
    if oscillation(tr, (design or Design()).scaling.x_fullscale) is not None:
        return "oscillates"
    return None


# ----------------------------------------------------------------------------------------
# Format study
# ----------------------------------------------------------------------------------------

def predicted_band(design: Design, fmt_name: str, io: Io) -> tuple[float, float, str]:
    """(eq. 26 sampling part, prediction including quantisation, what it includes in words:
    e.g. "eq. 26 + quantisation of q15 + DAC", "eq. 26 + sensor/DAC as delta_p")."""
    dm = discretise(design)
    la = design.gains.lambda_a
    base = qsd_width(design, dm, 0.0)
    ksum = abs(dm.mbar) + abs(dm.bbar) + abs(dm.kbar)
    dac_lsb = Dac(bits=io.dac_bits).lsb if io.dac_bits else 0.0
    fmt, opts, spec = parse_format_spec(fmt_name)
    io_parts = [n for n, v in (("sensor", io.sensor_resolution), ("DAC", dac_lsb)) if v]
    if fmt.is_fixed:
        try:
            qa = qsd_analysis(plan(design, Options(fmt, **opts)), sensor_resolution=io.sensor_resolution or None)
        except Exception as exc:  # noqa: BLE001 -- prediction unavailable: say so, keep the row
            return base, math.nan, f"none: the quantisation analysis of {spec} failed ({type(exc).__name__})"
        pred = qa["qsd_quantised_um"] + la / abs(dm.kbar) * abs(dm.dbar) * dac_lsb / 2
        return base, pred, " + ".join(["eq. 26", f"quantisation of {spec}", *io_parts])
    dp = ksum * io.sensor_resolution / 2 + abs(dm.dbar) * dac_lsb / 2
    return base, base + la / abs(dm.kbar) * dp, (f"eq. 26 + {'/'.join(io_parts)} as delta_p" if dp else "eq. 26")


def measured_band(tr, band: float, t_from: float) -> float:
    """max |s| from the first sample at or after t_from at which |s| <= band (nan where the run
    has no sliding variable: a kind without an observer)."""
    if tr.s is None:
        return math.nan
    s = np.abs(np.asarray(tr.s))
    idx = np.nonzero((tr.t >= t_from - 1e-12) & (s <= band))[0] if math.isfinite(band) else \
        np.nonzero(tr.t >= t_from - 1e-12)[0]
    if idx.size == 0:
        return math.inf
    return float(np.max(s[idx[0]:]))


@dataclass
class FormatRow:
    """One format of the study. ``dx_f64_um``: RMS of x - x_f64 over 1-4 s, the position's
    difference from the same run with the f64 C (what the format costs, in um; 0 for f64)."""

    fmt: str
    rmse_um: float
    dx_f64_um: float
    band_measured_um: float
    band_eq26_um: float
    band_predicted_um: float
    prediction: str
    max_du_vs_f64_V: float


def format_study(formats, plant_kind: str = "discrete", io: Io = IDEAL_IO, base: Design | None = None,
                 controllers: dict | None = None, own: tuple[bool, bool] = (False, False),
                 plant_options: PlantOptions | None = None, law: str = "paper") -> tuple[list[FormatRow], dict]:
    """Set-point, DSMC #1 (or the user's gains), one run per format; returns the rows and {fmt: Trace}."""
    design = design_for("dsmc1", base, own)
    ref = setpoint_step(design.T)
    traces = {}
    for f in formats:
        key = ("own" if own[0] else "dsmc1", f, id(base), law)
        ctl = (controllers or {}).get(key)
        if ctl is None:
            ctl = CController(design, f, law=law)
            if controllers is not None:
                controllers[key] = ctl
        traces[f] = run_closed_loop(ctl, make_plant(plant_kind, design, None, plant_options), ref,
                                    sensor=io.sensor(), dac=io.dac())
    if "f64" not in traces:
        ctl = CController(design, "f64", law=law)
        traces_f64 = run_closed_loop(ctl, make_plant(plant_kind, design, None, plant_options), ref,
                                     sensor=io.sensor(), dac=io.dac())
    else:
        traces_f64 = traces["f64"]
    window = (1.0, float(ref.t[-1]))
    rows = []
    for f, tr in traces.items():
        r = M.rmse(tr.t, tr.e, window)
        dx = M.rmse(tr.t, np.asarray(tr.x) - np.asarray(traces_f64.x), window)
        base_w, pred, what = (predicted_band(design, f, io) if law == "paper" else
                              (math.nan, math.nan, "none: eq. 26 is the paper's law's band"))
        rows.append(FormatRow(parse_format_spec(f)[2], r, dx,
                              measured_band(tr, pred, ref.events["step"]), base_w, pred, what,
                              float(np.max(np.abs(tr.u_cmd - traces_f64.u_cmd)))))
    return rows, traces


# ----------------------------------------------------------------------------------------
# Output
# ----------------------------------------------------------------------------------------

class WithinFirstSample(float):
    """A time metric of 0 s: settled (or recovered) by the first sample after the event, i.e.
    in less than one sample time. It is the float 0.0 (the CSV keeps the number, arithmetic
    works); the text tables print ``text``, "< T = 4 ms"."""

    def __new__(cls, T: float):
        obj = super().__new__(cls, 0.0)
        obj.text = f"< T = {T * 1e3:g} ms"
        return obj


FIRST_SAMPLE_NOTE = "'< T': within the first sample after the event (a time of 0 on the sample grid)"


def _fmt(v: float) -> str:
    if isinstance(v, str):
        return v
    if getattr(v, "text", None):
        return v.text
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "n/a"
    if math.isinf(v):
        return "inf"
    if v == 0:
        return "0"
    return f"{v:.4g}"


def table_columns(results: list[ExperimentResult]) -> tuple[str, ...]:
    """The controllers' columns of the table: PID and DSMC, or the one that ran."""
    return tuple(k for k, _ in results[0].runs()) if results else ("PID", "DSMC")


def _row_label(r: ExperimentResult) -> str:
    """Who ran in this row: 'DSMC #1/PID #1', 'ZOH law/PID #2', 'given gains', or one of them alone."""
    dsmc = (f"{r.law.upper()} law" if r.law != "paper" else
            {"dsmc1": "DSMC #1", "dsmc2": "DSMC #2"}.get(r.gains, "given gains"))
    pid = {"pid1": "PID #1", "pid2": "PID #2"}.get(r.pid_gains, "given PID")
    if r.pid is None:
        return dsmc
    if r.dsmc is None:
        return pid
    if r.law == "paper":  # the pair as the paper's Table 1 names it
        return {"dsmc1": "DSMC #1/PID #1", "dsmc2": "DSMC #2/PID #2"}.get(r.gains, "given gains")
    return f"{dsmc}/" + {"dsmc1": "PID #1", "dsmc2": "PID #2"}.get(r.gains, "given PID")


def table_rows(results: list[ExperimentResult]) -> list[tuple]:
    """(metric, PID, DSMC, improvement %), or (metric, value) where one controller ran; a run
    that diverged or oscillates shows 'diverged' or 'oscillates' instead of numbers (an
    oscillating loop has no settling or recovery time)."""
    out = []
    for r in results:
        both = r.pid is not None and r.dsmc is not None
        pdiv = status(r.pid, r.design) if r.pid is not None else None
        ddiv = status(r.dsmc, r.design) if r.dsmc is not None else None
        T = (r.design or Design()).T
        for metric, unit, p, d in r.rows:
            imp = M.improvement_pct(p, d) if (both and math.isfinite(d) and not (pdiv or ddiv)) else math.nan
            if unit == "s":  # a time of 0: within the first sample, which the tables say in words
                p, d = (WithinFirstSample(T) if v == 0.0 else v for v in (p, d))
            p = pdiv or p
            d = ddiv or d
            label = f"{metric} [{unit}] ({_row_label(r)})"
            out.append((label, p, d, imp) if both else (label, p if r.dsmc is None else d))
    return out


def _first_sample_note(rows) -> list[str]:
    return [FIRST_SAMPLE_NOTE] if any(isinstance(v, WithinFirstSample) for r in rows for v in r[1:]) else []


def table_text(rows, caption: str, columns: tuple[str, ...] = ("PID", "DSMC")) -> str:
    """``columns``: the controllers' (``table_columns``); with two, the improvement follows."""
    n = len(columns)
    w = max([len(r[0]) for r in rows] + [6])
    c = max([10] + [len(_fmt(v)) for r in rows for v in r[1:1 + n]])
    head = f"{'metric':<{w}}" + "".join(f"  {k:>{c}}" for k in columns) + (f"  {'improv. %':>10}" if n == 2 else "")
    lines = [caption, head]
    for r in rows:
        lines.append(f"{r[0]:<{w}}" + "".join(f"  {_fmt(v):>{c}}" for v in r[1:1 + n])
                     + (f"  {_fmt(r[3]):>10}" if n == 2 else ""))
    return "\n".join(lines + _first_sample_note(rows))


def table_markdown(rows, caption: str, columns: tuple[str, ...] = ("PID", "DSMC")) -> str:
    n = len(columns)
    head = ["metric", *columns] + (["improvement %"] if n == 2 else [])
    lines = [md.caption(caption), "", "| " + " | ".join(head) + " |", "|---|" + "---:|" * (len(head) - 1)]
    for r in rows:
        lines.append(md.row(tuple(_fmt(v) if i else v for i, v in enumerate(r[:len(head)]))))
    note = _first_sample_note(rows)
    return "\n".join(lines + ([""] + note if note else [])) + "\n"


def table_csv_header(columns: tuple[str, ...] = ("PID", "DSMC")) -> tuple[str, ...]:
    """table1.csv's header: metric, then pid and/or dsmc, then improvement_pct with both."""
    return ("metric", *(k.lower() for k in columns), *(("improvement_pct",) if len(columns) == 2 else ()))


FORMAT_CSV_HEADER = ("format", "rmse_um", "rms_dx_vs_f64_um", "band_measured_um", "band_eq26_um",
                     "band_predicted_um", "prediction", "max_du_vs_f64_V")


def format_csv_rows(rows: list[FormatRow]) -> list[tuple]:
    """formats.csv's rows, in the order of FORMAT_CSV_HEADER."""
    return [tuple(vars(r).values()) for r in rows]


def write_csv(path: Path, header, rows) -> None:
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for r in rows:
            w.writerow([("" if (isinstance(v, float) and math.isnan(v)) else v) for v in r])


def format_text(rows: list[FormatRow]) -> str:
    w = max([7] + [len(r.fmt) for r in rows])
    head = (f"{'format':<{w}} {'RMSE um':>10} {'rms x-x_f64 um':>14} {'|s| meas':>10} {'eq26':>10} "
            f"{'predicted':>10}  {'max|du| vs f64 V':>16}  prediction")
    lines = [head]
    for r in rows:
        lines.append(f"{r.fmt:<{w}} {_fmt(r.rmse_um):>10} {_fmt(r.dx_f64_um):>14} {_fmt(r.band_measured_um):>10} "
                     f"{_fmt(r.band_eq26_um):>10} {_fmt(r.band_predicted_um):>10}  {_fmt(r.max_du_vs_f64_V):>16}  "
                     f"{r.prediction}")
    return "\n".join(lines)


def format_markdown(rows: list[FormatRow], caption: str) -> str:
    lines = [md.caption(caption), "",
             "| format | RMSE (1-4 s) um | RMS of x - x_f64 (1-4 s) um | measured max abs(s) um | "
             "eq. 26 band um | predicted band um | max abs(du) vs f64 V | prediction |",
             "|---|---:|---:|---:|---:|---:|---:|---|"]
    for r in rows:
        lines.append(md.row((r.fmt, _fmt(r.rmse_um), _fmt(r.dx_f64_um), _fmt(r.band_measured_um), _fmt(r.band_eq26_um),
                             _fmt(r.band_predicted_um), _fmt(r.max_du_vs_f64_V), r.prediction)))
    return "\n".join(lines) + "\n"


def axis_limits(reference_x, traces: dict, fullscale: float = 64.0
                ) -> tuple[tuple[float, float], float, list[str]]:
    """The position axis, the error axis' half-height and the divergence notes of one plot.

    The axes are set by the reference, not by a run that left: position c +- H with c the
    middle of the reference and H = 0.75 span + margin (1.5 x the span, margin max(0.5 um,
    5 % of the span)), widened to hold every run that did not diverge; error +- H, widened
    likewise. A diverged run (``diverged``) is clipped and named in a note: 'DSMC diverges
    (|x| up to N um)'."""
    xr = np.asarray(reference_x, dtype=float)
    lo_r, hi_r = float(np.min(xr)), float(np.max(xr))
    span = hi_r - lo_r
    half = 0.75 * span + max(0.5, 0.05 * span)
    c = (lo_r + hi_r) / 2
    lo, hi, e_half = c - half, c + half, half
    notes = []
    for label, tr in traces.items():
        x = np.asarray(tr.x, dtype=float)
        if diverged(tr):
            fin = x[np.isfinite(x)]
            peak = float(np.max(np.abs(fin))) if fin.size else math.inf
            notes.append(f"{label} diverges (|x| up to {peak:.0f} um)" if math.isfinite(peak) and fin.size == x.size
                         else f"{label} diverges (|x| not finite)")
            continue
        amp = oscillation(tr, fullscale)
        if amp is not None:
            notes.append(f"{label} oscillates (|e| up to {amp:.3g} um at the end)")
        pad = 0.05 * max(float(np.max(x) - np.min(x)), span, 1.0)
        lo, hi = min(lo, float(np.min(x)) - pad), max(hi, float(np.max(x)) + pad)
        e_half = max(e_half, 1.05 * float(np.max(np.abs(np.asarray(tr.e, dtype=float)))))
    return (lo, hi), e_half, notes


def _pyplot():
    import matplotlib  # optional (the [plot] extra): imported only when plots are asked for

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


# How each run is drawn: the DSMC solid, the PID dashed above it (where the two overlap the
# PID's dashes stay visible on the DSMC's line), the reference dotted in dark grey.
STYLES = {"reference": dict(color="0.2", ls=":", lw=1.4, zorder=4),
          "DSMC": dict(color="C0", ls="-", lw=1.8, zorder=2),
          "PID": dict(color="C1", ls=(0, (5, 2)), lw=1.4, zorder=3)}


def _beside(ax, **kw) -> None:
    """The axes' legend outside it, to the right (constrained layout makes room for it), so
    that it hides no data."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=8, **kw)


def figure(r: ExperimentResult):
    """The matplotlib Figure of one experiment (see ``plot``); the caller saves and closes it."""
    plt = _pyplot()
    design = r.design or design_for(r.gains)
    runs = r.runs()
    n_axes = 5 if r.dsmc is not None else 3  # s and its change are the DSMC's
    fig, ax = plt.subplots(n_axes, 1, figsize=(9, 12 * n_axes / 5 + 0.4 * (n_axes < 5)), sharex=True,
                           layout="constrained")
    t = r.t
    # a diverged run is faded and drawn beneath the other, so that it hides nothing
    style = {k: {**STYLES[k], **(dict(alpha=0.4, zorder=1) if diverged(tr) else {})} for k, tr in runs}
    ax[0].plot(t, r.reference.x, label="reference", **STYLES["reference"])
    for k, tr in runs:
        ax[0].plot(t, tr.x, label=k, **style[k])
        ax[1].plot(t, tr.e, label=k, **style[k])
        ax[2].plot(t, tr.u, label=k, **{**style[k], "alpha": 1.0})
    ax[0].set_ylabel("x (um)")
    _beside(ax[0])
    ax[1].set_ylabel("e (um)")
    (lo, hi), e_half, notes = axis_limits(r.reference.x, dict(runs), design.scaling.x_fullscale)
    ax[0].set_ylim(lo, hi)
    ax[1].set_ylim(-e_half, e_half)
    if notes:
        for a in ax[:2]:
            a.text(0.01, 0.97, "\n".join(notes) + " (axis clipped)", transform=a.transAxes, va="top", ha="left",
                   color="r", fontsize=8, bbox=dict(facecolor="white", edgecolor="r", alpha=0.8))
    ax[2].set_ylabel("u (V)")
    if r.dsmc is None:
        ax[2].set_xlabel("t (s)")
    else:
        _s_axes(ax[3], ax[4], r, t)
    for a in ax:
        a.grid(True, alpha=0.35, lw=0.6)
    who = " and ".join(k for k, _ in reversed(runs))  # "DSMC and PID", as the titles always said
    fig.suptitle(f"{r.name}: {who} as generated {r.fmt_name} C on plant "
                 f"{PLANT_NAMES.get(r.plant, r.plant)}", fontsize=10)
    return fig


def _s_axes(ax_s, ax_ds, r: ExperimentResult, t) -> None:
    """The DSMC's sliding variable with the predicted QSD bands, and its change per sample."""
    band, pred, _ = predicted_band(r.design or design_for(r.gains), r.fmt_name, r.io or HARDWARE_IO)
    if r.dsmc.s is not None:
        ax_s.plot(t, r.dsmc.s, label="s (DSMC)", **STYLES["DSMC"])
    ax_s.axhline(band, color="r", ls=":", label="QSD eq. 26:\n+-lambda_a lambda_s/kbar")
    ax_s.axhline(-band, color="r", ls=":")
    if math.isfinite(pred) and pred != band:
        ax_s.axhline(pred, color="m", ls="--", label=f"QSD predicted with\n{r.fmt_name} and I/O\nquantisation")
        ax_s.axhline(-pred, color="m", ls="--")
    ax_s.set_ylabel("s (um)")
    _beside(ax_s)
    if r.dsmc.s is not None:
        ax_ds.plot(t[1:], np.diff(r.dsmc.s), label="s_k - s_k-1", **STYLES["DSMC"])
    ax_ds.set_ylabel("ds (um)")
    ax_ds.set_xlabel("t (s)")
    _beside(ax_ds)


def plot(results: list[ExperimentResult], out: Path) -> list[Path]:
    """PNG per experiment in the manner of the paper's Figs. 4-10: reference and position,
    error, control action, s_k with the predicted QSD band (eq. 26, and with the
    quantisation widening of the format and the I/O), and its change s_k - s_k-1. The
    position and error axes follow the reference (``axis_limits``): a diverged run is
    clipped and named in the axes instead of flattening the other."""
    plt = _pyplot()
    paths = []
    for r in results:
        fig = figure(r)
        p = out / f"{r.name}.png"
        try:
            fig.savefig(p, dpi=90)
        finally:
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
    format_rows: list | None  # None: no format study (it is the DSMC's; a PID-only study has none)
    format_caption: str | None
    seconds: float
    columns: tuple[str, ...] = ("PID", "DSMC")  # the table's controllers (table_columns)


def run_study(experiments=EXPERIMENTS, plant_kind: str = "discrete", formats=(DEFAULT_FORMATS,), *, io: Io = HARDWARE_IO,
              csv_ref: Reference | None = None, format_io: Io | None = None, base: Design | None = None,
              own: tuple[bool, bool] = (False, False), plant_options: PlantOptions | None = None,
              law: str = "paper", which: tuple[str, ...] = CONTROLLERS) -> Study:
    """``base``: plant, sampling, limits and scaling of every experiment (default the
    paper's); ``own``: keep base's DSMC / PID gains instead of the paper's pairing; ``law``:
    the DSMC's (``--law zoh``: its gains come from its rule, the PID keeps the pairing);
    ``which``: the controllers to run (simulate --controllers), the table, the plots and the
    format study (the DSMC's) hold only those."""
    t0 = time.perf_counter()
    controllers: dict = {}
    formats = [parse_format_spec(f)[2] for f in formats]
    if not formats:
        raise DsmcError("--formats: empty; expected e.g. f32 or f64,f32,q31,q15")
    exps = list(experiments) + (["csv"] if csv_ref is not None else [])
    results = [run_experiment(e, plant_kind, formats[0], io=io, csv_ref=csv_ref, controllers=controllers,
                              base=base, own=own, plant_options=plant_options, law=law, which=which) for e in exps]
    io_txt = (f"sensor {io.sensor_resolution * 1e3:g} nm" if io.sensor_resolution else "ideal sensor") + \
        (f" + noise {io.sensor_noise:g} um" if io.sensor_noise else "") + \
        (f", {io.dac_bits}-bit +-10 V DAC" if io.dac_bits else ", ideal DAC")
    dsmc_who = ("the ZOH law with its derived gains" if law == "zoh" else
                "the given DSMC gains" if own[0] else "DSMC #1 (set-point) / #2 (tracking)")
    pid_who = "the given PID gains" if own[1] else "PID #1 / #2"
    model = "" if base is None else ", the given model"
    head = f"Table 1 (simulated): plant {PLANT_NAMES.get(plant_kind, plant_kind)}, {io_txt}, "
    if BASELINE not in which:
        caption = f"{head}DSMC in {formats[0]} C (generated); gains: {dsmc_who}{model}."
    elif UNDER_STUDY not in which:
        caption = (f"{head}PID in {formats[0]} C; gains: {pid_who}{model}. "
                   f"{PID_CAPTION.split('; DSMC')[0]}.")
    else:
        caption = (f"{head}DSMC and PID in {formats[0]} C; gains: {dsmc_who}, {pid_who}{model}. "
                   f"{PID_CAPTION}. Improvement = 100 (PID - DSMC) / PID.")
    columns = table_columns(results)
    if UNDER_STUDY not in which:  # the format study runs the DSMC: none without it
        return Study(results, table_rows(results), caption, None, None, time.perf_counter() - t0, columns)
    fio = format_io if format_io is not None else IDEAL_IO
    frows, _ = format_study(formats, plant_kind, fio, controllers=controllers,
                            base=base, own=own, plant_options=plant_options, law=law)
    dsmc_g = "the ZOH law" if law == "zoh" else "the given DSMC gains" if own[0] else "DSMC #1"
    fio_txt = ("ideal I/O (only the format quantises)" if fio == IDEAL_IO else
               (f"sensor {fio.sensor_resolution * 1e3:g} nm" if fio.sensor_resolution else "ideal sensor")
               + (f" + noise {fio.sensor_noise:g} um" if fio.sensor_noise else "")
               + (f", {fio.dac_bits}-bit +-10 V DAC" if fio.dac_bits else ", ideal DAC"))
    fcap = (f"Format study: set-point 20 um at 1 s, {dsmc_g}, plant {PLANT_NAMES.get(plant_kind, plant_kind)}, "
            f"{fio_txt}; rms x-x_f64 = RMS over 1-4 s of the position's difference from the same run with the "
            "f64 C (what the format costs); 'inf' = |s| never inside the predicted band after the step"
            + ("" if plant_kind == "discrete" else "; the bands are predicted for model (5), not for this plant"))
    return Study(results, table_rows(results), caption, frows, fcap, time.perf_counter() - t0, columns)

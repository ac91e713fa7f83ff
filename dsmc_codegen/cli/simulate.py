"""``dsmc-codegen simulate``: the closed-loop study of the generated C (sim.study)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ..controllers.registry import LAWS
from ..design.config import load_toml
from ..design.model import Design
from ..errors import DsmcError, tag_warning
from ..sim.study import (CONTROLLERS, DEFAULT_FORMATS, EXPERIMENTS, FORMAT_CSV_HEADER, PLANTS, UNDER_STUDY, Io,
                         PlantOptions, diverged, format_csv_rows, format_markdown, format_text, oscillation, plot,
                         run_study, table_csv_header, table_markdown, table_text, write_csv)
from ..sim.compiled import SPEC_GROUPINGS, parse_format_spec
from ..sim.trajectories import load_csv
from .flags import SIMULATE_HELP, Once, add_design_flags, design_and_output, flags_mapping
from .streams import add_quiet, note, result, warn

CONTROLLER_VALUES = "dsmc, pid or dsmc,pid"


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("simulate", help=SIMULATE_HELP,
                              description="Without design flags: the paper's actuator and gain pairing. With "
                              "--config or model/gain flags: that plant (and those gains, if given, in every "
                              "experiment).")
    add_design_flags(p)
    p.add_argument("--experiments", default=",".join(EXPERIMENTS),
                   help=f"comma-separated subset of {','.join(EXPERIMENTS)} (default all)")
    p.add_argument("--controllers", metavar="dsmc|pid|dsmc,pid", default=None, action=Once,
                   help="the controllers to run (default dsmc,pid): --controllers dsmc leaves the PID out (the ZOH "
                        "law of --law zoh is a DSMC too), --controllers pid the DSMC and its format study; the "
                        "table, its CSV and the plots hold only those")
    p.add_argument("--plant", default=None, choices=PLANTS,
                   help="discrete: eq. (5); zoh: exact ZOH of (30); hysteresis: ZOH + Bouc-Wen (default discrete; zoh "
                        "when a --law or --laws is zoh: that law is designed for the real sampled plant)")
    p.add_argument("--law", choices=tuple(LAWS), default=None,
                   help="the DSMC's law, as for generate: paper (default) or zoh")
    p.add_argument("--laws", metavar="L1,L2", default=None,
                   help="several laws side by side, e.g. paper,zoh: the study for each, its tables and plots in "
                        "DIR/<law>/")
    p.add_argument("--formats", default=None,
                   help="comma-separated number formats, e.g. f64,f32,q31,q15,q15/acc64,q15/di (fixed point: "
                        f"/acc32|/acc64 and {'|'.join('/' + g for g in SPEC_GROUPINGS)}); the first is the DSMC's and "
                        "the PID's of the table (both "
                        f"generated C), all go into the format study (default {DEFAULT_FORMATS})")
    p.add_argument("--out", default="simulation", metavar="DIR", help="output directory (default simulation/)")
    p.add_argument("--sensor-noise", type=float, default=0.0, metavar="STD",
                   help="Gaussian sensor noise, um standard deviation (default 0)")
    p.add_argument("--ideal-io", action="store_true",
                   help="no sensor quantisation (default 25 nm) and no DAC (default 16 bit +-10 V)")
    p.add_argument("--no-plots", action="store_true", help="do not write PNG plots")
    p.add_argument("--csv", metavar="FILE", help="also run a reference trajectory from a time,position CSV")
    add_quiet(p)
    p.set_defaults(command="simulate")
    return p


def cmd_simulate(args) -> int:
    which = parse_controllers(args.controllers)
    exps = [e.strip() for e in str(args.experiments).split(",") if e.strip()]
    for e in exps:
        if e not in EXPERIMENTS:
            raise DsmcError(f"--experiments: unknown experiment; got {e!r}; expected a subset of "
                            f"{','.join(EXPERIMENTS)}")
    laws = _laws(args, cfg_law=None)
    if UNDER_STUDY not in which and (args.law is not None or args.laws is not None):
        given = f"--law {args.law}" if args.law is not None else f"--laws {args.laws}"
        raise DsmcError(f"--controllers: the PID alone runs no DSMC law; got --controllers pid with {given}; expected "
                        f"--controllers dsmc or dsmc,pid with a law, or no {given.split()[0]}. hint: --plant zoh runs "
                        "the PID on the exact ZOH plant")
    plant = args.plant or ("zoh" if "zoh" in laws else "discrete")
    if plant not in PLANTS:
        raise DsmcError(f"--plant: unknown plant; got {plant!r}; expected one of {', '.join(PLANTS)}")
    flags = flags_mapping(args)
    cfg = load_toml(args.config) if args.config else {}  # read once: design, and which sections were given
    base, output = design_and_output(args, cfg)
    noise = float(getattr(args, "sensor_noise", 0.0) or 0.0)
    fs = base.scaling.x_fullscale
    if not (math.isfinite(noise) and 0.0 <= noise <= fs):  # beyond the full scale the sensor reads noise only
        raise DsmcError(f"--sensor-noise: out of range; got {noise!r} um; expected 0 <= STD <= x_fullscale = "
                        f"{fs:g} um, a standard deviation")
    io = Io(0.0, noise, 0) if args.ideal_io else Io(0.025, noise, 16)
    custom = bool(args.config) or any(flags[k] for k in ("plant", "sampling", "limits", "scaling"))
    own = (bool(flags["gains"] or cfg.get("gains")), bool(flags["pid"] or cfg.get("pid")))
    if not custom and not any(own):
        base = None
    formats = [f.strip() for f in str(args.formats or output.get("format", DEFAULT_FORMATS)).split(",") if f.strip()]
    _check_formats(formats, "--formats" if args.formats else "[output] format")
    if UNDER_STUDY not in which and len(formats) > 1:
        note(args, f"--formats: the format study is the DSMC's; with --controllers pid only the first format, "
                   f"{formats[0]}, runs (the PID's)")
    csv_ref = load_csv(args.csv, (base or Design()).T) if getattr(args, "csv", None) else None
    if not exps and csv_ref is None:
        raise DsmcError("--experiments: empty; expected e.g. setpoint,sinusoid")
    popts = PlantOptions(dict(cfg.get("hysteresis", {})), dict(cfg.get("creep", {})))
    if args.law is None and args.laws is None and "law" in output:  # the TOML's [gains] law, as generate reads it
        laws = _laws(args, cfg_law=output["law"])
        plant = args.plant or ("zoh" if "zoh" in laws else "discrete")
    out_root = Path(args.out)
    for law in laws:
        out = out_root / law if len(laws) > 1 else out_root
        st = run_study(exps, plant, formats, io=io, csv_ref=csv_ref, base=base, own=own, plant_options=popts,
                       law=law, which=which)
        _write_study(args, st, out, plant)
    return 0


def parse_controllers(text: str | None) -> tuple[str, ...]:
    """--controllers: dsmc, pid or both, comma-separated in any order, each once (None: both);
    in :data:`CONTROLLERS`' order."""
    if text is None:
        return CONTROLLERS
    hint = "hint: --controllers dsmc leaves the PID out"
    items = [w.strip() for w in str(text).split(",")]
    if not all(items):
        raise DsmcError(f"--controllers: an empty item; got {text!r}; expected {CONTROLLER_VALUES}. {hint}")
    for w in items:
        if w not in CONTROLLERS:
            where = f"{w!r} in {text!r}" if len(items) > 1 else repr(w)
            raise DsmcError(f"--controllers: unknown controller; got {where}; expected {CONTROLLER_VALUES}. {hint}")
    if len(set(items)) != len(items):
        raise DsmcError(f"--controllers: each controller once; got {text!r}; expected {CONTROLLER_VALUES}. {hint}")
    return tuple(c for c in CONTROLLERS if c in items)


def _laws(args, cfg_law: str | None) -> list[str]:
    """The laws to run: --laws L1,L2, or --law L, or the config's, or the paper's; each known."""
    if args.laws is not None and args.law is not None:
        raise DsmcError(f"--laws: one of --law and --laws; got --law {args.law} and --laws {args.laws}; expected "
                        "either")
    text = args.laws if args.laws is not None else (args.law or cfg_law or "paper")
    laws = [w.strip() for w in str(text).split(",") if w.strip()]
    for w in laws:
        if w not in LAWS:
            raise DsmcError(f"--laws: unknown law; got {w!r}; expected {' or '.join(LAWS)}, comma-separated")
    if not laws or len(set(laws)) != len(laws):
        raise DsmcError(f"--laws: each law once; got {text!r}; expected e.g. paper,zoh")
    return laws


def _write_study(args, st, out: Path, plant: str) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise DsmcError(f"--out: cannot create the directory; got {exc}; expected a writable path") from None
    result(args, table_text(st.table, st.caption, st.columns))
    (out / "table1.md").write_text(table_markdown(st.table, st.caption, st.columns), encoding="utf-8")
    write_csv(out / "table1.csv", table_csv_header(st.columns), st.table)
    written = [out / "table1.md", out / "table1.csv"]
    if st.format_rows is not None:
        result(args)
        result(args, st.format_caption)
        result(args, format_text(st.format_rows))
        (out / "formats.md").write_text(format_markdown(st.format_rows, st.format_caption), encoding="utf-8")
        write_csv(out / "formats.csv", FORMAT_CSV_HEADER, format_csv_rows(st.format_rows))
        written += [out / "formats.md", out / "formats.csv"]
    for r in st.results:
        for what, tr in r.runs():
            if what == "DSMC" and r.law != "paper":
                what = f"{r.law.upper()} law"
            if diverged(tr):
                warn(tag_warning("simulate-diverges", f"{r.name}: the {what} diverges on plant {plant} (|x| or u "
                                 "on the clamp)"))
            elif (amp := oscillation(tr, (r.design or Design()).scaling.x_fullscale)) is not None:
                warn(tag_warning("simulate-oscillates", f"{r.name}: the {what} oscillates on plant {plant} (|e| up "
                                 f"to {amp:.3g} um in the last quarter of the run; no settling or recovery time is "
                                 "given for it)"))
    if not args.no_plots:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            warn(tag_warning("simulate-no-plots", "plots skipped: pip install matplotlib (or '.[plot]')"))
        else:
            for p in plot(st.results, out):
                result(args, f"wrote {p}")
    result(args, f"wrote {', '.join(str(p) for p in written)} ({st.seconds:.1f} s)")


def _check_formats(formats: list[str], where: str) -> None:
    """Every item of the format list parses, or one line naming ``where`` and the item
    (the parsers name the flag of generate, --fixed or --float, which simulate has not)."""
    for item in formats:
        try:
            parse_format_spec(item)
        except DsmcError as exc:
            msg = str(exc)
            for flag in ("--formats: ", "--fixed: ", "--float: "):
                if msg.startswith(flag):
                    msg = msg[len(flag):]
                    break
            raise DsmcError(f"{where}: bad item {item!r}: {msg}") from None

"""The ``dsmc-codegen`` command: parse, call the pure API, write, report on stderr.

Exit status: 0 ok, 2 bad input or usage (one line, nothing written), 1 a failed build
or verification.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

from . import __version__
from .config import design_from_mapping, load_toml, merge
from .emit import derived_summary, design_summary, emit
from .errors import BuildError, DsmcError, VerificationError
from .formats import parse_fixed, parse_float
from .model import GAIN_PRESETS, PID_PRESETS
from .profiles import PROFILES, profile

SUBCOMMANDS = ("generate", "verify", "simulate")
DEFAULT_FORMAT = "q15"
CONTROLLERS = ("dsmc", "pid")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2, as for every other user mistake
        self.exit(2, f"{self.prog}: error: {message}. hint: {self.prog} --help\n")


def _add_design_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="FILE", help="TOML file with [plant], [sampling], [gains], [limits], "
                   "[scaling], [pid], [output] (see examples/plant.toml); flags override it")
    m = p.add_argument_group("plant model (one form; default: the paper's actuator, eq. 30)")
    m.add_argument("--b", type=float, help="damping b = B/M, 1/s")
    m.add_argument("--k", type=float, help="stiffness k = K/M, 1/s^2")
    m.add_argument("--d", type=float, help="input gain d = D/M, um/(V s^2)")
    for name, doc in (("M", "mass"), ("B", "damping coefficient"), ("K", "stiffness"), ("D", "piezo coefficient")):
        m.add_argument(f"--{name}", dest=f"big_{name}", type=float, help=f"{doc} of eq. (1)")
    m.add_argument("--num", type=_float_list, help="transfer-function numerator, comma-separated: d")
    m.add_argument("--den", type=_float_list, help="transfer-function denominator, comma-separated: a2,a1,a0")
    s = p.add_argument_group("sampling, gains, limits, scaling")
    s.add_argument("--T", type=float, help="sampling time, s (default 0.004)")
    s.add_argument("--gains", choices=sorted(GAIN_PRESETS), help="gain preset (default dsmc1: the paper's DSMC #1)")
    s.add_argument("--lambda-p", type=float, help="lambda_p of the sliding function (dimensionless)")
    s.add_argument("--lambda-i", type=float, help="lambda_i of the sliding function (dimensionless)")
    s.add_argument("--lambda-s", type=float, help="switching gain lambda_s, um (divided by dbar it is V)")
    s.add_argument("--phi", type=float, help="boundary layer thickness phi, um")
    s.add_argument("--delta-p", type=float, help="bound on the perturbation estimation error |p~|, for the QSD")
    s.add_argument("--pid", choices=sorted(PID_PRESETS), help="PID baseline preset (default pid1)")
    s.add_argument("--kp", type=float, help="PID proportional gain Kp, V/um (overrides the preset)")
    s.add_argument("--ki", type=float, help="PID integral gain Ki, V/(um s): the term is Ki T sum(e)")
    s.add_argument("--kd", type=float, help="PID derivative gain Kd, V/um per sample: the term is Kd (e_k - e_k-1)")
    s.add_argument("--u-min", type=float, help="output lower limit, V (default -10)")
    s.add_argument("--u-max", type=float, help="output upper limit, V (default 10)")
    s.add_argument("--x-fullscale", type=float, help="position full scale, um (default 64)")
    s.add_argument("--u-fullscale", type=float, help="voltage full scale, V (default 10)")


def _float_list(text: str) -> list[float]:
    try:
        return [float(v) for v in text.replace(" ", "").split(",") if v]
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a comma-separated list of numbers: {text!r}") from None


def _flags_mapping(a: argparse.Namespace) -> dict:
    plant = {k: getattr(a, k) for k in ("b", "k", "d", "num", "den") if getattr(a, k) is not None}
    plant.update({n: getattr(a, f"big_{n}") for n in "MBKD" if getattr(a, f"big_{n}") is not None})
    gains = {k: getattr(a, k) for k in ("lambda_p", "lambda_i", "lambda_s", "phi", "delta_p")
             if getattr(a, k) is not None}
    if a.gains:
        gains["preset"] = a.gains
    out = {
        "plant": plant,
        "sampling": {"T": a.T} if a.T is not None else {},
        "gains": gains,
        "limits": {k: getattr(a, k) for k in ("u_min", "u_max") if getattr(a, k) is not None},
        "scaling": {k: getattr(a, k) for k in ("x_fullscale", "u_fullscale") if getattr(a, k) is not None},
        "pid": {**({"preset": a.pid} if a.pid else {}),
                **{k: getattr(a, k) for k in ("kp", "ki", "kd") if getattr(a, k, None) is not None}},
    }
    return out


def _design_and_output(a: argparse.Namespace, file_data: dict | None = None):
    """The design and the [output] section from --config (or ``file_data``, the file
    already read) and the flags, which override the file key by key."""
    file_data = dict(file_data if file_data is not None else (load_toml(a.config) if a.config else {}))
    output = dict(file_data.pop("output", {}))
    flags = _flags_mapping(a)
    data = merge(file_data, flags)
    design = design_from_mapping(data, Path(a.config).name if a.config else "flags")
    return design, output


def _parser() -> argparse.ArgumentParser:
    top = _Parser(prog="dsmc-codegen", description="C code for the discrete-time sliding mode controller of "
                  "Xu (IET CTA 2013): float or fixed point, proven through cffi against a Python reference.",
                  epilog="With no subcommand, 'generate' is meant: dsmc-codegen --fixed q15 writes the C files.")
    top.add_argument("--version", action="version", version=f"dsmc-codegen {__version__}")
    sub = top.add_subparsers(dest="command", parser_class=_Parser)

    g = sub.add_parser("generate", help="write the C files (the default)",
                       description="Write P.h, P.c and the runtime headers, after proving them through cffi.")
    _add_design_flags(g)
    fmt = g.add_mutually_exclusive_group()
    fmt.add_argument("--float", dest="float_fmt", metavar="f32|f64", help="float format")
    fmt.add_argument("--fixed", dest="fixed_fmt", metavar="FMT", help="fixed-point format: q15, q31, q7 or Qm.n")
    g.add_argument("--acc", type=int, choices=(32, 64), help="fixed point: accumulator bits (default 32 for "
                   "8/16-bit words, 64 for 32-bit words)")
    g.add_argument("--rounding", choices=("nearest", "floor"), help="fixed point: rounding of every shift "
                   "(default nearest)")
    g.add_argument("--grouping", choices=("sig", "ed", "di"), help="fixed point: how the law is grouped; sig: one "
                   "product per input word on a common scale, fastest on every target (default with a 32-bit "
                   "accumulator); ed, di: per-coefficient shifts, a smaller error bound (default with --acc 64: "
                   "the smallest bound); see the report")
    g.add_argument("--controller", metavar="dsmc|pid", help="dsmc (default): the sliding mode controller; pid: "
                   "the PID baseline of eq. (31) with the [pid] gains (--pid pid1|pid2, --kp --ki --kd)")
    g.add_argument("--target", help="the processor the files are for: " + ", ".join(PROFILES) + "; shapes the "
                   "runtime's shift path and says in the report which format is the faster choice there")
    g.add_argument("--prefix", help="prefix of every C symbol and the file names (default dsmc, or pid for "
                   "--controller pid)")
    g.add_argument("--out", metavar="DIR", help="output directory (default: the current directory)")
    g.add_argument("--force", action="store_true", help="overwrite files not generated by dsmc-codegen")
    g.add_argument("--no-verify", action="store_true", help="skip the cffi proof (no C compiler needed)")
    g.add_argument("--vectors", type=int, default=20_000, help="vectors for the proof (default 20000)")

    v = sub.add_parser("verify", help="prove a directory of generated files against the reference",
                       description="Compile DIR with cffi and compare every step with the Python reference; "
                       "exit 1 on a mismatch.")
    v.add_argument("dir", metavar="DIR")
    v.add_argument("--prefix", help="which controller in DIR (default: the only one)")
    v.add_argument("--vectors", type=int, help="number of vectors (default 100000 on the host, 2000 on a "
                   "simulated processor)")
    v.add_argument("--seed", type=int, default=0)
    v.add_argument("--sanitize", action="store_true", help="build with -fsanitize=undefined")
    v.add_argument("--target", default="host", help="run on a simulated processor: host, avr, cortex-m0, "
                   "cortex-m4, cortex-m4f, rv32, stm8 (default host, through cffi)")
    v.add_argument("--json", metavar="FILE", help="with --target: also write the result (counts, bytes, stack) "
                   "as JSON")
    from .simulate import add_parser as add_simulate

    add_simulate(sub)
    return top


def _resolve_format(a, output: dict):
    if a.float_fmt:
        return parse_float(a.float_fmt)
    if a.fixed_fmt:
        return parse_fixed(a.fixed_fmt)
    name = output.get("format", DEFAULT_FORMAT)
    return parse_float(name) if str(name).lower().startswith("f") else parse_fixed(name)


def cmd_generate(a) -> int:
    design, output = _design_and_output(a)
    fmt = _resolve_format(a, output)
    controller = a.controller or output.get("controller", "dsmc")
    if controller not in CONTROLLERS:
        raise DsmcError(f"--controller: unknown controller; got {controller!r}; expected dsmc or pid")
    prefix = a.prefix or output.get("prefix", controller)
    out_dir = Path(a.out or output.get("out", "."))
    extra_lines: list[str] = []
    target = a.target or output.get("target")
    profile(target)  # an unknown name is refused before anything else happens
    if controller == "pid":
        return _generate_pid(a, design, output, fmt, prefix, out_dir, target)
    if fmt.is_fixed:
        from .quantise import plan_fixed
        from .report import report_summary_lines

        plan = plan_fixed(design, fmt, acc_bits=a.acc or output.get("acc"),
                          rounding=a.rounding or output.get("rounding", "nearest"),
                          grouping=a.grouping or output.get("grouping"))
        files = emit(design, fmt, prefix, plan=plan, target=target)
        extra_lines = report_summary_lines(plan, r=json.loads(files[f"{prefix}_report.json"]))
    else:
        if a.acc or a.rounding or a.grouping:
            raise DsmcError(f"--{'acc' if a.acc else 'rounding' if a.rounding else 'grouping'}: a fixed-point "
                            f"option; got it with --float {fmt.name}; expected --fixed FMT, or no such option")
        files = emit(design, fmt, prefix, target=target)
        if target:
            from .profiles import advice

            extra_lines = [f"target {target}: {line}" for line in advice(profile(target), fmt.name, None)]
    return _prove_and_write(a, design, files, prefix, out_dir, f"DSMC step, {fmt.name}, prefix {prefix}",
                            design_summary(design) + derived_summary(design) + extra_lines, target)


def _prove_and_write(a, design, files: dict, prefix: str, out_dir: Path, what: str, summary: list[str],
                     target: str | None = None) -> int:
    """Check the destination, print the summary, prove the files through cffi (unless
    --no-verify) and, with --target T, on T's simulator too where its toolchain is
    installed; only then write them: a failed proof writes nothing."""
    from .verify import verify
    from .writer import check_writable, write_files

    err = sys.stderr
    check_writable(out_dir, files, a.force)
    print(f"dsmc-codegen {__version__}: {what}", file=err)
    for line in summary:
        print(f"  {line}", file=err)
    if not a.no_verify:
        with tempfile.TemporaryDirectory(prefix="dsmc-verify-") as tmp:
            for name, text in files.items():
                Path(tmp, name).write_text(text, encoding="utf-8")
            result = verify(tmp, prefix, design=design, n=a.vectors)
            print(f"  proof: {result.summary()}", file=err)
            if target and target != "host":
                _prove_on_target(tmp, prefix, target, min(a.vectors, 2000), err)
    for path in write_files(out_dir, files, a.force):
        print(f"wrote {path}", file=err)
    return 0


def _prove_on_target(c_dir: str, prefix: str, target: str, n: int, err) -> None:
    """The PIL proof at generation time, when the target's simulator is installed."""
    from .pil import TARGETS
    from .pil.runner import PilError
    from .pil_verify import verify_on_target

    missing = TARGETS[target].missing()
    if missing:
        print(f"  proof on {target}: skipped, toolchain not installed ({', '.join(missing)}; "
              "bash .ci/install-pil-toolchains)", file=err)
        return
    try:
        res = verify_on_target(c_dir, target, prefix, n=n)
    except PilError as exc:
        raise BuildError(f"--target {target}: {str(exc).splitlines()[0]}") from None
    print(f"  proof on {target}: {res.summary()}", file=err)


def _generate_pid(a, design, output: dict, fmt, prefix: str, out_dir: Path, target: str | None = None) -> int:
    """``--controller pid``: the PID baseline of eq. (31), same formats, same proof."""
    from .emit_pid import emit_pid, pid_derived_summary, pid_design_summary

    if a.grouping or output.get("grouping"):
        raise DsmcError(f"--grouping: a DSMC option; got {a.grouping or output.get('grouping')!r} with --controller "
                        "pid; expected no --grouping (the PID has one grouping)")
    extra_lines: list[str] = []
    if fmt.is_fixed:
        from .pid_fixed import plan_pid_fixed, plan_summary_lines

        plan = plan_pid_fixed(design, fmt, acc_bits=a.acc or output.get("acc"),
                              rounding=a.rounding or output.get("rounding", "nearest"))
        files = emit_pid(design, fmt, prefix, plan=plan)
        extra_lines = plan_summary_lines(plan)
    else:
        files = emit_pid(design, fmt, prefix)
    return _prove_and_write(a, design, files, prefix, out_dir, f"PID step (eq. 31), {fmt.name}, prefix {prefix}",
                            pid_design_summary(design) + pid_derived_summary(design) + extra_lines, target)


def cmd_verify(a) -> int:
    from .verify import verify

    if a.vectors is not None and a.vectors < 1:
        raise DsmcError(f"--vectors: must be at least 1; got {a.vectors}; expected e.g. 2000")
    if a.target != "host":
        from .pil import TARGETS
        from .pil.runner import PilError
        from .pil_verify import verify_on_target

        names = [t for t in TARGETS if t != "host"]
        if a.target not in names:
            raise DsmcError(f"--target: unknown target; got {a.target!r}; expected host or one of {', '.join(names)}")
        missing = TARGETS[a.target].missing()
        if missing:
            raise BuildError(f"--target {a.target}: toolchain not installed ({', '.join(missing)}); install it with "
                             "bash .ci/install-pil-toolchains (Debian 12)")
        try:
            res = verify_on_target(a.dir, a.target, a.prefix, n=a.vectors or 2000, seed=a.seed)
        except PilError as exc:
            raise BuildError(f"--target {a.target}: {str(exc).splitlines()[0]}") from None
        print(res.summary())
        print(f"counts: {res.count_note}")
        if a.json:
            Path(a.json).write_text(res.to_json() + "\n", encoding="utf-8")
        return 0
    result = verify(a.dir, a.prefix, n=a.vectors or 100_000, seed=a.seed, sanitize=a.sanitize)
    print(result.summary())
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or (argv[0] not in SUBCOMMANDS and argv[0] not in ("-h", "--help", "--version")):
        argv.insert(0, "generate")
    parser = _parser()
    a = parser.parse_args(argv)
    try:
        if a.command == "verify":
            return cmd_verify(a)
        if a.command == "simulate":
            from .simulate import cmd_simulate

            return cmd_simulate(a)
        return cmd_generate(a)
    except DsmcError as exc:
        print(f"dsmc-codegen: error: {exc}", file=sys.stderr)
        return 2
    except (BuildError, VerificationError) as exc:
        print(f"dsmc-codegen: failed: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

"""The ``dsmc-codegen`` command: parse, call the stages, write, report.

Streams, in every subcommand: results (the summary of what was generated, the proof lines,
'wrote PATH', verify's result, simulate's tables) on stdout; diagnostics, warnings and
errors on stderr; ``-q``/``--quiet`` leaves only the errors. Exit status: 0 ok, 2 bad input
or usage (one line on stderr, nothing written), 1 a failed build or verification (one line
on stderr).
"""

from __future__ import annotations

import argparse
import difflib
import os
import sys
import tempfile
from pathlib import Path

from ..version import __version__
from ..contract import check_prefix
from ..controllers.generate import Generated, generate
from ..controllers.options import DEFAULT_FORMAT, Options
from ..controllers.registry import KINDS
from ..design.config import load_toml
from ..design.profiles import PROFILES
from ..errors import BuildError, DsmcError, VerificationError, tag_warning
from ..fixed.formats import parse_fixed, parse_float
from ..prove.build import COMPILER_OUTPUT_ENV
from ..prove.vectors import GENERATE_VECTORS, TARGET_VECTORS, VERIFY_VECTORS
from ..render import resources
from ..prove.verify import check_one_generation, find_prefix, prove, verify
from .flags import SIMULATE_HELP, add_design_flags, design_and_output, number
from . import streams
from .streams import add_quiet, note, result
from .writer import check_writable, write_files

SUBCOMMANDS = ("generate", "verify", "simulate")
# The most vectors a proof takes: the host's proof keeps every output and state of every
# vector, about 360 bytes and 20-28 us each (bench/input_cost.py), so 2 M is ~0.7 GB and
# 40-55 s; more is a mistyped count, not a stronger proof.
MAX_VECTORS = 2_000_000


def _shown(n: int) -> str:
    """An integer for a message: as it is, or beyond 10^12 as 9.22e+18; from its digits where
    it is too large for a float (an int of 400 digits does not convert to one)."""
    if abs(n) < 10**12:
        return str(n)
    try:
        return f"{n:.3g}"
    except OverflowError:
        d = str(abs(n))
        return f"{'-' if n < 0 else ''}{d[0]}.{d[1:3]}e+{len(d) - 1}"


def _check_vectors(n: int | None, example: int) -> None:
    """--vectors N within 1..MAX_VECTORS, refused with --no-verify too (a bad value given is
    an error, used or not)."""
    if n is not None and not 1 <= n <= MAX_VECTORS:
        raise DsmcError(f"--vectors: out of range; got {_shown(n)}; expected "
                        f"1 <= N <= {MAX_VECTORS}, e.g. {example}")


class _Parser(argparse.ArgumentParser):
    """No abbreviated flags (``--fix`` is not ``--fixed``): a later flag sharing the prefix
    would change what an old script means."""

    def __init__(self, *args, **kwargs):
        kwargs["allow_abbrev"] = False
        super().__init__(*args, **kwargs)

    def error(self, message: str):  # one line, exit 2, as for every other user mistake
        self.exit(2, f"{self.prog}: error: {message}. hint: {self._did_you_mean(message)}{self.prog} --help\n")

    def _did_you_mean(self, message: str) -> str:
        """For an unknown flag (an abbreviation, a typo), the flags it is closest to."""
        if not message.startswith("unrecognized arguments"):
            return ""
        extra = message.split(":", 1)[1].split()
        if extra and all(_is_number(t) for t in extra):
            return ("a list flag takes one comma-separated value: --den 1,126.8,5.943e6 (or --num, the same way); ")
        parsers = [self] + [sp for act in self._actions if isinstance(act, argparse._SubParsersAction)
                            for sp in act.choices.values()]  # the top parser reports its subcommand's extras
        known = sorted({o for sp in parsers for act in sp._actions for o in act.option_strings if o.startswith("--")})
        for tok in extra:
            if tok.startswith("--"):
                flag = tok.split("=", 1)[0]
                others = [o for o in known if o != flag]  # a flag of another subcommand is no hint for this one
                near = [o for o in others if o.startswith(flag)] or difflib.get_close_matches(flag, others, n=2,
                                                                                               cutoff=0.75)
                if near:
                    return f"did you mean {' or '.join(near[:3])}? "
        return ""


def _parser(command: str | None = None) -> argparse.ArgumentParser:
    """The command's parser; with ``command``, one whose other subcommands are only listed
    (the simulate subcommand's flags come from the simulator, which a generate or a verify
    does not import)."""
    top = _Parser(prog="dsmc-codegen", description="C code for the discrete-time sliding mode controller of "
                  "Xu (IET CTA 2013): float or fixed point, proven through cffi against a Python reference.",
                  epilog="With no subcommand, 'generate' is meant: dsmc-codegen --fixed q15 writes the C files.")
    top.add_argument("--version", action="version", version=f"dsmc-codegen {__version__}")
    top.add_argument("--example-config", action="store_true", help="print an annotated configuration file (the "
                     "default design: every section and key --config reads)")
    top.add_argument("--doc", metavar="NAME", help="print one of the notes the generated files cite: " +
                     ", ".join(resources.docs()))
    top.add_argument("--cmake-dir", action="store_true", help="print the folder of the CMake package "
                     "(DsmcCodegenConfig.cmake: cmake -DDsmcCodegen_DIR=$(dsmc-codegen --cmake-dir), then "
                     "find_package(DsmcCodegen CONFIG REQUIRED) and dsmc_codegen_add(<name> CONFIG <file.toml>))")
    sub = top.add_subparsers(dest="command", parser_class=_Parser)

    g = sub.add_parser("generate", help="write the C files (the default)",
                       description="Write P.h, P.c and the runtime headers, after proving them through cffi.")
    add_design_flags(g)
    fmt = g.add_mutually_exclusive_group()
    fmt.add_argument("--float", dest="float_fmt", metavar="f32|f64", help="float format")
    fmt.add_argument("--fixed", dest="fixed_fmt", metavar="FMT", help="fixed-point format: q15, q31, q7 or Qm.n "
                     f"(default {DEFAULT_FORMAT})")
    g.add_argument("--acc", type=int, choices=(32, 64), help="fixed point: accumulator bits (default 32 for "
                   "8/16-bit words, 64 for 32-bit words)")
    g.add_argument("--rounding", choices=("nearest", "floor"), help="fixed point: rounding of every shift "
                   "(default nearest)")
    g.add_argument("--grouping", choices=("sig", "ed", "di", "wide"), help="fixed point: how the law is grouped; "
                   "sig: one product per input word on a common scale, fastest on every target (default with a "
                   "32-bit accumulator); wide: sig with two-word mantissas, for 16-bit words at fast sampling; ed, "
                   "di: per-coefficient shifts, a smaller error bound (default with --acc 64: the smallest bound); "
                   "see the report")
    g.add_argument("--controller", metavar="|".join(KINDS), help="dsmc (default): the sliding mode controller; "
                   "pid: the PID baseline of eq. (31) with the [pid] gains (--pid pid1|pid2, --kp --ki --kd)")
    g.add_argument("--law", choices=("paper", "zoh"), help="the sliding-mode controller's law: paper (default): Xu's "
                   "law, stable on the sampled plant only near T = 4 ms; zoh: the same structure designed on the exact "
                   "zero-order-hold model, stable at any T, its gains derived by a rule (--bandwidth); same C API")
    g.add_argument("--target", help="the processor the files are for: " + ", ".join(PROFILES) + "; shapes the "
                   "runtime's shift path and says in the report which format is the faster choice there")
    g.add_argument("--backend", choices=("c", "verilog"), help="c (default): P.h, P.c and the runtime headers; "
                   "verilog: P.v, one synthesizable Verilog-2005 module of the fixed-point step, proven by "
                   "co-simulation (Icarus Verilog) against the same integer reference")
    g.add_argument("--prefix", help="prefix of every C symbol and the file names (default dsmc, or pid for "
                   "--controller pid)")
    g.add_argument("--out", metavar="DIR", help="output directory (default: the current directory)")
    g.add_argument("--force", action="store_true", help="overwrite files not generated by dsmc-codegen")
    g.add_argument("--list-outputs", action="store_true", help="print the paths this generation would write, one per "
                   "line, and write nothing (for a build system's list of outputs)")
    g.add_argument("--strict", action="store_true", help="any warning is an error: exit 1 and nothing written (for a "
                   "CI or build rule)")
    g.add_argument("--no-verify", action="store_true", help="skip the cffi proof (no C compiler needed)")
    g.add_argument("--accept-inaccurate", action="store_true", help="write a fixed-point design whose per-step "
                   "error bound is above 2%% of u_max - u_min (refused without it; the run warns)")
    g.add_argument("--vectors", type=int, default=GENERATE_VECTORS, help="vectors for the proof (default "
                   f"{GENERATE_VECTORS}, plus the controller's probe steps; with --target T, at most "
                   f"{TARGET_VECTORS} of them on T's simulator)")
    add_quiet(g)

    v = sub.add_parser("verify", help="prove a directory of generated files against the reference",
                       description="Compile DIR with cffi and compare every step with the Python reference; "
                       "exit 1 on a mismatch.")
    v.add_argument("dir", metavar="DIR")
    v.add_argument("--prefix", help="which controller in DIR (default: the only one)")
    v.add_argument("--vectors", type=int, help=f"number of vectors (default {VERIFY_VECTORS} on the host, plus the "
                   f"controller's probe steps; {TARGET_VECTORS} on a simulated processor)")
    v.add_argument("--seed", type=int, default=0)
    v.add_argument("--sanitize", action="store_true", help="build with -fsanitize=undefined")
    v.add_argument("--skip-render-check", action="store_true", help="do not first require the files to be exactly "
                   "what their config line generates (any edit fails that check at once); prove them as they stand, "
                   "with the vectors alone")
    v.add_argument("--target", default="host", help="run on a simulated processor: host, avr, cortex-m0, "
                   "cortex-m4, cortex-m4f, rv32, stm8 (default host, through cffi)")
    v.add_argument("--json", metavar="FILE", help="with --target: also write the result (counts, bytes, stack) "
                   "as JSON")
    v.add_argument("--formal", action="store_true", help="prove with Frama-C EVA instead of vectors: no run-time "
                   "error and the state invariant for every input and every state, on 16- and 32-bit int "
                   "(needs frama-c; Debian: frama-c-base)")
    add_quiet(v)
    if command in (None, "simulate"):
        from .simulate import add_parser as add_simulate
        s = add_simulate(sub)
    else:
        s = sub.add_parser("simulate", help=SIMULATE_HELP)
    top.subcommands = {"generate": g, "verify": v, "simulate": s}  # for _negative_values
    return top


_FILE_FIXED_KEYS = ("acc", "rounding", "grouping")


def _options(a, output: dict) -> Options:
    """The options from the [output] section and the flags, which override it key by key.
    A --float flag replaces the file's format choice, and with it the file's fixed-point
    keys (they were part of that choice); the same keys given as flags are refused."""
    fmt = parse_float(a.float_fmt) if a.float_fmt else parse_fixed(a.fixed_fmt) if a.fixed_fmt else None
    if fmt is None and "format" in output:
        name = output["format"]
        fmt = parse_float(name) if str(name).lower().startswith("f") else parse_fixed(name)
    if a.float_fmt:
        output = {k: v for k, v in output.items() if k not in _FILE_FIXED_KEYS}
    return Options.from_output(output, format=fmt, controller=a.controller, law=a.law, prefix=a.prefix, acc_bits=a.acc,
                               rounding=a.rounding, grouping=a.grouping, target=a.target,
                               backend=a.backend, accept_inaccurate=a.accept_inaccurate)


def cmd_generate(a) -> int:
    cfg = load_toml(a.config) if a.config else {}
    # the simulator's sections, unused here, are validated as simulate validates them: a bad
    # configuration fails in one line whichever subcommand reads it
    if "hysteresis" in cfg or "creep" in cfg:
        from ..sim.study import PlantOptions
        PlantOptions(dict(cfg.get("hysteresis", {})), dict(cfg.get("creep", {})))
    design, output = design_and_output(a, cfg)
    options = _options(a, output)
    gen = generate(design, options)
    out_dir = Path(a.out or output.get("out", "."))
    if a.list_outputs:  # what a build rule lists as its outputs: the set, nothing proved or written
        for name in sorted(gen.files):
            streams.listing(str(out_dir / name))
        return 0
    return _prove_and_write(a, gen, out_dir)


def _prove_and_write(a, gen: Generated, out_dir: Path) -> int:
    """Check the destination, print the summary, prove the files through cffi (unless
    --no-verify) and, with --target T, on T's simulator too where its toolchain is
    installed; only then write them: a failed proof writes nothing."""
    _check_vectors(a.vectors, GENERATE_VECTORS)
    check_writable(out_dir, gen.files, a.force)
    forced = gen.plausibility()  # refuses here (nothing written) unless --accept-inaccurate
    result(a, f"dsmc-codegen {__version__}: {gen.title}")
    for line in gen.summary():
        result(a, f"  {line}")
    warned = gen.warnings() + forced
    for line in warned:
        streams.warn(line)  # one line each, even with -q; the files are still written (unless --strict)
    if a.strict and warned:
        topics = ", ".join(w.split(":")[0] for w in warned)
        raise VerificationError(f"--strict: {len(warned)} warning{'s' if len(warned) > 1 else ''} ({topics}); "
                                "expected none; nothing written. hint: the lines above say what to change")
    if not a.no_verify:
        res = prove(gen, n=a.vectors)
        result(a, f"  proof: {res.summary()}")
        target = gen.options.target
        if target and target != "host":
            _prove_on_target(a, gen, target, min(a.vectors, TARGET_VECTORS))
    for path in write_files(out_dir, gen.files, a.force):
        result(a, f"wrote {path}")
    return 0


def _prove_on_target(a, gen: Generated, target: str, n: int) -> None:
    """The PIL proof at generation time, when the target's simulator is installed (a
    warning on stderr where it is not)."""
    from ..prove.on_target import verify_on_target
    from ..prove.pil.runner import TARGETS, PilError
    missing = TARGETS[target].missing()
    if missing:
        streams.warn(tag_warning("target-toolchain-missing", f"proof on {target}: skipped, toolchain not installed "
                                 f"({', '.join(missing)}; bash .ci/install-pil-toolchains)"))
        return
    with tempfile.TemporaryDirectory(prefix="dsmc-pil-") as tmp:  # the PIL runner builds from a directory
        for name, text in gen.files.items():
            Path(tmp, name).write_text(text, encoding="utf-8")
        try:
            res = verify_on_target(tmp, target, gen.options.prefix, n=n)
        except PilError as exc:
            raise BuildError(f"--target {target}: {_first_of(exc)}", output=str(exc)) from None
    result(a, f"  proof on {target}: {res.summary()}")


def cmd_verify(a) -> int:
    d = Path(a.dir)
    if not d.is_dir():
        what = "is not a directory" if d.exists() else "does not exist"
        raise DsmcError(f"verify: DIR {what}; got {a.dir!r}; expected the directory dsmc-codegen wrote the files "
                        "into (its --out)")
    if a.prefix is not None:  # the rule generate applies: never a path, a NUL or a runtime header's name
        check_prefix(a.prefix)
    c_only = [f for f, v in (("--formal", a.formal), ("--target", a.target != "host"), ("--sanitize", a.sanitize)) if v]
    if c_only:  # these prove C; a Verilog module is proved by co-simulation (prove/cosim.py)
        prefix = a.prefix or find_prefix(d)
        if (d / f"{prefix}.v").is_file() and not (d / f"{prefix}.h").is_file():
            raise DsmcError(f"verify: {prefix}.v is a Verilog module; got {c_only[0]}; expected verify DIR without "
                            "--formal, --target or --sanitize (they prove C; the module is co-simulated with Icarus "
                            "Verilog)")
    # a broken set is named before any option of --formal or --target is judged (prove_formal and
    # verify_on_target check it again when called from Python; verify() checks it itself)
    if a.formal or a.target != "host":
        check_one_generation(d, a.prefix or find_prefix(d))
    if a.formal:  # --- verify --formal: Frama-C EVA on the files (prove/formal.py)
        from ..prove.formal import prove_formal  # imported only where it runs, as the PIL's below
        given = [f for f, v in (("--target", a.target != "host"), ("--vectors", a.vectors is not None),
                                ("--sanitize", a.sanitize), ("--json", a.json is not None)) if v]
        if given:
            raise DsmcError(f"--formal: proves the files for all inputs, it runs no vectors; got {given[0]}; "
                            "expected --formal alone (with DIR and --prefix)")
        result(a, prove_formal(a.dir, a.prefix).summary())
        return 0
    _check_vectors(a.vectors, TARGET_VECTORS)
    if a.json is not None:
        _check_json(a.json, a.target)
    if not 0 <= a.seed < 2**63:
        raise DsmcError(f"--seed: out of range; got {_shown(a.seed)}; expected "
                        "0 <= seed < 2^63")
    if a.target != "host":
        from ..prove.on_target import verify_on_target
        from ..prove.pil.runner import TARGETS, PilError
        names = [t for t in TARGETS if t != "host"]
        if a.target not in names:
            raise DsmcError(f"--target: unknown target; got {a.target!r}; expected host or one of {', '.join(names)}")
        missing = TARGETS[a.target].missing()
        if missing:
            raise BuildError(f"--target {a.target}: toolchain not installed ({', '.join(missing)}); install it with "
                             "bash .ci/install-pil-toolchains (Debian 12)")
        try:
            res = verify_on_target(a.dir, a.target, a.prefix, n=a.vectors or TARGET_VECTORS, seed=a.seed)
        except PilError as exc:
            raise BuildError(f"--target {a.target}: {_first_of(exc)}", output=str(exc)) from None
        result(a, res.summary())
        result(a, f"counts: {res.count_note}")
        if a.json:
            try:
                Path(a.json).write_text(res.to_json() + "\n", encoding="utf-8")
            except OSError as exc:  # checked up front; what is left is the disk's (permissions, full)
                raise DsmcError(f"--json: cannot write {a.json!r}; got {type(exc).__name__}: {exc.strerror or exc}; "
                                "expected a file path that can be written") from None
        return 0
    res = verify(a.dir, a.prefix, n=a.vectors or VERIFY_VECTORS, seed=a.seed, sanitize=a.sanitize,
                 render_check=not a.skip_render_check)
    if not a.skip_render_check:
        result(a, "render check: the files are what their config line generates")
    result(a, res.summary())
    return 0


def _check_json(path: str, target: str) -> None:
    """--json FILE before the run (a simulator's run takes seconds to minutes): only with
    --target T (the host's proof has no JSON result), and a path a file can be written at."""
    if target == "host":
        raise DsmcError("--json: writes the result of a run on a simulated processor; got --json without --target "
                        "(the host); expected --target T with it, or no --json")
    p = Path(path)
    if "\x00" in path or not path.strip():
        raise DsmcError(f"--json: not a file path; got {path!r}; expected a path such as result.json")
    try:
        if p.is_dir():
            raise DsmcError(f"--json: a directory; got {path!r}; expected a file path such as {path.rstrip('/')}/"
                            "result.json")
        if not p.parent.is_dir():
            raise DsmcError(f"--json: its directory does not exist; got {path!r}; expected a path in an existing "
                            "directory")
    except OSError as exc:  # a name too long for the file system, and the like
        raise DsmcError(f"--json: not a usable path; got {path[:80]!r}; expected a file path that can be written "
                        f"({exc.strerror or exc})") from None


_NUMERIC_TYPES = (int, float)


def _negative_number(text: str) -> bool:
    """'-5e6', '-0.1', '-inf', or a comma-separated list of numbers that starts with '-'."""
    if not text.startswith("-"):
        return False
    try:
        return all(float(v) is not None for v in text.replace(" ", "").split(",") if v)
    except ValueError:
        return False


def _negative_values(parser: argparse.ArgumentParser, argv: list[str]) -> list[str]:
    """``--k -5e6`` as ``--k=-5e6``: argparse takes a value that starts with '-' (and is not
    of the few forms it knows as negative numbers) for an option. Every flag that takes a
    number (or a list of numbers) gets its negative value joined to it (flags in full: the
    parsers take no abbreviations)."""
    numeric = {}
    for act in parser._actions:  # argparse keeps no public list of a parser's options
        takes = act.type in _NUMERIC_TYPES or getattr(act.type, "numeric", False)
        for opt in act.option_strings:
            numeric[opt] = takes and act.nargs is None
    out, i = [], 0
    while i < len(argv):
        tok = argv[i]
        if tok == "--":
            out.extend(argv[i:])
            break
        if tok.startswith("--") and "=" not in tok and i + 1 < len(argv):
            full = tok if tok in numeric else None
            if full is not None and numeric[full] and _negative_number(argv[i + 1]):
                out.append(f"{tok}={argv[i + 1]}")
                i += 2
                continue
        out.append(tok)
        i += 1
    return out


def _first_of(exc: BaseException) -> str:
    """The first line of a tool's failure, saying how to see the rest where there is more."""
    lines = str(exc).strip().splitlines() or [type(exc).__name__]
    more = (f" ({len(lines) - 1} more lines. hint: {COMPILER_OUTPUT_ENV}=1 shows them)" if len(lines) > 1 else "")
    return lines[0][:300] + more


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).splitlines()) or type(exc).__name__


def _refuse_empty_values(parser: argparse.ArgumentParser, a: argparse.Namespace) -> None:
    """A text flag given explicitly with an empty value (``--prefix ""``, ``--fixed ""``) is an
    error naming the flag, never the default in disguise."""
    for act in parser._actions:  # argparse keeps no public list of a parser's options
        value = getattr(a, act.dest, None)
        if act.option_strings and isinstance(value, str) and not value.strip() and value != act.default:
            raise DsmcError(f"{act.option_strings[0]}: empty value; got {value!r}; expected a value"
                            f"{' (' + act.metavar + ')' if act.metavar else ''}, or no {act.option_strings[0]} "
                            "for the default")
    for name in ("dir",):  # the positional DIR of verify
        if getattr(a, name, None) is not None and not str(getattr(a, name)).strip():
            raise DsmcError(f"verify: empty DIR; got {getattr(a, name)!r}; expected the directory dsmc-codegen "
                            "wrote the files into")


def _package_text(argv: list[str]) -> str | None:
    """The text of a top-level flag that shows what the package holds, or None."""
    if argv == ["--cmake-dir"]:  # the folder of DsmcCodegenConfig.cmake, for -DDsmcCodegen_DIR=...
        return str(resources.cmake_dir())
    if argv == ["--example-config"]:
        return resources.example_config().rstrip("\n")
    if len(argv) == 2 and argv[0] == "--doc":
        notes = resources.docs()
        if argv[1] not in notes:
            raise DsmcError(f"--doc: no such note; got {argv[1]!r}; expected one of {', '.join(notes)}")
        return notes[argv[1]].rstrip("\n")
    return None


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if len(argv) > 1 and argv[0] in ("-q", "--quiet") and argv[1] in SUBCOMMANDS:
        argv[0], argv[1] = argv[1], argv[0]  # dsmc-codegen -q verify DIR
    try:
        shown = _package_text(argv)  # --cmake-dir, --example-config, --doc NAME: what the package holds
    except DsmcError as exc:
        print(f"dsmc-codegen: error: {exc}", file=sys.stderr)
        return 2
    if shown is not None:
        try:
            streams.listing(shown)
            streams.flush()
        except BrokenPipeError:
            _stdout_to_devnull()
            return 1
        return 0
    if not argv or (argv[0] not in SUBCOMMANDS and argv[0] not in ("-h", "--help", "--version")):
        argv.insert(0, "generate")
    parser = _parser(argv[0] if argv[0] in SUBCOMMANDS else "generate")
    top_help = argv in (["-h"], ["--help"])  # generate is the default: its flags are the top level's too
    if argv[0] in parser.subcommands:
        argv = [argv[0], *_negative_values(parser.subcommands[argv[0]], argv[1:])]
    a = None if top_help else parser.parse_args(argv)
    try:
        if top_help:
            streams.listing(parser.format_help() + "\n" + parser.subcommands["generate"].format_help().rstrip("\n"))
            code = 0
        else:
            code = _dispatch(parser, a)
        streams.flush()  # a closed or full stdout shows here, not at the interpreter's exit
        return code
    except BrokenPipeError:
        # the reader went away (| head): say nothing, as Unix tools do, and leave nothing
        # for the interpreter's last flush to complain of
        _stdout_to_devnull()
        return 1
    except streams.StdoutError as exc:
        _stdout_to_devnull()
        print(f"dsmc-codegen: error: cannot write the results to stdout; got {exc}; expected a writable stream. "
              "hint: -q, or send stdout elsewhere (a file set is written whole or not at all)", file=sys.stderr)
        return 1
    except DsmcError as exc:
        print(f"dsmc-codegen: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except (OverflowError, ZeroDivisionError, ValueError) as exc:
        # The net, not the fix: the design objects refuse what the stages cannot carry, so an
        # arithmetic error escaping a stage is an input the validation missed (a bug to report).
        print(f"dsmc-codegen: error: {a.command}: the arithmetic failed on this input; got {type(exc).__name__}: "
              f"{_one_line(exc)[:120]}; expected inputs within the ranges of --help. hint: change the values, and "
              "please report this input", file=sys.stderr)
        return 2
    except (BuildError, VerificationError) as exc:
        print(f"dsmc-codegen: failed: {_one_line(exc)}", file=sys.stderr)
        output = getattr(exc, "output", "")
        if output and os.environ.get(COMPILER_OUTPUT_ENV, "") not in ("", "0"):  # the dump, on request
            sys.stderr.write(output if output.endswith("\n") else output + "\n")
        return 1
    except KeyboardInterrupt:
        return 130


def _dispatch(parser: argparse.ArgumentParser, a: argparse.Namespace) -> int:
    if a.command in parser.subcommands:
        _refuse_empty_values(parser.subcommands[a.command], a)
    if a.command == "verify":
        return cmd_verify(a)
    if a.command == "simulate":
        from .simulate import cmd_simulate
        return cmd_simulate(a)
    return cmd_generate(a)


def _is_number(text: str) -> bool:
    try:
        number(text)
    except argparse.ArgumentTypeError:
        return False
    return True


def _stdout_to_devnull() -> None:
    try:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except (OSError, ValueError):  # no descriptor to replace: nothing will be flushed to it either
        pass


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

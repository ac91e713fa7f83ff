"""A formal proof of generated C with Frama-C EVA (``dsmc-codegen verify DIR --formal``).

:func:`~dsmc_codegen.prove.verify.verify` runs vectors; this module proves, for *every*
input and *every* state, what vectors can only sample. Frama-C's abstract interpreter EVA
analyses the files as they stand on disk (``P.c`` with its headers) beside a small driver
written here. For a fixed-point file the driver

* sets every field of ``P_state_t`` to an arbitrary value inside the state invariant the
  kind's range proof guarantees (``kind.state_bounds(plan)``, planned again from the
  header's config line), and both inputs to arbitrary words, and calls ``P_step``;
* calls ``P_init`` with arbitrary words;
* asserts, field by field, that the state is inside the invariant again after each;

and every ``DSMC_FIXED_CHECK`` precondition of the runtime (``dsmc_fixed.h``) becomes an
assertion, proved at every call.

EVA is sound: it over-approximates every execution, so "no alarm" means no signed
overflow, no out-of-range signed conversion, no invalid or negative shift, no invalid
memory access, for any of them. The header's ACSL contracts (``requires P_valid(st)``,
``ensures P_valid(st)``, ``assigns *st``) are checked in the same run, so the contract a
user reads is the one proved, and a header without them is refused. Together it is an
induction: every state ``init`` makes is valid, and a valid state stays valid whatever
the inputs, so no run of the controller ever leaves the invariant or meets a run-time
error. It runs on a 16-bit-``int`` and a 32-bit machine model (``-machdep x86_16`` and
``x86_32``), whose integer promotions differ, with the runtime's shifts of a core with a
barrel shifter (:data:`SHIFTS`; the word-by-word path is not analysed, see there).

Intervals do not relate variables. Where the invariant holds only by a case split (the
PID's conditional integration holds the integral near its bound because the output is
then at a limit), the first run finds a field past its bound after the step by some
overshoot d; the driver then splits that field at d from each bound, [lo, lo + d),
[lo + d, hi - d], (hi - d, hi], and EVA runs again. The pieces cover the range, so the
split keeps the proof sound; the summary says where it split.

A float file has no proved invariant (a float law keeps no range: the DSMC's eps is a
plain sum). There the driver takes inputs in [-x_fullscale, x_fullscale], ``u0`` in
[-u_fullscale, u_fullscale] and every state field within a wide box (u_prev, which init and
step store clamped, within [u_min, u_max]), and EVA proves that step and init raise no
run-time error and make no NaN or infinity, and that step's output and u_prev are in
[u_min, u_max]. Not proved: that the state stays in the box, or how large the
rounding error is (that is ``verify``'s bound).
"""

from __future__ import annotations

import csv
import os
import re
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from ..controllers.generate import generate, plan
from ..errors import BuildError, DsmcError, VerificationError
from .build import COMPILER_OUTPUT_ENV, read_state_fields
from .verify import check_one_generation, find_prefix, read_config, state_tags_of

MACHDEPS = ("x86_16", "x86_32")  # int of 16 bits (AVR, MSP430, STM8) and of 32 bits (Cortex-M, RISC-V)

# Alarms EVA raises besides its own always-on ones (invalid memory access, division by
# zero, shift amounts out of range, float-to-int overflow, reads of uninitialised
# memory): signed overflow and out-of-range signed conversion (the fixed point's whole
# hazard), shifts of negative values, invalid pointers, NaN or infinite float results.
ALARM_FLAGS = ("-warn-signed-overflow", "-warn-signed-downcast", "-warn-left-shift-negative",
               "-warn-right-shift-negative", "-warn-invalid-pointer", "-warn-special-float", "non-finite")
EVA_FLAGS = ("-eva", "-eva-no-show-progress", "-eva-slevel", "64", "-from-verify-assigns")
TIMEOUT_S = 600

DRIVER = "dsmc_formal_driver.c"
CHECKS = "dsmc_formal_checks.h"
# Included before P.c (fixed point): the runtime's precondition hook made a proof
# obligation, so every documented precondition of dsmc_fixed.h is proved at every call.
CHECKS_H = """/* dsmc-codegen verify --formal: every DSMC_FIXED_CHECK of dsmc_fixed.h an assertion. */
#define DSMC_FIXED_CHECK(cond) dsmc_formal_require((cond) ? 1 : 0)
static void dsmc_formal_require(int ok)
{
    /*@ assert dsmc_fixed_precondition: ok == 1; */
}
"""
# The runtime's shifts as on a core with a barrel shifter. The word-by-word path
# (DSMC_SHIFT_BY_WORDS=1: AVR, MSP430, STM8) goes through offset binary, where intervals
# lose the sign and EVA raises false alarms; tests/test_primitives.py checks that path
# against the same integer twins instead.
SHIFTS = "DSMC_SHIFT_BY_WORDS=0"
# A file with the step's 8-bit shape (``#if DSMC_8BIT_SHAPE``, what avr-gcc, msp430-gcc and
# sdcc build) is analysed in its 32-bit shape, and the summary says so. The 8-bit shape's sums
# are offset binary, uint32 modulo 2^32, where intervals lose the sign as in the word-shift
# path: on the default q15 file, proved by 100 000 vectors on the host and on simavr, EVA
# marks a runtime precondition invalid. verify proves the two shapes equal on every vector,
# output and state (prove.build.shape_cflags), and the 8-bit shape's static bounds are checked
# when the file is rendered (its clamps' bounds in order, controllers.dsmc.render).
SHAPE_ANALYSED = "DSMC_8BIT_SHAPE=0"
SHAPE_NOTE = "the 32-bit shape, DSMC_8BIT_SHAPE=0 (the 8-bit shape: verify's vectors)"
FLOAT_BOX = 2.0 ** 40  # a float state field is taken within +-FLOAT_BOX * max(x_fullscale, u_fullscale)


@dataclass(frozen=True)
class FormalResult:
    """What Frama-C EVA proved for one file: ``proved`` says what and ``not_proved`` what
    it leaves open (empty for fixed point); ``properties`` is how many properties of the
    analysed files the last run proved valid (the header's contracts, at their calls too,
    the driver's assertions, the runtime's preconditions); ``alarms`` is 0 (an alarm
    raises instead); ``splits`` the case splits it needed, ``(field, cut_lo, cut_hi)``;
    ``seconds`` in all, and per machine model."""

    file: str
    format: str
    machdeps: tuple[str, ...]
    defines: tuple[str, ...]  # the macros the analysis set (fixed point: the runtime's shift path)
    proved: str
    not_proved: str
    properties: int
    alarms: int
    splits: tuple[tuple[str, int, int], ...]
    seconds: float
    seconds_per_machdep: tuple[float, ...]
    command: tuple[str, ...]  # the last Frama-C command line

    def summary(self) -> str:
        config = "; ".join([f"machdeps {', '.join(self.machdeps)}", *self.defines])
        line = f"formal: {self.file}: EVA proves {self.proved} ({config}): {self.alarms} alarms in {self.seconds:.1f} s"
        if self.splits:
            line += " (split " + "; ".join(f"{f} at {a}, {b}" for f, a, b in self.splits) + ")"
        return f"{line}; not proved: {self.not_proved}" if self.not_proved else line


def frama_c() -> str:
    """The ``frama-c`` executable, or :class:`BuildError` saying how to install it."""
    exe = shutil.which("frama-c")
    if exe is None:
        raise BuildError("verify --formal: frama-c not found on PATH; install Frama-C (Debian 12: "
                         "apt-get install frama-c-base)")
    return exe


def prove_formal(c_dir: str | Path, prefix: str | None = None, machdeps: tuple[str, ...] = MACHDEPS
                 ) -> FormalResult:
    """Frama-C EVA on ``c_dir/P.c`` as it stands, on each machine model of ``machdeps``.
    Raises :class:`VerificationError` naming the first alarm or unproved property, and
    :class:`BuildError` when Frama-C is missing or fails."""
    exe = frama_c()
    c_dir = Path(c_dir)
    prefix = prefix or find_prefix(c_dir)
    design, options = read_config(c_dir, prefix)
    # what is proved is one whole generation, as verify requires (the set from the config just read)
    files = generate(design, options).files
    check_one_generation(c_dir, prefix, names=files)
    tags = state_tags_of(files, prefix)  # the tail tags of the generation the config line makes
    fmt, kind = options.format, options.kind
    file = f"{prefix}.c"
    if not (c_dir / file).is_file():
        raise DsmcError(f"verify --formal: no {file} in {str(c_dir)!r}; expected the generated files")
    if not machdeps:
        raise DsmcError("verify --formal: no machine model; got none; expected e.g. x86_16, x86_32")
    fields = [name for _, name in read_state_fields((c_dir / f"{prefix}.h").read_text(encoding="utf-8"), prefix)]
    if fmt.is_fixed:
        bounds = kind.state_bounds(plan(design, options))
        # init writes each tail tag, step never touches them: the invariant holds each at its P_STATE_TAG...
        bounds = {**bounds, **{name: (v, v) for name, v in tags.items()}}
        if sorted(bounds) != sorted(fields):  # the header holds them by size (render.c_text.by_size)
            raise VerificationError(f"formal: {prefix}.h: the state has the fields {fields}, the plan of its config "
                                    f"line {list(bounds)}: the header was edited. hint: regenerate the files")
        bounds = {f: bounds[f] for f in fields}  # in struct order, as the header's predicate
        proved = "no run-time error, the runtime's preconditions and the state invariant, for all inputs and states"
        not_proved = ""

        def driver(cuts):
            return fixed_driver(prefix, fmt, bounds, cuts)
    else:
        sc, lim = design.scaling, design.limits
        box = FLOAT_BOX * max(sc.x_fullscale, sc.u_fullscale)
        bounds = {}
        proved = (f"no run-time error, no NaN or infinity and the output in [u_min, u_max], for inputs in "
                  f"[-{sc.x_fullscale:g}, {sc.x_fullscale:g}] um, u0 in [-{sc.u_fullscale:g}, {sc.u_fullscale:g}] V "
                  f"and every state field within +-{box:.3g}")
        not_proved = "that the state stays in that box (a float law has no proved invariant), nor the rounding error"

        def driver(cuts):
            return float_driver(prefix, fields, sc.x_fullscale, sc.u_fullscale, box, lim.u_min, lim.u_max)

    here = c_dir.resolve()
    env = {**os.environ, "PWD": str(here)}  # Frama-C resolves relative names against $PWD, not the cwd
    c_text = (c_dir / file).read_text(encoding="utf-8", errors="replace")
    shapes = (SHAPE_ANALYSED,) if fmt.is_fixed and "#if DSMC_8BIT_SHAPE" in c_text else ("",)
    times, cuts, last = [], {}, None
    with tempfile.TemporaryDirectory(prefix="dsmc-formal-") as tmp:
        Path(tmp, CHECKS).write_text(CHECKS_H, encoding="utf-8")
        def run(m: str, cuts: dict, shape: str) -> _Run:
            text, asserts = driver(cuts)
            Path(tmp, DRIVER).write_text(text, encoding="utf-8")
            csv_path = Path(tmp, f"report-{m}.csv")
            cpp = ("-cpp-extra-args=-I.",) + ((f"-cpp-extra-args=-D{SHIFTS}",
                                               f"-cpp-extra-args-per-file={file}:-include {Path(tmp, CHECKS)}")
                                              if fmt.is_fixed else ()) + ((f"-cpp-extra-args=-D{shape}",) if shape else ())
            cmd = (exe, "-machdep", m, *cpp, "-kernel-warn-key", "annot-error=abort", *ALARM_FLAGS,
                   file, str(Path(tmp, DRIVER)), "-main", "formal_main", *EVA_FLAGS,
                   "-then", "-report-csv", str(csv_path))
            t0 = time.perf_counter()
            try:
                p = subprocess.run(cmd, cwd=here, env=env, capture_output=True, text=True, timeout=TIMEOUT_S)
            except subprocess.TimeoutExpired:
                raise VerificationError(f"formal: {file}: EVA did not finish in {TIMEOUT_S} s (-machdep {m}"
                                        f"{', -D' + shape if shape else ''})") from None
            times.append(time.perf_counter() - t0)
            log = p.stdout + p.stderr
            if p.returncode != 0 or not csv_path.is_file():
                raise BuildError(f"formal: {file}: frama-c -machdep {m} failed (exit {p.returncode}): "
                                 f"{_first_error(log)}. hint: {COMPILER_OUTPUT_ENV}=1 shows its full output",
                                 output=log)
            return _Run(m, cmd, _read_csv(csv_path), asserts, log, bounds)

        per_machdep = [0.0] * len(machdeps)
        for shape in shapes:
            for i, m in enumerate(machdeps):
                n0 = len(times)
                last = run(m, cuts, shape)
                if last.failures(prefix, fmt.is_fixed) and not cuts:
                    cuts = overshoot_cuts(bounds, final_values(last.log, f"{prefix}_step"))
                    if cuts:
                        last = run(m, cuts, shape)
                failures = last.failures(prefix, fmt.is_fixed)
                if failures:
                    raise VerificationError(f"formal: {file}: EVA (-machdep {m}{', -D' + shape if shape else ''}) "
                                            f"cannot prove {failures[0]}"
                                            + (f" ({len(failures)} unproved)" if len(failures) > 1 else ""))
                per_machdep[i] += sum(times[n0:])
    splits = tuple((f, lo, hi) for f, (lo, hi) in cuts.items())
    defines = ((SHIFTS,) if fmt.is_fixed else ()) + ((SHAPE_NOTE,) if shapes != ("",) else ())
    return FormalResult(file, fmt.name, tuple(machdeps), defines, proved, not_proved,
                        last.proved, 0, splits, sum(times), tuple(per_machdep), tuple(str(c) for c in last.cmd))


# --------------------------------------------------------------------------- driver

def overshoot_cuts(bounds: dict[str, tuple[int, int]], after: dict[str, tuple[int, int]]
                   ) -> dict[str, tuple[int, int]]:
    """Where to split each field that one step took past its bound: a field found in
    [a, b] after the step overshoots by d = b - hi above (lo - a below); a value below
    hi - d cannot pass hi, so the pieces are [lo, lo + d_lo), [lo + d_lo, hi - d_hi] and
    (hi - d_hi, hi]. Returns ``{field: (lo + d_lo, hi - d_hi)}`` for the fields worth it."""
    cuts = {}
    for f, (lo, hi) in bounds.items():
        if f not in after:
            continue
        a, b = after[f]
        if a >= lo and b <= hi:
            continue
        c_lo, c_hi = lo + max(0, lo - a), hi - max(0, b - hi)
        if lo <= c_lo <= c_hi <= hi:
            cuts[f] = (c_lo, c_hi)
    return cuts


def _ll(v: int) -> str:
    """A ``long long`` constant of ``v`` (-2^63 has no literal)."""
    return f"({v + 1}LL - 1)" if v == -(1 << 63) else f"{v}LL"


def _head(prefix: str, what: str) -> list[str]:
    return [f"/* dsmc-codegen verify --formal: the driver Frama-C EVA analyses beside {prefix}.c.", f" * {what} */",
            '#include "__fc_builtin.h"', f'#include "{prefix}.h"', ""]


_ASSERT = re.compile(r"/\*@ assert ([A-Za-z0-9_]+):")


def _finish(lines: list[str]) -> tuple[str, dict[int, str]]:
    """The driver's text with its entry point, and its assertions by line number (the
    report gives lines, not names)."""
    text = "\n".join(lines + ["}", "", "void formal_main(void)", "{", "    formal_step();", "    formal_init();", "}",
                              ""])
    return text, {i: m.group(1) for i, m in enumerate(map(_ASSERT.search, text.splitlines()), 1) if m}


def fixed_driver(prefix: str, fmt, bounds: dict[str, tuple[int, int]], cuts: dict[str, tuple[int, int]] | None = None
                 ) -> tuple[str, dict[int, str]]:
    """The C of the driver for a fixed-point file, and its assertions by line. ``cuts``:
    fields to split in three (:func:`overshoot_cuts`)."""
    P, cuts = prefix, cuts or {}
    word = f"Frama_C_long_long_interval({_ll(fmt.min_int)}, {_ll(fmt.max_int)})"
    lines = _head(P, "Every state inside the invariant and every input word into step, every input word into "
                     "init; the invariant\n * asserted again after each.")
    lines += ["static void formal_step(void)", "{", f"    {P}_state_t st;", f"    {P}_x_t x_meas, x_ref;"]
    for f, (lo, hi) in bounds.items():
        if f in cuts:
            a, b = cuts[f]
            pieces = [(p_lo, p_hi) for p_lo, p_hi in ((lo, a - 1), (a, b), (b + 1, hi)) if p_lo <= p_hi]
            lines.append(f"    switch (Frama_C_interval_split(0, {len(pieces) - 1})) {{  /* the case split: "
                         "pieces that cover the range */")
            for k, (p_lo, p_hi) in enumerate(pieces):
                label = f"case {k}" if k < len(pieces) - 1 else "default"
                lines += [f"    {label}:", f"        st.{f} = Frama_C_long_long_interval({_ll(p_lo)}, {_ll(p_hi)});",
                          f"        /*@ assert split_{f}_{k}_reached: \\true; */", "        break;"]
            lines.append("    }")
        else:
            lines.append(f"    st.{f} = Frama_C_long_long_interval({_ll(lo)}, {_ll(hi)});")
    lines += [f"    x_meas = {word};", f"    x_ref = {word};", f"    (void){P}_step(&st, x_meas, x_ref);"]
    lines += [f"    /*@ assert step_keeps_{f}: {lo} <= st.{f} <= {hi}; */" for f, (lo, hi) in bounds.items()]
    lines += ["}", "", "static void formal_init(void)", "{", f"    {P}_state_t st;",
              f"    {P}_init(&st, {word}, {word});"]
    lines += [f"    /*@ assert init_makes_{f}: {lo} <= st.{f} <= {hi}; */" for f, (lo, hi) in bounds.items()]
    return _finish(lines)


def float_driver(prefix: str, fields: list[str], x_fs: float, u_fs: float, box: float, u_min: float,
                 u_max: float) -> tuple[str, dict[int, str]]:
    """The C of the driver for a float file, and its assertions by line."""
    P = prefix
    x_any = f"Frama_C_double_interval({-x_fs!r}, {x_fs!r})"
    lines = _head(P, "Every state field in a box and every input in range into step, every input in range into "
                     "init; the output\n * asserted clamped and every field finite after each.")
    lines += ["static void formal_step(void)", "{", f"    {P}_state_t st;", f"    {P}_x_t x_meas, x_ref;",
              f"    {P}_u_t u;"]
    # u_prev is the one field a float state keeps in a range: init and step store it clamped
    # (and a step with a non-finite u returns it), so it is taken in the limits, and asserted so.
    lines += [f"    st.{f} = Frama_C_double_interval({u_min!r}, {u_max!r});" if f == "u_prev" else
              f"    st.{f} = Frama_C_double_interval({-box!r}, {box!r});" for f in fields]
    lines += [f"    x_meas = {x_any};", f"    x_ref = {x_any};", f"    u = {P}_step(&st, x_meas, x_ref);",
              f"    /*@ assert step_output_clamped: {u_min!r} <= u <= {u_max!r}; */"]
    lines += [f"    /*@ assert step_keeps_{f}_finite: \\is_finite(st.{f}); */" for f in fields]
    if "u_prev" in fields:
        lines.append(f"    /*@ assert step_keeps_u_prev_clamped: {u_min!r} <= st.u_prev <= {u_max!r}; */")
    lines += ["}", "", "static void formal_init(void)", "{", f"    {P}_state_t st;",
              f"    {P}_init(&st, {x_any}, Frama_C_double_interval({-u_fs!r}, {u_fs!r}));"]
    lines += [f"    /*@ assert init_makes_{f}_finite: \\is_finite(st.{f}); */" for f in fields]
    if "u_prev" in fields:
        lines.append(f"    /*@ assert init_makes_u_prev_clamped: {u_min!r} <= st.u_prev <= {u_max!r}; */")
    return _finish(lines)


# --------------------------------------------------------------------------- report

@dataclass(frozen=True)
class _Row:
    """One property of Frama-C's ``-report-csv``."""

    directory: str
    file: str
    line: str
    function: str
    kind: str
    status: str
    prop: str

    @property
    def ours(self) -> bool:  # not Frama-C's libc and builtins (specified, not analysed)
        return not self.directory.startswith("FRAMAC_SHARE") and not self.function.startswith("Frama_C_")


def _read_csv(path: Path) -> list[_Row]:
    with path.open(encoding="utf-8", newline="") as fh:
        reader = csv.reader(fh, delimiter="\t")
        next(reader, None)
        return [_Row(*r[:7]) for r in reader if len(r) >= 7]


_LOGICAL = ("postcondition", "precondition", "user assertion", "assigns", "from")


@dataclass(frozen=True)
class _Run:
    machdep: str
    cmd: tuple
    rows: list[_Row]
    asserts: dict[int, str]  # the driver's assertions by line
    log: str
    bounds: dict[str, tuple[int, int]]  # the invariant, to say which field left it

    @property
    def proved(self) -> int:
        return sum(r.ours and r.status == "Valid" for r in self.rows)

    def failures(self, prefix: str, invariant: bool) -> list[str]:
        """What this run did not prove, first the likeliest cause: every property of the
        analysed files must be valid (a run-time error first, an unproved contract is its
        consequence), every assertion of the driver reached, and the header's contracts
        present (``assigns`` for init and step; with ``invariant`` their ``ensures``)."""
        ours = [r for r in self.rows if r.ours]
        bad = [r for r in ours if r.status != "Valid"]
        bad.sort(key=lambda r: r.kind.startswith(_LOGICAL))
        out = [self._describe(r, prefix) for r in bad]
        reached = {int(r.line) for r in ours if r.file == DRIVER and r.kind == "user assertion" and r.line.isdigit()}
        out += [f"the driver's assertion {name}: never reached, the proof would be vacuous"
                for line, name in self.asserts.items() if line not in reached]
        if invariant and not any(r.file == CHECKS for r in ours):
            out.append(f"the runtime's preconditions: {CHECKS} never reached, the proof would be vacuous")
        for fn in (f"{prefix}_init", f"{prefix}_step"):
            for what in ("assigns clause",) + (("postcondition",) if invariant else ()):
                if not any(r.function == fn and r.kind == what for r in ours):
                    out.append(f"{prefix}.h: {fn} has no ACSL {what}; expected the contracts dsmc-codegen writes. "
                               "hint: regenerate the files")
        return out

    def _describe(self, r: _Row, prefix: str) -> str:
        name = self.asserts.get(int(r.line)) if r.file == DRIVER and r.line.isdigit() else None
        what = (f"assertion {name}" if name else
                "a precondition (DSMC_FIXED_CHECK) of a dsmc_fixed.h primitive" if r.file == CHECKS else
                f"{r.kind.replace('_', ' ')} in {r.function}")
        text = f"{r.file}:{r.line}: {what}: {_ascii(r.prop)} ({r.status.lower()})"
        fn = {"step": f"{prefix}_step", "init": f"{prefix}_init"}.get((name or "").split("_", 1)[0], r.function)
        found = {f: (a, b) for f, (a, b) in final_values(self.log, fn).items()
                 if f in self.bounds and not self.bounds[f][0] <= a <= b <= self.bounds[f][1]}
        if found and r.kind in ("postcondition", "user assertion"):
            text += "; after " + fn + " EVA finds " + ", ".join(
                f"{f} in [{a}, {b}], outside [{self.bounds[f][0]}, {self.bounds[f][1]}]" for f, (a, b) in found.items())
        return text


_ASCII = {"\u2264": "<=", "\u2265": ">=", "\u2261": "==", "\u2262": "!=", "\u2227": "&&", "\u2228": "||",
          "\u2208": "in"}


def _ascii(text: str) -> str:
    return "".join(_ASCII.get(ch, ch) for ch in text)


_FINAL = re.compile(r"^\[eva:final-states\] Values at end of function (\w+):$")
_VALUE = re.compile(r"^\s*(?:\w+)?(?:\{([^}]*)\}|(\.\w+))\s*\u2208\s*(.+)$")
_NUMS = re.compile(r"^(?:\[(-?\d+)\.\.(-?\d+)\]|\{(-?\d+(?:; -?\d+)*)\})")


def final_values(log: str, function: str) -> dict[str, tuple[int, int]]:
    """The integer ranges of the state's fields EVA prints at the end of ``function``
    (best effort: only what parses, e.g. ``.u_prev ∈ [-5..7]`` or ``.eps_i ∈ {0}``)."""
    out, inside = {}, False
    for line in log.splitlines():
        head = _FINAL.match(line)
        if head:
            inside = head.group(1) == function
            continue
        if line.startswith("["):
            inside = False
        if not inside:
            continue
        m = _VALUE.match(line)
        if not m:
            continue
        names = [n.strip().lstrip(".") for n in (m.group(1) or m.group(2)).split(";")]
        v = _NUMS.match(m.group(3).strip())
        if v is None:
            continue
        lo, hi = (int(v.group(1)), int(v.group(2))) if v.group(1) else (
            min(map(int, v.group(3).split("; "))), max(map(int, v.group(3).split("; "))))
        out.update({n: (lo, hi) for n in names if re.fullmatch(r"\w+", n)})
    return out


def _first_error(log: str) -> str:
    for line in log.splitlines():
        if "error" in line.lower():
            return line.strip()
    lines = [line.strip() for line in log.splitlines() if line.strip()]
    return lines[-1] if lines else "no output"

"""Proving generated C against the Python reference of its controller kind.

:func:`prove` takes what ``controllers.generate`` just made (the files in memory and the
plan they were rendered from), compiles the files with cffi, runs a vector set through
them and through the kind's reference, and compares every output of every step:

* fixed point: bit for bit against the kind's integer-only reference of that plan;
* float: bit for bit against the kind's emulation of the C's float operations, and that
  emulation against the float64 law, per step from the same state, within a bound the
  kind derives for one step (so it does not grow with the run);

and every field of the state after init and after every step, the same way. The vector
set calls init again with u0 across the output range (``prove.vectors``).

:func:`verify` does the same for a directory of files on disk: it rebuilds the design
and the options from the ``config:`` line every generated header carries, plans again,
and takes the same path, so the files alone are enough.
"""

from __future__ import annotations

from collections import OrderedDict

import json
import os
import stat
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..contract import (CONFIG_TAG, RUNTIME_HEADERS, carried_digest, check_prefix, config_json, is_generated,
                        own_file_names)
from ..controllers.base import run_traced_runs
from ..controllers.generate import Generated, generate, plan
from ..controllers.options import Options
from ..design.config import design_from_mapping
from ..design.model import Design
from ..errors import DsmcError, VerificationError
from ..inputs import read_text_file
from ..fixed.io import to_words
from ..render.c_text import TAIL_TAGS, tag_values
from .build import Controller, build, build_files, read_state_fields, shape_cflags
from .cosim import verilog_controller
from .vectors import GENERATE_VECTORS, VERIFY_VECTORS, VectorSet, proof_vectors


@dataclass(frozen=True)
class VerifyResult:
    """Outcome of a verification. Every output and every state field of every step was
    equal to the reference's, bit for bit (``exact``): the integer reference in fixed
    point, the emulation of the C's float operations in float. For float, ``worst_error``
    (V), ``worst_ratio`` and ``tolerance_at_worst`` are the emulation's distance from the
    float64 law, checked per step from the same state."""

    format: str
    n_steps: int
    exact: bool
    worst_error: float
    worst_step: int
    worst_ratio: float
    tolerance_at_worst: float
    n_inits: int = 1  # calls of init in the vector set (u0 across the range)
    n_fields: int = 0  # state fields compared after init and every step
    n_probe_steps: int = 0  # of n_steps: the controller kind's probes (the rest are the vectors)
    via: str = ""  # how the files ran, where it is not the cffi build (the Verilog's co-simulation)

    def summary(self) -> str:
        probes = f" + {self.n_probe_steps} probe steps" if self.n_probe_steps else ""
        what = (f"{self.format}: {self.n_steps - self.n_probe_steps} vectors{probes}, {self.n_inits} inits, outputs "
                f"and {self.n_fields} state fields bit-exact against ")
        if self.worst_ratio == 0.0 and self.tolerance_at_worst == 0.0:
            return what + "the integer reference" + (f" ({self.via})" if self.via else "")
        return (what + "the emulation of the C's float operations; the emulation within the per-step bound of "
                f"the float64 law from the same state: worst |error| {self.worst_error:.3g} V, closest to its "
                f"bound at step {self.worst_step} ({self.worst_ratio:.1%} of {self.tolerance_at_worst:.3g} V)")


def read_config(c_dir: str | Path, prefix: str) -> tuple[Design, Options]:
    """The design and the options embedded in ``c_dir/P.h`` by the generator."""
    check_prefix(prefix)  # a name, never a path
    header = Path(c_dir) / f"{prefix}.h"
    if not header.exists() and (Path(c_dir) / f"{prefix}.v").exists():
        header = Path(c_dir) / f"{prefix}.v"  # --backend verilog: the module carries the same config line
    if not os.path.lexists(header):
        others = [n for n in own_file_names(prefix) if os.path.lexists(Path(c_dir) / n)]
        if others:  # the rest of a set whose header is gone (removed, or a generation killed early)
            raise DsmcError(f"verify: an incomplete file set in {str(c_dir)!r}: {prefix}.h is missing (beside "
                            f"{', '.join(others)}); expected the header (or the module {prefix}.v) that carries the "
                            "set's config line. hint: a generation was interrupted or a file was removed; regenerate "
                            "the whole set")
    text = read_text_file(header, "verify", f"a header written by dsmc-codegen --prefix {prefix}")
    found = config_json(text)
    if found is None:
        raise DsmcError(f"verify: {header.name} has no '{CONFIG_TAG.strip()}' line; got a header not written by "
                        "dsmc-codegen (or edited); expected generated files. hint: regenerate them")
    try:
        data = json.loads(found)
    except (ValueError, RecursionError) as exc:
        raise DsmcError(f"verify: the '{CONFIG_TAG.strip()}' line of {header.name} is not JSON; got "
                        f"{found[:40]!r} ({str(exc).splitlines()[0][:60]}); expected the JSON object dsmc-codegen "
                        "wrote. hint: the line was edited; regenerate the files") from None
    if not isinstance(data, dict) or not isinstance(data.get("output", {}), dict):
        raise DsmcError(f"verify: the '{CONFIG_TAG.strip()}' line of {header.name} is not a JSON object of "
                        f"sections; got {found[:40]!r}; expected the JSON line dsmc-codegen wrote. hint: "
                        "regenerate the files")
    output = data.pop("output", {})
    return design_from_mapping(data, header.name), Options.from_output(output)


def _regular(path: Path) -> bool:
    """Whether ``path`` is a regular file (a link to one counts; a dangling link, a FIFO, a
    directory do not), asked with one stat and nothing opened."""
    try:
        return stat.S_ISREG(os.stat(path).st_mode)
    except OSError:
        return False


def set_names(c_dir: str | Path, prefix: str) -> tuple[str, ...]:
    """The files the generation in ``c_dir`` of ``prefix`` wrote: what its config line's
    options write (``generate --list-outputs`` with them lists the same names)."""
    design, options = read_config(c_dir, prefix)
    return tuple(sorted(generate(design, options).files))


def check_complete(c_dir: str | Path, names) -> None:
    """Every file of the set (``names``) is in ``c_dir`` as a regular file: a set that lacks
    one (a report deleted, a generation killed before its last rename) is refused in one line
    naming it, before anything is compiled."""
    c_dir = Path(c_dir)
    missing = [n for n in sorted(names) if not _regular(c_dir / n)]
    if missing:
        what = ", ".join(missing[:3]) + (f" and {len(missing) - 3} more" if len(missing) > 3 else "")
        odd = [n for n in missing if os.path.lexists(c_dir / n)]
        how = f" ({odd[0]} is there but not a regular file)" if odd else ""
        verb = "is" if len(missing) == 1 else "are"
        raise DsmcError(f"verify: an incomplete file set in {str(c_dir)!r}: {what} {verb} missing{how}; expected "
                        f"every file its generation writes ({', '.join(sorted(names))}). "
                        "hint: a generation was interrupted or a file was removed; regenerate the whole set "
                        "(generate --list-outputs with the same options names it)")


def check_one_generation(c_dir: str | Path, prefix: str, names=None) -> None:
    """The set in ``c_dir`` is complete (:func:`check_complete`: every file its config line's
    options write, ``names`` if given) and of one generation: every controller file of the
    prefix there (``P.h``, ``P.c`` or ``P.v``, the reports, and any other of
    contract.own_file_names left beside them) carries the header's inputs digest. A set mixed
    by an interrupted generation (or by hand) is refused in one line, naming the file and both
    digests, before anything is compiled. (The runtime headers are the same for every design
    of a version: the render check compares their text, the compiler their ABI number.)"""
    check_prefix(prefix)  # a name, never a path
    c_dir = Path(c_dir)
    check_complete(c_dir, set_names(c_dir, prefix) if names is None else names)
    seen = {}
    for name in own_file_names(prefix):
        if not os.path.lexists(c_dir / name):
            continue  # not of this set (check_complete has required the set's own)
        seen[name] = carried_digest(read_text_file(c_dir / name, "verify", "a file written by dsmc-codegen"))
    want = seen.get(f"{prefix}.h", seen.get(f"{prefix}.v"))  # the header, or the module (Verilog sets)
    for name, digest in seen.items():
        if digest != want:
            raise DsmcError(f"verify: a mixed file set in {str(c_dir)!r}: {name} carries inputs digest "
                            f"{digest or 'none'}, {prefix}.h {want or 'none'}; expected one generation (the "
                            "same digest in every file). hint: a generation was interrupted or files were "
                            "copied together; regenerate the whole set")


def find_prefix(c_dir: str | Path) -> str:
    """The prefix of the single controller in ``c_dir`` (found by its generated header)."""
    found = sorted({p.stem for p in [*Path(c_dir).glob("*.h"), *Path(c_dir).glob("*.v")]
                    if p.stem not in RUNTIME_HEADERS and CONFIG_TAG in _text_or_empty(p)})
    if not found:  # a set whose header is gone: its other generated files name the prefix
        orphans = sorted({p.name.rsplit(".", 1)[0].removesuffix("_report")
                          for p in [*Path(c_dir).glob("*.c"), *Path(c_dir).glob("*_report.*")]
                          if is_generated(_text_or_empty(p)[:400], p.name)})
        if len(orphans) == 1:
            read_config(c_dir, orphans[0])  # refuses: the header is missing
    if not found:
        raise DsmcError(f"verify: no generated files in {str(c_dir)!r}: no header or module there carries "
                        "dsmc-codegen's config line; expected the folder a generation wrote. hint: dsmc-codegen "
                        "--out DIR writes one")
    if len(found) != 1:
        raise DsmcError(f"verify: {len(found)} controllers in {str(c_dir)!r}: {', '.join(found)}; expected one to "
                        "verify. hint: pass --prefix (prefix= from Python) to choose")
    return found[0]


def _text_or_empty(path: Path) -> str:
    """The text of a regular, readable UTF-8 file of bounded size, else "" (a FIFO, a
    directory or a dangling link of the name is no generated header: it is never opened)."""
    if not _regular(path):
        return ""
    try:
        return read_text_file(path, "verify", "a text file")
    except DsmcError:
        return ""


def check_rendered(c_dir: str | Path, files: dict[str, str]) -> None:
    """Every file of ``files`` is in ``c_dir`` with exactly that text; raise
    :class:`VerificationError` at the first line that differs."""
    c_dir = Path(c_dir)
    for name in sorted(files):
        path = c_dir / name
        have = read_text_file(path, "verify", "the file its config line generates", error=VerificationError)
        if have != files[name]:
            got, want = have.splitlines(), files[name].splitlines()
            k = next((i for i, (a, b) in enumerate(zip(got, want)) if a != b), min(len(got), len(want)))
            raise VerificationError(
                f"verify: {name} is not what its config line generates: line {k + 1} is "
                f"{(got[k] if k < len(got) else '<end of file>')[:80]!r}, expected "
                f"{(want[k] if k < len(want) else '<end of file>')[:80]!r}. hint: regenerate the files, or pass "
                "--skip-render-check (render_check=False from Python) to prove them as they stand with the vectors "
                "alone")


def state_tags_of(files, prefix: str) -> dict[str, int]:
    """``{field: value}`` of the tail tags (``render.c_text.TAIL_TAGS``: ``tag8``, ``tag``,
    ``tag32``) that end the state of the generation ``files`` (``{filename: text}`` as the
    generator makes them, not the files under proof): each one's ``P_STATE_TAG...``, the value
    ``contract.state_tag`` gives for its inputs digest and width. Empty where its state has
    no tag, or there is no C header (the Verilog backend: no struct, no init-written
    register)."""
    header = files.get(f"{prefix}.h")
    if header is None:
        return {}
    names = {name for _, name in read_state_fields(header, prefix)}
    tags = [t for t in TAIL_TAGS if t.name in names]
    if not tags:
        return {}
    digest = carried_digest(header)
    if digest is None:  # pragma: no cover - every generated header carries it
        raise AssertionError(f"{prefix}.h carries no inputs digest")
    return tag_values(tags, digest)


class Tagged:
    """A reference (``init``/``step``/``c_state``, and ``over_lanes`` if it has one) whose
    state also holds the tail tags: the constants ``P_init`` writes, which no step changes.
    So every proof compares the C's tag fields after init and after every step, and a wrong
    ``P_STATE_TAG...`` (or an init that does not write one, or a step that does) is caught."""

    def __init__(self, ref, tags: dict[str, int]):
        self._ref, self._tags = ref, dict(tags)

    def __getattr__(self, name):  # the rest of the reference (run, ops) as it is
        attr = getattr(self._ref, name)  # AttributeError where it has none: hasattr(over_lanes) stays its own
        if name == "over_lanes":  # its lanes, each with the tags
            return lambda: Tagged(attr(), self._tags)
        return attr

    def init(self, x0, u0):
        return self._ref.init(x0, u0)

    def step(self, x_meas, x_ref):
        return self._ref.step(x_meas, x_ref)

    def c_state(self) -> dict:
        return {**self._ref.c_state(), **self._tags}


def with_state_tags(ref, tags: dict[str, int] | None):
    """``ref``, its state with the tail tags where the generation has any (:func:`state_tags_of`;
    None or empty: ``ref`` itself)."""
    return Tagged(ref, tags) if tags else ref


def prove(gen: Generated, *, n: int = GENERATE_VECTORS, seed: int = 0, vectors: VectorSet | None = None,
          sanitize: bool = False, controller: Controller | None = None) -> VerifyResult:
    """Compile ``gen.files`` (unless ``controller`` is given), run the vectors through them
    and the reference, compare every output; raise :class:`VerificationError` at the first
    step that disagrees (bit-exact for fixed point, the derived bound for float). ``n``:
    the number of vectors (default ``GENERATE_VECTORS``, 20 000, as ``dsmc-codegen generate``),
    run with the kind's probes after them."""
    o = gen.options
    if controller is None and o.backend == "verilog":  # co-simulation of P.v (prove.cosim)
        controller = verilog_controller(gen.files, o.kind.hdl_module(gen.design, gen.plan, o.prefix),
                                        o.kind.integer_reference(gen.plan))
    vs = vectors or proof_vectors(gen.design, o.format, n=n, seed=seed, probes=o.kind.probes(gen.design, o.format, gen.plan))
    tags = state_tags_of(gen.files, o.prefix)
    if controller is not None:
        return _compare(gen.design, o, gen.plan, controller, vs, tags=tags)
    memo: dict = {}
    for flags in shape_cflags(str(gen.files.get(f"{o.prefix}.c", ""))):  # each shape of the step the .c holds
        res = _compare(gen.design, o, gen.plan, build_files(gen.files, o.prefix, sanitize=sanitize, extra_cflags=flags),
                       vs, memo, tags)
    return res


def verify(c_dir: str | Path, prefix: str | None = None, *, design: Design | None = None,
           vectors: VectorSet | None = None, n: int = VERIFY_VECTORS, seed: int = 0, sanitize: bool = False,
           controller: Controller | None = None, render_check: bool = True) -> VerifyResult:
    """:func:`prove` for the files in ``c_dir``: the design and options from the header's
    config line (or ``design=``), the plan made again from them. ``render_check``: first
    render the files again from that line and require the same text (any edit is caught
    at once); without it the vectors alone prove the files as they stand. ``n``: the number
    of vectors (default ``VERIFY_VECTORS``, 100 000, as ``dsmc-codegen verify DIR``)."""
    prefix = prefix or find_prefix(c_dir)
    file_design, options = read_config(c_dir, prefix)
    design = design or file_design
    files = generate(design, options).files
    check_one_generation(c_dir, prefix, names=files)
    if render_check:
        check_rendered(c_dir, files)
    fixed_plan = plan(design, options)
    if controller is None and options.backend == "verilog":  # P.v as it stands on disk, co-simulated
        v_files = {f"{prefix}.v": read_text_file(Path(c_dir) / f"{prefix}.v", "verify",
                                                 "the module dsmc-codegen wrote")}
        controller = verilog_controller(v_files, options.kind.hdl_module(design, fixed_plan, prefix),
                                        options.kind.integer_reference(fixed_plan))
    vs = vectors or proof_vectors(design, options.format, n=n, seed=seed,
                                  probes=options.kind.probes(design, options.format, fixed_plan))
    tags = state_tags_of(files, prefix)  # of the generation the config line makes, not of the header on disk
    memo = _reference_memo(design, options, fixed_plan, n, seed) if vectors is None else {}
    if controller is not None:
        return _compare(design, options, fixed_plan, controller, vs, memo, tags)
    c_file = Path(c_dir) / f"{prefix}.c"  # build() says so if it is missing
    for flags in shape_cflags(c_file.read_text(encoding="utf-8", errors="replace") if c_file.is_file() else ""):
        res = _compare(design, options, fixed_plan, build(c_dir, prefix, sanitize=sanitize, extra_cflags=flags), vs,
                       memo, tags)
    return res


# The integer reference's trace of the last few proofs, by (design, options, plan, n, seed):
# what one verify makes for both shapes of a file, kept for the next verify of the same design,
# whatever it compiles or is given to compare (the mutation tests prove dozens of edited copies
# of one set, each build of each shape; a script may verify a folder again). The trace depends
# on nothing else: the vectors are made from the design, the format, n, seed and the plan's probes.
_MEMOS: "OrderedDict[tuple, dict]" = OrderedDict()
_MEMO_SLOTS = 4


def _reference_memo(design: Design, options: Options, fixed_plan, n: int, seed: int) -> dict:
    key = (repr(design), repr(options), repr(fixed_plan), n, seed)
    memo = _MEMOS.pop(key, None)
    if memo is None:
        memo = {}
        while len(_MEMOS) >= _MEMO_SLOTS:
            _MEMOS.popitem(last=False)
    _MEMOS[key] = memo
    return memo


def _compare(design: Design, options: Options, fixed_plan, ctrl: Controller, vs: VectorSet,
             memo: dict | None = None, tags: dict[str, int] | None = None) -> VerifyResult:
    """``memo``: a dict kept across the builds of one proof (the shapes of one file), where
    the reference's trace is made once and read again. ``tags``: the generation's tail
    tags (:func:`state_tags_of`), which the reference's state then holds."""
    fmt, k = options.format, options.kind
    what = f"{options.prefix}.{'v' if options.backend == 'verilog' else 'c'} ({k.name.upper()}, {fmt.name})"
    memo = {} if memo is None else memo
    if fmt.is_fixed:
        if "trace" not in memo:  # both at once: a reference that raised leaves no half memo
            words = to_words(design, fmt, vs)
            memo["trace"] = reference_trace(with_state_tags(k.integer_reference(fixed_plan), tags), words)
            memo["words"] = words
        check_traced(what, "the integer reference", ctrl, None, memo["words"], memo["trace"])
        via = (f"Icarus Verilog co-simulation; {ctrl.module.latency} cycles from start to done at every step"
               if options.backend == "verilog" else "")
        return VerifyResult(fmt.name, len(vs), True, 0.0, 0, 0.0, 0.0, len(vs.inits) + 1, len(ctrl.state_fields),
                            vs.probe_steps, via)
    seen = as_seen(vs, ctrl.x_dtype, ctrl.u_dtype)
    bits = 8 * np.dtype(ctrl.x_dtype).itemsize
    emu = with_state_tags(k.float_emulation(design, bits), tags)
    if ("emulation", bits) not in memo:
        memo[("emulation", bits)] = reference_trace(emu, seen)
    got, before = check_traced(what, "the reference (the emulation of its float operations)", ctrl, emu, seen,
                               memo[("emulation", bits)])
    # the C's states equal the emulation's here (bit for bit, or check_traced raised): the law's
    # check from them is the same for every build that gets this far
    if ("law", bits) not in memo:
        memo[("law", bits)] = k.law_check(design, fmt.unit_roundoff, seen.x_meas, seen.x_ref, before)
    law, bound = memo[("law", bits)]
    res = check_within_bound(what, fmt.name, seen, got, law, bound)
    return replace(res, exact=True, n_inits=len(vs.inits) + 1, n_fields=len(ctrl.state_fields),
                   n_probe_steps=vs.probe_steps)


def as_seen(vs: VectorSet, x_dtype, u_dtype) -> VectorSet:
    """A physical vector set as a float C of these types sees it (rounded to them)."""
    def x(v):
        return float(x_dtype(v))

    return replace(vs, x_meas=np.asarray(vs.x_meas, x_dtype).astype(float), x_ref=np.asarray(vs.x_ref, x_dtype).astype(float),
                   x0=x(vs.x0), u0=float(u_dtype(vs.u0)), inits=tuple((j, x(a), float(u_dtype(b))) for j, a, b in vs.inits))


def plain(v):
    """A numpy scalar as the plain Python number it is, for messages."""
    return v.item() if hasattr(v, "item") else v


def _bits(a: np.ndarray) -> np.ndarray:
    """The raw bits of an array, so that -0.0 and 0.0 (and two NaNs) compare as the C's do."""
    a = np.ascontiguousarray(a)
    return a.view(f"u{a.dtype.itemsize}") if a.dtype.kind == "f" else a.astype(np.int64)


def reference_trace(ref, vs: VectorSet) -> list[tuple[list, dict[str, list]]]:
    """``ref``'s outputs and states (``run_traced``) for every segment of ``vs``: what
    :func:`check_traced` compares a build with, made once for all the shapes of a proof."""
    return run_traced_runs(ref, [(vs.x_meas[a:b], vs.x_ref[a:b], x0, u0) for a, b, x0, u0 in vs.segments()])


def check_traced(what: str, against: str, ctrl: Controller, ref, vs: VectorSet, trace=None
                 ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Every output and every state field after init and after each step of the compiled
    ``ctrl`` equal, bit for bit, to ``ref``'s (``init``/``step``/``c_state``), segment by
    segment; raise :class:`VerificationError` at the first difference. ``trace``: ``ref``'s
    :func:`reference_trace` of ``vs``, if made already. Returns the outputs (as floats; the
    reference's too, since they are equal) and the C's state before each step
    (``{field: n values}``)."""
    trace = reference_trace(ref, vs) if trace is None else trace
    segments = list(vs.segments())
    # a controller that can run the segments side by side (the Verilog's simulator) runs a few ahead
    ran = (ctrl.run_traced_runs((vs.x_meas[a:b], vs.x_ref[a:b], x0, u0) for a, b, x0, u0 in segments)
           if hasattr(ctrl, "run_traced_runs") else None)
    try:
        return _check_segments(what, against, ctrl, vs, segments, trace, ran)
    finally:
        if ran is not None:
            ran.close()  # a difference stops it: the runs not started never start


def check_state_fields(what: str, against: str, have: list[str], trace) -> None:
    """The C's state fields ``have`` are those of the reference's ``trace`` (its runs'
    ``(outputs, states)``, each run with the same fields): a field the reference does not
    model, or one it does that the C lacks, is a VerificationError, not a KeyError or a field
    nobody compares."""
    want = sorted(trace[0][1]) if trace else sorted(have)
    if sorted(have) != want:
        raise VerificationError(f"{what}: its state has the fields {have}, {against} {want}; expected the "
                                "same fields. hint: regenerate the files")


def _check_segments(what, against, ctrl, vs, segments, trace, ran):
    """check_traced's loop over the segments (``ran``: the controller's runs, in order, or None
    to run each here)."""
    outputs: list = []
    before: dict[str, list] = {n: [] for _, n in ctrl.state_fields}
    check_state_fields(what, against, [n for _, n in ctrl.state_fields], trace)
    for (a, b, x0, u0), (want_u, want_s) in zip(segments, trace):
        xm, xr = vs.x_meas[a:b], vs.x_ref[a:b]
        got_u, got_s = next(ran) if ran is not None else ctrl.run_traced(xm, xr, x0, u0)
        want_u = np.asarray(want_u, dtype=got_u.dtype)
        rows = [("output", _bits(got_u), _bits(want_u), 0)]
        rows += [(f"state {n}", _bits(got_s[n]), _bits(np.asarray(want_s[n], dtype=got_s[n].dtype)), -1)
                 for _, n in ctrl.state_fields]
        bad = [(int(np.flatnonzero(g != w)[0]) + off, name, g, w) for name, g, w, off in rows if np.any(g != w)]
        if bad:
            j, name, g, w = min(bad, key=lambda t: t[0])
            step = a + j
            at = (f"after init(x0={plain(x0)!r}, u0={plain(u0)!r}) before step {a}" if j < 0 else
                  f"at step {step}: x_meas={plain(xm[j])!r}, x_ref={plain(xr[j])!r}")
            i = j + 1 if name != "output" else j
            gv = got_u[j] if name == "output" else got_s[name.split()[1]][i]
            wv = want_u[j] if name == "output" else want_s[name.split()[1]][i]
            bad_steps = np.zeros(b - a + 1, dtype=bool)  # index 0: the state init left
            for _, g, w, off in rows:
                bad_steps[np.flatnonzero(g != w) + off + 1] = True
            raise VerificationError(f"{what} differs from {against} {at}; {name}: C gave {plain(gv)!r}, reference {plain(wv)!r} "
                                    f"({int(bad_steps[1:].sum())} of the {b - a} steps of this run differ in the "
                                    "output or the state)")
        outputs.extend(got_u.tolist())
        for n in before:
            before[n].extend(got_s[n][:-1].tolist())
    return np.asarray(outputs, float), {n: np.asarray(v) for n, v in before.items()}


def check_within_bound(what: str, fmt_name: str, seen: VectorSet, got, want, bound) -> VerifyResult:
    """Float C against a reference: every step within its derived bound (every kind)."""
    err = np.abs(np.asarray(got, float) - np.asarray(want, float))
    bad = np.flatnonzero(~(err <= bound))
    if bad.size:
        k = int(bad[0])
        raise VerificationError(
            f"{what} disagrees with the reference at step {k}: x_meas={seen.x_meas[k]!r} um, "
            f"x_ref={seen.x_ref[k]!r} um; C gave {got[k]!r} V, reference {want[k]!r} V; |error| {err[k]:.3g} V "
            f"exceeds the derived bound {bound[k]:.3g} V")
    ratio = np.divide(err, bound, out=np.zeros_like(err), where=bound > 0)
    k = int(np.argmax(ratio)) if len(ratio) else 0
    return VerifyResult(fmt_name, len(err), False, float(err.max(initial=0.0)), k,
                        float(ratio[k]) if len(ratio) else 0.0, float(bound[k]) if len(bound) else 0.0)

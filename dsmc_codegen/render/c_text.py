"""C text shared by every controller kind: literals, the header comment, the controller
header, and the file set with its runtime headers.

Everything here is pure and deterministic (no time stamps, paths or hash-seed-dependent
ordering): identical inputs give byte-identical text. A controller kind renders its own
``.c`` template (``controllers/<kind>/render.py``) and calls these for the rest.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Mapping, Sequence

import jinja2
import math

import numpy as np

from ..version import __version__
from ..contract import (CONFIG_TAG, DIGEST_TEXT, FUNCTIONS, MARKER, RUNTIME_ABI, RUNTIME_FILES_FIXED,
                        RUNTIME_FILES_FLOAT, CFunction, carried_digest, inputs_digest, prototype, state_tag)
from ..design.config import design_to_json
from ..design.model import Design
from ..errors import DsmcError
from ..fixed.converters import c_functions, plan_converters
from ..fixed.formats import FixedFormat, FloatFormat
from .resources import read_runtime, read_template
from .runtime_select import select_primitives


# Every generated .c refuses to compile against a runtime header of another ABI.
ABI_CHECK = (f"#if DSMC_RUNTIME_ABI != {RUNTIME_ABI}\n"
             '#error "dsmc_runtime.h does not match this file: regenerate both with the same dsmc-codegen"\n'
             "#endif")


def abi_check(prefix: str, banner_text: str) -> str:
    """What every generated ``.c`` checks before its code: the runtime's ABI (:data:`ABI_CHECK`)
    and that ``P.h`` is of the same generation, by the inputs digest the file's own banner
    carries. Files are renamed one by one, so a run killed between two renames can leave a
    new ``.c`` beside an old header of another design: that pair compiles warning-free and
    is wrong; with this check it does not compile."""
    digest = carried_digest(banner_text)
    if digest is None:
        raise AssertionError("abi_check: the banner carries no inputs digest")  # a bug of the caller
    PU = prefix.upper()
    return (f"{ABI_CHECK}\n"
            f"#if !defined({PU}_INPUTS_DIGEST) || {PU}_INPUTS_DIGEST != 0x{digest}u\n"
            f'#error "{prefix}.h is not of the same generation as this file (inputs digest {digest}): '
            'a generation was interrupted or files were mixed; regenerate the whole set with dsmc-codegen"\n'
            "#endif")


@dataclass(frozen=True)
class StateField:
    ctype: str
    name: str
    doc: str
    pad: int = 0


# The nominal size in bytes of every type a state field may have (the prefix's x_t and u_t
# are the format's ctype): what orders the fields of P_state_t, largest first.
_FIELD_BYTES = {"int8_t": 1, "uint8_t": 1, "int16_t": 2, "uint16_t": 2, "int32_t": 4, "uint32_t": 4, "float": 4,
                "int64_t": 8, "double": 8}


def _field_ctype(f: StateField, prefix: str, fmt: FloatFormat | FixedFormat) -> str:
    """The C type a state field is: the prefix's x_t and u_t are the format's ctype."""
    return {f"{prefix}_x_t": fmt.ctype, f"{prefix}_u_t": fmt.ctype}.get(f.ctype, f.ctype)


def _field_size(f: StateField, prefix: str, fmt: FloatFormat | FixedFormat) -> int:
    ctype = _field_ctype(f, prefix, fmt)
    if ctype not in _FIELD_BYTES:
        raise AssertionError(f"state field {f.name}: no size for {f.ctype}")  # a bug of the kind
    return _FIELD_BYTES[ctype]


def by_size(fields: Sequence[StateField], prefix: str, fmt: FloatFormat | FixedFormat) -> list[StateField]:
    """``fields`` in the order of ``P_state_t``: by decreasing size, the kind's own order kept
    among fields of one size (a stable sort). The sizes are powers of two and no type aligns
    to more than its size, so every field starts at a multiple of its alignment without
    padding on any target, and the struct is the sum of its fields rounded up to its
    alignment, the least a C compiler can give (the tail that rounding leaves, which no order
    avoids, :func:`tail_tags` fills). The order is part of the runtime ABI
    (``contract.RUNTIME_ABI``)."""
    return sorted(fields, key=lambda f: _field_size(f, prefix, fmt), reverse=True)


@dataclass(frozen=True)
class TailTag:
    """A field that fills tail padding of the state: ``ctype name``, which ``P_init`` sets to
    ``P_<macro>`` (``bits`` of the inputs digest, never 0: ``contract.state_tag``) and
    ``P_step`` never touches; ``fills`` says whose padding it takes, for the field's comment."""

    ctype: str
    name: str
    macro: str
    bits: int
    fills: str

    @property
    def size(self) -> int:
        return self.bits // 8

    def literal(self, value: int) -> str:
        return f"0x{value:0{self.bits // 4}X}{'ul' if self.bits > 16 else 'u'}"


# The tail tags, smallest first: the order they are appended in. "tag" is the one of ABI 3
# (a 2-byte tail under 4-byte alignment: the default q15 state), whose name it keeps.
TAIL_TAGS = (TailTag("uint8_t", "tag8", "STATE_TAG8", 8, "the odd byte every target but the AVR would pad"),
             TailTag("uint16_t", "tag", "STATE_TAG", 16, "the tail a 32-bit core would pad"),
             TailTag("uint32_t", "tag32", "STATE_TAG32", 32, "the tail a 64-bit host or a Cortex-M would pad"))
TAG_FIELDS = frozenset(t.name for t in TAIL_TAGS)


def tail_tags(fields: Sequence[StateField], prefix: str, fmt: FloatFormat | FixedFormat) -> tuple[TailTag, ...]:
    """The tags that end the state of ``fields``, smallest first: they fill it to a multiple of
    its largest field's size A (1, 2, 4 or 8), the alignment the struct has on a target that
    aligns every type to its size. A ``uint8_t tag8`` where the fields' sizes sum to an odd
    number (and A > 1), then a ``uint16_t tag`` where the end is 2 mod 4 (and A >= 4), then a
    ``uint32_t tag32`` where it is 4 mod 8 (and A = 8). Each starts at a multiple of its size
    (the bytes before it are a multiple of it), so no target pads before it, and the struct
    ends at a multiple of A: the same size, with no padding, on the AVR (alignment 1), on
    32-bit cores (int64_t aligned to 4 on i386, 8 on the Cortex-M and RV32) and on 64-bit
    hosts. After the kind's fields (:func:`by_size`), the kind's fields keep the offsets they
    had without the tags."""
    sizes = [_field_size(f, prefix, fmt) for f in fields]
    align, end = max(sizes), sum(sizes)
    tags = []
    for t in TAIL_TAGS:
        if t.size < align and end % (2 * t.size) == t.size:
            tags.append(t)
            end += t.size
    return tuple(tags)


@dataclass(frozen=True)
class Description:
    """What a controller kind says of itself in every header comment."""

    what: str  # "DSMC step"
    source: tuple[str, str]  # two lines: the law and where it comes from


def _template_source(name: str):
    """(text, name, up to date?) of a template: jinja keeps a template compiled while its text
    is unchanged (read again at each use: microseconds, against a compile's tens of ms)."""
    text = read_template(name)
    return text, name, lambda: read_template(name) == text


@functools.cache
def environment() -> jinja2.Environment:
    """The one environment of the process, so that each template is compiled once (a new one
    per file compiled the template again: 40 ms of the 64 ms generate of the default set)."""
    return jinja2.Environment(
        loader=jinja2.FunctionLoader(_template_source),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        autoescape=False,
    )


# Every generated file and runtime header says under which licence it may be used: dsmc-codegen's
# (LICENSE), whose templates and runtime the files are made of.
LICENCE_LINE = "SPDX-License-Identifier: MIT (dsmc-codegen's licence, of the templates and runtime this file is made of)"


def banner(design: Design, output: dict, description: Description, inputs: Sequence[str],
           derived: Sequence[str]) -> str:
    """The header comment: what made the file, from which inputs, and what they imply.

    The ``config:`` line is the exact input as JSON (the TOML file's schema, ``output``
    as its ``[output]`` section), so that ``dsmc-codegen verify DIR`` can rebuild the
    design and the options from the files alone.
    """
    config = design_to_json(design, output)
    digest = inputs_digest(__version__, config)
    lines = [f"/* {MARKER} {__version__} -- do not edit; regenerate instead.",
             f" * {description.what}: {description.source[0]}",
             f" * {description.source[1]}",
             f" * format: {output['format']}; prefix: {output['prefix']}; {DIGEST_TEXT.format(digest=digest)}",
             f" * {LICENCE_LINE}",
             " * inputs:"]
    lines += [f" *   {line}" for line in inputs]
    lines.append(" * derived:")
    lines += [f" *   {line}" for line in derived]
    lines.append(CONFIG_TAG + config)
    lines.append(" */")
    return "\n".join(lines)


def c_float_literal(value: float, fmt: FloatFormat) -> str:
    """A decimal literal that the C compiler turns into exactly the value the Python
    reference uses: the nearest binary32/binary64 of ``value``, written with the
    fewest digits that round-trip it (so ``0.01f``, not ``0.00999999978f``);
    negative values are parenthesised so that a macro expands safely."""
    text = str(np.float32(value)) if fmt.bits == 32 else repr(float(value))
    if not any(ch in text for ch in ".en"):
        text += ".0"
    text += fmt.literal_suffix
    return f"({text})" if text.startswith("-") else text


def double_literal(v: float) -> str:
    return c_float_literal(v, FloatFormat("f64"))


def c_int_literal(value: int, ctype: str) -> str:
    """An integer constant of exactly ``ctype`` that is valid on a 16-bit-int target."""
    bits = int(ctype[3:-2])
    if bits == 64:
        return f"INT64_C({value})" if value >= -(1 << 63) + 1 else "INT64_MIN"
    if bits == 32:
        body = f"INT32_C({value})" if value > -(1 << 31) else "INT32_MIN"
        return f"(({ctype}){body})"
    return f"(({ctype}){value})" if value >= 0 else f"(({ctype})({value}))"


def float_coefficients(prefix: str, fmt: FloatFormat, rows: Sequence[tuple[str, float, str]]) -> list[dict]:
    """``(macro suffix, value, doc)`` rows as the float templates list them."""
    PU = prefix.upper()
    return [{"macro": f"{PU}_{m}", "literal": c_float_literal(v, fmt), "doc": f"{d}: {v!r}"} for m, v, d in rows]


def fixed_coefficient(prefix: str, q, mant_ctype: str) -> dict:
    """A quantised coefficient (``fixed.quantise.QCoef``) as the fixed-point templates list
    it: the mantissa as a C constant, its shift, and its real value and error."""
    return {"macro": f"{prefix.upper()}_{q.name}", "literal": c_int_literal(q.mantissa, mant_ctype), "shift": q.shift,
            "doc": f"{q.doc} = {q.unit_real:.6g}{(' ' + q.unit) if q.unit else ''}; K = {q.stored:.8g}, "
                   f"rel err {q.rel_error:.1e}, {q.significant_bits} bits"}


def header_int_literal(value: int, ctype: str) -> str:
    """An integer constant of exactly ``ctype`` (8, 16 or 32 bits) for the header: valid on a
    16-bit-int target (``long`` has at least 32 bits) and free of ``<stdint.h>``'s macros, which
    C++ before C++11 defines only on request (``__STDC_CONSTANT_MACROS``), so that the header
    stays C++-clean whatever the including file defines."""
    bits = int(ctype[3:-2])
    if bits not in (8, 16, 32):
        raise AssertionError(f"header_int_literal: {ctype}")  # fixed formats are 8, 16 or 32 bits
    if bits == 32:
        body = f"{value}L" if value > -(1 << 31) else f"-{(1 << 31) - 1}L - 1"
        return f"(({ctype})({body}))" if value < 0 else f"(({ctype}){body})"
    return f"(({ctype}){value})" if value >= 0 else f"(({ctype})({value}))"


def float32_literal(value: float) -> str:
    """``value`` rounded to binary32, as a C float literal (``512.0f``)."""
    return c_float_literal(value, FloatFormat("f32"))


def x_from_phys_expr(prefix: str, fmt: FixedFormat, x_fullscale: float) -> str:
    """Round half away from zero after saturating (+-inf saturate, NaN gives 0); only doubles,
    a constant expression for static initialisers (the C of ``fixed.io.phys_to_q``; evaluates ``v`` up to five times,
    so run-time values go through ``P_x_from_double``/``P_x_from_float``, :func:`conversions`)."""
    scale = double_literal(2.0**fmt.frac_bits / x_fullscale)
    hi, lo = fmt.max_int, fmt.min_int
    t = f"{prefix}_x_t"
    # Total: +-inf and huge values saturate, and NaN, which fails every comparison, gives 0
    # rather than reaching the cast (converting NaN to an integer is undefined behaviour).
    return (f"((v) * {scale} >= {hi}.0 ? ({t}){header_int_literal(hi, fmt.ctype)} : (v) * {scale} > {lo}.0 ? "
            f"({t})((v) * {scale} + ((v) >= 0.0 ? 0.5 : -0.5)) : (v) * {scale} <= {lo}.0 ? "
            f"({t}){header_int_literal(lo, fmt.ctype)} : ({t})0)")


def conversions(fmt: FixedFormat, x_fullscale: float, u_fullscale: float) -> dict:
    """What ``controller.h.j2`` needs for the run-time conversions of a fixed-point header,
    ``P_x_from_double``, ``P_x_from_float``, ``P_u_to_double`` and ``P_u_to_float``: the
    scales and the saturation bounds as double and as float literals.

    The float bounds are the bounds rounded to binary32 (2^31 for 2^31 - 1): ``y >= 2^31``
    for a float ``y`` is ``y >= 2^31 - 1``, as no float lies between them."""
    n = fmt.frac_bits
    hi, lo = fmt.max_int, fmt.min_int
    return dict(x_scale_d=double_literal(2.0**n / x_fullscale), x_scale_f=float32_literal(2.0**n / x_fullscale),
                hi=header_int_literal(hi, fmt.ctype), lo=header_int_literal(lo, fmt.ctype),
                hi_d=f"{hi}.0", lo_d=f"({lo}.0)", hi_f=f"{int(np.float32(hi))}.0f", lo_f=f"({int(np.float32(lo))}.0f)",
                u_lsb_d=double_literal(u_fullscale * 2.0**-n), u_lsb_f=float32_literal(u_fullscale * 2.0**-n),
                exact=exact_float_conversion(2.0**n / x_fullscale) if fmt.word == 32 else None)


def exact_float_conversion(scale: float) -> dict:
    """The constants of the 32-bit words' ``P_x_from_float``, which is exactly ``P_x_from_double``
    of the float (``fixed.io.phys_to_q``) in float and integer arithmetic: for |v| in [2^a, 2^b)
    (below, |v * scale| < 1/8 gives 0; above, |v * scale| >= 2^32 saturates), ``w = |v| 2^(23-a)``
    is an integer-valued float in [2^23, 2^(23+b-a)), halved by powers of two (k in all) into
    [2^23, 2^24): |v| = m 2^(a-23+k) with m a 24-bit integer, exactly. With ``scale = M 2^s``
    (M of 53 bits, split into m_hi 2^29 + m_lo), ``m M`` (75 to 77 bits) is formed exactly in
    two 64-bit words, rounded to 53 bits as the double product rounds, and then rounded half
    away from zero as the double version does: the product is ``r 2^-h``, h = f0 - 24 - k (or
    - 23 where m M < 2^76)."""
    mant, exp = math.frexp(scale)  # scale = mant 2^exp, mant in [0.5, 1)
    M, s = int(mant * 2.0**53), exp - 53
    assert M * 2.0**s == scale and 1 << 52 <= M < 1 << 53
    a = math.floor(math.log2(0.125 / scale)) + 1
    while math.ldexp(scale, a) > 0.125:  # the largest a with 2^a scale <= 1/8, by exact comparisons
        a -= 1
    b = math.ceil(math.log2(2.0**32 / scale)) - 1
    while math.ldexp(scale, b) < 2.0**32:  # the smallest b with 2^b scale >= 2^32
        b += 1
    f0 = 23 - s - a
    k_max = b - a - 1
    # every shift count in range: h - 1 >= 0 and h <= 63 for every k of the window
    assert 1 <= f0 - 24 - k_max and f0 - 23 <= 63 and k_max < 64 and -126 <= a and b <= 127 and abs(23 - a) <= 127
    return dict(small=float32_literal(2.0**a), big=float32_literal(2.0**b), up=float32_literal(2.0**(23 - a)),
                steps=[(float32_literal(2.0**(23 + st)), float32_literal(2.0**-st), f"{st}u")
                       for st in (32, 16, 8, 4, 2, 1)],
                m_hi=f"{M >> 29}UL", m_lo=f"{M & ((1 << 29) - 1)}UL", f0=f"{f0}u", a=a, b=b)


def acsl_contract(fn: CFunction, prefix: str, invariant: bool) -> list[str]:
    """The ACSL contract of one function of the C API, a line per clause: the state
    pointer valid and the state all it assigns; with ``invariant``, init establishes
    ``P_valid`` and step needs and keeps it (``P_valid`` is the predicate of
    :func:`controller_header`)."""
    st = next(name for ctype, name in fn.params if ctype == "{P}_state_t *")
    lines = [f"requires \\valid({st});"]
    if invariant and fn.name != "init":
        lines.append(f"requires {prefix}_valid({st});")
    lines.append(f"assigns *{st};")
    if invariant:
        lines.append(f"ensures {prefix}_valid({st});")
    return lines


def controller_header(design: Design, fmt: FloatFormat | FixedFormat, prefix: str, state_fields: list[StateField],
                      banner_text: str, functions: Sequence[CFunction] = FUNCTIONS,
                      state_bounds: Mapping[str, tuple[int, int]] | None = None) -> str:
    """``P.h``: the I/O types of ``fmt`` with their conversions (the macros for constant
    expressions, and ``static inline`` functions for run-time values), the state, the design's
    constants and the prototypes of :data:`~dsmc_codegen.contract.FUNCTIONS`, each with
    its ACSL contract (:func:`acsl_contract`).

    ``state_fields``: the kind's fields in its own order; the struct holds them by size
    (:func:`by_size`). ``state_bounds`` (fixed point: the kind's ``state_bounds(plan)``,
    ``{field: (lo, hi)}`` for every field) is written, in struct order, as the ACSL predicate
    ``P_valid``, the state invariant that init establishes and step keeps."""
    if state_bounds is not None and sorted(state_bounds) != sorted(f.name for f in state_fields):
        raise AssertionError(f"state_bounds {list(state_bounds)} do not name the state's fields "
                             f"{[f.name for f in state_fields]}")  # a bug of the kind
    if any(f.name in TAG_FIELDS for f in state_fields):
        raise AssertionError(f"a kind's state field has a tail tag's name ({sorted(TAG_FIELDS)})")  # a bug of the kind
    PU = prefix.upper()
    digest = carried_digest(banner_text)
    if digest is None:
        raise AssertionError("controller_header: the banner carries no inputs digest")  # a bug of the caller
    tags = tail_tags(state_fields, prefix, fmt)
    values = tag_values(tags, digest)
    kind_fields = by_size(state_fields, prefix, fmt)
    state_fields = [*kind_fields, *(StateField(t.ctype, t.name, f"{PU}_{t.macro}, set by {prefix}_init() only: fills "
                                               f"{t.fills}") for t in tags)]
    if state_bounds is not None:
        state_bounds = {**state_bounds, **{name: (v, v) for name, v in values.items()}}
    invariant = [{"name": f.name, "lo": str(int(state_bounds[f.name][0])), "hi": str(int(state_bounds[f.name][1]))}
                 for f in state_fields] if state_bounds else []
    width = max(len(f"{f.ctype} {f.name};") for f in state_fields)
    fields = [StateField(f.ctype, f.name, f.doc, width - len(f"{f.ctype} {f.name};") + 1) for f in state_fields]
    sc = design.scaling
    if fmt.is_fixed:
        n = fmt.frac_bits
        io = dict(
            x_doc=f"{fmt.name}, x_q = x / {sc.x_fullscale!r} um * 2^{n} ({sc.x_fullscale * 2.0**-n:.6g} um per LSB).",
            u_doc=f"{fmt.name}, u_q = u / {sc.u_fullscale!r} V * 2^{n} ({sc.u_fullscale * 2.0**-n:.6g} V per LSB).",
            x_from_phys=x_from_phys_expr(prefix, fmt, sc.x_fullscale),
            u_to_phys=f"((double)(q) * {double_literal(sc.u_fullscale * 2.0**-n)})",
            x_conv_doc=", rounded to nearest (half away from zero) and saturated (+-inf too); NaN gives 0",
            conv=conversions(fmt, sc.x_fullscale, sc.u_fullscale))
    else:
        io = dict(x_doc=f"position in um, as a plain {fmt.ctype}.", u_doc=f"voltage in V, as a plain {fmt.ctype}.",
                  x_from_phys=f"(({prefix}_x_t)(v))", u_to_phys="((double)(q))", x_conv_doc=" (a cast)",
                  conv=None)
    int_io = ""
    if design.io is not None:
        if not fmt.is_fixed:
            raise DsmcError(f"io: integer converter I/O is for the fixed-point formats; got [io] with --float "
                            f"{fmt.name}; expected --fixed FMT, or no [io]")
        int_io = c_functions(plan_converters(fmt, sc.x_fullscale, sc.u_fullscale, design.io), prefix, sc.x_fullscale,
                             sc.u_fullscale)
    return environment().get_template("controller.h.j2").render(int_io=int_io,
        banner=banner_text, digest=digest, guard=f"{PU}_H", P=prefix,
        PU=PU, abi=RUNTIME_ABI, tags=[dict(ctype=t.ctype, macro=t.macro, literal=t.literal(values[t.name]))
                                      for t in tags],
        **_tag_docs(kind_fields, tags, prefix, fmt),
        x_ctype=fmt.ctype, u_ctype=fmt.ctype, state_fields=fields,
        T_lit=double_literal(design.T), xfs_lit=double_literal(sc.x_fullscale),
        ufs_lit=double_literal(sc.u_fullscale), umin_lit=double_literal(design.limits.u_min),
        umax_lit=double_literal(design.limits.u_max),
        invariant=invariant, invariant_width=max((len(r["lo"]) for r in invariant), default=0),
        functions=[{"doc": fn.doc, "proto": prototype(fn, prefix),
                    "contract": acsl_contract(fn, prefix, bool(invariant))} for fn in functions], **io)


def tag_values(tags: Sequence[TailTag], digest: str) -> dict[str, int]:
    """``{field: value}`` of the tail tags ``tags`` in the generation of inputs digest
    ``digest``: what ``P_init`` writes (``contract.state_tag`` of each one's width)."""
    return {t.name: state_tag(digest, t.bits) for t in tags}


def _tag_docs(kind_fields: Sequence[StateField], tags: Sequence[TailTag], prefix: str,
              fmt: FloatFormat | FixedFormat) -> dict[str, str]:
    """The header's words on the tail tags: the state comment's note where they break the
    order by size, and the tags' comment (what they are, how firmware tests them, whose
    padding they fill and the struct's size)."""
    sizes = [_field_size(f, prefix, fmt) for f in kind_fields]
    all_sizes = [*sizes, *(t.size for t in tags)]
    order_note = "" if all_sizes == sorted(all_sizes, reverse=True) else (
        ";\n *  the tags after them, smallest first, fill the tail")
    if not tags:
        return dict(order_note=order_note)
    PU, many, align = prefix.upper(), len(tags) > 1, max(sizes)
    tail, size = sum(t.size for t in tags), sum(all_sizes)
    where = {2: "every target but the AVR", 4: "a 32-bit core"}.get(align, "a 64-bit host or a Cortex-M")
    bits = " and ".join([", ".join(str(t.bits) for t in tags[:-1]), str(tags[-1].bits)] if many else [str(tags[0].bits)])
    double = " (double as 8 bytes; the AVR's is 4)" if any(
        _field_ctype(f, prefix, fmt) == "double" for f in kind_fields) else ""
    return dict(
        order_note=order_note,
        tag_what=(f"tags: {bits} bits of this generation's inputs digest, each never 0" if many else
                  f"tag: {bits} bits of this generation's inputs digest, never 0"),
        tag_it="them" if many else "it",
        tag_check=" && ".join(f"st.{t.name} == {PU}_{t.macro}" for t in tags),
        tag_exact=" and ".join(f"{PU}_{t.macro}" for t in tags),
        tag_fill=(f"\n * The fields fill what would be {tail} bytes of tail padding on {where}: the struct\n"
                  f" * is {size} bytes{double}, with no padding, on every target" if many else
                  f" The field fills what would be {tail} bytes\n * of tail padding on {where}: the struct is "
                  f"{size} bytes{double}, with no padding,\n * on every target"))


def file_set(prefix: str, fmt: FloatFormat | FixedFormat, header: str, body: str) -> dict[str, str]:
    """``{filename: text}`` of one controller: its header and source, and the runtime
    headers its format needs, copied verbatim."""
    files = {f"{prefix}.h": header, f"{prefix}.c": body}
    for name in (RUNTIME_FILES_FIXED if fmt.is_fixed else RUNTIME_FILES_FLOAT):
        files[name] = read_runtime(name)
    if fmt.is_fixed:
        files[f"{prefix}.c"] = select_primitives(body, files["dsmc_fixed.h"])
    return files


def rounding_doc(rounding: str) -> str:
    return "to nearest, ties up (floor(x/2^n + 1/2))" if rounding == "nearest" else "floor (toward minus infinity)"

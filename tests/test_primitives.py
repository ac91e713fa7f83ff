"""The C fixed-point primitives (c_runtime/dsmc_fixed.h) against their Python twins.

* The header compiles warning-free under the project's strict flags with gcc, clang and
  avr-gcc (16-bit int), and the registry, the header and the docstrings agree.
* Every primitive is run in C (cffi, a C batch loop per primitive over numpy arrays) and
  compared with its Python twin: exhaustively over int8 x int8, over every int16 value
  for one operand against a dense set for the other, over every shift count for edge and
  random values, and with hypothesis (derandomised) over the full 32/64-bit ranges after
  every combination of the edges (pinned). The dense sweeps are too large for a Python
  loop, so there C is compared with a vectorised numpy oracle, and the twin with C on a sample.
* A second build with UBSan (-fsanitize=undefined -fno-sanitize-recover=all -fno-wrapv)
  and DSMC_FIXED_CHECK enabled runs every edge combination: no report may occur.

Everything C-side is generated from fixed.primitives.PRIMITIVES, the one table.
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import itertools
import math
import random
import re
import shutil
import subprocess
import sys
import tempfile
import time
import zlib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from dsmc_codegen.fixed import primitives as fp
from dsmc_codegen.prove.pil.stepcache import run_cached
from dsmc_codegen.fixed.primitives import C_INT_RANGE, PRIMITIVES, parse_signature

ROOT = Path(__file__).resolve().parents[1]
RUNTIME = ROOT / "c_runtime"
HEADER = RUNTIME / "dsmc_fixed.h"

STRICT = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wsign-conversion", "-Wshadow",
          "-Werror", "-fno-wrapv"]
UBSAN = ["-fsanitize=undefined", "-fno-sanitize-recover=all", "-fno-wrapv"]

NP = {"int8_t": np.int8, "int16_t": np.int16, "int32_t": np.int32, "int64_t": np.int64, "unsigned": np.uintc,
      "uint16_t": np.uint16, "uint32_t": np.uint32}
WIDTH = {"int8_t": 8, "int16_t": 16, "int32_t": 32, "int64_t": 64, "uint16_t": 16, "uint32_t": 32}
# the offset-binary primitives compute modulo 2^32 on purpose (well defined for unsigned types)
MODULAR = {n for n, p in PRIMITIVES.items() if "mod 2^32" in (p.py.__doc__ or "")}
SIGS = {name: parse_signature(p.c_signature) for name, p in PRIMITIVES.items()}
HYP = settings(max_examples=120, derandomize=True, deadline=None, database=None)


# ------------------------------------------------------------------ value sets

def edges(ctype: str) -> list[int]:
    """min, min+1, max-1, max, 0, +-1, +-2, and the bounds (+-1) of every narrower type."""
    lo, hi = C_INT_RANGE[ctype]
    vals = {-2, -1, 0, 1, 2}
    if lo == 0:  # unsigned: every byte boundary, where offset binary moves a carry or a top byte
        for k in range(8, WIDTH[ctype] + 1, 8):
            vals |= {(1 << k) + d for d in (-2, -1, 0, 1)}
        vals |= {(1 << (WIDTH[ctype] - 1)) + d for d in (-2, -1, 0, 1)}
    for w in (8, 16, 32, 64):
        if w <= WIDTH[ctype]:
            m = 1 << (w - 1)
            vals |= {-m - 1, -m, -m + 1, m - 2, m - 1, m}
    return sorted(v for v in vals if lo <= v <= hi)


def pins(ctype: str) -> list[int]:
    lo, hi = C_INT_RANGE[ctype]
    return [lo, lo + 1, -1, 0, 1, hi - 1, hi]


def randoms(ctype: str, k: int, seed: int) -> list[int]:
    """k values of log-uniform magnitude (every bit length equally likely), both signs."""
    r = random.Random(seed)
    bits = WIDTH[ctype] - 1
    out = []
    for _ in range(k):
        m = r.randint(0, bits)
        v = r.randint(-(1 << m), (1 << m) - 1)
        out.append(v + (1 << bits) if C_INT_RANGE[ctype][0] == 0 else v)  # unsigned: around the middle
    return out


def arg_values(name: str, seed: int, k_random: int) -> list[list[int]]:
    """Per data argument of `name`: edges plus random values."""
    _, _, params = SIGS[name]
    return [sorted(set(edges(t) + randoms(t, k_random, seed + i))) for i, (t, _) in enumerate(params)
            if t != "unsigned"]


def shift_counts(name: str) -> list[int]:
    rng = PRIMITIVES[name].shift_range
    return list(range(rng[0], rng[1] + 1)) if rng else []


def twin_or_none(name: str, args: tuple[int, ...]) -> int | None:
    """The twin's value, or None where args break its asserted preconditions (lo <= hi, a sum
    or product that must fit): one call both filters a row and gives what C must return."""
    try:
        return PRIMITIVES[name].py(*args)
    except AssertionError:
        return None


def valid(name: str, args: tuple[int, ...]) -> bool:
    """The twin's asserted preconditions (lo <= hi, a sum or product that must fit)."""
    return twin_or_none(name, args) is not None


# Both caches hold arrays, not lists of tuples and ints: every full collection of Python's
# garbage collector visits each object a list holds, and with a process's two million rows
# held as tuples one took 0.16 s instead of 0.014 s (the file ran 73 of them: 7.1 s).
_CASES: dict[tuple, np.ndarray] = {}
_TWIN_RESULTS: dict[tuple[str, bytes], np.ndarray] = {}  # the twin over the same rows, once per process


# The most tuples a cross product is formed of; a larger one (five uint32 operands and a
# shift count: 25^5 x 32 of edges alone) is drawn from instead, PRODUCT_CAP / 8 tuples.
PRODUCT_CAP = 2_000_000
_CHUNK = 1 << 14  # product indices decoded into rows at a time


def cases(name: str, seed: int = 1, k_random: int = 0, limit: int | None = None) -> np.ndarray:
    """Cross product of the argument value sets (and every shift count), valid ones only, or
    where it has more than PRODUCT_CAP tuples the distinct ones of PRODUCT_CAP / 8 seeded draws
    from it (each operand from its set); with `limit`, a seeded uniform sample of `limit` of
    those. Formed once per process, in the product's order, as a read-only int64 array (a row
    per call; every C type's values fit); the twin's value of each row is kept for
    twin_values, which the C of every build is checked against.

    The tuples are visited in a seeded random order, so that with `limit` the first `limit`
    valid ones are the sample and the rest are never formed or filtered: the same distribution
    as filtering all and sampling, without most of the twin calls (one per tuple filtered: the
    sampled cases of a process took 6.3M, now 2.7M). Without `limit` every tuple is visited."""
    key = (name, seed, k_random, limit)
    if key not in _CASES:
        sets = arg_values(name, seed, k_random)
        if PRIMITIVES[name].shift_range:
            sets.append(shift_counts(name))
        shape = tuple(map(len, sets))
        size = math.prod(shape)
        assert size < 1 << 63, shape  # flat indices are int64
        columns = [np.array(s, dtype=np.int64) for s in sets]  # every C type's values fit int64
        gen = np.random.default_rng(seed)
        if size <= PRODUCT_CAP:
            order = gen.permutation(size) if limit is not None else np.arange(size)
        else:  # draws uniform over the product, i.e. each operand independently from its set
            uniq, first = np.unique(gen.integers(0, size, PRODUCT_CAP // 8), return_index=True)
            order = uniq[np.argsort(first)]  # the distinct draws in the order they came
        py = PRIMITIVES[name].py
        kept: list[int] = []  # positions in `order` of the valid tuples
        values = []  # the twin's value of each
        for start in range(0, len(order), _CHUNK):
            if limit is not None and len(kept) >= limit:
                break
            idx = order[start:start + _CHUNK]
            decoded = [c[d].tolist() for c, d in zip(columns, np.unravel_index(idx, shape))]  # Python ints
            for pos, row in enumerate(zip(*decoded), start):
                try:
                    v = py(*row)
                except AssertionError:
                    continue
                kept.append(pos)
                values.append(v)
                if len(kept) == limit:
                    break
        by_index = np.argsort(order[kept])  # the product's order
        digits = np.unravel_index(order[kept][by_index], shape)
        out = np.stack([c[d] for c, d in zip(columns, digits)], axis=1)
        out.flags.writeable = False
        _CASES[key] = out
        _TWIN_RESULTS[(name, _digest(out))] = np.array(values, dtype=np.int64)[by_index]
    return _CASES[key]


# ------------------------------------------------------------------ the C side

def _batch_proto(name: str) -> str:
    ret, _, params = SIGS[name]
    args = ", ".join(f"const {t} *{p}" for t, p in params)
    return f"void batch_{name}(size_t len, {args}, {ret} *out)"


def _call_proto(name: str) -> str:
    ret, _, params = SIGS[name]
    return f"{ret} call_{name}({', '.join(f'{t} {p}' for t, p in params)})"


def batch_source() -> str:
    """Per primitive, a batch loop and a function of its own that calls it once: the header's
    are static inline, and the library is loaded by its exported symbols (cffi's ABI mode)."""
    parts = ["#include <stddef.h>\n#include \"dsmc_fixed.h\"\n"]
    for name in PRIMITIVES:
        _, _, params = SIGS[name]
        call = ", ".join(f"{p}[i]" for _, p in params)
        parts.append(f"{_batch_proto(name)};\n{_batch_proto(name)}\n{{\n    size_t i;\n"
                     f"    for (i = 0; i < len; ++i) out[i] = {name}({call});\n}}\n"
                     f"{_call_proto(name)};\n{_call_proto(name)}\n{{\n"
                     f"    return {name}({', '.join(p for _, p in params)});\n}}\n")
    return "\n".join(parts)


def cdef() -> str:
    return "\n".join(f"{_call_proto(name)};\n{_batch_proto(name)};" for name in PRIMITIVES)


class CLib:
    def __init__(self, ffi, lib):
        self.ffi, self.lib = ffi, lib

    def run(self, name: str, *cols) -> np.ndarray:
        """The C primitive over arrays (broadcast against each other), in one C loop."""
        ret, _, params = SIGS[name]
        assert len(cols) == len(params)
        arrs = [np.asarray(c, dtype=NP[t]).ravel() for c, (t, _) in zip(cols, params)]
        arrs = [np.ascontiguousarray(a) for a in np.broadcast_arrays(*arrs)]
        out = np.empty(arrs[0].shape, dtype=NP[ret])
        ffi = self.ffi
        ptrs = [ffi.cast(f"{t} *", ffi.from_buffer(a)) for a, (t, _) in zip(arrs, params)]
        getattr(self.lib, f"batch_{name}")(out.size, *ptrs, ffi.cast(f"{ret} *", ffi.from_buffer(out)))
        return out

    def call(self, name: str, *args: int) -> int:
        return int(getattr(self.lib, f"call_{name}")(*args))


BUILDS = [("0", "1"), ("1", "1"), ("1", "0")]
BUILD_IDS = ["shifts", "shifts-by-words", "by-words-round-first"]


def _bodies(words: str, sat_first: str) -> dict[str, str]:
    """Each primitive's text after the preprocessor, for one build of the header."""
    proc = subprocess.run(["gcc", "-E", "-P", "-std=c99", f"-DDSMC_SHIFT_BY_WORDS={words}",
                           f"-DDSMC_OB_SAT_FIRST={sat_first}", "-I", str(RUNTIME), "-x", "c", str(HEADER)],
                          capture_output=True, text=True, check=True)
    text = " ".join(proc.stdout.split())
    out = {}
    for m in re.finditer(r"\b(dsmc_\w+)\s*\([^;{]*\)\s*\{", text):
        depth, i = 1, m.end()
        while depth:
            depth += {"{": 1, "}": -1}.get(text[i], 0)
            i += 1
        out[m.group(1)] = text[m.start():i]
    return out


def _build_dependent() -> set[str]:
    """The primitives whose code differs between the three builds, themselves or through a
    primitive they call; all of them where gcc cannot tell (then every build runs everything)."""
    if shutil.which("gcc") is None:
        return set(PRIMITIVES)
    bodies = [_bodies(w, s) for w, s in BUILDS]
    varies = {n for n in PRIMITIVES if len({b.get(n) for b in bodies}) > 1}
    calls = {n: set(re.findall(r"\b(dsmc_\w+)\s*\(", bodies[0].get(n, ""))) - {n} for n in PRIMITIVES}
    while True:
        more = {n for n in PRIMITIVES if calls[n] & varies} - varies
        if not more:
            return varies
        varies |= more


BUILD_DEPENDENT = _build_dependent()


def builds_for(name: str) -> list:
    """The builds a test of `name` runs on: all three where the preprocessor gives its code a
    different text, else the first (the other two compile the same text)."""
    keep = BUILDS if name in BUILD_DEPENDENT else BUILDS[:1]
    return [pytest.param(b, id=i) for b, i in zip(BUILDS, BUILD_IDS) if b in keep]


def over_builds(names: list[str]) -> list:
    """(build, name) pairs for a test parametrised over primitives, as builds_for has them."""
    return [pytest.param(p.values[0], n, id=f"{p.id}-{n}") for n in names for p in builds_for(n)]


@pytest.fixture(scope="session")
def clib_builds(tmp_path_factory):
    """The header compiled three ways, each once per session, on first use: as on 32-bit
    cores, with DSMC_SHIFT_BY_WORDS as on AVR/MSP430, and that with DSMC_OB_SAT_FIRST=0 as
    sdcc (STM8) builds it, so the host proves every code path the targets take."""
    built: dict[tuple[str, str], CLib] = {}

    def get(build: tuple[str, str]) -> CLib:
        if build not in built:
            words, sat_first = build
            built[build] = compile_clib(RUNTIME, tmp_path_factory.mktemp("dsmc_fixed_cffi"), f"{words}{sat_first}",
                                        [f"-DDSMC_SHIFT_BY_WORDS={words}", f"-DDSMC_OB_SAT_FIRST={sat_first}"])
        return built[build]
    return get


@pytest.fixture(params=BUILDS, ids=BUILD_IDS)
def clib(request, clib_builds) -> CLib:
    """One of the three builds. A test over one primitive runs on the builds where that
    primitive's code differs (builds_for); a session fixture with parameters would be built
    again each time the tests' order switches builds, which indirect parameters do."""
    return clib_builds(request.param)


def test_build_dependence_is_seen():
    """The analysis that lets a test skip two builds sees what the macros change: the shifts by
    words and the offset-binary saturation order vary, a multiply-accumulate does not."""
    if shutil.which("gcc") is None:
        pytest.skip("gcc absent: every test runs on every build")
    for n in ("dsmc_shr_floor_i32", "dsmc_ob_shr_nearest_sat_i16"):
        assert n in BUILD_DEPENDENT, n
    assert "dsmc_ob_mac_i16" not in BUILD_DEPENDENT and "dsmc_mul_i8_i8" not in BUILD_DEPENDENT
    assert set(_bodies(*BUILDS[0])) >= set(PRIMITIVES)


_FFI: list = []  # the one cffi.FFI of compile_clib, once made


def compile_clib(include: Path, work: Path, tag: str, flags: list[str], opt: str = "-O2") -> CLib:
    """The batch wrappers of every primitive over the header in `include`, as a shared library
    loaded by cffi in ABI mode, as the proof loads its own (prove.build): no glue against
    Python's headers to compile, which was 0.65 s of a 0.75 s build at -O0 and 2.2 s of 2.6 s
    at -O2 (with an empty build cache the offset-binary mutants build 25 of these, the sweeps 3)."""
    import cffi

    from dsmc_codegen.prove.build import building, cache_root, compiler, publish
    source, args = batch_source(), ["-std=c99", opt, "-fno-wrapv", *flags]
    h = hashlib.sha256(repr((source, args, compiler(), "cffi abi mode")).encode())
    for f in sorted(include.glob("*.h")):
        h.update(f.name.encode() + b"\0" + f.read_bytes())
    modname = f"_dsmc_fixed_primitives_test_{tag}_{h.hexdigest()[:16]}"
    kept = cache_root() / modname  # by content, in the build cache: a second run compiles nothing
    so = kept / f"{modname}.so"
    if not so.is_file():
        try:
            kept.parent.mkdir(parents=True, exist_ok=True)
        except OSError:
            pass
        with building(kept):  # the other xdist worker needs the same three builds
            if not so.is_file():
                so = work / so.name
                src = work / f"{modname}.c"
                src.write_text(source)
                cmd = [compiler(), *args, "-shared", "-fPIC", "-I", str(include), str(src), "-o", str(so)]
                proc = subprocess.run(cmd, capture_output=True, text=True)
                assert proc.returncode == 0, f"{' '.join(cmd)}\n{proc.stderr}"
                try:
                    tmp = Path(tempfile.mkdtemp(prefix=modname + ".", dir=kept.parent))
                    shutil.copy(so, tmp / so.name)
                except OSError:
                    pass
                else:
                    publish(tmp, kept)
    if not _FFI:  # one cffi.FFI opens every build: its cdef is parsed once, not per build (30 ms)
        _FFI.append(cffi.FFI())
        _FFI[0].cdef(cdef())
    return CLib(_FFI[0], _FFI[0].dlopen(str(so)))


def _digest(rows: np.ndarray) -> bytes:
    return hashlib.blake2b(np.ascontiguousarray(rows).data, digest_size=16).digest()


def as_rows(name: str, rows) -> np.ndarray:
    """Rows (a list of argument tuples, or an array as cases() gives) as an int64 array."""
    return np.asarray(rows, dtype=np.int64).reshape(-1, len(SIGS[name][2]))


def twin_values(name: str, rows: np.ndarray) -> np.ndarray:
    """The Python twin called on each row (as_rows), as int64; kept for the other builds of
    the header (and compilers), which are checked against the same rows."""
    key = (name, _digest(rows))
    want = _TWIN_RESULTS.get(key)
    if want is None:
        py = PRIMITIVES[name].py
        want = _TWIN_RESULTS[key] = np.array([py(*r) for r in rows.tolist()], dtype=np.int64)
    return want


def twin_check(clib: CLib, name: str, rows) -> None:
    """C batch over rows (as_rows) == the Python twin called on each row."""
    rows = as_rows(name, rows)
    got = clib.run(name, *rows.T)
    want = twin_values(name, rows)
    if not np.array_equal(got, want):
        bad = np.flatnonzero(got != want)
        first = [(tuple(rows[i].tolist()), int(got[i]), int(want[i])) for i in bad[:5]]
        pytest.fail(f"{name}: {len(bad)} of {len(rows)} differ; first (args, C, Python): {first}")


# ------------------------------------------------------------ compiling the header

def _compilers():
    out = []
    for cc in ("gcc", "clang"):
        out.append(pytest.param(cc, [], id=cc, marks=pytest.mark.skipif(shutil.which(cc) is None,
                                                                          reason=f"{cc} absent")))
    out.append(pytest.param("avr-gcc", ["-mmcu=atmega328p"], id="avr-gcc-int16",
                            marks=pytest.mark.skipif(shutil.which("avr-gcc") is None, reason="avr-gcc absent")))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("cc,target", _compilers())
@pytest.mark.parametrize("opt", ["-O0", "-O2"])
def test_header_strict(tmp_path, cc, target, opt):
    """The header alone, and the batch wrappers that use every primitive, compile warning-free."""
    only = tmp_path / "only_header.c"
    only.write_text('#include "dsmc_fixed.h"\n#include "dsmc_fixed.h"\ntypedef int dsmc_nonempty_unit;\n')
    batch = tmp_path / "batch.c"
    batch.write_text(batch_source())
    for src in (only, batch):
        cmd = [cc, *target, *STRICT, opt, "-I", str(RUNTIME), "-c", str(src), "-o", str(tmp_path / "x.o")]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        assert proc.returncode == 0 and not proc.stderr.strip(), f"{' '.join(cmd)}\n{proc.stderr}"


@pytest.mark.skipif(shutil.which("avr-gcc") is None, reason="avr-gcc absent")
def test_avr_split_product_needs_no_64bit(tmp_path):
    """On AVR the split 32x16 multiply-shift calls no 64-bit helper (libgcc's *di3)."""
    src = tmp_path / "avr.c"
    src.write_text('#include "dsmc_fixed.h"\n'
                   "int32_t f(int32_t a, int16_t b);\nint32_t g(int32_t a, int16_t b);\n"
                   "int32_t f(int32_t a, int16_t b) { return dsmc_mul_i32_i16_shr_nearest(a, b, 20u); }\n"
                   "int32_t g(int32_t a, int16_t b) { return dsmc_mul_i32_i16_shr_floor(a, b, 16u); }\n")
    cmd = ["avr-gcc", "-mmcu=atmega328p", *STRICT, "-Os", "-I", str(RUNTIME), "-S", str(src), "-o", "-"]
    asm = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    calls = re.findall(r"\b(?:r?call)\s+(\w+)", asm)
    assert calls and not [c for c in calls if c.endswith("di3")], calls


# ------------------------------------------------------------ registry and contract

def header_functions(text: str) -> dict[str, list[tuple[str, str | None]]]:
    """Every ``static inline`` function of a header text: name -> [(prototype, contract)], the
    prototype being the line after "static inline" and the contract the comment block that
    ends on the line directly above it (None if there is none), both with comment markers
    (``/*``, `` * ``, ``*/``) and runs of white space folded away. A list, in case of twice."""
    lines = text.splitlines()
    out: dict[str, list[tuple[str, str | None]]] = {}
    for i, line in enumerate(lines):
        m = re.match(r"static inline\s+(.*?(\w+)\s*\(.*)$", line)
        if m is None:
            continue
        comment = None
        if i > 0 and lines[i - 1].rstrip().endswith("*/"):
            j = i - 1
            while j > 0 and "/*" not in lines[j]:
                j -= 1
            block = "\n".join(lines[j:i])
            block = block[block.index("/*") + 2:block.rindex("*/")]
            comment = " ".join(" ".join(re.sub(r"^\s*\*(?=\s|$)", "", ln) for ln in block.splitlines()).split())
        out.setdefault(m.group(2), []).append((" ".join(m.group(1).split()), comment))
    return out


def header_mismatches(text: str) -> list[str]:
    """Where a header text and the registry disagree, as "name: what" (-- details):

    * each registry entry is declared once, as ``static inline <c_signature>``, directly
      under a comment block that is word for word the twin's docstring;
    * each ``static inline dsmc_*`` function of the header is in the registry, but for
      the ``dsmc_impl_*`` helpers (proved through the primitives that call them)."""
    funcs = header_functions(text)
    out = []
    for name, p in PRIMITIVES.items():
        if len(funcs.get(name, [])) != 1:
            out.append(f"{name}: declared {len(funcs[name])} times in the header" if name in funcs
                       else f"{name}: not in the header")
            continue
        ((proto, comment),) = funcs[name]
        if proto != p.c_signature:
            out.append(f"{name}: prototype differs -- header {proto!r}, registry {p.c_signature!r}")
        doc = (p.py.__doc__ or "").split()
        if comment is None:
            out.append(f"{name}: no comment block directly above it in the header")
        elif comment.split() != doc:
            c = comment.split()
            k = next((k for k, (u, v) in enumerate(zip(c, doc)) if u != v), min(len(c), len(doc)))
            out.append(f"{name}: contract differs -- from word {k}: header {' '.join(c[k:k + 8])!r}, "
                       f"docstring {' '.join(doc[k:k + 8])!r}")
    for name in funcs:
        if name.startswith("dsmc_") and not name.startswith("dsmc_impl_") and name not in PRIMITIVES:
            out.append(f"{name}: in the header, not in the registry")
    return out


def test_header_matches_registry():
    """Prototypes and contract comments of dsmc_fixed.h are the registry's, both ways."""
    text = HEADER.read_text(encoding="utf-8")
    assert header_mismatches(text) == []
    assert "dsmc_impl_ushr_u32" in header_functions(text)  # a helper, which needs no twin
    for name, p in PRIMITIVES.items():
        assert p.py.__name__ == name and getattr(fp, name) is p.py
        _, _, params = SIGS[name]
        assert list(inspect.signature(p.py).parameters) == [q for _, q in params], name
        assert (p.shift_range is not None) == (params[-1] == ("unsigned", "n")), name
        doc = p.py.__doc__ or ""
        assert doc.startswith("Contract:") and "Rounding:" in doc and "Scaling and overflow:" in doc, name
    assert "#ifndef DSMC_FIXED_H" in text and re.findall(r"#include\s+(\S+)", text) == ["<stdint.h>",
                                                                                        '"dsmc_runtime.h"']


_EXTRA_FUNCTION = "/* Contract: none. */\nstatic inline int32_t dsmc_extra_i32(int32_t x)\n{\n    return x;\n}\n\n"
HEADER_MUTANTS = {  # a change of the header text -> what the check must say (the part before " -- ")
    "one contract word": ("which\n * 32-bit compilers turn into one arithmetic shift",
                          "which\n * 32-bit compilers turn into two arithmetic shift",
                          ["dsmc_shr_floor_i32: contract differs"]),
    "one prototype type": ("int16_t dsmc_add_sat_i16(int16_t a, int16_t b)",
                           "int16_t dsmc_add_sat_i16(int16_t a, int32_t b)",
                           ["dsmc_add_sat_i16: prototype differs"]),
    "a function not in the registry": ("#endif /* DSMC_FIXED_H */", _EXTRA_FUNCTION + "#endif /* DSMC_FIXED_H */",
                                       ["dsmc_extra_i32: in the header, not in the registry"]),
    "a function renamed": ("int32_t dsmc_wsub_i8(int8_t a, int8_t b)", "int32_t dsmc_wsub8(int8_t a, int8_t b)",
                           ["dsmc_wsub_i8: not in the header",
                            "dsmc_wsub8: in the header, not in the registry"]),
    "a contract not directly above": ("never wraps. */\nstatic inline int16_t dsmc_sat_i16",
                                      "never wraps. */\n\nstatic inline int16_t dsmc_sat_i16",
                                      ["dsmc_sat_i16: no comment block directly above it in the header"]),
    "a comment wrapped anew (no difference)": (" * On 8-bit cores prefer dsmc_mul_i32_i16_shr_nearest or _floor, ",
                                               " * On 8-bit cores prefer\n *   dsmc_mul_i32_i16_shr_nearest or _floor,\n * ",
                                               []),
}


@pytest.mark.parametrize("old,new,expected", list(HEADER_MUTANTS.values()), ids=list(HEADER_MUTANTS))
def test_header_check_catches_mutants(old, new, expected):
    """The check of test_header_matches_registry is not vacuous: each changed header says so."""
    text = HEADER.read_text(encoding="utf-8")
    assert text.count(old) == 1, old
    got = header_mismatches(text.replace(old, new))
    assert [g.split(" -- ")[0] for g in got] == expected, got


def test_twins_are_integer_only():
    """No float literal, round(), true division or float-ish module in the twins' code."""
    import tokenize

    toks = _code_tokens(Path(fp.__file__).read_text(encoding="utf-8"))
    names = {s for _, s in toks}
    forbidden = {"/", "/=", "round", "float", "math", "divmod", "fractions", "Fraction", "decimal", "numpy"}
    assert not names & forbidden, names & forbidden
    numbers = [s for ty, s in toks if ty == tokenize.NUMBER]
    assert numbers and all(re.fullmatch(r"0[xX][0-9a-fA-F_]+|0[bB][01_]+|0[oO][0-7_]+|[0-9_]+", s)
                           for s in numbers), numbers


def _code_tokens(src: str) -> list[tuple[int, str]]:
    """(type, text) of the source's tokens, without docstrings and comments (they may say floor(x / 2^n))."""
    import ast
    import io
    import tokenize

    doc_lines: set[int] = set()
    for node in ast.walk(ast.parse(src)):
        if isinstance(node, (ast.FunctionDef, ast.ClassDef, ast.Module)) and ast.get_docstring(node):
            d = node.body[0]
            doc_lines |= set(range(d.lineno, d.end_lineno + 1))
    return [(t.type, t.string) for t in tokenize.generate_tokens(io.StringIO(src).readline)
            if t.type not in (tokenize.COMMENT, tokenize.STRING) and t.start[0] not in doc_lines]


@pytest.mark.skipif(not __debug__, reason="asserts are off under python -O")
@pytest.mark.parametrize("name", list(PRIMITIVES))
def test_twin_asserts_preconditions(name):
    """Out-of-range operands, shift counts and non-int arguments are refused."""
    py, _, rng = PRIMITIVES[name]
    _, _, params = SIGS[name]
    base = [rng[0] if t == "unsigned" else 0 for t, _ in params]
    py(*base)
    for i, (t, _) in enumerate(params):
        lo, hi = rng if t == "unsigned" else C_INT_RANGE[t]
        bad_values = [lo - 1, hi + 1, np.int64(0) if t != "unsigned" else np.uintc(rng[0])]
        for bad in bad_values:
            args = list(base)
            args[i] = bad
            with pytest.raises(AssertionError):
                py(*args)
    if name.startswith("dsmc_clamp"):  # lo > hi (x, lo, hi first; any other data argument 0)
        with pytest.raises(AssertionError):
            py(0, 1, 0, *[0] * (len(params) - 3 - bool(rng)), *([rng[0]] if rng else []))


# --------------------------------------------------------------- exhaustive and dense

@pytest.mark.slow
@pytest.mark.parametrize("clib", builds_for("dsmc_mul_i8_i8"), indirect=True)
def test_mul_i8_i8_exhaustive(clib):
    a, b = np.meshgrid(np.arange(-128, 128), np.arange(-128, 128))
    twin_check(clib, "dsmc_mul_i8_i8", list(zip(a.ravel().tolist(), b.ravel().tolist())))


@pytest.mark.slow
@pytest.mark.parametrize("clib, name, lo, hi", [
    pytest.param(b.values[0], n, lo, hi, id=f"{b.id}-{n}")
    for n, lo, hi in [("dsmc_sat_i8", -(1 << 15), 1 << 15), ("dsmc_sat_i16", -70000, 70000)] for b in builds_for(n)],
    indirect=["clib"])
def test_sat_narrow_exhaustive(clib, name, lo, hi):
    xs = sorted(set(range(lo, hi + 1)) | set(edges("int32_t")))
    twin_check(clib, name, [(x,) for x in xs])


@pytest.mark.parametrize("clib", builds_for("dsmc_sat_i32"), indirect=True)
def test_sat_i32(clib):
    xs = sorted(set(edges("int64_t") + randoms("int64_t", 5000, 7)
                    + [fp.INT32_MAX + d for d in range(-300, 300)] + [fp.INT32_MIN + d for d in range(-300, 300)]))
    twin_check(clib, "dsmc_sat_i32", [(x,) for x in xs])


@pytest.mark.slow
@pytest.mark.parametrize("clib, name", over_builds(["dsmc_add_sat_i16", "dsmc_sub_sat_i16"]), indirect=["clib"])
def test_add_sub_i16_exhaustive_a(clib, name):
    """All int16 a against 2000 b (C vs numpy); the twin on all int8-range pairs and a sample."""
    sign = 1 if "add" in name else -1
    _dense_i16(clib, name, lambda a, b, n, out: np.clip(np.add(a, sign * b, out=out), fp.INT16_MIN, fp.INT16_MAX,
                                                        out=out), with_n=False)


@pytest.mark.slow
@pytest.mark.parametrize("clib", builds_for("dsmc_mul_i16_i16"), indirect=True)
def test_mul_i16_i16_dense(clib):
    _dense_i16(clib, "dsmc_mul_i16_i16", lambda a, b, n, out: np.multiply(a, b, out=out), with_n=False)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["dsmc_mulsr_nearest_i16", "dsmc_mulsr_floor_i16"])
def test_mulsr_i16_dense(clib, name):
    def oracle(a, b, n, out):
        p = np.multiply(a, b, out=out)
        if "nearest" in name:
            p += (1 << n) >> 1
        p >>= n
        return p
    _dense_i16(clib, name, oracle, with_n=True)


def dense_b(k: int, seed: int) -> np.ndarray:
    vals = set(edges("int16_t"))
    for j in range(15):
        vals |= {(1 << j) - 1, 1 << j, (1 << j) + 1, -(1 << j) - 1, -(1 << j), -(1 << j) + 1}
    vals = {v for v in vals if fp.INT16_MIN <= v <= fp.INT16_MAX}
    rng = np.random.default_rng(seed)
    while len(vals) < k:
        vals.add(int(rng.integers(fp.INT16_MIN, fp.INT16_MAX + 1)))
    return np.array(sorted(vals), dtype=np.int64)


def oracle_check(name: str, cols: list, got: np.ndarray, want: np.ndarray) -> None:
    """C's results (flat) equal the numpy oracle's, else a failure naming the first input
    where not (np.testing.assert_array_equal took longer than C and the oracle together)."""
    want = want.reshape(got.shape)
    if not np.array_equal(got, want):
        i = int(np.flatnonzero(got != want)[0])
        args = tuple(int(c[i]) if np.ndim(c) else int(c) for c in cols)
        pytest.fail(f"{name}{args}: C {got[i]}, oracle {want[i]}")


def _dense_i16(clib, name, oracle, *, with_n: bool, k_b: int = 2000, chunk: int = 64):
    """C over every int16 a against k_b values b (and with_n: every shift count, spread over
    the grid) == oracle(a, b, n, out), chunk b at a time; the twin on a sample and on small
    pairs. The oracle is given a as a row, b as a column and n as the grid, so that its
    arithmetic broadcasts into the grid (rows b, columns a, the order of C's flat columns)
    without the grid of each operand widened to int64 first, and `out`, an int64 grid to
    compute in: the same memory every chunk, where a new 32 MiB array was a new mapping of
    the process's memory each time, and its page faults a third of the oracle's time."""
    a_row = np.arange(fp.INT16_MIN, fp.INT16_MAX + 1, dtype=np.int16)
    A = np.tile(a_row, chunk)  # the same every chunk: all int16 a, once per b of the chunk
    a_wide = a_row.astype(np.int64)[None, :]
    out = np.empty((chunk, len(a_row)), dtype=np.int64)
    # the shift count of (b's index r, a's index i) is (i + 7 r) mod 32: for chunk j, n_grid + 7 j,
    # a grid of as many kinds as 7 j mod 32 takes (one where chunk is a multiple of 32)
    n_grid = ((np.arange(len(a_row), dtype=np.uintc) % 32)[None, :] + 7 * np.arange(chunk, dtype=np.uintc)[:, None])
    n_grids: dict[int, np.ndarray] = {}
    bs = dense_b(k_b, seed=11).astype(np.int16)
    rng = np.random.default_rng(5)
    sample_rows = []
    for j in range(0, len(bs), chunk):
        b = bs[j:j + chunk]
        m = len(b) * len(a_row)
        cols = [A[:m], np.repeat(b, len(a_row))]
        N = None
        if with_n:  # every shift count, spread over the grid
            if 7 * j % 32 not in n_grids:
                n_grids[7 * j % 32] = (n_grid + np.uintc(7 * j % 32)) & 31
            N = n_grids[7 * j % 32][:len(b)]
            cols.append(N.ravel())
        got = clib.run(name, *cols)
        want = oracle(a_wide, b.astype(np.int64)[:, None], N, out[:len(b)])
        oracle_check(name, cols, got, want)
        pick = rng.choice(m, 300, replace=False)
        sample_rows += [tuple(int(c[i]) for c in cols) for i in pick]
    twin_check(clib, name, sample_rows)  # the twin agrees with C (and so with the oracle)
    small = [(a, b) + ((n,) if with_n else ()) for a in range(-130, 130, 3) for b in range(-130, 130, 7)
             for n in ((a + b) % 32,)]
    twin_check(clib, name, small)


MUL_I32_I16 = ("dsmc_mul_i32_i16", "dsmc_mul_i32_i16_shr_floor", "dsmc_mul_i32_i16_shr_nearest")


def _mul_i32_i16_grids():
    """(a, b) grids: every low half of a under edge high halves x edge/random b, and
    edge/random a x every int16 b; in chunks of about 2^21 pairs."""
    ah = np.array(edges("int16_t") + [0x1234, -0x1234], dtype=np.int64)
    a1 = (ah[:, None] * 65536 + np.arange(65536, dtype=np.int64)[None, :]).ravel().astype(np.int32)
    for b in dense_b(24, seed=3).astype(np.int16):
        yield a1, np.full(len(a1), b, dtype=np.int16)
    a2 = np.array(sorted(set(edges("int32_t") + randoms("int32_t", 200, 9))), dtype=np.int32)
    b_all = np.arange(fp.INT16_MIN, fp.INT16_MAX + 1, dtype=np.int16)
    for j in range(0, len(a2), 32):
        a = a2[j:j + 32]
        yield np.repeat(a, len(b_all)), np.tile(b_all, len(a))


@pytest.mark.slow
@pytest.mark.parametrize("clib", builds_for("dsmc_mul_i32_i16"), indirect=True)
def test_mul_i32_i16_dense(clib):
    """dsmc_mul_i32_i16 and its split _shr_floor/_shr_nearest, C vs numpy int64 on dense
    grids with every shift count 16..47 spread over them; the twins on a sample."""
    rng = np.random.default_rng(8)
    samples = {name: [] for name in MUL_I32_I16}
    for k, (A, B) in enumerate(_mul_i32_i16_grids()):
        p = A.astype(np.int64) * B
        N = (16 + (np.arange(len(A), dtype=np.int64) * 5 + k) % 32)
        Nu = N.astype(np.uintc)
        pick = rng.choice(len(A), 100, replace=False)
        for name, want in (("dsmc_mul_i32_i16", p), ("dsmc_mul_i32_i16_shr_floor", p >> N),
                           ("dsmc_mul_i32_i16_shr_nearest", (p + (np.int64(1) << (N - 1))) >> N)):
            cols = [A, B] if name == "dsmc_mul_i32_i16" else [A, B, Nu]
            got = clib.run(name, *cols)
            oracle_check(name, cols, got, want)
            samples[name] += [tuple(int(c[i]) for c in cols) for i in pick]
    for name, rows in samples.items():
        twin_check(clib, name, rows)


# ------------------------------------------------------------ every shift count

SHIFTING = [n for n, p in PRIMITIVES.items() if p.shift_range]


@pytest.mark.slow
@pytest.mark.parametrize("clib, name", over_builds(SHIFTING), indirect=["clib"])
def test_every_shift_count(clib, name):
    """Edge and random operands, each with every valid shift count (C vs twin)."""
    k = 400 if len(SIGS[name][2]) == 2 else 14
    twin_check(clib, name, cases(name, seed=21, k_random=k, limit=120_000))


NOT_SHIFTING = [n for n, p in PRIMITIVES.items() if not p.shift_range]


@pytest.mark.parametrize("clib, name", over_builds(NOT_SHIFTING), indirect=["clib"])
def test_edges_and_randoms(clib, name):
    """Cross product of edge and random operands (C vs twin), plus overflow boundaries."""
    arity = len(SIGS[name][2])
    twin_check(clib, name, cases(name, seed=31, k_random={1: 3000, 2: 120, 3: 25, 4: 8}[arity], limit=120_000))
    t = SIGS[name][2][0][0]
    if arity == 2 and "_sat_" in name:  # a + b and a - b just at, below and above the limits
        lo, hi = C_INT_RANGE[t]
        rows = []
        for b in randoms(t, 300, 41) + edges(t):
            for lim in (lo, hi):
                for d in (-1, 0, 1):
                    a = (lim - b if "add" in name else lim + b) + d
                    if lo <= a <= hi:
                        rows.append((a, b))
        twin_check(clib, name, rows)  # on its own: the twin's values of the cases are kept by cases()


# ------------------------------------------------------ offset binary (the 8-bit shape)

MAC_K = [fp.INT16_MIN, fp.INT16_MIN + 1, -21477, -1412, -230, -47, -1, 0, 1, 47, 806, 22193, fp.INT16_MAX]


@pytest.mark.slow
@pytest.mark.parametrize("clib", builds_for("dsmc_ob_mac_i16"), indirect=True)
@pytest.mark.parametrize("k", MAC_K)
def test_ob_mac_i16_dense(clib, k):
    """Every int16 a against a dense b set, for edge and default-design mantissas k and
    accumulators at the edges of the offset-binary range (C vs numpy, mod 2^32)."""
    _ob_mac_dense(clib, "dsmc_ob_mac_i16", k)


@functools.lru_cache(maxsize=2)
def _i16_grid(b: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Every int16 a against each b (a row of every a per b), as int16 columns for C: the same
    for every accumulator and mantissa of the offset-binary dense tests, so formed once."""
    a = np.arange(fp.INT16_MIN, fp.INT16_MAX + 1, dtype=np.int16)
    return np.tile(a, len(b)), np.repeat(np.array(b, dtype=np.int16), len(a))


def _ob_mac_dense(clib, name: str, k: int) -> None:
    a = np.arange(fp.INT16_MIN, fp.INT16_MAX + 1, dtype=np.int64)
    # acc + k (a - b) mod 2^32 over the grid (rows b, columns a) as (acc - k b) + k a, each
    # term exact in int64 and taken mod 2^32 (& 0xFFFFFFFF, in two's complement) into uint32,
    # whose numpy sum wraps, i.e. is mod 2^32: one temporary of the grid's size, not five
    ka = ((k * a) & 0xFFFFFFFF).astype(np.uint32)
    for acc in (0, 1, (1 << 31) - 1, 1 << 31, fp.UINT32_MAX - 1, fp.UINT32_MAX, 0x12345678):
        b = dense_b(40, seed=acc & 0xFFFF)
        cols = [acc, *_i16_grid(tuple(b.tolist())), k]
        got = clib.run(name, *cols)
        want = ((acc - k * b) & 0xFFFFFFFF).astype(np.uint32)[:, None] + ka[None, :]
        oracle_check(name, cols, got, want)
    rows = [(acc, int(x), int(y), k) for acc in (0, fp.UINT32_MAX) for x in a[::4099] for y in dense_b(12, 3)]
    twin_check(clib, name, rows)


MAC_U8_K = [-255, -230, -47, -1, 0, 1, 47, 128, 230, 255]


@pytest.mark.slow
@pytest.mark.parametrize("clib", builds_for("dsmc_ob_mac_u8_i16"), indirect=True)
@pytest.mark.parametrize("k", MAC_U8_K)
def test_ob_mac_u8_i16_dense(clib, k):
    """dsmc_ob_mac_u8_i16 as dsmc_ob_mac_i16 is checked: every int16 a against a dense b set,
    for 8-bit mantissas k and accumulators at the edges of the offset-binary range."""
    _ob_mac_dense(clib, "dsmc_ob_mac_u8_i16", k)


def test_ob_shr_nearest_sat_i16_every_bound(clib):
    """Every shift count, x in offset binary on both sides of each value where the rounded
    result crosses INT16_MIN, INT16_MAX or a half (C vs numpy); the twin on a sample."""
    rng = np.random.default_rng(5)
    for n in range(32):
        centres = [(1 << 31) + (v << n) - ((1 << n) >> 1) for v in (-32768, -32767, 0, 1, 32767, 32768)]
        xs = {c + d for c in centres for d in range(-3, 4)} | {0, 1, fp.UINT32_MAX - 1, fp.UINT32_MAX}
        xs |= set(rng.integers(0, 1 << 32, 3000).tolist())
        xs = np.array(sorted(x for x in xs if 0 <= x <= fp.UINT32_MAX), dtype=np.int64)
        got = clib.run("dsmc_ob_shr_nearest_sat_i16", xs, n).astype(np.int64)
        want = np.clip((xs - (1 << 31) + ((1 << n) >> 1)) >> n, fp.INT16_MIN, fp.INT16_MAX)
        np.testing.assert_array_equal(got, want, err_msg=f"n={n}")
        twin_check(clib, "dsmc_ob_shr_nearest_sat_i16", [(int(x), n) for x in xs[::37]])


def test_ob_shr_nearest_sat_in_i16_within_bounds(clib):
    """Input bounds that reach past, just touch or stop short of each saturation bound
    (the 8-bit step passes the u clamp's): x over [in_lo, in_hi] on both sides of every
    crossing (C vs numpy); the twin on a sample."""
    rng = np.random.default_rng(6)
    for n in (0, 1, 8, 14, 15, 16, 17, 31):
        half = (1 << n) >> 1
        lo, hi = (1 << 31) - (32768 << n) - half, (1 << 31) + (32768 << n) - half - 1
        bounds = [(0, fp.UINT32_MAX), (lo, hi), (lo - 1, hi + 1), (lo + 1, hi - 1), (1 << 30, 3 << 30),
                  (max(0, lo - (1 << 20)), min(fp.UINT32_MAX, hi + (1 << 20)))]
        for in_lo, in_hi in bounds:
            if not 0 <= in_lo <= in_hi <= fp.UINT32_MAX:
                continue
            centres = [(1 << 31) + (v << n) - half for v in (-32768, -32767, 0, 1, 32767, 32768)] + [in_lo, in_hi]
            xs = {c + d for c in centres for d in range(-3, 4)} | set(rng.integers(in_lo, in_hi + 1, 2000).tolist())
            xs = np.array(sorted(x for x in xs if in_lo <= x <= in_hi), dtype=np.int64)
            got = clib.run("dsmc_ob_shr_nearest_sat_in_i16", xs, in_lo, in_hi, n).astype(np.int64)
            want = np.clip((xs - (1 << 31) + half) >> n, fp.INT16_MIN, fp.INT16_MAX)
            np.testing.assert_array_equal(got, want, err_msg=f"n={n} in [{in_lo}, {in_hi}]")
            twin_check(clib, "dsmc_ob_shr_nearest_sat_in_i16", [(int(x), in_lo, in_hi, n) for x in xs[::41]])


def test_ob_add_shl_shr_u32(clib):
    """The folded sums of the 8-bit step, every shift count, words at the edges of the
    offset-binary range and at random (C vs numpy, mod 2^32); the twins on a sample."""
    rng = np.random.default_rng(7)
    a = np.array([0, 1, (1 << 31) - 1, 1 << 31, fp.UINT32_MAX] + rng.integers(0, 1 << 32, 60).tolist(), dtype=np.int64)
    b = np.array([0, 1, 0xFF, 1 << 23, (1 << 31) + 1, fp.UINT32_MAX] + rng.integers(0, 1 << 32, 60).tolist(),
                 dtype=np.int64)
    aa, bb = np.meshgrid(a, b)
    for n in range(32):
        got = clib.run("dsmc_ob_add_shl_u32", aa, bb, n).astype(np.int64)
        np.testing.assert_array_equal(got.reshape(aa.shape), (aa + (bb << n)) % (1 << 32), err_msg=f"shl n={n}")
        got = clib.run("dsmc_ob_add_shr_u32", aa, bb, n).astype(np.int64)
        want = (aa + (bb >> n) - (1 << (31 - n))) % (1 << 32)
        np.testing.assert_array_equal(got.reshape(aa.shape), want, err_msg=f"shr n={n}")
        for name in ("dsmc_ob_add_shl_u32", "dsmc_ob_add_shr_u32"):
            twin_check(clib, name, [(int(x), int(y), n) for x, y in zip(aa.ravel()[::97], bb.ravel()[::97])])


def test_clamp_u32_top_byte_paths(clib):
    """Bounds whose top bytes (halves) are equal, adjacent or far apart, and x on every byte
    boundary near them: the fast paths never decide wrong (C vs twin)."""
    r = random.Random(9)
    rows = []
    for _ in range(400):
        lo = r.randrange(0, 1 << 32)
        hi = min(fp.UINT32_MAX, lo + r.choice([0, 1, 255, 1 << 16, (1 << 16) + 3, 1 << 24, 3 << 24, 1 << 31]))
        for x in {lo, hi, lo - 1, hi + 1, lo & 0xFF000000, hi | 0x00FFFFFF, lo & 0xFFFF0000, hi | 0xFFFF,
                  ((lo >> 24) + 1) << 24, (hi >> 24) << 24, r.randrange(0, 1 << 32)}:
            if 0 <= x <= fp.UINT32_MAX:
                rows.append((x, lo, hi))
    twin_check(clib, "dsmc_clamp_u32", rows)


def test_clamp_ushr_nearest_scale_add_u32_paths(clib):
    """Every shift count, bounds as the 8-bit step makes them (2^(31 - n) -+ C, C up to
    2^(31 - n)) and at random (equal, adjacent, far apart, from 0, up to 2^(32 - n) and past
    2^(32 - n) - 1), x on both sides of the least and greatest x that round into [lo, hi], on
    their top bytes' and top halves' boundaries and near 2^32, scales 0, 1, powers of two,
    others (3, 5, at random) and offsets with and without low bits: the byte and half tests,
    the whole-word compare where they tie, the added rounding constant and the OR of the
    offset's low bits never decide wrong (C vs twin, and the twin vs the scaled clamp of the
    rounded shift plus the offset)."""
    twin_check(clib, "dsmc_clamp_ushr_nearest_scale_add_u32", _clamp_ushr_rows())


@functools.cache
def _clamp_ushr_rows() -> np.ndarray:
    """The rows of test_clamp_ushr_nearest_scale_add_u32_paths, each checked twin against
    composition: formed and checked once per process, not again for each of its eight
    mutants (test_offset_binary_checks_catch_mutants), which only C can change."""
    r = random.Random(17)
    scales = [0, 1, 2, 3, 5, 1 << 8, 1 << 31, 0xFFFFFFFF]
    offsets = [0, 0x7F000001, 0xFFFFFFFF, 0x12345678]
    rows = []
    for n in range(32):
        half, top = (1 << n) >> 1, 1 << (32 - n)
        pairs = [(((1 << (31 - n)) - c) % (1 << 32), (1 << (31 - n)) + c)
                 for c in {0, 1, 9411 % top, top // 4, top // 2 - 1, top // 2}]
        for _ in range(12):
            lo = r.randrange(0, min(top, fp.UINT32_MAX) + 1)
            hi = min(fp.UINT32_MAX, lo + r.choice([0, 1, 2, 255, 1 << 16, 3 << 16, top // 3, top]))
            pairs.append((lo, hi))
        pairs += [(0, 0), (0, top - 1), (1, top - 1), (top - 1, top - 1), (0, min(top, fp.UINT32_MAX)),
                  (min(top, fp.UINT32_MAX), fp.UINT32_MAX)]
        for lo, hi in pairs:
            if not (lo <= hi <= fp.UINT32_MAX and (n == 0 or lo <= top)):
                continue
            xl = 0 if lo == 0 else (lo << n) - half
            xh = min(fp.UINT32_MAX, ((hi + 1) << n) - half - 1) if n else hi
            xs = {xl - 1, xl, xl + 1, xh - 1, xh, xh + 1, 0, 1, fp.UINT32_MAX, fp.UINT32_MAX - half,
                  fp.UINT32_MAX - half + 1, 0xFF000000, 0xFEFFFFFF, 0xFFFF0000, r.randrange(0, 1 << 32)}
            for b in (xl, xh):  # the boundaries of their top bytes and halves, and the next ones out
                for k in (24, 16):
                    xs |= {b >> k << k, (b >> k << k) - 1, ((b >> k) + 1) << k, (((b >> k) + 1) << k) - 1}
            for x in sorted(xs):
                if 0 <= x <= fp.UINT32_MAX:
                    rows.append((x, lo, hi, r.choice(scales + [r.randrange(0, 1 << 32)]), r.choice(offsets), n))
    for x, lo, hi, sc, a, n in rows:
        want = (a + sc * fp.dsmc_clamp_u32(fp.dsmc_ushr_nearest_u32(x, n), lo, hi)) % (1 << 32)
        assert fp.dsmc_clamp_ushr_nearest_scale_add_u32(x, lo, hi, sc, a, n) == want
    return as_rows("dsmc_clamp_ushr_nearest_scale_add_u32", rows)


def test_frac_within_u16_top_byte_paths(clib):
    """As dsmc_clamp_u32's: bounds whose top bytes (halves) are equal, adjacent or far apart,
    x on every byte boundary near them, both ends of f: the fast paths never decide wrong."""
    r = random.Random(13)
    rows = []
    for _ in range(400):
        lo = r.randrange(0, 1 << 32)
        hi = min(fp.UINT32_MAX, lo + r.choice([0, 1, 255, 1 << 16, (1 << 16) + 3, 1 << 24, 3 << 24, 1 << 31]))
        for x in {lo, hi, lo - 1, hi + 1, hi - 1, lo & 0xFF000000, hi | 0x00FFFFFF, lo & 0xFFFF0000, hi | 0xFFFF,
                  hi & 0xFF000000, hi & 0xFFFF0000, ((lo >> 24) + 1) << 24, r.randrange(0, 1 << 32)}:
            if 0 <= x <= fp.UINT32_MAX:
                rows += [(f, x, lo, hi) for f in (1, fp.UINT16_MAX)]
    twin_check(clib, "dsmc_frac_within_u16", rows)


def test_word_shifts_every_count(clib):
    """The by-words paths of the runtime's shifts (9..15 of a 32-bit word; an output's bits
    n .. n + 15), through the primitives that use them, every count, edge and random words."""
    test_ob_add_shl_shr_u32(clib)
    test_ob_shr_nearest_sat_i16_every_bound(clib)


OB_MUTANTS = {  # a one-token change of an offset-binary primitive -> (the test that must catch it, flags)
    "frac_within: the top byte of hi counted inside": (
        "        if (t > (uint8_t)(lo >> 24) && t < (uint8_t)(hi >> 24)) return f;",
        "        if (t > (uint8_t)(lo >> 24) && t <= (uint8_t)(hi >> 24)) return f;",
        test_frac_within_u16_top_byte_paths, "1", "1"),
    "frac_within: x = hi taken as inside": (
        "    if (x < lo || x >= hi) return 0u;", "    if (x < lo || x > hi) return 0u;",
        test_frac_within_u16_top_byte_paths, "1", "1"),
    "lowbits: one bit too many": (
        "(uint16_t)(0xFFFFu >> (16u - n))", "(uint16_t)(0xFFFFu >> (15u - n))",
        lambda c: twin_check(c, "dsmc_lowbits_u16", [(x, n) for x in (0, 0xFFFFFFFF, 0x12345678) for n in range(1, 16)]),
        "1", "1"),
    "shift by words: the high half one bit short": (
        "    if (n >= 9u) return ((v >> 16) << (16u - n))", "    if (n >= 9u) return ((v >> 16) << (15u - n))",
        test_word_shifts_every_count, "1", "1"),
    "output by words: the high half one bit short": (
        "const uint16_t h = (uint16_t)((unsigned)(uint16_t)(y >> 16) << (16u - n));",
        "const uint16_t h = (uint16_t)((unsigned)(uint16_t)(y >> 16) << (15u - n));",
        test_word_shifts_every_count, "1", "1"),
    "mac: the borrow's correction by 2^15": (
        "        else acc -= (uint32_t)m << 16;", "        else acc -= (uint32_t)m << 15;",
        lambda c: test_ob_mac_i16_dense(c, 806), "1", "1"),
    "mac_u8: the high byte's product one bit short": (
        "    const uint32_t p = (uint32_t)lo + ((uint32_t)hi << 8);", "    const uint32_t p = (uint32_t)lo + ((uint32_t)hi << 7);",
        lambda c: test_ob_mac_u8_i16_dense(c, 230), "1", "1"),
    "mac_u8: the borrow's correction by 2^15": (
        "        else acc -= (uint32_t)km << 16;", "        else acc -= (uint32_t)km << 15;",
        lambda c: test_ob_mac_u8_i16_dense(c, 47), "1", "1"),
    "clamp_ushr: x under xl with xl's top half taken as inside": (
        "            if (u >= (uint16_t)(0xFFFFu - (uint16_t)(xl >> 16))) {\n                if (u != 0xFFFFu || x < xl)",
        "            if (u >= (uint16_t)(0xFFFFu - (uint16_t)(xl >> 16))) {\n                if (u != 0xFFFFu)",
        test_clamp_ushr_nearest_scale_add_u32_paths, "1", "1"),
    "clamp_ushr: x over xh with xh's top byte taken as inside": (
        "            } else if (u != w || x > xh) {\n                return a + hi * s;\n            }\n        }\n    } else if",
        "            } else if (u != w) {\n                return a + hi * s;\n            }\n        }\n    } else if",
        test_clamp_ushr_nearest_scale_add_u32_paths, "1", "1"),
    "clamp_ushr: the top half wrapped past 2^16 taken as below xl's": (
        "if (u >= (uint16_t)(0xFFFFu - (uint16_t)(xl >> 16)))", "if (u >= (uint16_t)(0xFFFEu - (uint16_t)(xl >> 16)))",
        test_clamp_ushr_nearest_scale_add_u32_paths, "1", "1"),
    "clamp_ushr: xh's top half counted inside": (
        "const uint16_t w = (uint16_t)((uint16_t)(xh >> 16) - (uint16_t)((uint16_t)(xl >> 16) + 1u));",
        "const uint16_t w = (uint16_t)((uint16_t)(xh >> 16) - (uint16_t)((uint16_t)(xl >> 16) + 0u));",
        test_clamp_ushr_nearest_scale_add_u32_paths, "1", "1"),
    "clamp_ushr: xh one too high": (
        "(hi << n) + (half - 1u);", "(hi << n) + half;", test_clamp_ushr_nearest_scale_add_u32_paths, "1", "1"),
    "clamp_ushr: lo = 1 taken apart in place of lo = 0": (
        "const uint32_t xl = lo == 0u ? 0u : ((lo - 1u) << n)", "const uint32_t xl = lo == 1u ? 0u : ((lo - 1u) << n)",
        test_clamp_ushr_nearest_scale_add_u32_paths, "1", "1"),
    "clamp_ushr: the rounding constant added where x + 2^(n - 1) can wrap": (
        "(uint8_t)(xh >> 24) != 0xFFu) ? half : 0u;", "(uint8_t)(xh >> 24) != 0x00u) ? half : 0u;",
        test_clamp_ushr_nearest_scale_add_u32_paths, "1", "1"),
    "clamp_ushr: the offset's low bits joined by OR where s is not a power of two": (
        "if ((s & (s - 1u)) == 0u) return", "if ((s & (s >> 1u)) == 0u) return",
        test_clamp_ushr_nearest_scale_add_u32_paths, "1", "1"),
    "clamp: the top byte of lo counted inside": (
        "        if (t > (uint8_t)(lo >> 24) && t < (uint8_t)(hi >> 24)) return x;",
        "        if (t >= (uint8_t)(lo >> 24) && t < (uint8_t)(hi >> 24)) return x;",
        test_clamp_u32_top_byte_paths, "1", "1"),
    "clamp: the top half of hi counted inside": (
        "        if (t > (uint16_t)(lo >> 16) && t < (uint16_t)(hi >> 16)) return x;",
        "        if (t > (uint16_t)(lo >> 16) && t <= (uint16_t)(hi >> 16)) return x;",
        test_clamp_u32_top_byte_paths, "1", "1"),
    "output: saturate-first bound one too high": (
        "(UINT32_C(32768) << n) - half - 1u;", "(UINT32_C(32768) << n) - half;",
        test_ob_shr_nearest_sat_i16_every_bound, "1", "1"),
    "output: the fast path skips lo's top byte": (
        "if (in_lo < lo && t <= (uint8_t)(lo >> 24) && x < lo)", "if (in_lo < lo && t < (uint8_t)(lo >> 24) && x < lo)",
        test_ob_shr_nearest_sat_i16_every_bound, "1", "1"),
    "output: the input bound taken as reaching hi when it only touches it": (
        "if (in_hi > hi && t >=", "if (in_hi > hi + 1u && t >=", test_ob_shr_nearest_sat_in_i16_within_bounds, "1", "1"),
    "output: the low side skipped whatever the input bound": (
        "if (in_lo < lo && t <=", "if (in_lo < 1u && t <=", test_ob_shr_nearest_sat_in_i16_within_bounds, "1", "1"),
    "add_shr: the offset of a word shifted by n - 1": (
        "return a + dsmc_impl_ushr_u32(b, n) - (UINT32_C(0x80000000) >> n);",
        "return a + dsmc_impl_ushr_u32(b, n) - (UINT32_C(0x40000000) >> n);", test_ob_add_shl_shr_u32, "1", "1"),
    "add_shl: b shifted one bit too far": (
        "return a + ((b & (UINT32_MAX >> n)) << n);", "return a + ((b & (UINT32_MAX >> n)) << n << 1);", test_ob_add_shl_shr_u32, "1", "1"),
    "output: round-first takes n = 16 as always fitting": (
        "if (n >= 17u) return", "if (n >= 16u) return", test_ob_shr_nearest_sat_i16_every_bound, "1", "0"),
}


@pytest.mark.slow
@pytest.mark.parametrize("old, new, check, words, sat_first", list(OB_MUTANTS.values()), ids=list(OB_MUTANTS))
def test_offset_binary_checks_catch_mutants(tmp_path, old, new, check, words, sat_first):
    """The offset-binary checks are not vacuous: the header with one token changed fails them."""
    text = HEADER.read_text(encoding="utf-8")
    assert text.count(old) == 1, old
    for f in RUNTIME.glob("*.h"):
        (tmp_path / f.name).write_text(f.read_text(encoding="utf-8"))
    (tmp_path / "dsmc_fixed.h").write_text(text.replace(old, new))
    tag = f"mutant_{zlib.crc32((old + new).encode()):08x}"
    # -O0: a changed token changes the value at any optimisation level, and the build takes a
    # third of the time of -O2 (the -O2 build of the real header is what the twins prove)
    lib = compile_clib(tmp_path, tmp_path, tag, [f"-DDSMC_SHIFT_BY_WORDS={words}", f"-DDSMC_OB_SAT_FIRST={sat_first}"],
                       opt="-O0")
    with pytest.raises((AssertionError, pytest.fail.Exception)):
        check(lib)


# ------------------------------------ the AVR's MUL path (DSMC_AVR_ASM), on the simulated AVR
# avr-gcc compiles dsmc_ob_mac_i16 and dsmc_ob_mac_u8_i16 as GNU asm of MUL instructions, which
# no host build sees: they are run on the ATmega328P in simavr through the PIL harness, a
# controller-shaped program whose state is an accumulator per mantissa, printed after every
# init and every step and compared with the twins.

# both sides of dsmc_ob_mac_i16's 8-bit path (|k| <= 255) too
AVR_MAC_K = sorted(set(MAC_K) | {-256, -255, 255, 256})
# dsmc_impl_ob_mac2_i16's word pairs: every pair of signs with both asm words (|k| > 255) at the
# edges, and pairs with an 8-bit word (two dsmc_ob_mac_i16 calls then)
AVR_MAC2_K = [(256, 256), (-256, -256), (256, -256), (-256, 256), (fp.INT16_MAX, fp.INT16_MIN),
              (fp.INT16_MIN, fp.INT16_MAX), (22193, -21477), (-1412, 806), (255, 4509), (-4364, -255), (0, 0)]
AVR_INITS = [(0, 0), (-1, -1), (-32768, 0), (32767, -1), (0, 1), (-1, -2), (-32768, -1), (0x1234, 0x5678)]
AVR_HEADER = """#ifndef DSMC_H
#define DSMC_H
#include <stdint.h>
typedef int16_t dsmc_x_t;
typedef int16_t dsmc_u_t;
typedef struct {{ {fields} }} dsmc_state_t;
void dsmc_init(dsmc_state_t *st, dsmc_x_t x0, dsmc_u_t u0);
dsmc_u_t dsmc_step(dsmc_state_t *st, dsmc_x_t x_meas, dsmc_x_t x_ref);
#endif
"""


def _avr_c_int16(k: int) -> str:
    return "INT16_MIN" if k == fp.INT16_MIN else f"((int16_t)({k}))"


def _avr_mac_program(d: Path, header: str) -> list[tuple[str, str]]:
    """Write the program into d (with `header` as dsmc_fixed.h): each step runs
    dsmc_ob_mac_i16 for every mantissa of AVR_MAC_K and dsmc_ob_mac_u8_i16 for every one of
    MAC_U8_K on (x_meas, x_ref), each into its own accumulator, and both once more with the
    mantissa in a register (the previous x_meas; the previous x_ref % 256), and
    dsmc_impl_ob_mac2_i16 for every word pair of AVR_MAC2_K and two of registers; init sets every
    accumulator to (x0 mod 2^16) 2^16 + (u0 mod 2^16). Returns the state's fields."""
    calls = [("dsmc_ob_mac_i16", f"m{i}", _avr_c_int16(k)) for i, k in enumerate(AVR_MAC_K)]
    calls += [("dsmc_ob_mac_u8_i16", f"u{i}", _avr_c_int16(k)) for i, k in enumerate(MAC_U8_K)]
    calls += [("dsmc_ob_mac_i16", "v16", "st->ka"), ("dsmc_ob_mac_u8_i16", "v8", "st->kb")]
    pairs = [(f"p{i}", _avr_c_int16(kl), _avr_c_int16(kh)) for i, (kl, kh) in enumerate(AVR_MAC2_K)]
    pairs += [("pr", "st->ka", "st->kb"), ("qr", "st->kb", "st->ka")]
    fields = [("uint32_t", f) for _, f, _ in calls] + [("uint32_t", f"{p}{w}") for p, _, _ in pairs for w in "lh"]
    fields += [("int16_t", "ka"), ("int16_t", "kb")]
    (d / "dsmc.h").write_text(AVR_HEADER.format(fields=" ".join(f"{c} {n};" for c, n in fields)))
    body = ["#include \"dsmc.h\"", "#include \"dsmc_fixed.h\"",
            "void dsmc_init(dsmc_state_t *st, dsmc_x_t x0, dsmc_u_t u0)", "{",
            "    const uint32_t acc = ((uint32_t)(uint16_t)x0 << 16) | (uint16_t)u0;"]
    body += [f"    st->{f} = acc;" for _, f in fields if f not in ("ka", "kb")]
    body += ["    st->ka = x0;", "    st->kb = (int16_t)(u0 % 256);", "}",
             "dsmc_u_t dsmc_step(dsmc_state_t *st, dsmc_x_t x_meas, dsmc_x_t x_ref)", "{"]
    mac2 = [f"    dsmc_impl_ob_mac2_i16(&st->{p}l, &st->{p}h, x_meas, x_ref, {kl}, {kh});" for p, kl, kh in pairs]
    # the pairs of constants first and those of registers last: code of the other kind follows each
    # asm, which a zero register left dirty breaks
    body += mac2[:-2] + [f"    st->{f} = {fn}(st->{f}, x_meas, x_ref, {k});" for fn, f, k in calls] + mac2[-2:]
    body += ["    st->ka = x_meas;", "    st->kb = (int16_t)(x_ref % 256);", "    return x_meas;", "}", ""]
    (d / "dsmc.c").write_text("\n".join(body))
    (d / "dsmc_fixed.h").write_text(header)
    (d / "dsmc_runtime.h").write_text((RUNTIME / "dsmc_runtime.h").read_text(encoding="utf-8"))
    return fields


def _avr_mac_vectors() -> tuple[list[tuple[int, int]], list[tuple[int, int, int]]]:
    """(x_meas, x_ref) with every pair of int16 edges, then a differing by a dense stride of
    differences from a random b; init again every 61 steps with the accumulators at an
    edge of the offset-binary range, where a carry or borrow runs through every byte."""
    r = random.Random(24)
    e = sorted(set(edges("int16_t")) | {-257, -256, -255, 255, 256, 257})
    vec = [(a, b) for a in e for b in e]
    for i in range(5000 - len(vec)):
        b = r.randint(fp.INT16_MIN, fp.INT16_MAX)
        a = (b + i * 40503 + 0x8000) % (1 << 16) - 0x8000  # a - b = 40503 i mod 2^16: every high byte
        vec.append((a, b))
    inits = [(k, *AVR_INITS[(k // 61) % len(AVR_INITS)]) for k in range(61, len(vec), 61)]
    return vec, inits


def _avr_mac_model(vec, inits, fields) -> dict[str, list[int]]:
    """The state after every step, from the twins."""
    mac, mac8 = PRIMITIVES["dsmc_ob_mac_i16"].py, PRIMITIVES["dsmc_ob_mac_u8_i16"].py
    ks = {f"m{i}": k for i, k in enumerate(AVR_MAC_K)}
    ks8 = {f"u{i}": k for i, k in enumerate(MAC_U8_K)}
    starts = dict((k, (x0, u0)) for k, x0, u0 in [(0, *AVR_INITS[0]), *inits])
    st: dict[str, int] = {}
    out: dict[str, list[int]] = {n: [] for _, n in fields}
    for i, (a, b) in enumerate(vec):
        if i in starts:
            x0, u0 = starts[i]
            st = {n: ((x0 % (1 << 16)) << 16) | (u0 % (1 << 16)) for _, n in fields}
            st["ka"], st["kb"] = x0, int(math.fmod(u0, 256))
        for j, (kl, kh) in enumerate(AVR_MAC2_K):
            st[f"p{j}l"], st[f"p{j}h"] = mac(st[f"p{j}l"], a, b, kl), mac(st[f"p{j}h"], a, b, kh)
        st["prl"], st["prh"] = mac(st["prl"], a, b, st["ka"]), mac(st["prh"], a, b, st["kb"])
        st["qrl"], st["qrh"] = mac(st["qrl"], a, b, st["kb"]), mac(st["qrh"], a, b, st["ka"])
        for n in st:
            if n in ks:
                st[n] = mac(st[n], a, b, ks[n])
            elif n in ks8:
                st[n] = mac8(st[n], a, b, ks8[n])
        st["v16"], st["v8"] = mac(st["v16"], a, b, st["ka"]), mac8(st["v8"], a, b, st["kb"])
        st["ka"], st["kb"] = a, int(math.fmod(b, 256))
        for n in out:
            out[n].append(st[n])
    return out


@functools.cache
def _avr_mac_expected(n: int, fields: tuple[tuple[str, str], ...]):
    """The first n vectors, their inits and the twins' states after every step: the same for
    the real header's runs and every asm mutant's, so modelled once per process (in Python,
    0.07 s a thousand vectors)."""
    vec, inits = _avr_mac_vectors()
    vec, inits = vec[:n], [i for i in inits if i[0] < n]
    return vec, inits, _avr_mac_model(vec, inits, list(fields))


def _avr_mac_run(tmp_path: Path, header: str, flags: list[str], timeout: float = 120.0, n: int = 5000):
    from dsmc_codegen.prove.pil import run_on_target
    d = tmp_path / "src"
    d.mkdir()
    fields = _avr_mac_program(d, header)
    vec, inits, want = _avr_mac_expected(n, tuple(fields))
    x0, u0 = AVR_INITS[0]
    res = run_on_target("avr", d, x_type="int16_t", u_type="int16_t", x0=x0, u0=u0, vectors=vec, inits=inits,
                        state_fields=fields, extra_cflags=flags, build_dir=tmp_path / "b", timeout=timeout)
    bad = {n: next(i for i, (g, w) in enumerate(zip(res.states[n], want[n])) if g != w)
           for n in want if res.states[n] != want[n]}
    assert not bad, f"first step that differs, per accumulator: {bad}"
    assert res.outputs == [a for a, _ in vec]
    return res


def _need_avr():
    from dsmc_codegen.prove.pil import TARGETS
    if not TARGETS["avr"].available():
        pytest.skip(f"avr: {TARGETS['avr'].missing()} absent")


@pytest.mark.slow
@pytest.mark.parametrize("asm", ["1", "0"])
def test_ob_mac_on_the_simulated_avr(tmp_path, asm):
    """Every mantissa of the host's dense tests, and one in a register, over every pair of
    int16 edges and a dense stride of differences, from accumulators at every byte edge:
    the accumulators after every step equal the twins', with the MUL asm (DSMC_AVR_ASM 1, the
    default: no call of libgcc's __umulhisi3 is left) and with the portable C (0: there is)."""
    _need_avr()
    res = _avr_mac_run(tmp_path, HEADER.read_text(encoding="utf-8"), [f"-DDSMC_AVR_ASM={asm}"])
    syms = subprocess.run(["avr-nm", res.elf], capture_output=True, text=True, check=True).stdout
    assert ("__umulhisi3" in syms) == (asm == "0"), syms


AVR_ASM_MUTANTS = {  # a one-token change of the MUL asm or of how it is chosen
    "u16: byte 0's carry stops at byte 2": (
        '"mul %A[" M "], %A[d]\\n\\t" ADD " %A[" ACC "], r0\\n\\t" ADC " %B[" ACC "], r1\\n\\t" '
        'ADC " %C[" ACC "], %[z]\\n\\t" ADC " %D[" ACC "], %[z]\\n\\t" \\\n    "mul %B[" M "], %B[d]',
        '"mul %A[" M "], %A[d]\\n\\t" ADD " %A[" ACC "], r0\\n\\t" ADC " %B[" ACC "], r1\\n\\t" '
        'ADC " %C[" ACC "], %[z]\\n\\t" \\\n    "mul %B[" M "], %B[d]'),
    "u16: the last cross product's carry dropped": (
        '"mul %B[" M "], %A[d]\\n\\t" ADD " %B[" ACC "], r0\\n\\t" ADC " %C[" ACC "], r1\\n\\t" '
        'ADC " %D[" ACC "], %[z]\\n\\t"\n',
        '"mul %B[" M "], %A[d]\\n\\t" ADD " %B[" ACC "], r0\\n\\t" ADC " %C[" ACC "], r1\\n\\t"\n'),
    "u16: a cross product of the wrong bytes": ('"mul %B[" M "], %A[d]\\n\\t"', '"mul %B[" M "], %B[d]\\n\\t"'),
    "u16: the high product one byte low": (
        '"mul %B[" M "], %B[d]\\n\\t" ADD " %C[" ACC "], r0\\n\\t" ADC " %D[" ACC "], r1\\n\\t"',
        '"mul %B[" M "], %B[d]\\n\\t" ADD " %B[" ACC "], r0\\n\\t" ADC " %C[" ACC "], r1\\n\\t"'),
    "u8: the high byte's carry dropped": (
        '"mul %[m], %B[d]\\n\\t" ADD " %B[acc], r0\\n\\t" ADC " %C[acc], r1\\n\\t" ADC " %D[acc], %[z]\\n\\t" \\',
        '"mul %[m], %B[d]\\n\\t" ADD " %B[acc], r0\\n\\t" ADC " %C[acc], r1\\n\\t" \\'),
    "u8: the low byte's carry stops at byte 1": (
        '"mul %[m], %A[d]\\n\\t" ADD " %A[acc], r0\\n\\t" ADC " %B[acc], r1\\n\\t" ADC " %C[acc], %[z]\\n\\t" '
        'ADC " %D[acc], %[z]\\n\\t" \\\n    "mul %[m], %B[d]',
        '"mul %[m], %A[d]\\n\\t" ADD " %A[acc], r0\\n\\t" ADD " %B[acc], r1\\n\\t" ADC " %C[acc], %[z]\\n\\t" '
        'ADC " %D[acc], %[z]\\n\\t" \\\n    "mul %[m], %B[d]'),
    "u16: a borrow taken as a carry": ('DSMC_IMPL_AVR_MAC_U16("sub", "sbc")', 'DSMC_IMPL_AVR_MAC_U16("sub", "adc")'),
    "u8: the sum where the difference is meant": ('DSMC_IMPL_AVR_MAC_U8("sub", "sbc")', 'DSMC_IMPL_AVR_MAC_U8("add", "adc")'),
    "the zero register left dirty": ('DSMC_IMPL_AVR_MUL_U16(ADD, ADC, "m", "acc") "clr __zero_reg__"',
                                     'DSMC_IMPL_AVR_MUL_U16(ADD, ADC, "m", "acc") ""'),
    "u16: z without its early clobber, in an input's register": (
        'DSMC_IMPL_AVR_MAC_U16("sub", "sbc") : [acc] "+r" (acc), [z] "=&r" (z)',
        'DSMC_IMPL_AVR_MAC_U16("sub", "sbc") : [acc] "+r" (acc), [z] "=r" (z)'),
    "the 8-bit path taken for 256": ("if (m <= 255u) acc = dsmc_impl_avr_mac_u8(", "if (m <= 256u) acc = dsmc_impl_avr_mac_u8("),
    "pair: corrected where a >= b": ('"brge 1f\\n\\t"', '"brlt 1f\\n\\t"'),
    "pair: lo's correction dropped": ('LSUB " %C[lo], %A[ml]\\n\\t" LSBC " %D[lo], %B[ml]\\n\\t" ', ''),
    "pair: hi's correction of the wrong sign": (
        'else if (kl < 0) __asm__ (DSMC_IMPL_AVR_MAC2("sub", "sbc", "add", "adc", "add", "adc", "sub", "sbc")',
        'else if (kl < 0) __asm__ (DSMC_IMPL_AVR_MAC2("sub", "sbc", "add", "adc", "add", "adc", "add", "adc")'),
    "pair: the zero register left dirty": ('DSMC_IMPL_AVR_MUL_U16(HADD, HADC, "mh", "hi") \\\n    "clr __zero_reg__"',
                                           'DSMC_IMPL_AVR_MUL_U16(HADD, HADC, "mh", "hi") \\\n    ""'),
    "pair: both words on lo's mantissa": ('DSMC_IMPL_AVR_MUL_U16(HADD, HADC, "mh", "hi")',
                                          'DSMC_IMPL_AVR_MUL_U16(HADD, HADC, "ml", "hi")'),
}


@pytest.fixture(scope="module")
def avr_mutant_budget(tmp_path_factory) -> float:
    """The seconds a mutant's run may take before it counts as hung: four times what the real
    header's run of the same 1000 vectors takes here and now (about 1 s on a quiet machine,
    build included), and never under 4 s."""
    _need_avr()
    t0 = time.monotonic()
    _avr_mac_run(tmp_path_factory.mktemp("avr_real"), HEADER.read_text(encoding="utf-8"), [], n=1000)
    return max(4.0, 4 * (time.monotonic() - t0))


@pytest.mark.slow
@pytest.mark.parametrize("old, new", list(AVR_ASM_MUTANTS.values()), ids=list(AVR_ASM_MUTANTS))
def test_avr_asm_checks_catch_mutants(tmp_path, avr_mutant_budget, old, new):
    """The simulated AVR's checks are not vacuous: the asm with one token changed fails them
    on the first 1000 vectors (every pair of edges, then 10 inits with the accumulators at byte
    edges), or the program no longer runs to its end: with r1 left dirty it hangs, so a run is
    given four times what the real header's takes on these vectors (avr_mutant_budget)."""
    _need_avr()
    from dsmc_codegen.prove.pil import PilError
    text = HEADER.read_text(encoding="utf-8")
    assert text.count(old) == 1, old
    with pytest.raises((AssertionError, PilError)):
        _avr_mac_run(tmp_path, text.replace(old, new), [], timeout=avr_mutant_budget, n=1000)


# ------------------------------------------------------------------ hypothesis

def _strategy(ctype: str):
    lo, hi = C_INT_RANGE[ctype]
    return st.one_of(st.sampled_from(edges(ctype)), st.integers(lo, hi))


def _hypothesis_test(name: str):
    _, _, params = SIGS[name]
    rng = PRIMITIVES[name].shift_range
    strategies = {f"v{i}": (st.integers(*rng) if t == "unsigned" else _strategy(t)) for i, (t, _) in enumerate(params)}

    def check(clib, **kw):
        args = [kw[f"v{i}"] for i in range(len(params))]
        if name.startswith("dsmc_clamp") and args[1] > args[2]:
            args[1], args[2] = args[2], args[1]
        if name.startswith("dsmc_ob_shr_nearest_sat_in"):  # in_lo <= x <= in_hi, else five in six are filtered
            args[:3] = [sorted(args[:3])[i] for i in (1, 0, 2)]
        assume(valid(name, tuple(args)))
        assert clib.call(name, *args) == PRIMITIVES[name].py(*args), (name, args)

    # check's text is as it was when the pins were @example's: hypothesis seeds its
    # derandomised draws from the test function's source, so the draws are the same ones
    # (calling the twin once, not in valid and again, would save 20 ms of the 83 tests)
    return HYP(given(**strategies)(check))


HYPOTHESIS_TESTS = {name: _hypothesis_test(name) for name in PRIMITIVES}


@functools.cache
def pinned(name: str) -> list[tuple[tuple[int, ...], int]]:
    """Every valid combination of each operand's pins (and of both ends of the shift range),
    with the twin's value: formed once per process, for each build."""
    _, _, params = SIGS[name]
    rng = PRIMITIVES[name].shift_range
    out = []
    for combo in itertools.product(*[pins(t) for t, _ in params if t != "unsigned"], *([rng] if rng else [])):
        want = twin_or_none(name, combo)
        if want is not None:
            out.append((combo, want))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("clib, name", over_builds(list(PRIMITIVES)), indirect=["clib"])
def test_hypothesis(clib, name):
    """The pinned edges, each called as hypothesis calls it (one call of the primitive, not
    the batch loop), then hypothesis's draws. The pins were @example's: hypothesis spent half
    a millisecond on each, and there are 16 879 of them (9 288 of the five-operand clamp)."""
    bad = [(args, got, want) for args, want in pinned(name) if (got := clib.call(name, *args)) != want]
    assert not bad, f"{name}: {len(bad)} of {len(pinned(name))} pinned differ; first (args, C, Python): {bad[:5]}"
    HYPOTHESIS_TESTS[name](clib)


# ------------------------------------------------------------------ UBSan build

_UB_PROGRAM_HEAD = r"""
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
static void dsmc_fixed_check_failed(const char *cond, const char *file, int line)
{
    fprintf(stderr, "DSMC_FIXED_CHECK failed: %s (%s:%d)\n", cond, file, line);
    abort();
}
#define DSMC_FIXED_CHECK(cond) do { if (!(cond)) dsmc_fixed_check_failed(#cond, __FILE__, __LINE__); } while (0)
#include "dsmc_fixed.h"
"""

_UB_READ = r"""
static int64_t rd(FILE *f)
{
    int64_t v;
    if (fread(&v, sizeof v, 1, f) != 1) {
        fprintf(stderr, "short read\n");
        exit(3);
    }
    return v;
}
"""

_FMT = {"int8_t": "PRId8", "int16_t": "PRId16", "int32_t": "PRId32", "int64_t": "PRId64", "unsigned": None,
        "uint16_t": "PRIu16", "uint32_t": "PRIu32"}


def ubsan_program(rows_by_name: dict[str, np.ndarray]) -> tuple[str, bytes]:
    """The UBSan program and its operands. The operands are read from a file of native int64
    words rather than compiled in as literals: half a million rows as C initialisers were a
    30 MB source that took each of the nine sanitizer builds seconds to compile."""
    out = [_UB_PROGRAM_HEAD, _UB_READ]
    main = ["int main(int argc, char **argv)\n{\n    size_t i;\n    FILE *f;",
            '    if (argc > 1 && strcmp(argv[1], "misuse") == 0) {',
            "        volatile unsigned n = 32u;",
            '        printf("%" PRId32 "\\n", dsmc_shr_floor_i32(1, n));\n        return 0;\n    }',
            '    if (argc > 1 && strcmp(argv[1], "overflow") == 0) {',
            "        volatile int32_t x = INT32_MAX;",
            '        printf("%" PRId32 "\\n", x + 1);\n        return 0;\n    }',
            '    f = argc > 1 ? fopen(argv[1], "rb") : NULL;',
            '    if (f == NULL) {\n        fprintf(stderr, "usage: ub OPERANDS\\n");\n        return 2;\n    }']
    for name, rows in rows_by_name.items():
        ret, _, params = SIGS[name]
        # one operand per declarator: each initialiser is sequenced, so the file is read in
        # parameter order; the explicit casts narrow values the table keeps within the type
        decls = " ".join(f"const {t} a{k} = ({t})rd(f);" for k, (t, _) in enumerate(params))
        args = ", ".join(f"a{k}" for k in range(len(params)))
        main.append(f"    for (i = 0; i < {len(rows)}u; ++i) {{ {decls} "
                    f'printf("%" {_FMT[ret]} "\\n", {name}({args})); }}')
    main.append("    fclose(f);\n    return 0;\n}\n")
    operands = np.concatenate([r.ravel() for r in rows_by_name.values()])  # row by row, in parameter order
    return "\n".join(out) + "\n" + "\n".join(main), operands.tobytes()


def _ubsan_compilers():
    out = []
    for w, sat_first in (("0", "1"), ("1", "1"), ("1", "0")):
        flags = [f"-DDSMC_SHIFT_BY_WORDS={w}", f"-DDSMC_OB_SAT_FIRST={sat_first}"]
        out.append(pytest.param(("gcc", flags, None), id=f"gcc-words{w}-satfirst{sat_first}",
                                marks=pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc absent")))
        # clang also flags implicit value-changing conversions and unsigned wrap-around (the
        # offset-binary shifts must never rely on it); trap mode needs no sanitizer runtime
        # library (a report is then a SIGILL, not a message). The primitives that compute
        # modulo 2^32 by contract run without the wrap-around check, everything else with it.
        trap = ["-fsanitize=integer,implicit-conversion", "-fsanitize-trap=all"]
        out.append(pytest.param(("clang", [*trap, *flags], False), id=f"clang-words{w}-satfirst{sat_first}",
                                marks=pytest.mark.skipif(shutil.which("clang") is None, reason="clang absent")))
        out.append(pytest.param(("clang", [*trap, "-fno-sanitize=unsigned-integer-overflow", *flags], True),
                                id=f"clang-modular-words{w}-satfirst{sat_first}",
                                marks=pytest.mark.skipif(shutil.which("clang") is None, reason="clang absent")))
    return out


def _ubsan_rows(name: str) -> np.ndarray:
    return cases(name, seed=51, k_random=0)


@functools.cache
def _ubsan_inputs(modular):
    """(rows by primitive, program text, operands) for one selection of primitives: made once
    per process for the three builds of the header and both compilers (the edge cases and the
    program take seconds to form)."""
    rows = {name: _ubsan_rows(name) for name in PRIMITIVES
            if modular is None or (name in MODULAR) == modular}
    return (rows, *ubsan_program(rows))


@functools.cache
def _ubsan_expected_stdout(modular) -> str:
    """The UBSan program's output where every primitive returns its twin's value: printf of
    each value in decimal, a line each (formed once per process, the same for every build)."""
    return "".join(_ubsan_printed(name) for name in _ubsan_inputs(modular)[0])


@functools.cache
def _ubsan_printed(name: str) -> str:
    """The twin's values over the UBSan rows of one primitive, a line each: formed once for
    the three selections of primitives (_ubsan_inputs) that share them."""
    return "".join(f"{w}\n" for w in twin_values(name, _ubsan_rows(name)).tolist())


@pytest.fixture(scope="session", params=_ubsan_compilers())
def ubsan_exe(request, tmp_path_factory):
    cc, extra, modular = request.param
    rows, text, operands = _ubsan_inputs(modular)
    work = tmp_path_factory.mktemp(f"ubsan_{cc}_{len(extra)}_{modular}")
    src = work / "ub.c"
    src.write_text(text)
    (work / "operands.bin").write_bytes(operands)
    exe = work / "ub"
    cmd = [cc, "-std=c99", "-O1", "-g", *UBSAN, *extra, "-I", str(RUNTIME), str(src), "-o", str(exe),
           "-fsanitize=undefined", *extra]
    def compile_it():
        proc = subprocess.run(cmd, capture_output=True, text=True)
        assert proc.returncode == 0, f"{' '.join(cmd)}\n{proc.stderr}"
        return proc

    run_cached(compile_it, cmd, work, exe)  # by the contents of the program and the headers, as PIL steps
    return exe, rows, modular


@pytest.mark.slow
def test_ubsan_edges(ubsan_exe):
    """Every edge combination and shift count under UBSan: no report, and twin results."""
    exe, rows, modular = ubsan_exe
    proc = subprocess.run([str(exe), str(exe.parent / "operands.bin")], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr[-3000:]
    if proc.stdout == _ubsan_expected_stdout(modular):
        return  # what the checks below pass on, at the cost of one string compare, not 700 000 int()
    got = proc.stdout.split()
    total = sum(len(r) for r in rows.values())
    assert len(got) == total
    pos = 0
    for name, rs in rows.items():
        want = twin_values(name, rs)
        bad = [(r, g, w) for r, g, w in zip(rs.tolist(), got[pos:pos + len(rs)], want.tolist()) if int(g) != w]
        assert not bad, (name, bad[:5])
        pos += len(rs)


@pytest.mark.slow
def test_ubsan_and_check_hook_fire(ubsan_exe):
    """The build really aborts on signed overflow and on a violated precondition."""
    exe = ubsan_exe[0]
    ovf = subprocess.run([str(exe), "overflow"], capture_output=True, text=True, timeout=30)
    assert ovf.returncode != 0 and ("runtime error" in ovf.stderr or ovf.returncode < 0), ovf.stderr
    mis = subprocess.run([str(exe), "misuse"], capture_output=True, text=True, timeout=30)
    assert mis.returncode != 0 and "DSMC_FIXED_CHECK failed: n <= 31u" in mis.stderr, mis.stderr


if __name__ == "__main__":
    sys.exit(pytest.main([__file__, "-q"]))

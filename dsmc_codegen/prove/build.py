"""Compiling a directory of generated files into a loaded library (cffi ABI mode).

Part of the prove stage, with ``verify``; with ``cli`` the only code that touches the disk. The generated ``.c`` is compiled with the
strict flags of the project's contract (warnings are errors) and linked into a shared library
with a batch entry point beside it, a C loop over arrays, so that a million steps are checked
in a fraction of a second. cffi loads it in ABI mode: no glue module against Python's headers
to compile, which was two thirds of a build. What ABI mode cannot check at compile time, the
batch file does: it is compiled against the set's header, so the prototypes are the C's own,
and it reports the state struct's size and offsets, which must be cffi's (checked at load).
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

try:  # POSIX: where there is no flock, concurrent builders of one entry each build it (``building``)
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None

try:  # the proof needs cffi's compiled backend; rendering does not
    import cffi
except ImportError as _exc:  # pragma: no cover - depends on the installation
    cffi = None
    _CFFI_MISSING = f"{type(_exc).__name__}: {_exc}"

from ..contract import FUNCTIONS, RUNTIME_FILES_FIXED, prototype
from ..errors import BuildError, DsmcError
from ..inputs import read_text_file

STRICT_CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wsign-conversion",
                 "-Wdouble-promotion", "-Wshadow", "-Werror")
# CPython's own CFLAGS carry -fwrapv, which would define signed overflow and so blind
# UBSan (and any test) to the very bug class fixed point must not have. No contraction
# either: the float C is proved bit for bit against an emulation of its operations one
# by one, and a fused multiply-add would round once where the C text rounds twice.
NO_WRAPV = ("-fno-wrapv", "-ffp-contract=off")
SANITIZE_CFLAGS = ("-fsanitize=undefined", "-fno-sanitize-recover=all")

# The step's 8-bit shape (DSMC_8BIT_SHAPE in dsmc_fixed.h) as avr-gcc takes it: what the
# default q15 files run on 8/16-bit cores, so the host proof builds it too; and as sdcc takes
# it (DSMC_OB_GCC_FORM 0, DSMC_OB_SAT_FIRST 0), where the file has that form beside it.
SHAPE8_CFLAGS = ("-DDSMC_8BIT_SHAPE=1", "-DDSMC_SHIFT_BY_WORDS=1")
SHAPE8_SDCC_CFLAGS = (*SHAPE8_CFLAGS, "-DDSMC_OB_GCC_FORM=0", "-DDSMC_OB_SAT_FIRST=0")


def shape_cflags(c_text: str) -> list[tuple[str, ...]]:
    """The extra flags of each build that proves every shape of the step in ``c_text``:
    the host's own, and the 8-bit shape where the file has one (in both of its forms where
    it has two)."""
    if "#if DSMC_8BIT_SHAPE && DSMC_OB_GCC_FORM" in c_text:
        return [(), SHAPE8_CFLAGS, SHAPE8_SDCC_CFLAGS]
    return [(), SHAPE8_CFLAGS] if "#if DSMC_8BIT_SHAPE" in c_text else [()]


_CTYPES_NP = {"int8_t": np.int8, "int16_t": np.int16, "int32_t": np.int32, "int64_t": np.int64, "uint8_t": np.uint8,
              "uint16_t": np.uint16, "uint32_t": np.uint32, "float": np.float32, "double": np.float64}


@dataclass
class Controller:
    """A compiled controller: ``lib.P_init``/``lib.P_step`` plus numpy-friendly wrappers."""

    prefix: str
    x_ctype: str
    u_ctype: str
    ffi: object
    lib: object
    module_path: Path
    state_fields: tuple[tuple[str, str], ...] = ()  # (C type, name) of P_state_t, in order

    @property
    def x_dtype(self):
        return _CTYPES_NP[self.x_ctype]

    @property
    def u_dtype(self):
        return _CTYPES_NP[self.u_ctype]

    def new_state(self):
        return self.ffi.new(f"{self.prefix}_state_t *")

    def init(self, state, x0, u0) -> None:
        getattr(self.lib, f"{self.prefix}_init")(state, x0, u0)

    def step(self, state, x_meas, x_ref):
        return getattr(self.lib, f"{self.prefix}_step")(state, x_meas, x_ref)

    def _inputs(self, x_meas, x_ref):
        xm = np.ascontiguousarray(x_meas, dtype=self.x_dtype)
        xr = np.ascontiguousarray(x_ref, dtype=self.x_dtype)
        if xm.shape != xr.shape or xm.ndim != 1:
            raise DsmcError(f"run: x_meas and x_ref must be 1-D of equal length; got {xm.shape} and {xr.shape}")
        return xm, xr

    def run(self, x_meas, x_ref, x0=0, u0=0) -> np.ndarray:
        """init(x0, u0) then one step per input pair, in a C loop; returns every output."""
        xm, xr = self._inputs(x_meas, x_ref)
        out = np.empty(xm.shape, dtype=self.u_dtype)
        ffi = self.ffi
        getattr(self.lib, f"{self.prefix}_batch")(
            ffi.cast(f"{self.x_ctype} *", ffi.from_buffer(xm)), ffi.cast(f"{self.x_ctype} *", ffi.from_buffer(xr)),
            ffi.cast(f"{self.u_ctype} *", ffi.from_buffer(out)), len(xm), x0, u0)
        return out

    def run_traced(self, x_meas, x_ref, x0=0, u0=0) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Like :meth:`run`, and the state after init and after every step: ``{field: array
        of n + 1 values}`` (index 0 is the state init left, index k + 1 the state after step k)."""
        xm, xr = self._inputs(x_meas, x_ref)
        out = np.empty(xm.shape, dtype=self.u_dtype)
        ffi, P = self.ffi, self.prefix
        states = ffi.new(f"{P}_state_t[]", len(xm) + 1)
        getattr(self.lib, f"{P}_batch_state")(
            ffi.cast(f"{self.x_ctype} *", ffi.from_buffer(xm)), ffi.cast(f"{self.x_ctype} *", ffi.from_buffer(xr)),
            ffi.cast(f"{self.u_ctype} *", ffi.from_buffer(out)), states, len(xm), x0, u0)
        types = {f"{P}_x_t": self.x_ctype, f"{P}_u_t": self.u_ctype}
        dtype = np.dtype({"names": [n for _, n in self.state_fields],
                          "formats": [_CTYPES_NP[types.get(t, t)] for t, _ in self.state_fields],
                          "offsets": [ffi.offsetof(f"{P}_state_t", n) for _, n in self.state_fields],
                          "itemsize": ffi.sizeof(f"{P}_state_t")})
        rec = np.frombuffer(ffi.buffer(states), dtype=dtype)
        return out, {n: rec[n].copy() for _, n in self.state_fields}


_TYPEDEF = r"typedef\s+([A-Za-z_][A-Za-z0-9_]*)\s+{p}_{t}_t\s*;"


def read_io_types(header_text: str, prefix: str) -> tuple[str, str]:
    types = []
    for t in ("x", "u"):
        m = re.search(_TYPEDEF.format(p=re.escape(prefix), t=t), header_text)
        if not m or m.group(1) not in _CTYPES_NP:
            raise DsmcError(f"build: {prefix}.h declares no usable {prefix}_{t}_t; got "
                            f"{m.group(1) if m else 'none'}; expected one of {', '.join(_CTYPES_NP)}")
        types.append(m.group(1))
    return types[0], types[1]


_STATE = r"typedef\s+struct\s*\{{(.*?)\}}\s*{p}_state_t\s*;"
_FIELD = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s+([A-Za-z_][A-Za-z0-9_]*)\s*;", re.M)


def read_state_fields(header_text: str, prefix: str) -> tuple[tuple[str, str], ...]:
    """(C type, name) of every field of ``P_state_t`` in the header, in order."""
    m = re.search(_STATE.format(p=re.escape(prefix)), header_text, re.S)
    body = re.sub(r"/\*.*?\*/", "", m.group(1), flags=re.S) if m else ""
    fields = tuple(_FIELD.findall(body))
    allowed = set(_CTYPES_NP) | {f"{prefix}_x_t", f"{prefix}_u_t"}
    if not fields or any(t not in allowed for t, _ in fields):
        raise DsmcError(f"build: {prefix}.h declares no usable {prefix}_state_t; got "
                        f"{[t for t, _ in fields] or 'none'}; expected fields of exact-width integer or float types")
    return fields


def _cdef(prefix: str, x_ctype: str, u_ctype: str, state_fields) -> str:
    protos = "\n".join(prototype(fn, prefix) + ";" for fn in FUNCTIONS)
    fields = " ".join(f"{t} {n};" for t, n in state_fields)
    return (f"typedef {x_ctype} {prefix}_x_t;\ntypedef {u_ctype} {prefix}_u_t;\n"
            f"typedef struct {{ {fields} }} {prefix}_state_t;\n{protos}\n{_batch_proto(prefix)};\n"
            f"{_batch_proto(prefix, True)};\n{_layout_proto(prefix)};\n")


def _layout_proto(prefix: str) -> str:
    return f"size_t {prefix}_batch_layout(size_t *offsets)"


def _batch_proto(prefix: str, states: bool = False) -> str:
    return (f"void {prefix}_batch{'_state' if states else ''}(const {prefix}_x_t *x_meas, const {prefix}_x_t *x_ref, "
            f"{prefix}_u_t *u, {f'{prefix}_state_t *states, ' if states else ''}size_t n, {prefix}_x_t x0, "
            f"{prefix}_u_t u0)")


def _batch_source(prefix: str, state_fields) -> str:
    P = prefix
    offsets = "".join(f"    offsets[{i}] = offsetof({P}_state_t, {n});\n" for i, (_, n) in enumerate(state_fields))
    return (f'#include "{P}.h"\n#include <float.h>\n#include <stddef.h>\n'
            "/* The float proof emulates every operation in its own type: no wider evaluation. */\n"
            "#if !defined(FLT_EVAL_METHOD) || FLT_EVAL_METHOD != 0\n#error \"FLT_EVAL_METHOD must be 0\"\n#endif\n"
            f"{_batch_proto(P)}\n{{\n    {P}_state_t st;\n    size_t i;\n"
            f"    {P}_init(&st, x0, u0);\n"
            f"    for (i = 0; i < n; ++i) u[i] = {P}_step(&st, x_meas[i], x_ref[i]);\n}}\n"
            f"{_batch_proto(P, True)}\n{{\n    size_t i;\n"
            f"    {P}_init(&states[0], x0, u0);\n"
            f"    for (i = 0; i < n; ++i) {{\n        states[i + 1] = states[i];\n"
            f"        u[i] = {P}_step(&states[i + 1], x_meas[i], x_ref[i]);\n    }}\n}}\n"
            "/* The state struct as this compiler lays it out, for the loader to hold cffi's to. */\n"
            f"{_layout_proto(P)}\n{{\n{offsets}    return sizeof({P}_state_t);\n}}\n")


def compiler() -> str:
    return os.environ.get("CC") or sysconfig.get_config_var("CC").split()[0] or "cc"


def check_strict(c_file: Path, include_dir: Path, cc: str | None = None, extra: tuple[str, ...] = ()) -> None:
    """Compile one generated file with the contract's flags; raise BuildError on any warning."""
    cmd = [cc or compiler(), *STRICT_CFLAGS, *extra, "-I", str(include_dir), "-fsyntax-only", str(c_file)]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True)
    except OSError as exc:  # no such compiler, or not executable
        raise BuildError(f"build: cannot run the C compiler {cmd[0]!r} ({exc.strerror}); expected a C99 compiler "
                         "for the proof. hint: apt-get install gcc, or set CC=..., or pass --no-verify to write the "
                         "files without the proof") from None
    if proc.returncode != 0:
        raise BuildError(f"build: {c_file.name} does not compile warning-free with {cmd[0]} and the contract's "
                         f"flags: {compiler_summary(proc.stderr, include_dir)}",
                         output=f"$ {' '.join(cmd)}\n{proc.stdout}{proc.stderr}")


# What a user sets to see the compiler's whole output after the one line of a failed build.
COMPILER_OUTPUT_ENV = "DSMC_CODEGEN_COMPILER_OUTPUT"
_DIAGNOSTIC = re.compile(r"^(?P<where>[^\s:][^:]*:\d+(?::\d+)?): (?:fatal )?(?P<kind>error|warning): (?P<what>.*)$")


def compiler_summary(output: str, build_dir: Path | None = None) -> str:
    """One line for a compiler's output: its first error (else its first warning, else its
    first line), without the build directory's path, the count of errors and warnings, and
    how to see the rest (``DSMC_CODEGEN_COMPILER_OUTPUT=1``)."""
    lines = [ln for ln in output.splitlines() if ln.strip()]
    if build_dir is not None:
        lines = [ln.replace(f"{build_dir}{os.sep}", "") for ln in lines]
    found = [m for m in map(_DIAGNOSTIC.match, lines) if m]
    first = next((m for m in found if m.group("kind") == "error"), found[0] if found else None)
    head = (f"{first.group('where')}: {first.group('kind')}: {first.group('what')}" if first else
            (lines[0] if lines else "no output, a non-zero exit status"))
    errors = sum(m.group("kind") == "error" for m in found)
    warnings = len(found) - errors
    counts = ", ".join(f"{n} {w}{'s' if n != 1 else ''}" for n, w in ((errors, "error"), (warnings, "warning")) if n)
    more = f"{counts}; " if counts else ""
    return (f"{head[:200]} ({more}{len(lines)} line{'s' if len(lines) != 1 else ''} of compiler output). hint: "
            f"{COMPILER_OUTPUT_ENV}=1 shows the compiler's full output")


def cache_root() -> Path:
    """The build cache, absolute (the compiler runs in another directory); whether it can be
    written shows where an entry is made (``_cache_error``)."""
    root = os.environ.get("DSMC_CODEGEN_CACHE")
    return Path(os.path.abspath(root)) if root else (
        Path(tempfile.gettempdir()) / f"dsmc-codegen-{os.getuid() if hasattr(os, 'getuid') else 'user'}")


def publish(tmp: Path, entry: Path) -> None:
    """Move a finished cache entry, built in ``tmp`` beside it, into place as ``entry``: whole
    or not at all, so that concurrent builders of the same key agree; where another got there
    first (or the move fails), ``tmp`` is removed and theirs stands."""
    try:
        os.replace(tmp, entry)
    except OSError:
        shutil.rmtree(tmp, ignore_errors=True)


# How long a builder waits for another's build of the same entry before it builds the entry
# itself: longer than any one compile (sdcc: up to a minute for a 64-bit file), so that only a
# holder that is stopped, not one that is slow, is passed by.
BUILDING_WAIT_S = 600.0


@contextmanager
def building(entry: Path, wait: float = BUILDING_WAIT_S) -> Iterator[None]:
    """Held while ``entry`` is built, so that a second builder of the same entry (the suite's
    other xdist worker, a second verify) waits for the first's and then finds it published,
    instead of compiling it too (two workers that reach the same STM8 file together would each
    run sdcc on it: 4-21 s). The caller looks again once it has the lock. The lock is an flock on
    ``<entry>.lock``, beside the entry: one per entry, so unrelated builds never wait on each
    other, and the kernel drops it when its holder exits, however it exits. Where it cannot be
    had (a read-only or missing folder, a file system without flock) or not within ``wait``
    seconds (a holder that is stopped), the build goes ahead without it, as before there was a
    lock: ``publish`` still keeps one entry whole."""
    try:
        fd = os.open(f"{entry}.lock", os.O_RDWR | os.O_CREAT, 0o666) if fcntl else None
    except OSError:
        fd = None
    try:
        end = time.monotonic() + wait
        while fd is not None:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() >= end:
                    break
                time.sleep(0.05)
            except OSError:  # no flock here
                break
        yield
    finally:
        if fd is not None:
            os.close(fd)  # and with it the lock


def _cache_error(path: Path, exc: OSError) -> BuildError:
    return BuildError(f"build: the build cache {str(path)!r} is not a writable directory; got {exc.strerror or exc}; "
                      "expected one. hint: set DSMC_CODEGEN_CACHE to a writable directory")


def _published_module(work: Path, modname: str) -> Path | None:
    """The compiled module of a cache entry, or None where there is none (an entry left
    without one, e.g. by an older version or a cleaner, is removed so it is built again)."""
    if not work.is_dir():
        return None
    so = next((p for p in work.glob(f"{modname}*.so") if p.is_file() and p.stat().st_size > 0), None)
    if so is None:
        shutil.rmtree(work, ignore_errors=True)
    return so


def build(c_dir: str | Path, prefix: str = "dsmc", *, sanitize: bool = False,
          extra_cflags: tuple[str, ...] = ()) -> Controller:
    """Compile ``c_dir/P.c`` (and the headers beside it) into a loaded cffi module."""
    c_dir = Path(c_dir)
    for name in (f"{prefix}.h", f"{prefix}.c"):
        if not (c_dir / name).is_file():
            raise DsmcError(f"build: missing {name} in {str(c_dir)!r}; expected the files written by "
                            f"dsmc-codegen --prefix {prefix}")
    # The set's own C files only: the .c includes its header and the runtime headers, nothing
    # else of the folder (an unrelated notes.h, a FIFO, a directory or a dangling link named
    # *.h is never opened); each read as a regular file of bounded size.
    names = [f"{prefix}.h", f"{prefix}.c", *(n for n in RUNTIME_FILES_FIXED if os.path.lexists(c_dir / n))]
    files = {n: read_text_file(c_dir / n, "build", f"the files written by dsmc-codegen --prefix {prefix}")
             for n in names}
    return build_files(files, prefix, sanitize=sanitize, extra_cflags=extra_cflags)


def build_files(files: dict[str, str | bytes], prefix: str = "dsmc", *, sanitize: bool = False,
                extra_cflags: tuple[str, ...] = (), _retry: bool = False) -> Controller:
    """Compile the C files of ``files`` (``{filename: text}``, as ``generate`` returns them)
    into a loaded cffi module, without writing them anywhere but the build cache.

    The module is cached by the hash of the sources and flags, so rebuilding the same
    files is free. ``sanitize=True`` builds with UBSan, aborting on the first report.
    """
    if cffi is None:
        raise BuildError(f"build: cffi cannot be loaded ({_CFFI_MISSING}); expected the cffi package with its compiled "
                         "backend. hint: pip install --force-reinstall cffi, or pass --no-verify to write the files "
                         "without the proof")
    sources = {name: (text.encode("utf-8") if isinstance(text, str) else text)
               for name, text in sorted(files.items()) if name.endswith((".c", ".h"))}
    header_name, source_name = f"{prefix}.h", f"{prefix}.c"
    for name in (header_name, source_name):
        if name not in sources:
            raise DsmcError(f"build: missing {name}; expected the files written by dsmc-codegen --prefix {prefix}")
    header_text = sources[header_name].decode("utf-8")
    x_ctype, u_ctype = read_io_types(header_text, prefix)
    state_fields = read_state_fields(header_text, prefix)
    flags = (*NO_WRAPV, *(SANITIZE_CFLAGS if sanitize else ()), *extra_cflags)
    h = hashlib.sha256()
    for name, data in sources.items():
        h.update(name.encode() + b"\0" + data + b"\0")
    h.update(repr(("cffi abi mode", flags, sys.version, prefix)).encode())
    digest = h.hexdigest()[:20]
    modname = f"_dsmc_{prefix}_{digest}"
    root = cache_root()
    work = root / modname
    so = _published_module(work, modname)
    if so is None:
        try:
            root.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise _cache_error(root, exc) from None
        with building(work):  # another builder may have published it while this one waited
            so = _published_module(work, modname) or _compile_entry(sources, prefix, state_fields, flags, work)
    loaded = _LOADED.get(modname)
    if loaded is None:
        try:
            loaded = _load(so, work, _cdef(prefix, x_ctype, u_ctype, state_fields), prefix, state_fields)
        except _StaleModule:
            if _retry:
                raise
            return build_files(files, prefix, sanitize=sanitize, extra_cflags=extra_cflags, _retry=True)
        _LOADED[modname] = loaded
    ffi, lib = loaded
    return Controller(prefix, x_ctype, u_ctype, ffi, lib, so, state_fields)


def _compile_entry(sources: dict[str, bytes], prefix: str, state_fields, flags: tuple[str, ...],
                   work: Path) -> Path:
    """Compile the module of the cache entry ``work`` in a folder beside it and publish it;
    returns the published module."""
    root, modname, source_name = work.parent, work.name, f"{prefix}.c"
    try:
        tmp = Path(tempfile.mkdtemp(prefix=modname + ".", dir=root))
    except OSError as exc:
        raise _cache_error(root, exc) from None
    for name, data in sources.items():
        (tmp / name).write_bytes(data)
    try:
        check_strict(tmp / source_name, tmp, extra=flags)
    except BuildError:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    (tmp / "_batch.c").write_text(_batch_source(prefix, state_fields), encoding="utf-8")
    built = tmp / f"{modname}.so"
    cmd = [compiler(), "-shared", "-fPIC", "-O2", *flags, "-I", str(tmp), str(tmp / source_name),
           str(tmp / "_batch.c"), "-o", str(built), "-Wl,-Bsymbolic"]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp, stdin=subprocess.DEVNULL)
    except OSError as exc:  # the compiler went away since the warning check
        shutil.rmtree(tmp, ignore_errors=True)
        raise BuildError(f"build: cannot run the C compiler {cmd[0]!r} ({exc.strerror})") from None
    if proc.returncode != 0:
        shutil.rmtree(tmp, ignore_errors=True)
        output = f"$ {' '.join(cmd)}\n{proc.stdout}{proc.stderr}"
        raise BuildError(f"build: the C compiler could not build the proof's library of {source_name} (exit "
                         f"{proc.returncode}); {compiler_summary(proc.stdout + proc.stderr, tmp)}", output=output)
    if not (built.is_file() and built.stat().st_size > 0):  # a compiler that exits 0 and writes nothing
        shutil.rmtree(tmp, ignore_errors=True)
        raise BuildError(f"build: the compiler wrote no module for {source_name} (CC="
                         f"{os.environ.get('CC', 'cc')!r}); expected {built.name}. hint: set CC to a working C "
                         "compiler")
    publish(tmp, work)
    so = _published_module(work, modname)
    if so is None:
        raise BuildError(f"build: the build cache entry {str(work)!r} could not be published; expected a "
                         "writable cache. hint: set DSMC_CODEGEN_CACHE to a writable directory")
    return so


_LOADED: dict[str, tuple[object, object]] = {}  # libraries of this process, by module name (each loaded once)


def _load(so: Path, work: Path, cdef: str, prefix: str, state_fields) -> tuple[object, object]:
    """Load the compiled library; a cached file that is not one (corrupt, truncated, another
    library) is removed from the cache (``build_files`` then builds it once more). The state
    struct's layout as compiled must be cffi's."""
    ffi = cffi.FFI()
    ffi.cdef(cdef)
    try:
        lib = ffi.dlopen(str(so))
        offsets = ffi.new("size_t[]", max(1, len(state_fields)))
        size = getattr(lib, f"{prefix}_batch_layout")(offsets)
    except (OSError, AttributeError) as exc:
        shutil.rmtree(work, ignore_errors=True)
        raise _StaleModule(f"build: the cached module {so.name} does not load ({_first_line(exc)}), built anew, "
                           "still does not; expected a library this Python can load") from None
    want = [ffi.offsetof(f"{prefix}_state_t", n) for _, n in state_fields]
    got = list(offsets)[:len(want)]
    if size != ffi.sizeof(f"{prefix}_state_t") or got != want:
        raise BuildError(f"build: {prefix}_state_t as compiled (sizeof {size}, offsets {got}) "
                         f"is not as cffi lays out its fields (sizeof {ffi.sizeof(f'{prefix}_state_t')}, offsets "
                         f"{want}); expected the same layout. hint: a compiler flag that changes struct packing")
    return ffi, lib


class _StaleModule(BuildError):
    """A cache entry whose module does not load: removed, so that one more build makes it anew."""


def _first_line(exc: BaseException) -> str:
    return (str(exc).strip().splitlines() or [type(exc).__name__])[0][:200]



"""Compiling a directory of generated files into an importable module (cffi API mode).

Part of the prove stage, with ``verify``; with ``cli`` the only code that touches the disk. The generated ``.c`` is compiled with the
strict flags of the project's contract (warnings are errors); the cffi glue around it
is compiled without them, since cffi's own code is not ours to hold to -Wconversion.

Besides ``P_init`` and ``P_step`` the module gets a batch entry point, a C loop over
arrays, so that a million steps are checked in a fraction of a second.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from dataclasses import dataclass
from pathlib import Path

import cffi
import numpy as np

from ..contract import FUNCTIONS, prototype
from ..errors import BuildError, DsmcError

STRICT_CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wsign-conversion",
                 "-Wdouble-promotion", "-Wshadow", "-Werror")
# CPython's own CFLAGS carry -fwrapv, which would define signed overflow and so blind
# UBSan (and any test) to the very bug class fixed point must not have.
NO_WRAPV = ("-fno-wrapv",)
SANITIZE_CFLAGS = ("-fsanitize=undefined", "-fno-sanitize-recover=all")

_CTYPES_NP = {"int8_t": np.int8, "int16_t": np.int16, "int32_t": np.int32, "int64_t": np.int64,
              "float": np.float32, "double": np.float64}


@dataclass
class Controller:
    """A compiled controller: ``lib.P_init``/``lib.P_step`` plus numpy-friendly wrappers."""

    prefix: str
    x_ctype: str
    u_ctype: str
    ffi: object
    lib: object
    module_path: Path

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

    def run(self, x_meas, x_ref, x0=0, u0=0) -> np.ndarray:
        """init(x0, u0) then one step per input pair, in a C loop; returns every output."""
        xm = np.ascontiguousarray(x_meas, dtype=self.x_dtype)
        xr = np.ascontiguousarray(x_ref, dtype=self.x_dtype)
        if xm.shape != xr.shape or xm.ndim != 1:
            raise DsmcError(f"run: x_meas and x_ref must be 1-D of equal length; got {xm.shape} and {xr.shape}")
        out = np.empty(xm.shape, dtype=self.u_dtype)
        ffi = self.ffi
        getattr(self.lib, f"{self.prefix}_batch")(
            ffi.cast(f"{self.x_ctype} *", ffi.from_buffer(xm)), ffi.cast(f"{self.x_ctype} *", ffi.from_buffer(xr)),
            ffi.cast(f"{self.u_ctype} *", ffi.from_buffer(out)), len(xm), x0, u0)
        return out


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


def _cdef(prefix: str, x_ctype: str, u_ctype: str) -> str:
    protos = "\n".join(prototype(fn, prefix) + ";" for fn in FUNCTIONS)
    return (f"typedef {x_ctype} {prefix}_x_t;\ntypedef {u_ctype} {prefix}_u_t;\n"
            f"typedef struct {{ ...; }} {prefix}_state_t;\n{protos}\n{_batch_proto(prefix)};\n")


def _batch_proto(prefix: str) -> str:
    return (f"void {prefix}_batch(const {prefix}_x_t *x_meas, const {prefix}_x_t *x_ref, {prefix}_u_t *u, "
            f"size_t n, {prefix}_x_t x0, {prefix}_u_t u0)")


def _batch_source(prefix: str) -> str:
    return (f'#include "{prefix}.h"\n#include <stddef.h>\n'
            f"{_batch_proto(prefix)}\n{{\n    {prefix}_state_t st;\n    size_t i;\n"
            f"    {prefix}_init(&st, x0, u0);\n"
            f"    for (i = 0; i < n; ++i) u[i] = {prefix}_step(&st, x_meas[i], x_ref[i]);\n}}\n")


def compiler() -> str:
    return os.environ.get("CC") or sysconfig.get_config_var("CC").split()[0] or "cc"


def check_strict(c_file: Path, include_dir: Path, cc: str | None = None, extra: tuple[str, ...] = ()) -> None:
    """Compile one generated file with the contract's flags; raise BuildError on any warning."""
    cmd = [cc or compiler(), *STRICT_CFLAGS, *extra, "-I", str(include_dir), "-fsyntax-only", str(c_file)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"{c_file.name}: does not compile warning-free with {' '.join(cmd)}:\n{proc.stderr}")


def _cache_root() -> Path:
    root = os.environ.get("DSMC_CODEGEN_CACHE")
    if root:
        return Path(root)
    return Path(tempfile.gettempdir()) / f"dsmc-codegen-{os.getuid() if hasattr(os, 'getuid') else 'user'}"


def build(c_dir: str | Path, prefix: str = "dsmc", *, sanitize: bool = False,
          extra_cflags: tuple[str, ...] = ()) -> Controller:
    """Compile ``c_dir/P.c`` (and the headers beside it) into a loaded cffi module."""
    c_dir = Path(c_dir)
    for name in (f"{prefix}.h", f"{prefix}.c"):
        if not (c_dir / name).is_file():
            raise DsmcError(f"build: missing {name} in {str(c_dir)!r}; expected the files written by "
                            f"dsmc-codegen --prefix {prefix}")
    files = {p.name: p.read_bytes() for p in sorted(c_dir.glob("*.[ch]"))}
    return build_files(files, prefix, sanitize=sanitize, extra_cflags=extra_cflags)


def build_files(files: dict[str, str | bytes], prefix: str = "dsmc", *, sanitize: bool = False,
                extra_cflags: tuple[str, ...] = ()) -> Controller:
    """Compile the C files of ``files`` (``{filename: text}``, as ``generate`` returns them)
    into a loaded cffi module, without writing them anywhere but the build cache.

    The module is cached by the hash of the sources and flags, so rebuilding the same
    files is free. ``sanitize=True`` builds with UBSan, aborting on the first report.
    """
    sources = {name: (text.encode("utf-8") if isinstance(text, str) else text)
               for name, text in sorted(files.items()) if name.endswith((".c", ".h"))}
    header_name, source_name = f"{prefix}.h", f"{prefix}.c"
    for name in (header_name, source_name):
        if name not in sources:
            raise DsmcError(f"build: missing {name}; expected the files written by dsmc-codegen --prefix {prefix}")
    x_ctype, u_ctype = read_io_types(sources[header_name].decode("utf-8"), prefix)
    flags = (*NO_WRAPV, *(SANITIZE_CFLAGS if sanitize else ()), *extra_cflags)
    h = hashlib.sha256()
    for name, data in sources.items():
        h.update(name.encode() + b"\0" + data + b"\0")
    h.update(repr((flags, sys.version, prefix)).encode())
    digest = h.hexdigest()[:20]
    modname = f"_dsmc_{prefix}_{digest}"
    work = _cache_root() / modname
    so = next(work.glob(f"{modname}*.so"), None) if work.is_dir() else None
    if so is None:
        tmp = Path(tempfile.mkdtemp(prefix=modname + ".", dir=_mkdir(_cache_root())))
        for name, data in sources.items():
            (tmp / name).write_bytes(data)
        try:
            check_strict(tmp / source_name, tmp, extra=flags)
        except BuildError:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        ffi = cffi.FFI()
        ffi.cdef(_cdef(prefix, x_ctype, u_ctype))
        ffi.set_source(modname, _batch_source(prefix), sources=[str(tmp / source_name)],
                       include_dirs=[str(tmp)], extra_compile_args=["-std=c99", *flags],
                       extra_link_args=["-Wl,-Bsymbolic", *(SANITIZE_CFLAGS if sanitize else ())])
        try:
            built = Path(ffi.compile(tmpdir=str(tmp), verbose=False))
        except Exception as exc:  # distutils/setuptools raise a zoo of types
            raise BuildError(f"build: cffi could not compile {source_name}: {exc}") from exc
        try:
            os.replace(tmp, work)  # atomic publish: concurrent builders of the same digest agree
        except OSError:
            shutil.rmtree(tmp, ignore_errors=True)
        so = work / built.name if (work / built.name).exists() else next(work.glob(f"{modname}*.so"))
    spec = importlib.util.spec_from_file_location(modname, so)
    if spec is None or spec.loader is None:
        raise BuildError(f"build: cannot load {so}")
    module = sys.modules.get(modname)
    if module is None:
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        sys.modules[modname] = module
    return Controller(prefix, x_ctype, u_ctype, module.ffi, module.lib, so)


def _mkdir(p: Path) -> Path:
    p.mkdir(parents=True, exist_ok=True)
    return p

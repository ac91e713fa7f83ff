"""A cache for the compile and link steps of a processor-in-the-loop build.

A cross compiler's output is a function of the compiler, its command line and the files it
reads, so a step seen before is not run again: its outputs and its diagnostics are copied from
the cache (the same folder as the host build cache, ``DSMC_CODEGEN_CACHE``). sdcc takes 5-20 s
for one generated file; verify --target after a change to a test's vectors, or a second
verify of the same set, then compiles only what changed. The simulation, which is the proof,
always runs.

The key of a step: the compiler (its resolved path, size and modification time), the command
with the build folder's path written as a placeholder, and the name and contents of every file
the step can read: the command's arguments that name files, and every header in each ``-I``
folder and in each source's own folder. Its outputs: the files the step wrote in its output's
folder named as the output or beginning with its stem and a dot (``dsmc.rel``, ``dsmc.asm``,
``dsmc.su``, ``pil.map`` ...). Where the cache cannot be read or written, the step simply runs.
Two processes that need the same step at once run it once: the second waits for the first's
(``build.building``) and copies it.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Callable, Optional, Sequence

# one place decides where the cache is and how an entry is made
from ..build import BUILDING_WAIT_S, building, cache_root as build_cache_root, publish

_FORMAT = b"dsmc-codegen pil step cache 1\0"


def _cache_root() -> Path:
    return build_cache_root() / "pil-steps"


def _compiler_id(name: str) -> Optional[bytes]:
    path = shutil.which(name)
    if path is None:
        return None
    real = os.path.realpath(path)
    try:
        st = os.stat(real)
    except OSError:  # gone since which() found it: no key, the step just runs (and says why)
        return None
    return f"{real}\0{st.st_size}\0{st.st_mtime_ns}".encode()


def _headers(folder: Path) -> list[Path]:
    try:
        return sorted(p for p in folder.iterdir() if p.suffix == ".h" and p.is_file())
    except OSError:
        return []


def step_key(cmd: Sequence[str], cwd: Path) -> Optional[str]:
    """The cache key of the step ``cmd`` run in ``cwd``, or None where it cannot be formed (no
    such compiler, an unreadable input). Paths enter by name only, in the command's order (the
    order the compiler searches): what a step reads enters by its contents, so the same
    sources in another folder are the same step."""
    ident = _compiler_id(str(cmd[0]))
    if ident is None:
        return None
    h = hashlib.sha256(_FORMAT + ident + b"\0")

    def contents(tag: str, files: Sequence[Path]) -> None:
        h.update(f"<{tag}>\0".encode())
        for f in files:
            h.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")

    args = [str(a) for a in cmd[1:]]
    try:
        i = 0
        while i < len(args):
            a = args[i]
            if a == "-o" and i + 1 < len(args):
                i += 1
                h.update(f"-o {Path(args[i]).name}\0".encode())
            elif a.startswith("-I"):
                if a == "-I" and i + 1 < len(args):
                    i += 1
                contents("-I", _headers(Path(args[i] if a == "-I" else a[2:])))
            elif not a.startswith("-") and (f := Path(a) if os.path.isabs(a) else cwd / a).is_file():
                contents("file", [f])
                if f.suffix in (".c", ".S"):  # "..." includes are searched beside the source first
                    contents("beside", _headers(f.parent))
            else:
                h.update(a.replace(str(cwd), "<build>").encode() + b"\0")
            i += 1
    except OSError:
        return None
    return h.hexdigest()[:32]


def run_cached(run: Callable[[], subprocess.CompletedProcess], cmd: Sequence[str], cwd: Path,
               out: Path, wait: float = BUILDING_WAIT_S) -> subprocess.CompletedProcess:
    """``run()`` (which runs ``cmd`` in ``cwd`` and raises if it fails), or what it wrote
    and printed the last time, copied from the cache. Where another process is running the
    same step, this one waits for it (up to ``wait`` seconds) and copies what it wrote."""
    key = step_key(cmd, cwd)
    if key is None:
        return run()
    entry = _cache_root() / key
    found = _copied(entry, cmd, out)
    if found is not None:
        return found
    try:
        entry.parent.mkdir(parents=True, exist_ok=True)
    except OSError:
        pass
    with building(entry, wait):
        return _copied(entry, cmd, out) or _run_and_keep(run, entry, out)


def _copied(entry: Path, cmd: Sequence[str], out: Path) -> Optional[subprocess.CompletedProcess]:
    """What the step wrote and printed when it was run before, copied beside ``out``; None
    where the cache has no such step (or it cannot be read)."""
    try:
        if (entry / "_stderr").is_file():
            for f in entry.iterdir():
                if not f.name.startswith("_"):
                    shutil.copy(f, out.parent / f.name)  # with its mode: the host harness is run itself
            return subprocess.CompletedProcess(list(cmd), 0, (entry / "_stdout").read_text(),
                                               (entry / "_stderr").read_text())
    except OSError:
        pass
    return None


def _run_and_keep(run: Callable[[], subprocess.CompletedProcess], entry: Path,
                  out: Path) -> subprocess.CompletedProcess:
    """``run()``, and what it wrote beside ``out`` and printed kept as ``entry``."""
    stem = out.name.split(".")[0] + "."

    def ours(p: Path) -> bool:
        return p.name == out.name or p.name.startswith(stem)

    before = {p.name: p.stat().st_mtime_ns for p in out.parent.iterdir() if ours(p)}
    proc = run()
    try:
        wrote = [p for p in out.parent.iterdir()
                 if ours(p) and p.is_file() and before.get(p.name) != p.stat().st_mtime_ns]
        tmp = Path(tempfile.mkdtemp(prefix=entry.name + ".", dir=entry.parent))
        for p in wrote:
            shutil.copy(p, tmp / p.name)
        (tmp / "_stdout").write_text(proc.stdout or "")
        (tmp / "_stderr").write_text(proc.stderr or "")
        publish(tmp, entry)
    except OSError:
        pass
    return proc

"""Reading a file the user names, safely: a regular file of bounded size, or one line saying why
not. A FIFO with no writer would block forever, a device like /dev/zero would fill memory, a
directory is no file: each is refused after one stat, before anything is opened."""

from __future__ import annotations

import os
import stat
from pathlib import Path

from .errors import DsmcError

MAX_INPUT_BYTES = 16 * 1024 * 1024  # far above any config, header or reference CSV this tool reads

_KINDS = ((stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISSOCK, "a socket"), (stat.S_ISDIR, "a directory"))


def read_text_file(path: str | Path, what: str, expected: str, max_bytes: int = MAX_INPUT_BYTES,
                   error: type[DsmcError] = DsmcError) -> str:
    """The UTF-8 text of ``path`` (links followed), or ``error`` in one line naming ``what``
    (e.g. "--config"), the file and why, with ``expected`` saying what was meant."""
    p = Path(path)
    try:
        st = os.stat(p)
    except OSError as exc:
        raise error(f"{what}: cannot read {str(p)!r}; got {exc.strerror}; expected {expected}") from None
    for test, kind in _KINDS:
        if test(st.st_mode):
            raise error(f"{what}: {str(p)!r} is {kind}, not a regular file; expected {expected}")
    if st.st_size > max_bytes:
        raise error(f"{what}: {str(p)!r} is {st.st_size} bytes; expected at most {max_bytes} ({expected})")
    try:
        with open(p, "rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise error(f"{what}: cannot read {str(p)!r}; got {exc.strerror}; expected {expected}") from None
    if len(data) > max_bytes:  # grew since the stat
        raise error(f"{what}: {str(p)!r} is over {max_bytes} bytes; expected {expected}")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{what}: {p.name} is not UTF-8 text; got byte 0x{exc.object[exc.start]:02x} at offset "
                    f"{exc.start}; expected {expected}") from None

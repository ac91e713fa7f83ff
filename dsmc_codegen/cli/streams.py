"""Where the command's text goes, in every subcommand: results (what was generated, the
proofs, 'wrote PATH', verify's result, simulate's tables) on stdout; diagnostics on stderr;
``--quiet`` silences both. Warnings (one line each on stderr) and errors are printed with or
without ``--quiet``: a build rule that runs quietly still says the design is unstable."""

from __future__ import annotations

import sys


class StdoutError(Exception):
    """stdout cannot be written (a full disk, /dev/full, a closed descriptor): ``cli.main``
    says so in one line. A reader that went away (``| head``) is BrokenPipeError, left alone."""

    def __init__(self, exc: OSError):
        super().__init__(exc.strerror or str(exc))


def _to_stdout(write) -> None:
    """Do one write to stdout; a stream that cannot take it is StdoutError (a reader that
    went away stays BrokenPipeError)."""
    try:
        write()
    except BrokenPipeError:
        raise
    except OSError as exc:
        raise StdoutError(exc) from None


def result(a, line: str = "") -> None:
    """A result line on stdout (nothing with --quiet)."""
    if not getattr(a, "quiet", False):
        _to_stdout(lambda: print(line, file=sys.stdout))


def listing(line: str) -> None:
    """A line of a listing the user asked for (``--list-outputs``): printed with or without
    --quiet, since it is the command's whole answer."""
    _to_stdout(lambda: print(line, file=sys.stdout))


def flush() -> None:
    """Flush stdout, so that a stream that cannot take the results says so here, not at exit."""
    _to_stdout(sys.stdout.flush)


def warn(line: str) -> None:
    """A warning on stderr, with or without --quiet: ``dsmc-codegen: warning: <topic>: ...``."""
    print(f"dsmc-codegen: warning: {line}", file=sys.stderr)


def note(a, line: str) -> None:
    """A diagnostic on stderr (nothing with --quiet)."""
    if not getattr(a, "quiet", False):
        print(line, file=sys.stderr)


def add_quiet(p) -> None:
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing but warnings and errors (files are still "
                   "written)")

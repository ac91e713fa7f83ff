"""Where the command's text goes, in every subcommand: results (what was generated, the
proofs, 'wrote PATH', verify's result, simulate's tables) on stdout; diagnostics and
warnings on stderr; ``--quiet`` silences both, so only errors remain (one line on stderr,
printed by ``cli.main``)."""

from __future__ import annotations

import sys


def result(a, line: str = "") -> None:
    """A result line on stdout (nothing with --quiet)."""
    if not getattr(a, "quiet", False):
        print(line, file=sys.stdout)


def note(a, line: str) -> None:
    """A diagnostic or warning on stderr (nothing with --quiet)."""
    if not getattr(a, "quiet", False):
        print(line, file=sys.stderr)


def add_quiet(p) -> None:
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors (files are still written)")

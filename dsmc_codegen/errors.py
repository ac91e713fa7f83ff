"""The project's exceptions.

Every user mistake surfaces as a :class:`DsmcError` whose message is one line shaped
``where: what is wrong; got X; expected Y. hint: how to fix`` so the CLI can print it
as-is and exit 2. Failures of the tool's own proof (a compiler error, a mismatch
between C and reference) are :class:`BuildError` / :class:`VerificationError` and
exit 1.
"""


class DsmcError(ValueError):
    """Bad input: a parameter outside its valid range, a malformed file, ..."""


class ConfigError(DsmcError):
    """A configuration file or flag that cannot be understood."""


class RepresentationError(DsmcError):
    """A value that the chosen number format cannot represent well enough."""


class BuildError(RuntimeError):
    """Generated C failed to compile (a bug of the tool, or a broken toolchain). Its message
    is one line; ``output`` holds what the compiler printed, in full ("" where there is
    none), which the CLI prints after the line when ``DSMC_CODEGEN_COMPILER_OUTPUT=1``."""

    def __init__(self, message: str = "", output: str = ""):
        super().__init__(message)
        self.output = output


class VerificationError(AssertionError):
    """Generated C disagrees with the Python reference."""


class DsmcWarning(UserWarning):
    """What the tool warns of (the loop unstable on the sampled plant, an inaccurate program
    written because it was forced, ...): one line each, beginning with its topic
    ("stability:", "accuracy:", "plausibility:", ...) and ending with its stable id in
    brackets (``[stability-unstable]``, one of :data:`WARNING_IDS`). The Python API issues them
    with ``warnings.warn``; the CLI prints them on stderr, with or without --quiet, and
    ``--strict`` makes any of them an error."""


# Every warning the tool can print, by its stable id: what it says. The id ends the line, so a
# script can match on it whatever the numbers in the text; the troubleshooting page of the
# documentation has an entry for each (a test holds the two to each other).
WARNING_IDS = {
    "sampling-period": "T is far from the plant's dynamics (a second or more, or many resonance periods per sample)",
    "stability-unstable": "the loop is unstable on the exact zero-order-hold model of the plant",
    "stability-limit-cycle": "a set-point step on the zero-order-hold model ends in a limit cycle between the limits",
    "accuracy-above-bar": "the fixed-point program's per-step bound is above about one output LSB",
    "quantisation-coefficient-lost": "a nonzero coefficient quantises to 0 or keeps fewer than 4 significant bits",
    "quantisation-qsd-band": "the format's predicted quasi-sliding band is above 10 % of the position full scale",
    "plausibility-accepted": "a design above the 2 % per-step bound was written because of --accept-inaccurate",
    "target-toolchain-missing": "generate --target T could not prove on T's simulator: its toolchain is not installed",
    "simulate-diverges": "simulate: a controller diverges on the simulated plant",
    "simulate-oscillates": "simulate: a controller keeps swinging both ways in the last quarter of the run",
    "simulate-no-plots": "simulate: matplotlib is not installed, so no plots were written",
}


def tag_warning(wid: str, line: str) -> str:
    """``line`` with its stable id appended: ``<topic>: ... [<wid>]``."""
    if wid not in WARNING_IDS:
        raise KeyError(f"unknown warning id {wid!r}")
    return f"{line} [{wid}]"


def warning_id(line: str) -> str | None:
    """The stable id a warning line ends with, or None."""
    if line.endswith("]") and " [" in line:
        wid = line[line.rindex(" [") + 2:-1]
        return wid if wid in WARNING_IDS else None
    return None

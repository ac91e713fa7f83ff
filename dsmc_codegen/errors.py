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
    written because it was forced, ...): one line each, beginning with its topic, which is
    its stable id ("stability:", "accuracy:", "plausibility:"). The Python API issues them
    with ``warnings.warn``; the CLI prints them on stderr, with or without --quiet, and
    ``--strict`` makes any of them an error."""

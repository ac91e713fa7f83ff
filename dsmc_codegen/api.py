"""The C API of a generated controller, as one table.

Both the generated header's prototypes and the cffi ``cdef`` of the build step are
rendered from :data:`FUNCTIONS`, so the two cannot drift apart.
"""

from __future__ import annotations

from dataclasses import dataclass
import re

from .errors import DsmcError

C_KEYWORDS = frozenset("""
auto break case char const continue default do double else enum extern float for goto if inline
int long register restrict return short signed sizeof static struct switch typedef union unsigned
void volatile while _Bool _Complex _Imaginary bool true false
""".split())


@dataclass(frozen=True)
class CFunction:
    ret: str  # with "{P}" for the prefix
    name: str  # without the prefix
    params: tuple[tuple[str, str], ...]
    doc: str


FUNCTIONS = (
    CFunction("void", "init", (("{P}_state_t *", "st"), ("{P}_x_t", "x0"), ("{P}_u_t", "u0")),
              "Reset the controller: x_k-2 = x_k-3 = xd_k-1 = x0, u_k-1 = u0, eps = 0."),
    CFunction("{P}_u_t", "step", (("{P}_state_t *", "st"), ("{P}_x_t", "x_meas"), ("{P}_x_t", "x_ref")),
              "One control period: x_meas = x_k-1 (newest measurement), x_ref = xd_k (target one sample "
              "ahead); returns u_k clamped to [u_min, u_max]."),
)

# The PID baseline (``--controller pid``): the same prototypes, so one cdef and one
# firmware call site fit both controllers; only the documentation differs.
PID_FUNCTIONS = (
    CFunction(FUNCTIONS[0].ret, "init", FUNCTIONS[0].params,
              "Reset the PID: xd_k-1 = x0, e_k-1 = 0, integral preset so that the output is u0 at zero error."),
    CFunction(FUNCTIONS[1].ret, "step", FUNCTIONS[1].params,
              "One control period: x_meas = newest measurement, x_ref = target one sample ahead (kept for the "
              "next call; the error is e = xd_k-1 - x_meas); returns u clamped to [u_min, u_max]."),
)


def prototype(fn: CFunction, prefix: str) -> str:
    params = ", ".join(f"{t}{'' if t.endswith('*') else ' '}{n}" for t, n in fn.params)
    return f"{fn.ret} {prefix}_{fn.name}({params})".replace("{P}", prefix)


_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def check_prefix(prefix: str) -> str:
    """A prefix must make valid, non-reserved C identifiers of every exported name."""
    if not isinstance(prefix, str) or not _IDENT.match(prefix):
        raise DsmcError(f"--prefix: not a C identifier; got {prefix!r}; expected letters, digits and _ "
                        "not starting with a digit, e.g. dsmc or piezo_x")
    if prefix in C_KEYWORDS:
        raise DsmcError(f"--prefix: a C keyword; got {prefix!r}; expected an identifier that is not a keyword")
    if prefix.startswith("__") or (prefix.startswith("_") and prefix[1:2].isupper()):
        raise DsmcError(f"--prefix: reserved for the C implementation (starts with __ or _ and a capital); "
                        f"got {prefix!r}; expected e.g. {prefix.lstrip('_').lower() or 'dsmc'}")
    if len(prefix) > 24:
        raise DsmcError(f"--prefix: too long for portable external names; got {len(prefix)} characters; "
                        "expected at most 24")
    return prefix

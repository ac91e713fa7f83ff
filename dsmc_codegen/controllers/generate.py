"""Plan and render one controller: the design and the options in, the files out.

Pure: :func:`generate` returns the files as ``{filename: text}`` with the plan they were
rendered from, so that ``prove`` checks exactly what was planned (no round trip through
the disk) and only the CLI writes.
"""

from __future__ import annotations

import math

from collections.abc import Mapping
from dataclasses import dataclass

from ..design.model import Design
from ..errors import DsmcError, tag_warning
from .base import ControllerKind
from .options import Options


@dataclass(frozen=True)
class Generated(Mapping):
    """The files of one controller as a read-only mapping ``{filename: text}``, with the
    design, the options and the plan they were rendered from (for ``prove``)."""

    design: Design
    options: Options
    plan: object | None  # the kind's fixed-point plan; None for a float format
    files: dict[str, str]

    def __getitem__(self, name: str) -> str:
        return self.files[name]

    def __iter__(self):
        return iter(self.files)

    def __len__(self) -> int:
        return len(self.files)

    @property
    def kind(self) -> ControllerKind:
        return self.options.kind

    @property
    def title(self) -> str:
        o = self.options
        return f"{self.kind.label}, {o.format.name}, prefix {o.prefix}"

    def summary(self) -> list[str]:
        return self.kind.summary(self.design, self.options.request(), self.plan, self.files)

    def warnings(self) -> list[str]:
        """One line each: a sampling period far from the plant's dynamics, then the kind's (the
        loop on the real plant, the accuracy of the program, the QSD band)."""
        w = sampling_warning(self.design)
        return ([w] if w else []) + self.kind.warnings(self.design, self.options.request(), self.plan, self.files)

    def implausible(self) -> str | None:
        """Why these files are too inaccurate to write unless forced (--accept-inaccurate), or None."""
        return self.kind.implausible(self.design, self.plan)

    def plausibility(self) -> list[str]:
        """The one decision the CLI and the Python API share: raise the kind's one-line
        refusal (:class:`DsmcError`) for files too inaccurate to write, unless
        ``options.accept_inaccurate``; then return the warning saying they were forced
        (one line), else []."""
        refusal = self.implausible()
        if refusal is None:
            return []
        if not self.options.accept_inaccurate:
            raise DsmcError(refusal)
        return [tag_warning("plausibility-accepted", refusal.split(" hint:")[0] + "; written because of "
                            "--accept-inaccurate")]


# Beyond these a sampling period is questioned: a second or more per sample is no piezo loop,
# and more than this many resonance periods per sample leave the plant's dynamics unobserved
SLOW_T_S = 0.1
MAX_PERIODS_PER_SAMPLE = 10.0


def sampling_warning(design: Design) -> str | None:
    """The one "sampling:" warning of a T far from the plant's dynamics (``--T 4`` meant as
    4 ms), naming the likely intent, or None."""
    T, k = design.T, design.plant.k
    periods = T * math.sqrt(k) / (2 * math.pi) if k > 0 else 0.0
    if T < SLOW_T_S and periods <= MAX_PERIODS_PER_SAMPLE:
        return None
    meant = f" did you mean {T * 1e-3:g} (ms given as s)?" if T >= SLOW_T_S else ""
    resonance = f", {periods:.3g} resonance periods of the plant per sample" if periods else ""
    return tag_warning("sampling-period", f"sampling: T = {T:g} s{resonance}; expected T below {SLOW_T_S:g} s and "
                       f"at most {MAX_PERIODS_PER_SAMPLE:g} resonance periods. hint: T is in seconds;"
                       f"{meant or ' sample faster'}")


def plan(design: Design, options: Options):
    """The kind's fixed-point plan for ``options`` (None for a float format)."""
    return options.kind.plan(design, options.request())


def generate(design: Design, options: Options) -> Generated:
    k, req = options.kind, options.request()
    p = k.plan(design, req)
    files = k.render(design, req, p, k.output(req, p))
    return Generated(design, options, p, files)


def emit(design: Design, options: Options) -> dict[str, str]:
    """All files of one controller: ``{filename: text}``."""
    return generate(design, options).files

"""The one options object: what to generate besides the design, validated once.

Shared by the CLI, the Python API, ``verify`` (rebuilt from a header's config line) and
``simulate``. Every default lives here; an option that does not apply (a fixed-point
option with a float format, an option the controller kind does not take) is refused with
the one-line error, never dropped.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, Mapping

from ..contract import check_prefix
from ..design.profiles import profile
from ..errors import DsmcError
from ..fixed.formats import FixedFormat, FloatFormat, parse_format
from ..fixed.quantise import fixed_options
from .base import Request
from .registry import KINDS, kind_of

DEFAULT_FORMAT = "q15"
DEFAULT_ROUNDING = "nearest"
BACKENDS = ("c", "verilog")
# option field -> the flag and the [output] key that set it
_FLAGS = {"acc_bits": ("--acc", "acc"), "rounding": ("--rounding", "rounding"),
          "grouping": ("--grouping", "grouping"), "target": ("--target", "target")}
_FIXED_ONLY = ("acc_bits", "rounding", "grouping")


@dataclass(frozen=True)
class Options:
    """``format`` may be given as text (q15, Q3.12, f32, ...); after construction it is a
    :class:`FloatFormat` or :class:`FixedFormat`, and ``prefix`` is resolved (default: the
    controller's name). None means "the default" for the others: the accumulator and the
    grouping that the plan picks for the format, rounding to nearest, no target. ``backend``: "c"
    (the default) or "verilog" (fixed point only: the plan's step as one Verilog module).
    ``accept_inaccurate``: write a design that ``Generated.plausibility`` would refuse."""

    format: FloatFormat | FixedFormat | str = DEFAULT_FORMAT
    controller: str = "dsmc"
    prefix: str | None = None
    acc_bits: int | None = None
    rounding: str | None = None
    grouping: str | None = None
    target: str | None = None
    backend: str = "c"
    # Write files whose per-step bound is a sizeable part of the output range (the CLI's
    # --accept-inaccurate); it changes nothing in them, so no config line records it.
    accept_inaccurate: bool = False
    # The sliding-mode controller's law: "paper" (Xu 2013, the default) or "zoh" (the same
    # structure designed on the exact ZOH model of the plant). Last, so that the positional
    # Options(format, controller, prefix, ...) of existing scripts keeps its meaning.
    law: str = "paper"

    def __post_init__(self) -> None:
        k = kind_of(self.controller, self.law)
        fmt = self.format
        if not isinstance(fmt, (FloatFormat, FixedFormat)):
            if not isinstance(fmt, str):
                raise DsmcError(f"--fixed: not a number format; got {fmt!r}; expected q15, q31, Qm.n, f32 or f64")
            fmt = parse_format(fmt)
        object.__setattr__(self, "format", fmt)
        default_prefix = k.default_prefix or k.name
        object.__setattr__(self, "prefix", check_prefix(default_prefix if self.prefix is None else self.prefix))
        with_ = f"--law {self.law}" if self.law != "paper" else f"--controller {k.name}"
        profile(self.target)  # an unknown name is refused here, before anything is planned
        given = {name: getattr(self, name) for name in _FLAGS if getattr(self, name) is not None}
        if not fmt.is_fixed:
            for name in _FIXED_ONLY:
                if name in given:
                    raise DsmcError(f"{_FLAGS[name][0]}: a fixed-point option; got it with --float {fmt.name}; "
                                    "expected --fixed FMT, or no such option")
        for name, value in given.items():
            if name not in k.takes:
                owners = " or ".join(o.name.upper() for o in KINDS.values() if name in o.takes)
                flag = _FLAGS[name][0]
                raise DsmcError(f"{flag}: a {owners} option; got {value!r} with {with_}; expected "
                                f"no {flag} ({k.refusal.get(name, 'not an option of this controller')})")
        if self.acc_bits is not None and (type(self.acc_bits) is not int):
            raise DsmcError(f"--acc: unsupported accumulator width; got {self.acc_bits!r}; expected 32 or 64")
        if fmt.is_fixed:
            fixed_options(fmt, self.acc_bits, self.rounding if self.rounding is not None else DEFAULT_ROUNDING)
        if type(self.accept_inaccurate) is not bool:
            raise DsmcError(f"accept_inaccurate: not a bool; got {self.accept_inaccurate!r}; expected True or False")
        if self.backend not in BACKENDS:
            raise DsmcError(f"--backend: unknown backend; got {self.backend!r}; expected one of {', '.join(BACKENDS)}")
        if self.backend not in k.backends:
            raise DsmcError(f"--backend: the {k.name.upper()} has no {self.backend} backend; got --backend "
                            f"{self.backend} with {with_}; expected one of {', '.join(k.backends)}")
        if self.backend == "verilog":
            if not fmt.is_fixed:
                raise DsmcError(f"--backend verilog: the HDL is the fixed-point step; got --float {fmt.name}; "
                                "expected --fixed FMT (q15, q31, Qm.n)")
            if self.target is not None:
                raise DsmcError(f"--target: chooses a processor for the C; got --target {self.target} with --backend "
                                "verilog; expected no --target (the module is the same for every FPGA)")
        if self.grouping is not None and self.grouping not in k.groupings:
            raise DsmcError(f"--grouping: unknown grouping; got {self.grouping!r}; expected one of "
                            f"{', '.join(k.groupings)}")

    @classmethod
    def from_output(cls, output: Mapping[str, Any], **override) -> "Options":
        """From an ``[output]`` section (a TOML file's, or a header's config line), with
        ``override`` (the CLI's flags, None = not given) taking precedence key by key."""
        values = {"format": output.get("format", DEFAULT_FORMAT), "controller": output.get("controller", "dsmc"),
                  "law": output.get("law", "paper"), "prefix": output.get("prefix"),
                  "backend": output.get("backend", "c")}
        values.update({name: output.get(key) for name, (_, key) in _FLAGS.items()})
        values.update({k: v for k, v in override.items() if v is not None})
        return cls(**values)

    def replace(self, **changes) -> "Options":
        """A copy with ``changes``; a prefix that was the old controller's default follows
        a change of controller (as it would have, given from the start)."""
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        if "controller" in changes and "prefix" not in changes and self.prefix == self.controller:
            values["prefix"] = None
        values.update(changes)
        return Options(**values)

    @property
    def kind(self):
        return kind_of(self.controller, self.law)

    def request(self) -> Request:
        """What a controller kind reads: the defaults resolved, the target as its profile."""
        return Request(fmt=self.format, prefix=self.prefix, acc_bits=self.acc_bits,
                       rounding=self.rounding if self.rounding is not None else DEFAULT_ROUNDING,
                       grouping=self.grouping, target=profile(self.target), backend=self.backend)

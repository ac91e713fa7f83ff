"""The integer twins over lanes: one int64 array element per independent run.

A proof runs the integer reference over some twenty runs (one per ``init`` of the vector
set) that do not depend on each other, so it can step them side by side: each state field
is an array with one element (a lane) per run, and each primitive call is one numpy
operation over all lanes. The values are the twins' own (``primitives.LANE_SPECS``: the
same ``value`` function, over arrays), and so are the preconditions, checked over the
whole recorded trace at the end (:meth:`Lanes.check`) rather than once per call:
the same integers, the same contracts, at a fraction of the cost.

Exactness. Every operand is checked to lie in its C type, and the widest is int64, so each
fits an int64 element; every result is in its C type by the contract. What remains is the
value's intermediates: for operands of at most 32 bits they stay below 2^63 (the largest
are int32 x int32 products, 2^62, and a uint32 shifted left, which is done in Python ints,
below), so int64 arithmetic is exact. Of the primitives with a 64-bit operand, those whose
value is a sum, product or selection of the operands, or a right shift of one, are exact in
int64 too wherever the contract holds (wrapping arithmetic is exact modulo 2^64, and the
result lies in int64; where the contract fails, :meth:`Lanes.check` fails); the others, the
left shift of a uint32 by up to 31 and the uint32-by-uint32 scale compute in Python ints
(numpy ``object``), element by element, and so are their preconditions evaluated.
``tests/test_lanes.py`` compares every primitive over lanes with its twin, and shows that an
operand outside its contract is caught.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from . import primitives as fp

# the twins with a 64-bit operand, the left shift of a uint32 and the uint32 by uint32 scale:
# their preconditions are evaluated in Python ints (a sum or product that passes int64 must be
# seen, not wrapped)
_PRE_IN_PYTHON_INTS = frozenset({name for name, spec in fp.LANE_SPECS.items() if 64 in spec.widths}
                                | {"dsmc_ob_add_shl_u32", "dsmc_clamp_ushr_nearest_scale_add_u32"})
# ... and of those, the twins whose value is exact in int64 arithmetic whenever the contract
# holds: sums, products and selections of the operands (int64 arithmetic wraps modulo 2^64,
# and a result inside int64 is the same modulo 2^64, so the wrapped intermediates of a clamp
# cancel), and right shifts of an operand (the nearest rounding adds the bit below, never the
# half). Where the contract does not hold the value may be wrong, and check() says so.
_EXACT_IN_INT64 = frozenset({"dsmc_add_i64", "dsmc_mul_fit_i64_i32", "dsmc_clamp_i64", "dsmc_sat_i32"}
                            | {f"dsmc_shr_{r}_{tail}" for r in ("floor", "nearest")
                               for tail in ("i64", "sat_i32", "sat_i16_i64", "sat_i8_i64")})
# the rest compute their values in Python ints (the module docstring)
_IN_PYTHON_INTS = _PRE_IN_PYTHON_INTS - _EXACT_IN_INT64


def _clamp_lanes(v, lo, hi):
    return np.minimum(np.maximum(v, lo), hi)


# every clamp over lanes (the clamps' and the saturations' values) by numpy's ufuncs
fp.clamp_array = _clamp_lanes


class PreconditionError(AssertionError):
    """A primitive was called over lanes with an operand outside its contract (a bug of the
    plan or the reference, never of the user's input: the range proof rules it out)."""


class Lanes:
    """The namespace of the twins over lanes: ``Lanes().dsmc_add_i32(a, b)`` is
    ``fp.dsmc_add_i32`` element by element, for int64 arrays (any argument may be a plain
    int, such as a constant or a shift count). Every call is recorded; :meth:`check`
    checks every recorded operand against its twin's precondition at once."""

    def __init__(self):
        self._calls: dict[tuple, list[tuple[np.ndarray, ...]]] = defaultdict(list)
        self._checked = 0

    # the reference's own helpers, beside the primitives (primitives.ints / select)
    @staticmethod
    def ints(v) -> np.ndarray:
        """Input words as lanes: any integers, as int64 (a float is refused, not rounded)."""
        a = np.asarray(v)
        if a.dtype.kind not in "iu":
            raise TypeError(f"lanes take integer words; got dtype {a.dtype}")
        return a.astype(np.int64)

    select = staticmethod(fp.select)

    def __getattr__(self, name: str):
        if name not in fp.LANE_SPECS:
            raise AttributeError(name)
        value, calls = fp.LANE_SPECS[name].value, self._calls
        python_ints = name in _IN_PYTHON_INTS

        ndarray = np.ndarray

        def lane(*args):  # one pass over the arguments: a proof makes some 10^5 calls
            arrays, consts = [], [name]
            for a in args:
                if a.__class__ is ndarray:
                    arrays.append(a)
                    consts.append(None)
                else:
                    consts.append(a)
            if not arrays:  # constants only: the scalar twin, which asserts as it goes
                return getattr(fp, name)(*args)
            calls[tuple(consts)].append(arrays)
            if python_ints:
                got = value(*(a.astype(object) if isinstance(a, np.ndarray) else a for a in args))
                return np.asarray(got).astype(np.int64)
            return value(*args)

        lane.__name__ = name
        self.__dict__[name] = lane  # found without __getattr__ from now on
        return lane

    def check(self) -> int:
        """Check every operand of every call recorded since the last check against the twin's
        precondition (its operand ranges, its shift count, and ``pre``); raise
        :class:`PreconditionError` naming the first violation. Returns how many operand
        values were checked in all."""
        for (name, *consts), rows in self._calls.items():
            spec = fp.LANE_SPECS[name]
            stacked = iter([np.concatenate(col).reshape(len(rows), -1) for col in zip(*rows)])  # (calls, lanes)
            args = [next(stacked) if c is None else c for c in consts]
            data, n = (args[:-1], args[-1]) if spec.shift else (args, None)
            if spec.shift and not (type(n) is int and spec.shift[0] <= n <= spec.shift[1]):
                raise PreconditionError(f"{name}: shift count {n!r} outside {list(spec.shift)}")
            for i, (w, v) in enumerate(zip(spec.widths, data)):
                if isinstance(v, np.ndarray):
                    ok = fp.within(w, v)
                    self._checked += v.size
                else:
                    ok = type(v) is int and fp.within(w, v)
                self._fail_unless(ok, name, f"operand {i} outside int{w}" if isinstance(w, int) else
                                  f"operand {i} outside uint{w[1:]}", args)
            if spec.pre is not None:
                objs = [a.astype(object) if isinstance(a, np.ndarray) and name in _PRE_IN_PYTHON_INTS else a
                        for a in args]
                self._fail_unless(spec.pre(*objs), name, "precondition", args)
        self._calls.clear()
        return self._checked

    @staticmethod
    def _fail_unless(ok, name: str, what: str, args) -> None:
        ok = np.asarray(ok, dtype=bool)
        if ok.all():
            return
        where = np.argwhere(~ok)[0] if ok.ndim else ()
        got = [a[tuple(where)] if isinstance(a, np.ndarray) else a for a in args]
        at = f" at call {where[0]}, lane {where[1]}" if len(where) == 2 else ""
        raise PreconditionError(f"{name}: {what}{at}; operands {got}")

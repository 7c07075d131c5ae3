"""Per-connection value transforms: what happens to a value between an output and an input.

A connection without a transform copies the value (the fast path: no extra op in the program).
A transform is one of two plain, hashable values that both executors (``kernel.c`` and the
Python loop in ``program.py``) apply with the same IEEE operations, so they agree bit for bit:

* ``Linear(factor, offset)``: Real -> Real, ``y = x * factor + offset`` (one multiply, one add,
  never fused). Unit conversions (``units.py``) and SSP ``LinearTransformation`` compose into one.
* ``Mapping(pairs)``: Integer -> Integer or Boolean -> Boolean, a lookup table (SSP
  ``IntegerMappingTransformation``/``BooleanMappingTransformation``/
  ``EnumerationMappingTransformation``). A value without an entry stops the run with a failure
  naming the connection and the value: passing it through unchanged would be a silent guess.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Linear:
    factor: float = 1.0
    offset: float = 0.0

    def apply(self, x):
        return x * self.factor + self.offset

    def then(self, other: "Linear") -> "Linear":
        """``other(self(x))`` as one Linear."""
        return Linear(self.factor * other.factor, self.offset * other.factor + other.offset)

    @property
    def identity(self):
        return self.factor == 1.0 and self.offset == 0.0

    def __str__(self):
        return f"y = x * {self.factor!r} + {self.offset!r}"


@dataclass(frozen=True)
class Mapping:
    pairs: tuple  # ((source value, target value), ...) as floats (0.0/1.0 for Boolean)

    def apply(self, x):
        for a, b in self.pairs:
            if x == a:
                return b
        raise UnmappedValue(x)

    def __str__(self):
        return "map " + ", ".join(f"{_num(a)} -> {_num(b)}" for a, b in self.pairs)


class UnmappedValue(ValueError):
    """A value that a Mapping has no entry for."""

    def __init__(self, x):
        super().__init__(f"value {_num(x)} has no map entry")
        self.value = x


def _num(x):
    return repr(int(x)) if float(x).is_integer() else repr(x)


def compose(first, second):
    """``second(first(x))``; None means identity. Only Linear composes with Linear."""
    if first is None:
        return second
    if second is None:
        return first
    if isinstance(first, Linear) and isinstance(second, Linear):
        return first.then(second)
    raise ValueError(f"cannot combine transforms ({first}) and ({second})")

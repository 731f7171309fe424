"""Numbers a user types, checked where they enter: argparse types with a range.

``number(lo, hi)`` and ``integer(lo, hi)`` return argparse types that refuse text that is
not a number, NaN, infinity and values outside the range with a message naming the
range; argparse prints it as "argument --duration: …" and exits 2, without a traceback.
Each type keeps its range (``.lo``, ``.hi``, ``.open_lo``) so a test can check every
numeric option of the CLI against it. ``baud_rate`` accepts only rates of the control
table's list."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Iterable


class NumberType:
    """An argparse type: a finite number in lo..hi (lo excluded when open_lo)."""

    def __init__(
        self,
        lo: float | None = None,
        hi: float | None = None,
        *,
        open_lo: bool = False,
        integer: bool = False,
        what: str = "",
    ):
        self.lo, self.hi, self.open_lo, self.integer, self.what = lo, hi, open_lo, integer, what
        self.__name__ = "integer" if integer else "number"  # argparse names the type so

    def range_words(self) -> str:
        lo, hi = self.lo, self.hi
        if lo is not None and hi is not None:
            return f"{'more than ' if self.open_lo else ''}{lo:g}..{hi:g}{self.what}"
        if lo is not None:
            return f"{'> ' if self.open_lo else '≥ '}{lo:g}{self.what}"
        if hi is not None:
            return f"≤ {hi:g}{self.what}"
        return "a finite number"

    def accepts(self, v: float) -> bool:
        if not math.isfinite(v):
            return False
        if self.lo is not None and (v <= self.lo if self.open_lo else v < self.lo):
            return False
        return self.hi is None or v <= self.hi

    def __call__(self, text: str):
        try:
            v = int(text) if self.integer else float(text)
        except (TypeError, ValueError):
            kind = "a whole number" if self.integer else "a number"
            raise argparse.ArgumentTypeError(
                f"{text!r} is not {kind} (expected {self.range_words()})"
            ) from None
        if not self.accepts(v):
            problem = "is not a finite number" if not math.isfinite(v) else "is out of range"
            raise argparse.ArgumentTypeError(f"{text} {problem}: expected {self.range_words()}")
        return v


def number(lo=None, hi=None, *, open_lo: bool = False, what: str = "") -> NumberType:
    return NumberType(lo, hi, open_lo=open_lo, what=what)


def integer(lo=None, hi=None, *, what: str = "") -> NumberType:
    return NumberType(lo, hi, integer=True, what=what)


def seconds(hi: float = 1e7) -> NumberType:
    """A positive duration (no more than about four months)."""
    return NumberType(0.0, hi, open_lo=True, what=" seconds")


class ChoiceOfNumbers:
    """An argparse type: one of a list of whole numbers (baud rates)."""

    def __init__(self, choices: Iterable[int], what: str):
        self.choices = tuple(choices)
        self.what = what
        self.__name__ = what

    def accepts(self, v) -> bool:
        return v in self.choices

    def __call__(self, text: str) -> int:
        try:
            v = int(text)
        except (TypeError, ValueError):
            v = None
        if v not in self.choices:
            raise argparse.ArgumentTypeError(
                f"{text} is not a {self.what}; use one of "
                + ", ".join(str(c) for c in self.choices)
            )
        return v


def baud_rate() -> Callable[[str], int]:
    """A rate some DYNAMIXEL model's Baud Rate item selects (the control table's list)."""
    from twin.hardware.dxl.control_table import BAUD_RATES

    return ChoiceOfNumbers(BAUD_RATES, "DYNAMIXEL baud rate")


__all__ = ["ChoiceOfNumbers", "NumberType", "baud_rate", "integer", "number", "seconds"]

"""How a joint value is shown to a person: revolute joints in degrees, prismatic ones in
millimetres; code keeps radians and metres.

kind is a joint's type (JointType) or a track's value kind (ValueKind): a prismatic
joint or a position value is a length, anything else an angle."""

from __future__ import annotations

import math

import numpy as np

from twin.animation.clip import ValueKind
from twin.animation.skeleton import JointType

MM_PER_M = 1000.0
_LENGTHS = (JointType.PRISMATIC, ValueKind.POSITION)


def is_length(kind: str | None) -> bool:
    """Whether values of this kind are lengths (metres in code, millimetres shown)."""
    return kind in _LENGTHS


def display_unit(kind: str | None) -> str:
    """The unit a person reads: "mm" for a length, "°" for an angle."""
    return "mm" if is_length(kind) else "°"


def to_display(value, kind: str | None):
    """radians → degrees or metres → millimetres; a float or an array, as given."""
    if is_length(kind):
        return value * MM_PER_M
    if isinstance(value, np.ndarray):
        return np.degrees(value)
    return math.degrees(value)


def from_display(value: float, kind: str | None) -> float:
    """degrees → radians or millimetres → metres: what a person typed, in code's units."""
    return value * 1e-3 if is_length(kind) else math.radians(value)


def format_value(value: float, kind: str | None, spec: str, length_spec: str | None = None) -> str:
    """value in its display unit: "+12.34°" or "+5.00 mm" for spec "+.2f" (length_spec,
    where given, formats lengths instead)."""
    shown = to_display(value, kind)
    if is_length(kind):
        return f"{shown:{spec if length_spec is None else length_spec}} mm"
    return f"{shown:{spec}}°"


__all__ = ["MM_PER_M", "display_unit", "format_value", "from_display", "is_length", "to_display"]

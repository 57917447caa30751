"""How distances are printed: one convention for tables, warnings, logs and figures.

A via point's distances are in the unit of its space: the output of its ``map`` (metres
for :meth:`Kinematics.position <torch_rwpo.kinematics.Kinematics.position>`, which says so
with a ``unit`` attribute), or the trajectory's own unit (joint space: rad for revolute
joints, give ``ViaPoint(..., unit="rad")``). What is printed is in the unit of the task:
task-space metres are shown in millimetres, every other unit as it is; a distance whose
unit is unknown (None) is printed as a bare number.

Examples
--------
>>> format_distance(0.0121, "m")
'12.1 mm'
>>> format_distance(0.0121, "rad")
'0.0121 rad'
>>> format_distance(0.0121, None)
'0.0121'
>>> format_distance(3.7, "m")
'3700 mm'
>>> display_unit("m")
('mm', 1000.0)
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["DISPLAY", "display_unit", "format_distance", "unit_of", "units_of"]

#: The unit a distance is shown in, and the factor from its own unit.
DISPLAY = {"m": ("mm", 1e3)}


def display_unit(unit: str | None) -> tuple[str, float]:
    """The unit that distances in ``unit`` are shown in, and the factor to it: ``("mm",
    1000.0)`` for metres, ``(unit, 1.0)`` for any other unit, ``("", 1.0)`` for None."""
    if unit is None:
        return "", 1.0
    return DISPLAY.get(unit, (unit, 1.0))


def format_distance(value: float, unit: str | None, *, digits: int = 3) -> str:
    """``value`` (in ``unit``) in its display unit (:func:`display_unit`), with ``digits``
    significant digits (whole numbers from ``10**digits`` on, never an exponent there)
    and the unit after it."""
    shown, factor = display_unit(unit)
    value = float(value) * factor
    text = f"{value:.0f}" if abs(value) >= 10**digits else f"{value:.{digits}g}"
    return f"{text} {shown}" if shown else text


def unit_of(objective) -> str | None:
    """The unit of an objective's distances: its ``unit`` attribute (None without)."""
    unit = getattr(objective, "unit", None)
    return unit if isinstance(unit, str) and unit else None


def units_of(objectives: Sequence) -> list[str | None]:
    """:func:`unit_of` of each objective."""
    return [unit_of(o) for o in objectives]

"""The geometry of the bar through the window: whether the bar fits."""

import math

from torch_rwpo.tasks.bar_window import (
    Bar,
    Window,
    feasibility,
)


def test_feasibility_closed_form():
    window, bar = Window(0.0, 1.0, 0.15, 0.5), Bar(0.4, 0.03)
    f = feasibility(window, bar)
    # the best roll balances both side clearances: L (sin - cos) = h - w
    assert f.feasible and f.reason == "feasible"
    assert math.isclose(0.4 * (math.sin(f.roll) - math.cos(f.roll)), 0.35, rel_tol=1e-12)
    side_y = (0.15 - 0.03 - 0.4 * math.cos(f.roll)) / 2
    side_z = (0.5 - 0.03 - 0.4 * math.sin(f.roll)) / 2
    assert math.isclose(side_y, side_z, rel_tol=1e-12) and math.isclose(f.margin, side_y)
    # carried level (no turning) the 0.4 m bar cannot pass a 0.15 m wide window
    stiff = feasibility(window, bar, can_turn=False)
    assert not stiff.feasible and stiff.roll == 0.0
    assert stiff.reason.startswith("infeasible") and "without turning" in stiff.reason
    assert math.isclose(stiff.margin, (0.15 - 0.03 - 0.4) / 2)
    # a short bar passes without turning; a bar thicker than the window never does
    assert feasibility(window, Bar(0.1, 0.03), can_turn=False).feasible
    assert not feasibility(window, Bar(0.4, 0.2)).feasible
    # too long even on the diagonal of a square window
    assert feasibility(Window(0, 1, 0.4, 0.4), Bar(0.5, 0.02)).feasible
    assert not feasibility(Window(0, 1, 0.4, 0.4), Bar(0.56, 0.02)).feasible

"""Bar-window tasks: bad tasks, and the demonstrations."""

import pytest
import torch

from torch_rwpo.tasks.bar_window import (
    Bar,
    BarWindowTask,
    Wall,
    Window,
    bar_demos,
    check_bar_trajectories,
    random_windows,
    two_stage,
    wall_boxes,
)


def test_window_outside_the_wall_and_other_bad_tasks():
    with pytest.raises(ValueError, match="outside the wall"):
        BarWindowTask(Window(0.75, 1.0))  # y up to 0.825 > 0.8
    with pytest.raises(ValueError, match="outside the wall"):
        BarWindowTask(Window(0.0, 1.7))
    with pytest.raises(ValueError, match="outside the wall"):
        wall_boxes(Wall(), Window(0.0, 0.3))
    with pytest.raises(ValueError, match="approach must exceed"):
        BarWindowTask(Window(0.0, 1.0), approach=0.03)
    with pytest.raises(ValueError, match="start must lie before the wall"):
        BarWindowTask(Window(0.0, 1.0), start=(0.6, 0.0, 1.0))
    with pytest.raises(ValueError, match="window width"):
        Window(0.0, 1.0, width=0.0)
    with pytest.raises(ValueError, match="bar length"):
        Bar(length=-1.0)
    with pytest.raises(ValueError, match="y_range"):
        Wall(y_range=(1.0, -1.0))
    with pytest.raises(ValueError, match=r"\(T_i, 6\)"):
        two_stage(BarWindowTask(Window(0.0, 1.0)), [torch.zeros(10, 3)] * 2)
    with pytest.raises(ValueError, match=r"\(\.\.\., T, 6\)"):
        check_bar_trajectories(torch.zeros(10, 3), BarWindowTask(Window(0.0, 1.0)))


def test_demos_explore_the_window_range():
    g = torch.Generator().manual_seed(3)
    demos = bar_demos(n=12, generator=g)
    assert len(demos) == 12 and all(d.shape[-1] == 6 and 90 <= d.shape[0] <= 110
                                    for d in demos)
    assert all(float(d[:, 3:].norm(dim=-1).max()) < 1.0 for d in demos)
    crossing = torch.stack([d[(d[:, 0] - 0.5).abs().argmin(), 1:3] for d in demos])
    assert float(crossing[:, 0].std()) > 0.1 and float(crossing[:, 1].std()) > 0.1
    again = bar_demos(n=12, generator=torch.Generator().manual_seed(3))
    assert all(torch.equal(a, b) for a, b in zip(demos, again, strict=True))
    windows = random_windows(5, generator=g)
    assert len(windows) == 5 and all(abs(w.y) <= 0.3 for w in windows)

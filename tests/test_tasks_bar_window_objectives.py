"""The window passage objective."""

import math

import torch

from torch_rwpo.tasks.bar_window import (
    WindowPassage,
)


def test_window_passage_closed_form(bar_task, straight_bar):
    passage = WindowPassage(bar_task)
    assert float(passage(straight_bar(bar_task, bar_task.turned))) < 1e-12
    # 3 cm off the window's axis along the whole zone: 0.03
    off = straight_bar(bar_task, bar_task.turned, z=bar_task.window.z + 0.03)
    assert math.isclose(float(passage(off)), 0.03, rel_tol=1e-9)
    assert passage(torch.stack([off, off])).shape == (2,)

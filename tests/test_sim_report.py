"""Execution reports as a table."""

import numpy as np
import pytest

from torch_rwpo.kinematics import IIWA14_HOME
from torch_rwpo.sim import (
    execute,
    format_reports,
)

HOME = np.array(IIWA14_HOME)


def test_format_reports_rows_and_names(blend):
    reports = execute(np.stack([blend(HOME, HOME + 0.2, n=10)] * 2), duration=1.0,
                      via_points=[[0.5, 0.0, 0.5]])
    table = format_reports(reports, ["a", "b"])
    lines = table.splitlines()
    assert "via point 1 (mm)" in lines[0] and "EE rms (mm)" in lines[0]
    assert lines[2].startswith("a ") and lines[3].startswith("b ") and len(lines) == 4
    # the via point's cell: the executed end-effector path's closest approach to it, in mm
    closest = 1e3 * np.linalg.norm(reports[0].ee_path - [0.5, 0.0, 0.5], axis=-1).min()
    assert lines[2].split()[2] == lines[3].split()[2] == f"{closest:.4g}", (lines, closest)
    with pytest.raises(ValueError, match="names"):
        format_reports(reports, ["a"])

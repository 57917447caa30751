"""The MuJoCo model of the iiwa: its kinematics are Kinematics', its limits the URDF's."""

from pathlib import Path

import numpy as np
import pytest
import torch

from torch_rwpo.kinematics import Kinematics
from torch_rwpo.sim import (
    PREFIX,
    load_model,
)


def test_mujoco_end_effector_is_kinematics_position(iiwa_kin64, generator):
    import mujoco

    sim = load_model("table")
    assert sim.joint_names == tuple(iiwa_kin64.joint_names)
    np.testing.assert_array_equal(sim.lower, iiwa_kin64.lower.numpy())
    np.testing.assert_array_equal(sim.upper, iiwa_kin64.upper.numpy())
    lo, hi = iiwa_kin64.joint_limits
    q = lo + (hi - lo) * torch.rand(500, 7, generator=generator, dtype=torch.float64)
    data = mujoco.MjData(sim.model)
    site = sim.model.site(PREFIX + "ee").id
    ee = []
    for qi in q.numpy():
        data.qpos[sim.qpos_adr] = qi
        mujoco.mj_kinematics(sim.model, data)
        ee.append(data.site_xpos[site].copy())
    # both from the file's float64 offsets (torch_rwpo.kinematics.offsets): float64
    # round-off, measured up to 6.7e-16 m, the tolerance of docs/guarantees.md's test robots
    np.testing.assert_allclose(np.array(ee), iiwa_kin64.position(q).numpy(), rtol=0,
                               atol=1e-14)


def test_model_takes_torque_limits_from_the_urdf():
    sim = load_model("empty")
    m = sim.model
    np.testing.assert_array_equal(sim.effort_limit, [320, 320, 176, 176, 110, 40, 40])
    np.testing.assert_array_equal(m.jnt_actfrcrange, np.stack([-sim.effort_limit,
                                                               sim.effort_limit], 1))
    assert m.jnt_actfrclimited.all() and m.jnt_actgravcomp.all()
    np.testing.assert_array_equal(m.body_gravcomp[list(sim.link_of_body)], 1.0)
    np.testing.assert_array_equal(m.actuator_forcerange, 0.0)  # the joints clamp the sum
    assert (sim.kp > 0).all() and (sim.kv > 0).all()


def test_geoms_fitted_to_absent_meshes_are_warned_about_once():
    """Menagerie's PiPER as it ships (no mesh files): loading it warns that geoms fitted to
    them were left out; the check's own float64 reference load of the same file does not
    warn again (its notes name the missing files)."""
    import warnings

    from torch_rwpo.kinematics.mjcf import MissingMeshWarning

    path = Path(__file__).parent / "data" / "robots" / "menagerie" / "agilex_piper" / "piper.xml"
    with pytest.warns(MissingMeshWarning, match="7 geoms fitted to mesh files"):
        kin = Kinematics.from_file(path, "link6")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sim = load_model("empty", kin)
    assert not [w for w in caught if issubclass(w.category, MissingMeshWarning)]
    assert any("mesh files not found" in note for note in sim.notes)

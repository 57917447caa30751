"""The test robots of tests/data/robots/, each loaded as it ships, end to end.

A Panda-like 7-DoF arm (mimic fingers), a UR5e-like and an xArm-like 6-DoF arm (ROS 2 and
ROS 1 extensions, package:// and relative meshes), a Gen3-like 7-DoF MJCF arm. For each:
forward kinematics against two independent references in float64 - MuJoCo's
(``mj_kinematics`` on the same file) to 1e-14 (m and quaternion components), and
pytorch-kinematics' own parser (on the links and joints of the file: its parser cannot
read the xArm's transmissions), which keeps the offsets in float32, to 5e-7 m; a task-space
run (IK conditioning + RWPO, the iiwa recipe) through 3 via points inside its workspace
reaching each within 2 mm; and the MuJoCo check of that run.
"""

import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pytest
import pytorch_kinematics as pk
import torch
from mujoco_reference import mujoco_poses  # tests/: the independent reference

from torch_rwpo import Kinematics, ProMP
from torch_rwpo.sim import execute, format_reports
from torch_rwpo.tasks.iiwa import IIWA_COV_FLOOR, iiwa_ik_rwpo
from torch_rwpo.tasks.workspace import workspace_scenario

DATA = Path(__file__).parent / "data" / "robots"
ROBOTS = {  # name: (file, end link, joints)
    "panda": ("panda_like.urdf", "panda_hand_tcp", 7),
    "ur5e": ("ur5e_like.urdf", "tool0", 6),
    "xarm": ("xarm_like/xarm_like.urdf", "link_eef", 6),
    "gen3": ("gen3_like.xml", "pinch", 7),
}


def pk_reference(path: Path, end: str) -> pk.SerialChain:
    """pytorch-kinematics' chain, built by its own parser from the file (for URDF, its
    links and joints only; for MJCF, without the mesh that is not there; its MJCF builder
    needs the joint-type table that Kinematics.from_mjcf, called before, re-keys for
    MuJoCo 4: see torch_rwpo.kinematics.mjcf)."""
    root = ET.parse(path).getroot()
    if root.tag == "robot":
        for elem in list(root):
            if elem.tag not in ("link", "joint"):
                root.remove(elem)
        return pk.build_serial_chain_from_urdf(ET.tostring(root), end).to(dtype=torch.float64)
    _drop_meshes(root)
    return pk.build_serial_chain_from_mjcf(ET.tostring(root, encoding="unicode"),
                                           end).to(dtype=torch.float64)


def _drop_meshes(root: ET.Element) -> None:
    for parent in root.iter():
        for child in list(parent):
            if child.tag == "mesh" or (child.tag == "geom" and child.get("type") == "mesh"):
                parent.remove(child)


def mujoco_reference(path: Path, end: str, joints, q: np.ndarray):
    """MuJoCo's end-link position and quaternion for each row of ``q``."""
    root = ET.parse(path).getroot()
    if root.tag == "robot":
        for elem in list(root):
            if elem.tag not in ("link", "joint"):
                root.remove(elem)
        for link in root.iter("link"):
            for part in list(link):
                if part.tag in ("visual", "collision"):
                    link.remove(part)
        ET.SubElement(ET.SubElement(root, "mujoco"), "compiler", fusestatic="false")
    else:
        _drop_meshes(root)
    model = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))
    return mujoco_poses(model, end, None, joints, q)


@pytest.mark.parametrize("name", ROBOTS)
def test_forward_kinematics_agree_with_pytorch_kinematics_and_mujoco(name, generator, capfd):
    file, end, n = ROBOTS[name]
    path = DATA / file
    capfd.readouterr()
    kin = Kinematics.from_file(path, end, dtype=torch.float64)
    assert capfd.readouterr() == ("", "")  # no parser chatter
    assert kin.n_joints == n and kin.source.path == path.resolve()
    lower, upper = (torch.where(x.isfinite(), x, s * torch.pi)
                    for x, s in zip(kin.joint_limits, (-1, 1), strict=True))
    q = lower + (upper - lower) * torch.rand(200, n, generator=generator, dtype=torch.float64)
    position, quaternion = kin.pose(q)

    chain = pk_reference(path, end)
    assert chain.get_joint_parameter_names() == kin.joint_names
    expected = chain.forward_kinematics(q).get_matrix()
    # pk's parser keeps the offsets in float32: measured 2.0e-8 to 8.5e-8 m
    np.testing.assert_allclose(position.numpy(), expected[:, :3, 3].numpy(), rtol=0, atol=5e-7)

    pos, quat = mujoco_reference(path, end, kin.joint_names, q.numpy())
    # float64 round-off: measured 3.3e-16 to 6.7e-16 m, 6.1e-16 to 7.8e-16 in the quaternions
    np.testing.assert_allclose(position.numpy(), pos, rtol=0, atol=1e-14)
    np.testing.assert_allclose(quaternion.numpy(), quat, rtol=0, atol=1e-14)
    print(f"\n{name}: FK vs pk {float((position - expected[:, :3, 3]).abs().max()):.1e} m, "
          f"vs MuJoCo {np.abs(position.numpy() - pos).max():.1e} m, quaternion "
          f"{np.abs(quaternion.numpy() - quat).max():.1e}")


@pytest.mark.outcome
@pytest.mark.parametrize("name", ROBOTS)
def test_task_space_run_reaches_its_via_points_and_executes_in_mujoco(name):
    file, end, n = ROBOTS[name]
    kin = Kinematics.from_file(DATA / file, end, compile_mode="never")
    scenario = workspace_scenario(kin, seed=0)
    promp = ProMP(n, 3 * n, cov_floor=IIWA_COV_FLOOR).fit(scenario.demos)
    result, _ = iiwa_ik_rwpo(kin, scenario, promp=promp, iterations=100, samples=128, seed=0)
    distance = result.report.distance
    print(f"\n{name}: via point distances {[round(1e3 * d, 3) for d in distance.tolist()]} mm")
    assert bool((distance < 2e-3).all() and result.report.reached.all()), distance

    trajectories = torch.cat([result.promp.mean_trajectory(100)[None],
                              result.promp.sample(2, 100, generator=torch.Generator()
                                                  .manual_seed(0))])
    reports = execute(trajectories, duration=5.0, scene="empty", robot=kin,
                      via_points=scenario.objectives())
    table = format_reports(reports, ["mean", "sample 1", "sample 2"])
    print(table)
    mean = reports[0]
    assert mean.passed, mean.failures
    # executed, the via points lie up to the tracking error off the planned ones (measured,
    # default / AVX2: gen3's second 3.5 / 2.6 mm, where its end effector lags by up to
    # 7 mm; the other robots' below 0.9 mm)
    assert all(r.stable for r in reports) and (mean.via_distances < 7e-3).all()
    assert mean.robot == kin.source and mean.ee_path.shape == (2501, 3)
    assert "mean" in table and "True" in table

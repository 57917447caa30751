"""The robot's collision model from its file: capsules that contain the file's primitives
and meshes, posed as MuJoCo poses the geoms; missing meshes warned about; self pairs."""

import warnings
from pathlib import Path

import numpy as np
import pytest
import torch
from mujoco_reference import mujoco_model
from optional_deps import require

from torch_rwpo import Kinematics
from torch_rwpo.collision.model import RobotCollision, bounding_capsule
from torch_rwpo.kinematics.mjcf import MissingMeshWarning

DATA = Path(__file__).parent / "data" / "robots"


def _segment_distance(p, a, b):
    """Distance of points ``p`` (V, 3) to the segment a-b (NumPy, the reference)."""
    d = b - a
    t = np.clip(((p - a) @ d) / max(d @ d, 1e-300), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * d), axis=1)


@pytest.fixture(scope="module")
def iiwa():
    kin = Kinematics.iiwa14(dtype=torch.float64)
    return kin, RobotCollision.from_kinematics(kin, generator=torch.Generator().manual_seed(0))


def test_iiwa_capsules_contain_the_urdf_primitives(iiwa):
    import xml.etree.ElementTree as ET

    _, model = iiwa
    root = ET.parse(Path(Kinematics.iiwa14().source.path)).getroot()
    rng = np.random.default_rng(0)
    count = 0
    for link in root.iter("link"):
        cols = link.findall("collision")
        prims = [p for p in model.primitives if p.link == link.get("name")]
        assert len(prims) == len(cols)
        for col, prim in zip(cols, prims, strict=True):
            xyz = np.array([float(x) for x in col.find("origin").get("xyz").split()])
            shape = col.find("geometry")[0]
            r = float(shape.get("radius"))
            # points on the surface of the file's sphere or cylinder (axis z)
            u = rng.normal(size=(500, 3))
            u /= np.linalg.norm(u, axis=1, keepdims=True)
            if shape.tag == "sphere":
                pts = xyz + r * u
            else:
                h = float(shape.get("length")) / 2
                ang = rng.uniform(0, 2 * np.pi, 500)
                rad = np.sqrt(rng.uniform(0, 1, 500)) * r
                z = rng.uniform(-h, h, 500)
                ends = rng.integers(0, 2, 500) * 2 - 1.0
                side = np.stack([r * np.cos(ang), r * np.sin(ang), z], 1)
                cap = np.stack([rad * np.cos(ang), rad * np.sin(ang), ends * h], 1)
                pts = xyz + np.concatenate([side, cap, [[r, 0, h], [0, -r, -h]]])
            dist = _segment_distance(pts, np.array(prim.a), np.array(prim.b))
            assert dist.max() <= prim.radius + 1e-12  # contained
            assert dist.max() >= prim.radius - 1e-3  # and touching: the radius is r
            count += 1
    assert count == len(model.primitives) == 14


def test_mesh_capsules_contain_every_vertex_and_missing_meshes_are_named():
    with pytest.warns(MissingMeshWarning, match="link4.stl.*link5.stl.*link6.stl"):
        kin = Kinematics.from_file(DATA / "xarm_like" / "xarm_like.urdf", "link_eef",
                                   dtype=torch.float64)
        model = RobotCollision.from_kinematics(kin, samples=50)
    assert [p.link for p in model.primitives] == ["link_base", "link1", "link2", "link3"]
    for prim, name in zip(model.primitives, ["base", "link1", "link2", "link3"], strict=True):
        rows = [line.split()[1:4] for line in
                (DATA / "xarm_like" / "meshes" / f"{name}.obj").read_text().splitlines()
                if line.startswith("v ")]
        v = np.array(rows, dtype=float)  # the links' collision origins are the identity
        dist = _segment_distance(v, np.array(prim.a), np.array(prim.b))
        assert dist.max() <= prim.radius + 1e-9
        assert dist.max() >= prim.radius - 1e-9  # the radius is the farthest vertex's
    # a sphere where that is smaller than any capsule
    pts = np.random.default_rng(1).normal(size=(400, 3))
    a, b, r = bounding_capsule(pts / np.linalg.norm(pts, axis=1, keepdims=True))
    assert np.allclose(a, b) and r <= 1.02  # the bounding box's centre


def test_mjcf_capsules_are_posed_as_mujoco_poses_its_geoms(generator):
    mujoco = require("mujoco", "sim")
    path = DATA / "gen3_like.xml"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MissingMeshWarning)
        kin = Kinematics.from_file(path, "pinch", dtype=torch.float64)
        model = RobotCollision.from_kinematics(kin, samples=50)
    # within the limits, continuous joints within +-pi (an infinite limit would make q NaN)
    lo = torch.where(kin.lower.isfinite(), kin.lower, -torch.pi)
    hi = torch.where(kin.upper.isfinite(), kin.upper, torch.pi)
    q = lo + (hi - lo) * torch.rand(10, 7, generator=generator, dtype=torch.float64)
    a, b = model.capsules(q.T)
    ref = mujoco_model(path)
    data = mujoco.MjData(ref)
    adr = [ref.jnt_qposadr[ref.joint(j).id] for j in kin.joint_names]
    caps = [g for g in range(ref.ngeom) if ref.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE
            and ref.body(ref.geom_bodyid[g]).name in model.links]
    assert len(caps) == len(model.primitives)
    for m in range(10):
        data.qpos[:] = ref.qpos0
        data.qpos[adr] = q[m].numpy()
        mujoco.mj_kinematics(ref, data)
        for p, g in enumerate(caps):
            centre, axis = data.geom_xpos[g], data.geom_xmat[g].reshape(3, 3)[:, 2]
            half = ref.geom_size[g, 1]
            ends = np.array([centre - half * axis, centre + half * axis])
            ours = np.array([a[m, p].numpy(), b[m, p].numpy()])  # either way round
            assert min(np.abs(ours - ends).max(), np.abs(ours - ends[::-1]).max()) <= 1e-12
            assert model.radius[p] == ref.geom_size[g, 0]


def test_self_pairs_exclude_adjacent_links_and_can_be_overridden(iiwa):
    kin, model = iiwa
    names = list(model.frames.names)
    assert model.self_pairs  # some pairs can collide
    for i, j in model.self_pairs:
        assert names.index(j) - names.index(i) > 1  # never adjacent
    # every computed pair collides in some configuration and not in all of them: found
    # again with other samples
    q = kin.lower + (kin.upper - kin.lower) * torch.rand(
        4000, 7, generator=torch.Generator().manual_seed(5), dtype=torch.float64)
    d = model.self_distances(*model.capsules(q.T))
    assert d.shape == (4000, len(model.pair_index))
    for i, j in model.self_pairs:
        cols = [k for k, (x, y) in enumerate(model.pair_index.tolist())
                if {model.links[x], model.links[y]} == {i, j}]
        closest = d[:, cols].amin(-1)
        assert (closest < 0).any() and (closest > 0).any(), (i, j)
    override = RobotCollision.from_kinematics(kin, self_pairs=[("iiwa_link_4", "iiwa_link_1")])
    assert override.self_pairs == (("iiwa_link_1", "iiwa_link_4"),)
    assert [tuple(override.links[k] for k in pair) for pair in override.pair_index.tolist()] \
        == [("iiwa_link_1", "iiwa_link_4")] * 4
    with pytest.raises(ValueError, match="not a pair of chain links"):
        RobotCollision.from_kinematics(kin, self_pairs=[("iiwa_link_1", "nope")])


def test_reach_bounds_how_far_a_capsule_moves(iiwa):
    kin, model = iiwa
    g = torch.Generator().manual_seed(2)
    q = kin.lower + (kin.upper - kin.lower) * torch.rand(300, 7, generator=g,
                                                         dtype=torch.float64)
    dq = 1e-4 * torch.randn(300, 7, generator=g, dtype=torch.float64)
    a0, b0 = model.capsules(q.T)
    a1, b1 = model.capsules((q + dq).T)
    moved = torch.maximum((a1 - a0).norm(dim=-1), (b1 - b0).norm(dim=-1))  # (M, P)
    bound = dq.abs() @ model.reach
    assert (moved <= bound * (1 + 1e-3) + 1e-15).all()

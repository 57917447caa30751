"""Shared test settings: headless plotting and rendering, deterministic seeds, optional
dependencies that fail in CI, no writes into the repository's working folder."""

import math
import os
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402

# optional dependencies: skips that name the extra, failures in CI (tests/optional_deps.py)
from optional_deps import (  # noqa: E402, F401
    pytest_make_collect_report,
    pytest_runtest_makereport,
)

from torch_rwpo import HapticGuidance, Kinematics, ProMP  # noqa: E402
from torch_rwpo.rotations import quaternion_to_xyz  # noqa: E402
from torch_rwpo.tasks.bar_window import BarWindowTask, Window  # noqa: E402
from torch_rwpo.tasks.iiwa import iiwa_table_scenario  # noqa: E402

# A tree with a side branch, a general axis, non-trivial rpy offsets, fixed joints
# inside the chain, a prismatic and a continuous (unlimited) joint.
GENERIC_URDF = """<?xml version="1.0"?>
<robot name="generic">
  <link name="base"/> <link name="a"/> <link name="b"/> <link name="c"/> <link name="d"/>
  <link name="tool"/> <link name="side"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="a"/>
    <origin xyz="0.1 -0.05 0.2" rpy="0.3 -0.2 0.5"/><axis xyz="0.3 0.5 0.8"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/>
  </joint>
  <joint name="side_joint" type="revolute">
    <parent link="base"/><child link="side"/>
    <origin xyz="0 0.3 0"/><axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
  <joint name="fix" type="fixed">
    <parent link="a"/><child link="b"/><origin xyz="0 0.1 0.05" rpy="1.5707963 0 0"/>
  </joint>
  <joint name="j2" type="prismatic">
    <parent link="b"/><child link="c"/>
    <origin xyz="0.02 0 0.1" rpy="0 0.4 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.3" upper="0.3" effort="1" velocity="1"/>
  </joint>
  <joint name="j3" type="continuous">
    <parent link="c"/><child link="d"/>
    <origin xyz="0 0 0.3" rpy="0.1 0.2 0.3"/><axis xyz="0 -1 0"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="d"/><child link="tool"/><origin xyz="0.05 0.02 0.1" rpy="0 0 1.0"/>
  </joint>
</robot>
"""


ROOT = Path(__file__).resolve().parents[1]
#: what tools write into the working folder by design: caches, MuJoCo's error log, the
#: gallery that sphinx-gallery writes into docs/ (tests/test_docs.py)
WRITTEN_BY_TOOLS = {".git", "__pycache__", ".pytest_cache", ".hypothesis", ".ruff_cache",
                    "MUJOCO_LOG.TXT", "auto_examples", "auto_tutorials"}


def _working_folder():
    """The names two levels deep in the repository (``out/run``), tools' own left out."""
    names = set()
    for entry in os.scandir(ROOT):
        if entry.name in WRITTEN_BY_TOOLS:
            continue
        names.add(entry.name)
        if entry.is_dir(follow_symlinks=False):
            names.update(f"{entry.name}/{sub.name}" for sub in os.scandir(entry.path)
                         if sub.name not in WRITTEN_BY_TOOLS)
    return names


@pytest.fixture(autouse=True)
def _no_writes_into_the_working_folder():
    """Every test writes into ``tmp_path``: a file or folder that appears two levels deep
    in the repository during a test (e.g. the CLI's default ``out/<name>``) fails it."""
    before = _working_folder()
    yield
    new = sorted(_working_folder() - before)
    assert not new, (f"the test wrote into the repository's working folder {ROOT}, not "
                     f"into tmp_path: {new}")


@pytest.fixture
def generator():
    """A seeded CPU generator: every random test is reproducible."""
    return torch.Generator().manual_seed(1234)


@pytest.fixture
def curved_demos():
    """A builder of ``n`` distinct 2-DoF demonstrations ``(steps, 2)``: ``(t, t^2)``, each
    with a wiggle of its own (the degenerate-data tests of ProMP and RWPO)."""
    def make(n=5, steps=30, dtype=torch.float64):
        t = torch.linspace(0, 1, steps, dtype=dtype)[:, None]
        return [torch.cat([t, t**2], -1) + 0.02 * i * torch.sin(3 * t + i) for i in range(n)]
    return make


@pytest.fixture
def generic_urdf(tmp_path):
    """:data:`GENERIC_URDF` as a file."""
    path = tmp_path / "generic.urdf"
    path.write_text(GENERIC_URDF)
    return path


@pytest.fixture(scope="session")
def iiwa_kin():
    """The built-in iiwa 14 (float32, default options), built once."""
    return Kinematics.iiwa14()


@pytest.fixture(scope="session")
def iiwa_scenario(iiwa_kin):
    """The iiwa table scenario of ``iiwa_kin``, built once."""
    return iiwa_table_scenario(iiwa_kin)


@pytest.fixture
def line():
    """A builder of the straight line x from 0 to 1, y = z = 0: ``(T, 3)``."""
    def make(n_steps=11, dtype=torch.float64):
        x = torch.linspace(0, 1, n_steps, dtype=dtype)
        return torch.stack([x, torch.zeros_like(x), torch.zeros_like(x)], -1)
    return make


@pytest.fixture
def random_quaternions():
    """A builder of ``n`` random unit quaternions ``(n, 4)`` from a generator."""
    def make(n, generator, dtype=torch.float64):
        q = torch.randn(n, 4, dtype=dtype, generator=generator)
        return q / q.norm(dim=-1, keepdim=True)
    return make


@pytest.fixture
def bar_task():
    """A bar-window task with its window off the wall's centre."""
    return BarWindowTask(Window(0.1, 1.1))


@pytest.fixture
def straight_bar():
    """A builder of straight 6D trajectories ``(T, 6)`` from x = 0 to 1 at a constant
    orientation, through a task's window (or at ``y``, ``z``)."""
    def make(task, quaternion, *, y=None, z=None, n_steps=61):
        x = torch.linspace(0.0, 1.0, n_steps, dtype=torch.float64)
        yy = torch.full_like(x, task.window.y if y is None else y)
        zz = torch.full_like(x, task.window.z if z is None else z)
        xyz = quaternion_to_xyz(quaternion).expand(n_steps, 3)
        return torch.cat([torch.stack([x, yy, zz], -1), xyz], -1)
    return make


@pytest.fixture
def random_bar_poses():
    """A builder of ``n`` bar positions uniform in a box of ``spans`` (m) around
    (0.5, 0.1, 1.1), the window's neighbourhood, and uniformly random unit quaternions."""
    def make(n, spans, generator):
        f64 = torch.float64
        p = torch.stack([c + s * (torch.rand(n, generator=generator, dtype=f64) - 0.5)
                         for c, s in zip((0.5, 0.1, 1.1), spans, strict=True)], -1)
        q = torch.randn(n, 4, generator=generator, dtype=f64)
        return p, q / q.norm(dim=-1, keepdim=True)
    return make


@pytest.fixture(scope="session")
def iiwa_kin64():
    """The built-in iiwa 14 in float64, built once."""
    return Kinematics.iiwa14(dtype=torch.float64)


@pytest.fixture
def blend():
    """A builder of ``(n, 7)`` smooth rest-to-rest moves from ``q0`` to ``q1`` (cosine
    profile), numpy."""
    def make(q0, q1, n=60):
        s = 0.5 * (1 - np.cos(np.linspace(0.0, math.pi, n)))[:, None]
        return np.asarray(q0) + s * (np.asarray(q1) - np.asarray(q0))
    return make


@pytest.fixture
def smooth_promp():
    """A builder of ProMPs with a random smooth mean and a random full-rank covariance."""
    def make(n_dofs=3, n_basis=6, *, batch_shape=(), dtype=torch.float64, seed=0, scale=0.01):
        g = torch.Generator().manual_seed(seed)
        n = n_dofs * n_basis
        mean = torch.randn(*batch_shape, n, generator=g, dtype=dtype)
        a = torch.randn(*batch_shape, n, n, generator=g, dtype=dtype) / math.sqrt(n)
        cov = scale * (a @ a.transpose(-1, -2) + 0.01 * torch.eye(n, dtype=dtype))
        return ProMP(n_dofs, n_basis, dtype=dtype).with_distribution(mean, cov)
    return make


@pytest.fixture
def make_guide():
    """A builder of HapticGuidance of a ProMP, with test defaults for its gains."""
    def make(promp, **kw):
        kw = {"stiffness_max": 800.0, "stiffness_min": 10.0, "damping": 3.0, **kw}
        return HapticGuidance(promp, n_steps=kw.pop("n_steps", 60), **kw)
    return make


@pytest.fixture
def compile_calls(monkeypatch):
    """torch.compile replaced by the identity; the list of the functions it was asked to
    compile."""
    calls = []

    def fake_compile(fn, **kwargs):
        calls.append(fn)
        return fn

    monkeypatch.setattr(torch, "compile", fake_compile)
    return calls

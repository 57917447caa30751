"""A non-editable install has everything the library reads from disk (package data)."""

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

from optional_deps import require

ROOT = Path(__file__).resolve().parent.parent

CHECK = """
import sys
from pathlib import Path
import torch
import torch_rwpo
from torch_rwpo.kinematics import IIWA14_URDF, Kinematics
from torch_rwpo.app.runner import DEMO_CONFIG
from torch_rwpo.app.config import load_config
from torch_rwpo.sim.model import SCENES_DIR

site = Path(sys.argv[1]).resolve()
assert Path(torch_rwpo.__file__).resolve().is_relative_to(site), torch_rwpo.__file__
assert IIWA14_URDF.resolve().is_relative_to(site) and IIWA14_URDF.is_file()
assert sorted(p.name for p in SCENES_DIR.glob("*.xml")) == ["empty.xml", "table.xml"]
kin = Kinematics.iiwa14(compile_mode="never")
print(float(kin.position(torch.zeros(7))[2]))
print(load_config(DEMO_CONFIG).urdf)
"""


def test_wheel_has_the_robot_the_scenes_and_the_demo_config(tmp_path):
    src = tmp_path / "src"
    shutil.copytree(ROOT / "torch_rwpo", src / "torch_rwpo",
                    ignore=shutil.ignore_patterns("__pycache__"))
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src / name)
    # offline: the venv's setuptools (the dev extra's) builds it, nothing is downloaded
    require("setuptools", "dev")
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-index",
                            "--no-build-isolation", "-q", "-w", str(tmp_path / "dist"),
                            str(src)], capture_output=True, text=True)
    assert build.returncode == 0, build.stderr[-3000:]
    (wheel,) = (tmp_path / "dist").glob("torch_rwpo-*.whl")
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)  # a pure wheel is the installed files
    out = subprocess.run([sys.executable, "-c", CHECK, str(site)], cwd=tmp_path,
                         env={"PYTHONPATH": str(site), "PATH": "/usr/bin:/bin"},
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    height, robot = out.stdout.split("\n")[:2]
    # the iiwa 14 stretched upright, base to flange: 0.36 + 0.42 + 0.4 + 0.126 m (published)
    assert abs(float(height) - 1.306) < 1e-6
    assert "iiwa14" in robot

"""What ``import torch_rwpo`` and ``torch-rwpo --help`` load: never matplotlib,
pytorch-kinematics or MuJoCo, and for the package and ``--help`` not even torch.

Each check runs in a fresh interpreter and reads ``sys.modules``: which modules get
imported, never how long it takes (benchmarks/bench_import.py times it).
"""

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import torch_rwpo

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("torch", "matplotlib", "pytorch_kinematics", "mujoco")


def loaded_after(code: str) -> dict:
    """``{module: loaded}`` for the heavy modules after running ``code`` in a fresh
    interpreter, and the MUJOCO_GL it saw."""
    probe = (f"{code}\nimport json, os, sys\nprint(json.dumps({{'modules': {{m: m in "
             f"sys.modules for m in {HEAVY!r}}}, 'gl': os.environ.get('MUJOCO_GL')}}))")
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "MUJOCO_GL")}
    proc = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          env=env, cwd=ROOT, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_import_torch_rwpo_loads_nothing_heavy():
    seen = loaded_after("import torch_rwpo")
    assert seen["modules"] == dict.fromkeys(HEAVY, False)
    # the headless OpenGL setting is in place before anything can import MuJoCo
    assert seen["gl"] == "egl"


def test_help_loads_nothing_heavy():
    code = ("from torch_rwpo.app.cli import main\nimport contextlib, io\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    for argv in ([], ['demo'], ['run'], ['check']):\n"
            "        try:\n            main([*argv, '--help'])\n"
            "        except SystemExit as stop:\n"
            "            assert stop.code == 0, (argv, stop.code)")  # the help, not an error
    assert loaded_after(code)["modules"] == dict.fromkeys(HEAVY, False)


def test_the_algorithm_needs_torch_only():
    code = ("from torch_rwpo import RWPO, ProMP, ViaPoint, Penalties, PCCRelevance, "
            "load_demos, load_result, HapticGuidance, simulate_user\n"
            "import torch_rwpo.rotations, torch_rwpo.objectives.orientation")
    modules = loaded_after(code)["modules"]
    assert modules == {"torch": True, "matplotlib": False, "pytorch_kinematics": False,
                       "mujoco": False}


def test_the_robot_and_the_figures_load_on_first_use():
    modules = loaded_after("import torch_rwpo\ntorch_rwpo.Kinematics\n"
                           "import torch_rwpo.plotting")["modules"]
    assert modules["pytorch_kinematics"] and modules["matplotlib"]


def test_every_public_name_resolves_and_the_type_checking_imports_agree():
    for name in torch_rwpo.__all__:
        assert getattr(torch_rwpo, name) is not None, name
    assert set(dir(torch_rwpo)) >= set(torch_rwpo.__all__)
    with pytest.raises(AttributeError, match="has no attribute 'nope'"):
        torch_rwpo.nope  # noqa: B018
    # the TYPE_CHECKING block (for type checkers and tests/test_layers.py) names the same
    # modules as the table __getattr__ imports from
    tree = ast.parse((ROOT / "torch_rwpo" / "__init__.py").read_text())
    block = next(n for n in tree.body if isinstance(n, ast.If)
                 and getattr(n.test, "id", None) == "TYPE_CHECKING")
    static = {a.name: node.module for node in block.body for a in node.names}
    assert static == torch_rwpo._PUBLIC


def test_sampling_and_measuring_a_via_point_load_no_sympy():
    # torch.broadcast_shapes imports sympy (most of a second) on its first call
    probe = ("import sys, torch\nfrom torch_rwpo import ProMP, ViaPoint\n"
             "promp = ProMP(3, 5).fit([torch.randn(20, 3), torch.randn(25, 3)])\n"
             "w = promp.sample_weights(4)\n"
             "ViaPoint(torch.zeros(2, 3))(torch.randn(4, 2, 10, 3))\n"
             "print('sympy' in sys.modules)")
    proc = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          cwd=ROOT, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().splitlines()[-1] == "False"


@pytest.mark.parametrize("shapes", [((2, 3), (3,)), ((1,), (4, 1)), ((), (2,)),
                                    ((5, 1, 3), (4, 1)), ((2, 1), (1, 3), (1,))])
def test_broadcast_shapes_is_torch_s(shapes):
    import torch

    from torch_rwpo._checks import broadcast_shapes

    assert broadcast_shapes(*shapes) == torch.broadcast_shapes(*shapes)
    with pytest.raises(RuntimeError):
        broadcast_shapes(*shapes, (7, 7, 7, 7))

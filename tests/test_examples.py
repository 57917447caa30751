"""Every example runs (at full or reduced size) and reaches its documented outcome."""

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
pytestmark = pytest.mark.outcome


def load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_via_points_3d_rwpo_keeps_the_variance_plain_rwr_collapses(tmp_path):
    # full size: 60 iterations x 120 samples, 5 seeds
    d = load("via_points_3d").main(out=tmp_path)
    rwpo, rwr = d["RWPO (PCC)"], d["plain RWR"]
    assert (rwpo < 0.001).all() and (rwr < 0.001).all(), (rwpo, rwr)  # within 1 mm
    assert d["std RWPO (PCC)"] > 30 * d["std plain RWR"], d
    for name in ("relevances.png", "samples.png", "learning_curves.png"):
        assert (tmp_path / name).stat().st_size > 10_000


def test_sigmoid_relevances_need_the_normalisation(tmp_path):
    out = load("sigmoid_relevances").main(iterations=40, samples=100, sigmoid_iterations=10,
                                          sigmoid_samples=20, out=tmp_path)
    worst = {key: float(v["distances"].max()) for key, v in out.items()}
    assert worst[5, "sigmoid, normalised"] < 0.01
    assert worst[5, "sigmoid, sum"] > 2 * worst[5, "sigmoid, normalised"]
    assert worst[4, "PCC"] < 0.01 and worst[5, "PCC"] < 0.01
    # (that the explicit relevances cost more time than PCC is benchmarks/bench_rwpo.py's
    # row (c): a time is never asserted in a test)
    assert len(list(tmp_path.glob("relevances_*.png"))) == 6


def test_far_via_points_rescaling_gets_closer(tmp_path):
    d = load("far_via_points").main(iterations=60, samples=160, relevance_samples=100_000,
                                    seeds=(1, 2), out=tmp_path)
    hardest = 1  # the second via point lies farthest from the demonstrations
    assert (d["PCC, threshold"] < 0.002).all(), d  # every via point within 2 mm
    assert d["PCC, threshold"][hardest] < 0.5 * d["PCC"][hardest], d
    assert d["PCC / max"][hardest] < d["PCC"][hardest], d


# a bare environment for the scripts, but the SIMD path, the kernel cache and the checkout
# the tests run with
PASSED_ON = {k: os.environ[k] for k in ("ATEN_CPU_CAPABILITY", "TORCHINDUCTOR_CACHE_DIR",
                                        "PYTHONPATH") if k in os.environ}


@pytest.mark.parametrize("name", ["via_points_3d", "sigmoid_relevances", "far_via_points"])
def test_example_scripts_run_from_the_command_line(name, tmp_path):
    proc = subprocess.run([sys.executable, str(EXAMPLES / f"{name}.py"), "--quick", "--out",
                           str(tmp_path)], capture_output=True, text=True, timeout=300,
                          env={"MPLBACKEND": "Agg", "PATH": "/usr/bin:/bin", **PASSED_ON})
    assert proc.returncode == 0, proc.stderr
    assert "via" in proc.stdout and any(tmp_path.glob("*.png"))


def test_amortised_adaptation_network_and_refinement(tmp_path):
    # the quick size (the docs' gallery runs it too); the full-size numbers are in
    # docs/performance.md
    r = load("amortised_adaptation").main(steps=150, batch_size=128, n_test=200, n_rwpo=1,
                                          rwpo_iterations=20, rwpo_samples=64,
                                          refine_steps=100, out=tmp_path)
    network, refined = r["network"], r["network + refinement"]
    assert float(network["distances"].median()) < 5e-3, network["distances"].median()
    # refined: rates over the 200 tasks, not the worst of them, which hangs on one task that
    # 100 Adam steps leave short on one SIMD path (measured, default / AVX2: median 1.2 /
    # 1.3 um; 200 / 199 tasks within 10 um at every via point, the last one at 0.2 mm)
    worst = refined["distances"].amax(0)  # (200,): each task's farthest via point
    assert float(refined["distances"].median()) < 5e-6, refined["distances"].median()
    assert int((worst <= 1e-5).sum()) >= 196, worst.sort(descending=True).values[:5]
    assert bool(network["within_limits"].all()) and bool(refined["within_limits"].all())
    loss = r["training"].loss
    assert float(loss[-10:].mean()) < 0.2 * float(loss[:10].mean())
    assert r["RWPO"]["distances"].shape == (3, 1)
    assert torch.equal(r["network (RWPO's tasks)"]["distances"], network["distances"][:, :1])
    for name in ("training_loss.png", "distances.png"):
        assert (tmp_path / name).stat().st_size > 5_000


#: each example and the test that runs it and checks its outcome (the docs build,
#: tests/test_docs.py, runs every one of them with --quick as well)
EXAMPLE_TESTS = {
    "via_points_3d":
        "test_examples.py::test_via_points_3d_rwpo_keeps_the_variance_plain_rwr_collapses",
    "sigmoid_relevances": "test_examples.py::test_sigmoid_relevances_need_the_normalisation",
    "far_via_points": "test_examples.py::test_far_via_points_rescaling_gets_closer",
    "amortised_adaptation": "test_examples.py::test_amortised_adaptation_network_and_refinement",
    "iiwa_via_points": "test_tasks_iiwa.py::test_iiwa_example_reaches_every_task_space_via_point",
    "iiwa_mujoco_check":
        "test_sim_execute.py::test_iiwa_example_optimised_trajectory_executes_cleanly",
    "disentangling":
        "test_tasks_disentangling.py::test_example_plans_small_variants_clear_of_the_scene",
    "bar_through_window":
        "test_tasks_bar_window_solve.py::test_example_two_stage_passes_one_stage_does_not",
    "haptic_guidance": "test_user_simulation.py::test_example_guidance_reduces_the_via_point_error",
}


def test_every_example_is_run_by_a_test_and_takes_quick():
    assert {p.stem for p in EXAMPLES.glob("*.py")} == set(EXAMPLE_TESTS)
    tests = Path(__file__).parent
    for name, node in EXAMPLE_TESTS.items():
        file, test = node.split("::")
        source = (tests / file).read_text()
        body = source.split(f"\ndef {test}(")[1].split("\ndef ")[0]
        assert f'"{name}' in body, (name, node)  # the test loads that script
        script = (EXAMPLES / f"{name}.py").read_text()
        assert 'add_argument("--quick"' in script and 'add_argument("--out"' in script, name

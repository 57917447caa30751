"""Simulated users: exact execution without guidance, smooth noise, guided rest, batching,
bad input, and the example."""

import importlib.util
from pathlib import Path

import pytest
import torch

from torch_rwpo.user_simulation import simulate_user, smooth_noise

F64 = torch.float64


def test_simulate_user_bad_inputs(smooth_promp, make_guide):
    guide = make_guide(smooth_promp(), stiffness_max=5000.0)
    path = torch.zeros(2, 10, 3, dtype=F64)
    with pytest.raises(ValueError, match=r"intention must have shape \(\*batch, T, D\) = "
                       r"\(\*batch, T, 3\)"):
        simulate_user(torch.zeros(2, 10, 2), guidance=guide)
    with pytest.raises(ValueError, match="T >= 2"):
        simulate_user(torch.zeros(2, 1, 3), guidance=guide)
    with pytest.raises(ValueError, match="dt = 0.1 s is too large"):
        simulate_user(path, guidance=guide, dt=0.1)
    with pytest.raises(ValueError, match="mass must be a finite number > 0"):
        simulate_user(path, mass=0.0)
    with pytest.raises(TypeError, match="guidance must be a HapticGuidance"):
        simulate_user(path, guidance="guide")


def test_unguided_users_execute_their_target_exactly(generator):
    t = torch.linspace(0, 1, 120, dtype=F64)[:, None]
    intention = torch.cat([t, torch.sin(3 * t), t**2], -1).expand(4, 120, 3)
    run = simulate_user(intention, noise=0.0)
    torch.testing.assert_close(run.paths, intention, rtol=0, atol=1e-10)
    assert (run.forces == 0).all() and run.phases.isnan().all()
    noisy = simulate_user(intention, noise=0.03, generator=generator)
    torch.testing.assert_close(noisy.paths, noisy.targets, rtol=0, atol=1e-9)
    again = simulate_user(intention, noise=0.03, generator=torch.Generator().manual_seed(1234))
    torch.testing.assert_close(again.paths, noisy.paths, rtol=0, atol=0)


def test_smooth_noise_has_the_asked_std_and_is_smooth(generator):
    n = smooth_noise((400, 50, 3), std=0.02, correlation_steps=5.0, generator=generator,
                     dtype=F64)
    assert abs(float(n.std()) - 0.02) < 0.02 * 0.03
    # neighbouring steps are strongly correlated, distant ones are not
    a, b, c = n[:, 25].flatten(), n[:, 26].flatten(), n[:, 45].flatten()
    assert torch.corrcoef(torch.stack([a, b]))[0, 1] > 0.9
    assert abs(torch.corrcoef(torch.stack([a, c]))[0, 1]) < 0.15


def test_guided_user_comes_to_rest_where_the_forces_balance(smooth_promp, make_guide):
    # a user holds a fixed target off the path; at rest k_u (y - x) + F_guide(x, 0) = 0
    promp = smooth_promp()
    guide = make_guide(promp, stiffness_max=400.0, stiffness_min=50.0, damping=20.0)
    y = (guide.mean[30] + torch.tensor([0.05, -0.03, 0.04], dtype=F64))
    run = simulate_user(y.expand(1, 800, 3), guidance=guide, stiffness=150.0, noise=0.0)
    x = run.paths[0, -1]
    assert float((run.paths[0, -1] - run.paths[0, -2]).norm()) < 1e-9  # at rest
    f, _ = guide.force(x, torch.zeros(3, dtype=F64))
    torch.testing.assert_close(150.0 * (y - x) + f, torch.zeros(3, dtype=F64), rtol=0,
                               atol=1e-6)
    assert float((x - y).norm()) > 0.01  # the guide pulled it off its target


def test_batched_users_equal_one_at_a_time(smooth_promp, make_guide):
    guide = make_guide(smooth_promp(), window=0.1)
    t = torch.linspace(0, 1, 80, dtype=F64)[:, None]
    intention = torch.stack([guide.mean[0] + 0.1 * (k + 1) * torch.cat([t, -t, t**2], -1)
                             for k in range(3)])
    run = simulate_user(intention, guidance=guide, noise=0.0)
    assert run.paths.shape == (3, 80, 3) and run.phases.shape == (3, 80)
    for k in range(3):
        one = simulate_user(intention[k], guidance=guide, noise=0.0)
        torch.testing.assert_close(one.paths, run.paths[k], rtol=1e-12, atol=1e-12)
        torch.testing.assert_close(one.phases, run.phases[k], rtol=1e-12, atol=1e-12)


@pytest.mark.outcome
def test_example_guidance_reduces_the_via_point_error(tmp_path):
    path = Path(__file__).resolve().parents[1] / "examples" / "haptic_guidance.py"
    spec = importlib.util.spec_from_file_location("haptic_guidance", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = module.main(quick=True, out=tmp_path)
    free = out["no guidance"]["via_error"]
    guided = out["variable stiffness"]["via_error"]
    assert free.mean() > 2.0 * guided.mean(), (free, guided)
    assert (guided < free).all()
    assert free[1] > 4.0 * guided[1]  # the middle via point, where the guide is stiffest
    assert out["promp"].max() < 0.01
    # compliant where the distribution is wide: less force and more freedom than a
    # constant stiffness at K_max
    const = out["constant stiffness"]
    assert out["variable stiffness"]["force"] < const["force"]
    assert out["variable stiffness"]["deviation"] < const["deviation"]
    assert (tmp_path / "haptic_guidance.png").stat().st_size > 20_000


@pytest.mark.parametrize(("kwargs", "error", "match"), [
    ({"shape": (5,)}, ValueError, "shape must be \\(\\*batch, T, D\\)"),
    ({"shape": (0, 3)}, ValueError, "shape\\[0\\] must be"),
    ({"shape": "ab"}, TypeError, "shape must be a sequence"),
    ({"std": -1.0}, ValueError, "std"),
    ({"correlation_steps": -2.0}, ValueError, "correlation_steps"),
    ({"generator": 3}, TypeError, "generator must be a torch.Generator"),
])
def test_smooth_noise_bad_input(kwargs, error, match):
    args = {"shape": (10, 3), "std": 0.1, "correlation_steps": 2.0, **kwargs}
    with pytest.raises(error, match=match):
        smooth_noise(args.pop("shape"), **args)


def test_simulate_user_bad_generator():
    with pytest.raises(TypeError, match="generator must be a torch.Generator"):
        simulate_user(torch.zeros(10, 3), generator="seed")

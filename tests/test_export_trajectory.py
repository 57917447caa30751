"""Timed joint trajectories: time stamps, validation, and a ProMP's mean and samples at them."""

import numpy as np
import pytest
import torch

from torch_rwpo import ProMP
from torch_rwpo.basis import default_width
from torch_rwpo.export import JointTrajectory, even_times, from_promp

NAMES = ["j1", "j2", "j3"]


@pytest.fixture(scope="module")
def promp():
    """A 3-DoF ProMP fitted to noisy sines, float64."""
    g = torch.Generator().manual_seed(0)
    t = torch.linspace(0, 1, 40, dtype=torch.float64)
    demos = [torch.stack([torch.sin(3 * t + 0.1 * k), t * t, torch.cos(2 * t)], -1)
             + 0.01 * torch.randn(40, 3, generator=g, dtype=torch.float64) for k in range(6)]
    return ProMP(3, 8, dtype=torch.float64).fit(demos)


def test_even_times_are_whole_nanoseconds_of_the_rate():
    assert even_times(0.3, rate=10.0).tolist() == [0, 100_000_000, 200_000_000, 300_000_000]
    assert even_times(1.0, n_intervals=3).tolist() == [0, 333_333_333, 666_666_667,
                                                       1_000_000_000]
    # ten hours at 10 Hz: k * duration_ns overflows int64; the stamps stay exact
    long = even_times(36000.0, rate=10.0)
    assert len(long) == 360_001 and int(long[-1]) == 36000 * 10**9
    assert bool((long.diff() == 100_000_000).all())


@pytest.mark.parametrize("kwargs, match", [
    ({"rate": 10.0, "n_intervals": 3}, "either rate"),
    ({}, "either rate"),
    ({"rate": 8.0}, "rate: duration \\* rate must be a whole number"),
    ({"rate": -1.0}, "rate must be a finite number > 0"),
    ({"n_intervals": 0}, "n_intervals must be >= 1"),
])
def test_even_times_refuses(kwargs, match):
    with pytest.raises(ValueError, match=match):
        even_times(1.3 if kwargs.get("rate") == 8.0 else 1.0, **kwargs)
    with pytest.raises(ValueError, match="duration"):
        even_times(0.0, rate=10.0)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_trajectory_keeps_values_and_shapes(dtype):
    q = torch.randn(2, 5, 3, dtype=dtype, generator=torch.Generator().manual_seed(1))
    traj = JointTrajectory(q, joint_names=NAMES, time_ns=even_times(0.4, rate=10.0),
                           velocities=2 * q)
    assert traj.positions.dtype == dtype and torch.equal(traj.positions, q)
    assert torch.equal(traj.velocities, 2 * q) and traj.accelerations is None
    assert traj.n_trajectories == 2 and traj.duration == 0.4
    assert np.allclose(traj.time.numpy(), [0, 0.1, 0.2, 0.3, 0.4], rtol=0, atol=1e-15)
    assert traj.evenly_spaced()
    one = JointTrajectory(q[0], joint_names=NAMES, time_ns=even_times(0.4, rate=10.0))
    assert one.positions.shape == (1, 5, 3)
    uneven = JointTrajectory(q, joint_names=NAMES, time_ns=[0, 100, 200, 300, 500])
    assert not uneven.evenly_spaced()


def test_trajectory_refuses_bad_input_naming_the_argument():
    times = even_times(0.4, rate=10.0)
    q = torch.zeros(5, 3)
    with pytest.raises(ValueError, match=r"positions must have shape \(S, 5, 3\).*got \(5, 2\)"):
        JointTrajectory(torch.zeros(5, 2), joint_names=NAMES, time_ns=times)
    with pytest.raises(ValueError, match=r"positions must have shape.*got \(4, 3\)"):
        JointTrajectory(torch.zeros(4, 3), joint_names=NAMES, time_ns=times)
    bad = q.clone()
    bad[2, 1] = float("nan")
    with pytest.raises(ValueError, match=r"positions must be finite.*index \(2, 1\)"):
        JointTrajectory(bad, joint_names=NAMES, time_ns=times)
    with pytest.raises(ValueError, match=r"velocities must be finite"):
        JointTrajectory(q, joint_names=NAMES, time_ns=times, velocities=bad)
    with pytest.raises(ValueError, match=r"accelerations must have the shape of positions"):
        JointTrajectory(q, joint_names=NAMES, time_ns=times, accelerations=torch.zeros(1, 5, 3))
    with pytest.raises(ValueError, match="time_ns must be strictly increasing.*time stamp 3"):
        JointTrajectory(q, joint_names=NAMES, time_ns=[0, 1, 2, 2, 4])
    with pytest.raises(ValueError, match="time_ns must start at >= 0"):
        JointTrajectory(q, joint_names=NAMES, time_ns=[-1, 1, 2, 3, 4])
    with pytest.raises(TypeError, match="time_ns must hold integer nanoseconds"):
        JointTrajectory(q, joint_names=NAMES, time_ns=times / 1e9)
    with pytest.raises(ValueError, match="joint_names must be distinct, got j1 twice"):
        JointTrajectory(q, joint_names=["j1", "j1", "j3"], time_ns=times)
    with pytest.raises(TypeError, match="joint_names must be a sequence of strings"):
        JointTrajectory(q, joint_names="j1", time_ns=times)
    with pytest.raises(TypeError, match="positions must be a floating tensor"):
        JointTrajectory(torch.zeros(5, 3, dtype=torch.int64), joint_names=NAMES, time_ns=times)


def test_from_promp_is_the_promp_at_the_phases_of_the_time_stamps(promp):
    traj = from_promp(promp, duration=2.0, rate=24.5, joint_names=NAMES, samples=3,
                      generator=torch.Generator().manual_seed(4))
    assert traj.positions.shape == (4, 50, 3) and traj.duration == 2.0
    # 50 stamps over 2 s are the phases of promp's own 50-step grid: its mean and samples
    assert torch.allclose(traj.positions[0], promp.mean_trajectory(50), rtol=0, atol=1e-12)
    drawn = promp.sample(3, 50, generator=torch.Generator().manual_seed(4))
    assert torch.allclose(traj.positions[1:], drawn, rtol=0, atol=1e-12)
    # an independent float64 reference: normalised Gaussians (thesis eq. 2.1) at t / duration
    assert np.abs(traj.time.numpy() - np.arange(50) / 24.5).max() < 1e-9  # whole ns
    z = np.arange(50) / 49
    h = default_width(8) if promp.width is None else promp.width
    phi = np.exp(-(z[:, None] - np.linspace(0, 1, 8)) ** 2 / (2 * h))
    phi /= phi.sum(1, keepdims=True)
    w = promp.mean.numpy().reshape(3, 8)  # DoF-major weights
    assert np.allclose(traj.positions[0].numpy(), phi @ w.T, rtol=0, atol=1e-12)


def test_from_promp_velocities_and_accelerations_are_the_time_derivatives(promp):
    """Central differences of the exported positions at 2 kHz (an independent estimate),
    in rad/s and rad/s^2 for the duration; positions only with derivatives=False."""
    duration, rate = 1.5, 2000.0
    traj = from_promp(promp, duration=duration, rate=rate, joint_names=NAMES, samples=2,
                      generator=torch.Generator().manual_seed(1))
    y, dt = traj.positions.numpy(), 1 / rate
    v = (y[:, 2:] - y[:, :-2]) / (2 * dt)
    a = (y[:, 2:] - 2 * y[:, 1:-1] + y[:, :-2]) / dt**2
    assert np.abs(traj.velocities.numpy()[:, 1:-1] - v).max() < 1e-5 * np.abs(v).max()
    assert np.abs(traj.accelerations.numpy()[:, 1:-1] - a).max() < 1e-4 * np.abs(a).max()
    assert from_promp(promp, duration=duration, rate=10.0, joint_names=NAMES,
                      derivatives=False).velocities is None


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_from_promp_batch_equals_loop_and_keeps_the_dtype(promp, dtype):
    p = promp.to(dtype)
    both = from_promp(p, duration=1.0, n_steps=11, joint_names=NAMES, samples=2,
                      generator=torch.Generator().manual_seed(2))
    assert both.positions.dtype == dtype
    alone = from_promp(p, duration=1.0, n_steps=11, joint_names=NAMES, samples=2, mean=False,
                       generator=torch.Generator().manual_seed(2))
    mean = from_promp(p, duration=1.0, n_steps=11, joint_names=NAMES)
    assert torch.equal(both.positions, torch.cat([mean.positions, alone.positions]))


def test_from_promp_refuses(promp):
    with pytest.raises(ValueError, match="joint_names must name the ProMP's 3 DoFs, got 2"):
        from_promp(promp, duration=1.0, rate=10.0, joint_names=NAMES[:2])
    with pytest.raises(ValueError, match="promp must be unbatched"):
        from_promp(promp.expand(2), duration=1.0, rate=10.0, joint_names=NAMES)
    with pytest.raises(ValueError, match="nothing to export"):
        from_promp(promp, duration=1.0, rate=10.0, joint_names=NAMES, mean=False)
    with pytest.raises(ValueError, match="rate: duration"):
        from_promp(promp, duration=1.05, rate=10.0, joint_names=NAMES)
    with pytest.raises(TypeError, match="promp must be a ProMP"):
        from_promp(None, duration=1.0, rate=10.0, joint_names=NAMES)

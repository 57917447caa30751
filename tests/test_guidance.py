"""Haptic guidance: closed forms, closest-phase reference, batching, dtypes, gradients,
bad input, the simulated users and the example at reduced size."""

import math

import pytest
import torch

from torch_rwpo import ProMP
from torch_rwpo.guidance import HapticGuidance, closest_phase, stiffness_from_std

F64 = torch.float64


def curve_promp(curve, n_basis=30, var=1e-4):
    """A ProMP whose mean is fitted to one ``(T, D)`` curve."""
    promp = ProMP(curve.shape[-1], n_basis, dtype=F64)
    w = promp.demo_weights(curve[None])[0]
    return promp.with_distribution(w, var * torch.eye(w.shape[0], dtype=F64))


def spiral(n=400, turns=1.5, gap=0.1):
    """A 2D spiral whose turns pass ``gap * (2 pi / (turns 2 pi))`` apart."""
    z = torch.linspace(0, 1, n, dtype=F64)
    angle = 2 * math.pi * turns * z
    radius = 1.0 + gap * turns * z
    return torch.stack([radius * torch.cos(angle), radius * torch.sin(angle)], -1)


def dense_reference(x, mean, lo=0.0, hi=1.0, per_segment=2001):
    """Brute force in float64: the polyline sampled densely, phases restricted to [lo, hi].

    Returns (distance, phase) of the closest sample to every point ``x (B, D)``.
    """
    n_seg = mean.shape[0] - 1
    s = torch.linspace(0, 1, per_segment, dtype=F64)
    pts = torch.lerp(mean[:-1, None], mean[1:, None], s[None, :, None]).reshape(-1, mean.shape[1])
    z = ((torch.arange(n_seg, dtype=F64)[:, None] + s) / n_seg).reshape(-1)
    d = torch.cdist(x.double(), pts.double())  # (B, n_pts)
    lo = torch.as_tensor(lo, dtype=F64).reshape(-1, 1)
    hi = torch.as_tensor(hi, dtype=F64).reshape(-1, 1)
    d = torch.where((z >= lo - 1e-12) & (z <= hi + 1e-12), d, torch.inf)
    # the window's ends themselves, where the closest point often lies
    ends = torch.cat([lo, hi], -1).clamp(0, 1).expand(x.shape[0], 2)  # (B, 2)
    j = (ends * n_seg).floor().clamp(max=n_seg - 1).long()
    end_pts = torch.lerp(mean[j], mean[j + 1], (ends * n_seg - j)[..., None])  # (B, 2, D)
    d = torch.cat([d, (x[:, None].double() - end_pts).norm(dim=-1)], -1)
    z = torch.cat([z.expand(x.shape[0], -1), ends], -1)
    best = d.argmin(-1, keepdim=True)
    return d.gather(-1, best)[:, 0], z.gather(-1, best)[:, 0]


# ----------------------------------------------------------------------------- stiffness
def test_stiffness_closed_form_and_monotone_decreasing():
    k_max = torch.tensor([1000.0, 500.0], dtype=F64)
    k_min = torch.tensor([10.0, 0.0], dtype=F64)
    ref = torch.tensor([0.01, 0.002], dtype=F64)
    sigma = torch.tensor([[0.0, 0.0], [0.01, 0.002], [0.02, 0.006], [1e6, 1e6]], dtype=F64)
    k = stiffness_from_std(sigma, k_max, k_min, ref)
    expected = torch.tensor([[1000.0, 500.0], [505.0, 250.0],
                             [10.0 + 990.0 / 5, 500.0 / 10], [10.0, 0.0]], dtype=F64)
    torch.testing.assert_close(k, expected, rtol=1e-9, atol=1e-6)
    s = torch.logspace(-6, 1, 500, dtype=F64)[:, None].expand(-1, 2)
    k = stiffness_from_std(s, k_max, k_min, ref)
    assert (torch.diff(k, dim=0) < 0).all()
    assert ((k <= k_max) & (k >= k_min)).all()


def test_stiffness_profile_follows_the_std_table(smooth_promp, make_guide):
    promp = smooth_promp()
    guide = make_guide(promp, stiffness_max=700.0, stiffness_min=5.0, sigma_ref=0.05)
    std = promp.std_trajectory(60)
    torch.testing.assert_close(guide.std, std)
    hand = 5.0 + 695.0 / (1.0 + (std / 0.05) ** 2)
    torch.testing.assert_close(guide.stiffness_profile(), hand, rtol=1e-12, atol=1e-10)
    # narrower -> stiffer, pointwise along the table
    order = std.flatten().argsort()
    assert (torch.diff(guide.stiffness_profile().flatten()[order]) <= 1e-9).all()


def test_default_sigma_ref_is_the_geometric_mean_of_the_std(smooth_promp, make_guide):
    promp = smooth_promp()
    guide = make_guide(promp)
    std = promp.std_trajectory(60)
    torch.testing.assert_close(guide.sigma_ref, std.log().mean(0).exp())


# ----------------------------------------------------------------------------- closed forms
@pytest.mark.parametrize("relative", [True, False])
def test_force_is_zero_on_the_mean_at_rest(relative, smooth_promp, make_guide):
    guide = make_guide(smooth_promp(), relative_damping=relative)
    mean = guide.mean
    mid = 0.5 * (mean[:-1] + mean[1:])
    for x in (mean, mid):
        force, z = guide.force(x, torch.zeros_like(x))
        torch.testing.assert_close(force, torch.zeros_like(x), rtol=0, atol=1e-9)
    _, z = guide.force(mean, torch.zeros_like(mean))
    torch.testing.assert_close(z, guide.phases, rtol=0, atol=1e-9)


def _normal_offsets(mean, eps, seed=0):
    """Points ``p + eps n`` at segment midpoints ``p``, ``n`` a unit normal of the segment."""
    g = torch.Generator().manual_seed(seed)
    seg = mean[1:] - mean[:-1]
    u = seg / seg.norm(dim=-1, keepdim=True)
    r = torch.randn(seg.shape, generator=g, dtype=F64)
    n = r - (r * u).sum(-1, keepdim=True) * u
    n = n / n.norm(dim=-1, keepdim=True)
    p = 0.5 * (mean[:-1] + mean[1:])
    return p, n, p + eps * n


def test_force_points_back_to_the_mean_with_the_hand_computed_stiffness(smooth_promp, make_guide):
    promp = smooth_promp()
    n_steps, eps = 60, 1e-4
    k_max, k_min, ref = 900.0, 30.0, 0.04
    # constant stiffness: the force is exactly antiparallel to x - mu, of size K eps
    const = make_guide(promp, n_steps=n_steps, stiffness_max=k_max, stiffness_min=k_max)
    p, n, x = _normal_offsets(const.mean, eps)
    force, z = const.force(x, torch.zeros_like(x))
    torch.testing.assert_close(z, (torch.arange(n_steps - 1, dtype=F64) + 0.5) / (n_steps - 1))
    torch.testing.assert_close(force, -k_max * eps * n, rtol=1e-7, atol=1e-9)
    # variable stiffness, per DoF: K_d = K_min + (K_max - K_min) / (1 + (sigma_d / ref)^2)
    # with sigma the std interpolated at the segment midpoint
    var = make_guide(promp, n_steps=n_steps, stiffness_max=k_max, stiffness_min=k_min,
                    sigma_ref=ref, damping=0.0)
    force, _ = var.force(x, torch.zeros_like(x))
    sigma = 0.5 * (var.std[:-1] + var.std[1:])
    k = k_min + (k_max - k_min) / (1 + (sigma / ref) ** 2)
    torch.testing.assert_close(force, -k * (x - p), rtol=1e-7, atol=1e-9)


def test_damping_relative_to_the_guide_and_absolute(smooth_promp, make_guide):
    promp = smooth_promp()
    p, n, x = _normal_offsets(make_guide(promp).mean, 0.0)  # on the path
    seg = make_guide(promp).mean.diff(dim=0)
    u = seg / seg.norm(dim=-1, keepdim=True)
    v = 0.3 * u + 0.2 * n  # along the path and off it
    rel = make_guide(promp, damping=7.0, stiffness_min=800.0)
    force, _ = rel.force(x, v)
    torch.testing.assert_close(force, -7.0 * 0.2 * n, rtol=1e-9, atol=1e-9)
    absolute = make_guide(promp, damping=7.0, relative_damping=False)
    force, _ = absolute.force(x, v)
    torch.testing.assert_close(force, -7.0 * v, rtol=1e-9, atol=1e-9)
    # per-DoF damping
    d = torch.tensor([1.0, 2.0, 3.0], dtype=F64)
    force, _ = make_guide(promp, damping=d, relative_damping=False).force(x, v)
    torch.testing.assert_close(force, -d * v, rtol=1e-9, atol=1e-9)


# ----------------------------------------------------------------------------- phase search
def test_closest_phase_matches_a_dense_float64_reference(generator, smooth_promp, make_guide):
    promp = smooth_promp(seed=3)
    guide = make_guide(promp, n_steps=40)
    mean = guide.mean
    # points near and far from the path
    x = torch.cat([mean[torch.randint(0, 40, (60,), generator=generator)]
                   + 0.05 * torch.randn(60, 3, generator=generator, dtype=F64),
                   mean.mean(0) + 2.0 * torch.randn(40, 3, generator=generator, dtype=F64)])
    z, point = guide.closest_phase(x)
    d_ref, z_ref = dense_reference(x, mean)
    torch.testing.assert_close((x - point).norm(dim=-1), d_ref, rtol=0, atol=1e-6)
    torch.testing.assert_close(z, z_ref, rtol=0, atol=1e-3)
    # the point is the mean polyline at the returned phase
    j = (z * 39).floor().clamp(max=38).long()
    s = (z * 39 - j)[:, None]
    torch.testing.assert_close(point, torch.lerp(mean[j], mean[j + 1], s), rtol=0, atol=1e-12)


def test_windowed_phase_matches_the_reference_restricted_to_the_window(generator, smooth_promp,
                                                                        make_guide):
    promp = smooth_promp(seed=4)
    guide = make_guide(promp, n_steps=40, window=(0.05, 0.15))
    mean = guide.mean
    x = mean.mean(0) + 0.5 * torch.randn(80, 3, generator=generator, dtype=F64)
    prev = torch.rand(80, generator=generator, dtype=F64)
    z, point = guide.closest_phase(x, phase=prev)
    d_ref, z_ref = dense_reference(x, mean, prev - 0.05, prev + 0.15)
    torch.testing.assert_close((x - point).norm(dim=-1), d_ref, rtol=0, atol=1e-6)
    torch.testing.assert_close(z, z_ref, rtol=0, atol=1e-3)
    assert ((z >= prev - 0.05 - 1e-12) & (z <= prev + 0.15 + 1e-12)).all()
    # without a window the previous phase is ignored
    free = make_guide(promp, n_steps=40)
    torch.testing.assert_close(free.closest_phase(x, phase=prev)[0], free.closest_phase(x)[0])


def test_window_keeps_the_phase_on_its_turn_of_a_spiral(make_guide):
    curve = spiral()
    promp = curve_promp(curve)
    z0 = torch.tensor(0.2, dtype=F64)
    on_first = promp.trajectory(promp.mean, 400)[80]  # phase 0.2
    # move it outwards, past half the gap to the second turn (phase 0.2 + 2/3)
    radial = on_first / on_first.norm()
    x = (on_first + 0.07 * radial)[None]
    z_global, _ = make_guide(promp, n_steps=300).closest_phase(x)
    z_window, _ = make_guide(promp, n_steps=300, window=0.1).closest_phase(x, phase=z0[None])
    assert abs(float(z_global) - (0.2 + 2 / 3)) < 0.02, z_global
    assert abs(float(z_window) - 0.2) < 0.02, z_window


def test_kernel_handles_a_standing_start():
    # repeated points give zero-length segments: no NaN, the force still points home
    mean = torch.tensor([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], dtype=F64)
    x = torch.tensor([[-0.5, 0.3], [1.5, 0.2]], dtype=F64)
    z, point = closest_phase(x, mean)
    torch.testing.assert_close(point, torch.tensor([[0.0, 0.0], [1.5, 0.0]], dtype=F64))
    torch.testing.assert_close(z, torch.tensor([0.0, 2.5 / 3], dtype=F64))


# ----------------------------------------------------------------------------- batching
def test_batched_equals_loop(generator, smooth_promp, make_guide):
    guide = make_guide(smooth_promp(), window=0.2)
    x = guide.mean[::5][:10] + 0.05 * torch.randn(10, 3, generator=generator, dtype=F64)
    v = torch.randn(10, 3, generator=generator, dtype=F64)
    prev = torch.rand(10, generator=generator, dtype=F64)
    force, z = guide.force(x, v, phase=prev)
    for i in range(10):
        f_i, z_i = guide.force(x[i], v[i], phase=prev[i])
        assert f_i.shape == (3,) and z_i.shape == ()
        torch.testing.assert_close(f_i, force[i], rtol=1e-12, atol=1e-12)
        torch.testing.assert_close(z_i, z[i], rtol=1e-12, atol=1e-12)
    f2, z2 = guide.force(x.reshape(2, 5, 3), v.reshape(2, 5, 3), phase=prev.reshape(2, 5))
    torch.testing.assert_close(f2.reshape(10, 3), force, rtol=1e-12, atol=1e-12)
    torch.testing.assert_close(z2.reshape(10), z, rtol=1e-12, atol=1e-12)


def test_batched_promp_equals_one_guide_per_task(generator, smooth_promp, make_guide):
    batched = smooth_promp(batch_shape=(2,), seed=5)
    guide = make_guide(batched, sigma_ref=0.05)
    singles = [make_guide(batched.with_distribution(batched.mean[b], batched.cov[b]),
                         sigma_ref=0.05) for b in range(2)]
    x = 0.5 * torch.randn(4, 2, 3, generator=generator, dtype=F64)  # (users, tasks, D)
    v = torch.randn(4, 2, 3, generator=generator, dtype=F64)
    force, z = guide.force(x, v)
    assert force.shape == (4, 2, 3) and z.shape == (4, 2)
    for b, single in enumerate(singles):
        f_b, z_b = single.force(x[:, b], v[:, b])
        torch.testing.assert_close(force[:, b], f_b, rtol=1e-12, atol=1e-12)
        torch.testing.assert_close(z[:, b], z_b, rtol=1e-12, atol=1e-12)
    # one point for both tasks broadcasts
    f1, z1 = guide.force(x[0, 0], v[0, 0])
    assert f1.shape == (2, 3) and z1.shape == (2,)
    torch.testing.assert_close(f1[1], singles[1].force(x[0, 0], v[0, 0])[0])


def test_float32_matches_float64(generator, smooth_promp, make_guide):
    guide64 = make_guide(smooth_promp(), window=0.3)
    guide32 = make_guide(smooth_promp(), window=0.3).float()
    assert guide32.mean.dtype == torch.float32 and guide32.damping.dtype == torch.float32
    x = guide64.mean[::3] + 0.02 * torch.randn(20, 3, generator=generator, dtype=F64)
    v = torch.randn(20, 3, generator=generator, dtype=F64)
    prev = guide64.phases[::3]
    f64, z64 = guide64.force(x, v, phase=prev)
    f32, z32 = guide32.force(x.float(), v.float(), phase=prev.float())
    assert f32.dtype == torch.float32 and z32.dtype == torch.float32
    torch.testing.assert_close(f32.double(), f64, rtol=1e-4, atol=1e-3)
    torch.testing.assert_close(z32.double(), z64, rtol=0, atol=1e-5)


@pytest.mark.parametrize("relative", [True, False])
def test_gradcheck_in_float64(relative, generator, smooth_promp, make_guide):
    guide = make_guide(smooth_promp(), relative_damping=relative, window=0.2)
    x = (guide.mean[5:50:9] + 0.03 * torch.randn(5, 3, generator=generator, dtype=F64))
    v = torch.randn(5, 3, generator=generator, dtype=F64)
    prev = guide.phases[5:50:9]
    x.requires_grad_(True)
    v.requires_grad_(True)
    assert torch.autograd.gradcheck(lambda x, v: guide.force(x, v, phase=prev), (x, v))
    assert torch.autograd.gradcheck(lambda x: guide.closest_phase(x)[0], (x,))


# ----------------------------------------------------------------------------- bad input
def test_bad_inputs_name_the_argument(smooth_promp, make_guide):
    promp = smooth_promp()
    guide = make_guide(promp)
    x = torch.zeros(4, 3, dtype=F64)
    with pytest.raises(ValueError, match=r"x must have shape \(\*batch, D\) = \(\*batch, 3\)"
                       r".*\(4, 2\)"):
        guide.force(torch.zeros(4, 2), x)
    with pytest.raises(ValueError, match="v must have the shape of x"):
        guide.force(x, torch.zeros(4, 2))
    with pytest.raises(ValueError, match="x must be finite"):
        guide.force(torch.full((4, 3), math.nan), x)
    with pytest.raises(ValueError, match="v must be finite"):
        guide.force(x, torch.full((4, 3), math.inf))
    with pytest.raises(ValueError, match=r"phase must have shape \(\*S,\) = \(4,\)"):
        guide.force(x, x, phase=torch.zeros(3))
    with pytest.raises(ValueError, match=r"phase must lie in \[0, 1\]"):
        guide.force(x, x, phase=torch.full((4,), 2.0))
    with pytest.raises(TypeError, match="x must be a real floating tensor"):
        guide.force(torch.zeros(4, 3, dtype=torch.complex64), x)
    with pytest.raises(ValueError, match="batch shape of x"):
        make_guide(smooth_promp(batch_shape=(2,))).force(torch.zeros(3, 3), torch.zeros(3, 3))
    with pytest.raises(TypeError, match="promp must be a ProMP"):
        HapticGuidance("promp", stiffness_max=1.0)
    with pytest.raises(ValueError, match="n_steps must be >= 2"):
        HapticGuidance(promp, n_steps=1, stiffness_max=1.0)
    with pytest.raises(ValueError, match=r"stiffness_max must be > 0"):
        HapticGuidance(promp, stiffness_max=0.0)
    with pytest.raises(ValueError, match=r"stiffness_min must be >= 0"):
        HapticGuidance(promp, stiffness_max=1.0, stiffness_min=-1.0)
    with pytest.raises(ValueError, match="stiffness_min must be <= stiffness_max"):
        HapticGuidance(promp, stiffness_max=1.0, stiffness_min=2.0)
    with pytest.raises(ValueError, match=r"sigma_ref must be > 0"):
        HapticGuidance(promp, stiffness_max=1.0, sigma_ref=0.0)
    with pytest.raises(ValueError, match=r"damping must be a number or have shape \(D,\) = "
                       r"\(3,\), got \(2,\)"):
        HapticGuidance(promp, stiffness_max=1.0, damping=torch.ones(2))
    with pytest.raises(ValueError, match="damping must be finite"):
        HapticGuidance(promp, stiffness_max=1.0, damping=math.inf)
    with pytest.raises(ValueError, match="window"):
        HapticGuidance(promp, stiffness_max=1.0, window=-0.1)
    with pytest.raises(ValueError, match="window must be a phase width"):
        HapticGuidance(promp, stiffness_max=1.0, window=(0.1, 0.1, 0.1))


# ----------------------------------------------------------------------------- example



"""Phases from times, arc length and dynamic time warping, against closed forms and an
enumeration of warping paths."""

import itertools

import numpy as np
import pytest
import torch

from torch_rwpo import ProMP
from torch_rwpo.basis import gaussian_basis
from torch_rwpo.fitting.phases import (
    aligned_phases,
    dtw_path,
    phases_from_arc_length,
    phases_from_times,
)


def curve(u: torch.Tensor) -> torch.Tensor:
    """A 2D path at progress u in [0, 1] (a loop that never crosses itself)."""
    return torch.stack([torch.cos(3 * u) + u, torch.sin(2 * u) * (1 + u)], dim=-1)


def test_phases_from_times_are_the_elapsed_fraction():
    z = phases_from_times([torch.tensor([2.0, 2.5, 4.0, 6.0])])
    assert z[0].dtype == torch.float64 and z[0].tolist() == [0.0, 0.125, 0.5, 1.0]
    with pytest.raises(ValueError, match=r"times\[0\] must be finite and strictly increasing"):
        phases_from_times([torch.tensor([0.0, 1.0, 1.0])])
    with pytest.raises(TypeError, match="a dataset without times has times=None"):
        phases_from_times(None)


def test_arc_length_phases_do_not_depend_on_the_speed():
    """A straight line travelled with any monotone speed profile s(t): the arc-length phase
    of each step is s(t) / s(1), whatever the profile."""
    t = torch.linspace(0, 1, 60, dtype=torch.float64)
    for s in (t, t**3, torch.sin(torch.pi * t / 2), 0.5 - 0.5 * torch.cos(torch.pi * t)):
        line = torch.stack([2 * s, -s, 0.5 * s], dim=-1)
        z = phases_from_arc_length([line])[0]
        torch.testing.assert_close(z, (s - s[0]) / (s[-1] - s[0]), rtol=0, atol=1e-12)
    still = torch.ones(5, 2, dtype=torch.float64)
    assert phases_from_arc_length([still])[0].tolist() == [0.0, 0.25, 0.5, 0.75, 1.0]
    # through a map: the arc length of the mapped path
    z = phases_from_arc_length([t[:, None]], map=lambda y: torch.cat([y, y**2], -1))[0]
    assert float(z[-1]) == 1.0 and bool((z.diff() > 0).all())


def _brute_dtw(a, b):
    """The least summed cost over every monotone path from (0, 0) to (n-1, m-1)."""
    n, m = len(a), len(b)
    best = np.inf
    moves = [(1, 1), (1, 0), (0, 1)]
    for length in range(max(n, m), n + m):
        for seq in itertools.product(moves, repeat=length - 1):
            i = j = 0
            cost = np.linalg.norm(a[0] - b[0])
            for di, dj in seq:
                i, j = i + di, j + dj
                if i >= n or j >= m:
                    break
                cost += np.linalg.norm(a[i] - b[j])
            else:
                if (i, j) == (n - 1, m - 1):
                    best = min(best, cost)
    return best


def test_dtw_path_is_the_cheapest_monotone_path():
    rng = np.random.default_rng(0)
    for _ in range(30):
        n, m = rng.integers(1, 5, size=2)
        a, b = rng.standard_normal((n, 2)), rng.standard_normal((m, 2))
        path = dtw_path(a, b)
        assert tuple(path[0]) == (0, 0) and tuple(path[-1]) == (n - 1, m - 1)
        steps = np.diff(path, axis=0)
        assert ((steps >= 0) & (steps <= 1)).all() and (steps.sum(1) >= 1).all()
        cost = np.linalg.norm(a[path[:, 0]] - b[path[:, 1]], axis=-1).sum()
        assert cost == pytest.approx(_brute_dtw(a, b), rel=1e-12)


def test_aligned_phases_recover_the_warps_of_one_path():
    """Demonstrations of the same path at different speeds: step t of demo i sits at
    progress u = w_i(t) on the path; aligned to the evenly sampled reference, its phase
    is w_i(t), to about the reference's step."""
    t = torch.linspace(0, 1, 120, dtype=torch.float64)
    warps = [t, t**1.8, 1 - (1 - t) ** 2, 0.5 - 0.5 * torch.cos(torch.pi * t)]
    demos = [curve(w) for w in warps]
    z = aligned_phases(demos, reference=0)
    for w, zi in zip(warps, z, strict=True):
        assert float(zi[0]) == 0.0 and float(zi[-1]) == 1.0 and bool((zi.diff() >= 0).all())
        assert float((zi - w).abs().max()) < 3 / 119
    assert aligned_phases(demos)[0].shape == (120,)  # the medoid as reference
    with pytest.raises(ValueError, match=r"reference must be a demonstration's index"):
        aligned_phases(demos, reference=4)


def test_fit_at_given_phases_recovers_the_weights():
    """Demonstrations sampled at uneven phases from known weights: the fit at those phases
    gives the weights back (and the evenly spaced fit does not)."""
    g = torch.Generator().manual_seed(0)
    k = 8
    w = torch.randn(3, 2 * k, dtype=torch.float64, generator=g)
    phases = [torch.sort(torch.rand(70, dtype=torch.float64, generator=g)).values
              for _ in range(3)]
    for z in phases:
        z[0], z[-1] = 0.0, 1.0
    demos = [(gaussian_basis(z, k) @ wi.reshape(2, k).T) for z, wi in zip(phases, w,
                                                                         strict=True)]
    p = ProMP(2, k, dtype=torch.float64, ridge=0.0)
    torch.testing.assert_close(p.demo_weights(demos, phases=phases), w, rtol=0, atol=1e-8)
    assert float((p.demo_weights(demos) - w).abs().max()) > 1e-2
    p.fit(demos, phases=phases)
    torch.testing.assert_close(p.mean, w.mean(0), rtol=0, atol=1e-8)
    with pytest.raises(ValueError, match=r"phases\[1\] must have shape \(T_i,\) = \(70,\)"):
        p.fit(demos, phases=[phases[0], phases[1][:5], phases[2]])
    with pytest.raises(ValueError, match=r"phases\[0\] must be non-decreasing in \[0, 1\]"):
        p.fit(demos, phases=[phases[0].flip(0), *phases[1:]])
    with pytest.raises(ValueError, match=r"phases must be a list of one \(T_i,\) tensor per "
                                         r"demonstration \(3\), got 2"):
        p.fit(demos, phases=phases[:2])

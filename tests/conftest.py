"""Shared test settings: headless plotting and rendering, deterministic seeds."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402
import torch  # noqa: E402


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

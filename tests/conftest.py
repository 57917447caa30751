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

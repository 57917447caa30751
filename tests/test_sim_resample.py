"""Resampling the servo reference at the time step."""

import numpy as np

from torch_rwpo.sim.resample import resample


def test_resample_is_exact_for_quadratics():
    t = np.linspace(0.0, 2.0, 11)
    coef = np.array([0.3, -1.0, 0.5])
    traj = (coef[0] + coef[1] * t + coef[2] * t * t)[None, :, None] * np.ones(7)
    q, qd = resample(traj, 2.0, 0.002)
    tk = np.arange(1001) * 0.002
    np.testing.assert_allclose(q[0, :, 3], coef[0] + coef[1] * tk + coef[2] * tk * tk,
                               atol=1e-12)
    np.testing.assert_allclose(qd[0, :, 3], coef[1] + 2 * coef[2] * tk, atol=1e-10)
    # it passes through every sample
    np.testing.assert_allclose(q[0, ::100], traj[0], atol=1e-12)

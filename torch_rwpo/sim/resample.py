"""The servo reference: trajectories sampled over a duration, resampled at the time step."""

from __future__ import annotations

import numpy as np

__all__ = ["resample"]


def resample(traj: np.ndarray, duration: float, timestep: float) -> tuple[np.ndarray,
                                                                          np.ndarray]:
    """Positions and velocities of trajectories at every time step (cubic Hermite).

    The T samples of a trajectory lie evenly over ``duration``, at ``t_j = j h`` with
    ``h = duration / (T - 1)``. Between samples the reference is the cubic Hermite
    interpolant whose slopes are the samples' second-order finite differences
    (``numpy.gradient``): it passes through every sample, is continuous in velocity, and
    reproduces quadratic trajectories exactly.

    Parameters
    ----------
    traj : numpy.ndarray
        ``(S, T, D)`` trajectories, T >= 2.
    duration : float
        Seconds from the first sample to the last (> 0).
    timestep : float
        Seconds between the returned steps.

    Returns
    -------
    q, qd : numpy.ndarray
        ``(S, n + 1, D)`` positions and velocities at ``t_k = min(k timestep, duration)``,
        ``n = max(1, round(duration / timestep))``.
    """
    n_samples = traj.shape[-2]
    h = duration / (n_samples - 1)
    slope = np.gradient(traj, h, axis=-2, edge_order=2 if n_samples > 2 else 1)
    n = max(1, round(duration / timestep))
    t = np.minimum(np.arange(n + 1) * timestep, duration)
    j = np.minimum((t / h).astype(np.int64), n_samples - 2)
    s = (t / h - j)[:, None]  # (n + 1, 1), in [0, 1]
    y0, y1 = traj[:, j], traj[:, j + 1]  # (S, n + 1, D)
    m0, m1 = h * slope[:, j], h * slope[:, j + 1]
    s2, s3 = s * s, s * s * s
    q = ((2 * s3 - 3 * s2 + 1) * y0 + (s3 - 2 * s2 + s) * m0 + (3 * s2 - 2 * s3) * y1
         + (s3 - s2) * m1)
    qd = ((6 * s2 - 6 * s) * (y0 - y1) + (3 * s2 - 4 * s + 1) * m0 + (3 * s2 - 2 * s) * m1) / h
    return q, qd

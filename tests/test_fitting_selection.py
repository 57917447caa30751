"""n_basis by cross-validation: on data of a known K, and on real handwriting (LASA)."""

import pytest
import torch

from torch_rwpo import ProMP
from torch_rwpo.fitting.selection import choose_n_basis


def test_the_chosen_k_is_near_the_k_that_made_the_data():
    """Demonstrations drawn from a ProMP with K = 8 plus observation noise: too few basis
    functions cannot follow them, too many fit the noise; the chosen K lies in 6-12, and
    its held-out log-likelihood is the best of all tried."""
    g = torch.Generator().manual_seed(0)
    truth = ProMP(2, 8, dtype=torch.float64)
    truth.mean = 2 * torch.randn(16, dtype=torch.float64, generator=g)
    factor = 0.3 * torch.randn(16, 16, dtype=torch.float64, generator=g)
    truth.cov = factor @ factor.T / 16
    trajectories = truth.sample(16, 60, generator=g)
    demos = list(trajectories + 0.02 * torch.randn(trajectories.shape, dtype=torch.float64,
                                                   generator=g))
    chosen = choose_n_basis(demos, (3, 4, 6, 8, 10, 12, 20, 40))
    assert 6 <= chosen.n_basis <= 12
    means = {k: float(s.log_likelihood.mean()) for (k, _), s in chosen.scores.items()}
    assert means[chosen.n_basis] == max(means.values())
    assert means[3] < means[chosen.n_basis] - 1.0 and means[40] < means[chosen.n_basis]
    rows = chosen.rows()
    assert [r[0] for r in rows] == [3, 4, 6, 8, 10, 12, 20, 40]
    assert [r[-1] for r in rows].count("best") == 1


def test_on_real_handwriting_the_chosen_k_beats_the_fixed_ones():
    """Seven human demonstrations of each of three LASA shapes (every 20th of 1,000 steps):
    the cross-validated K predicts the held-out demonstration at least as well as each
    fixed K on every shape, and a ridge grid is searched alongside."""
    from torch_rwpo.data.lasa import read_lasa

    for name in ("Angle", "Sshape", "WShape"):
        demos = [y[::20] for y in read_lasa(name, dtype=torch.float64).trajectories]
        chosen = choose_n_basis(demos, (4, 6, 10, 15), ridges=(1e-11, 1e-3))
        best = float(chosen.scores[(chosen.n_basis, chosen.ridge)].log_likelihood.mean())
        assert all(best >= float(s.log_likelihood.mean()) for s in chosen.scores.values())
        assert len(chosen.scores) == 8


def test_bad_candidates_are_named():
    demos = [torch.zeros(5, 1, dtype=torch.float64) + i for i in range(3)]
    with pytest.raises(ValueError, match=r"every candidate K \(\[6, 8\]\) exceeds the shortest "
                                         r"demonstration's 5 steps"):
        choose_n_basis(demos, (6, 8))
    with pytest.raises(ValueError, match="candidates"):
        choose_n_basis(demos, (1,))

"""Amortised adaptation of the iiwa task: targets, the network, its distances, training."""

import pytest
import torch

from torch_rwpo import Penalties, ProMP, ViaPoint
from torch_rwpo.basis import weights_to_trajectory
from torch_rwpo.tasks.amortised import (
    IIWA_TARGET_RADIUS,
    ViaPointNetwork,
    sample_iiwa_targets,
    train_network,
    via_point_distances,
)
from torch_rwpo.tasks.iiwa import IIWA_TASK, IIWA_TASK_PHASES, iiwa_promp


@pytest.fixture(scope="module")
def base(iiwa_scenario):
    return iiwa_promp(iiwa_scenario)


def test_targets_lie_in_the_cubes_are_reachable_and_seeded(iiwa_kin):
    t = sample_iiwa_targets(iiwa_kin, 20, generator=torch.Generator().manual_seed(0))
    assert t.shape == (20, 3, 3) and t.dtype == iiwa_kin.dtype
    assert bool(((t - IIWA_TASK).abs() <= IIWA_TARGET_RADIUS).all())
    assert float(iiwa_kin.inverse(t.reshape(-1, 3)).error.max()) <= 1e-3
    again = sample_iiwa_targets(iiwa_kin, 20, generator=torch.Generator().manual_seed(0))
    assert torch.equal(t, again)
    with pytest.raises(ValueError, match="choose a smaller radius"):
        sample_iiwa_targets(iiwa_kin, 20, radius=5.0, generator=torch.Generator().manual_seed(0))


def test_an_untrained_network_predicts_the_fitted_promp(base):
    net = ViaPointNetwork(base, centre=IIWA_TASK, hidden=16)
    targets = IIWA_TASK + 0.05 * torch.randn(4, 3, 3, generator=torch.Generator().manual_seed(1))
    torch.testing.assert_close(net(targets), base.mean.expand(4, -1))
    promp = net.promp(targets)
    assert isinstance(promp, ProMP) and promp.batch_shape == (4,)
    torch.testing.assert_close(promp.cov[2], base.cov)
    with pytest.raises(ValueError, match=r"targets must have shape \(\*batch, M, P\)"):
        net(torch.zeros(4, 2, 3))
    with pytest.raises(TypeError, match="base must be an unbatched ProMP"):
        ViaPointNetwork(base.expand(2), centre=IIWA_TASK)


def test_distances_equal_the_via_points_task_by_task(iiwa_kin, base):
    g = torch.Generator().manual_seed(2)
    targets = IIWA_TASK + 0.05 * torch.randn(3, 3, 3, generator=g)
    weights = base.mean + 0.05 * torch.randn(3, base.n_weights, generator=g)
    basis = base.basis(40)
    d = via_point_distances(weights, targets, iiwa_kin, basis)
    assert d.shape == (3, 3)
    for b in range(3):
        traj = weights_to_trajectory(weights[b], basis)
        for m, z in enumerate(IIWA_TASK_PHASES):
            expected = ViaPoint(targets[b, m], phase=z, map=iiwa_kin.position)(traj)
            torch.testing.assert_close(d[m, b], expected)
    with pytest.raises(ValueError, match="phases must have one entry per via point"):
        via_point_distances(weights, targets, iiwa_kin, basis, phases=(0.0, 1.0))


@pytest.mark.outcome
def test_training_lowers_the_distances_of_unseen_tasks(iiwa_kin, base):
    torch.manual_seed(0)
    net = ViaPointNetwork(base, centre=IIWA_TASK, hidden=64)
    unseen = sample_iiwa_targets(iiwa_kin, 32, generator=torch.Generator().manual_seed(3))
    basis = base.basis(50)
    with torch.no_grad():
        before = via_point_distances(net(unseen), unseen, iiwa_kin, basis)
    log = train_network(net, iiwa_kin, steps=60, batch_size=32, lr=3e-3,
                        penalties=Penalties(length=0.03, jerk=20.0, map=iiwa_kin.position),
                        generator=torch.Generator().manual_seed(4))
    with torch.no_grad():
        after = via_point_distances(net(unseen), unseen, iiwa_kin, basis)
    assert log.loss.shape == (60,) and bool(torch.isfinite(log.loss).all())
    assert float(after.median()) < 0.5 * float(before.median()), (before.median(),
                                                                   after.median())
    assert not net.training
    with pytest.raises(TypeError, match="network must be a ViaPointNetwork"):
        train_network(torch.nn.Linear(2, 2), iiwa_kin, steps=1)
    with pytest.raises(TypeError, match="penalties must be a Penalties"):
        train_network(net, iiwa_kin, steps=1, penalties="jerk")

"""The amortised network trained from RWPO solutions: the dataset, the loss, generalisation."""

import copy

import pytest
import torch

from torch_rwpo.app.many import solve_many
from torch_rwpo.app.many.solutions import read_solutions
from torch_rwpo.app.many.taskset import iiwa_task_set
from torch_rwpo.tasks.amortised import (
    IIWA_TARGET_RADIUS,
    ViaPointNetwork,
    sample_iiwa_targets,
    via_point_distances,
)
from torch_rwpo.tasks.amortised_solutions import Solutions, train_on_solutions
from torch_rwpo.tasks.iiwa import IIWA_TASK, iiwa_promp

# a cheap RWPO per task: its solutions are rough (several cm), the network learns from them
SETTINGS = {"iterations": 10, "samples": 32, "relevance_samples": 200}


@pytest.fixture(scope="module")
def base(iiwa_scenario):
    return iiwa_promp(iiwa_scenario)


def _solutions(n: int, n_weights: int, dtype=torch.float32, seed: int = 0) -> Solutions:
    g = torch.Generator().manual_seed(seed)
    return Solutions(targets=IIWA_TASK.to(dtype) + 0.05 * torch.randn(n, 3, 3, generator=g,
                                                                     dtype=dtype),
                     mean=torch.randn(n, n_weights, generator=g, dtype=dtype),
                     var=torch.rand(n, n_weights, generator=g, dtype=dtype) + 0.01,
                     ids=[f"t{i}" for i in range(n)])


def test_solutions_check_their_shapes():
    good = _solutions(3, 8)
    assert len(good) == 3 and good.ids == ("t0", "t1", "t2")
    cases = [({"targets": good.targets[0]}, r"targets must have shape \(n, M, P\)"),
             ({"mean": good.mean[:2]}, r"mean must have shape \(n, N\) = \(3, N\)"),
             ({"var": good.var[:, :4]}, "var must have the shape of mean"),
             ({"var": -good.var}, "var must be > 0"),
             ({"ids": ["a"]}, "ids must have one entry per task"),
             ({"mean": good.mean.long()}, "mean must be a floating tensor")]
    fields = {"targets": good.targets, "mean": good.mean, "var": good.var, "ids": good.ids}
    for change, match in cases:
        with pytest.raises((ValueError, TypeError), match=match):
            Solutions(**{**fields, **change})


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("precision", [False, True])
def test_the_first_loss_is_the_weighted_error_of_the_fitted_promp(base, dtype, precision):
    """An untrained network predicts the base ProMP's mean: the first step's loss is the
    (precision-)weighted squared error of that mean, computed here in float64."""
    promp = copy.deepcopy(base).to(dtype)
    net = ViaPointNetwork(promp, centre=IIWA_TASK, hidden=8)
    one = _solutions(1, promp.n_weights, dtype=dtype, seed=1)
    log = train_on_solutions(net, one, steps=2, batch_size=5, precision=precision,
                             generator=torch.Generator().manual_seed(0))
    error = (promp.mean.double() - one.mean[0].double()).square()
    weight = 1 / one.var[0].double() if precision else torch.ones_like(error)
    expected = (weight * error).sum() / weight.sum()
    torch.testing.assert_close(log.loss[0], expected, rtol=1e-5 if dtype == torch.float32
                               else 1e-12, atol=0)
    assert not net.training and next(net.parameters()).dtype == dtype


def test_bad_training_arguments_are_named(base):
    net = ViaPointNetwork(base, centre=IIWA_TASK, hidden=8)
    with pytest.raises(TypeError, match="network must be a ViaPointNetwork"):
        train_on_solutions(torch.nn.Linear(2, 2), _solutions(2, base.n_weights))
    with pytest.raises(TypeError, match="solutions must be a Solutions"):
        train_on_solutions(net, {"mean": base.mean})
    with pytest.raises(ValueError, match="solutions.mean must have the network's N = 147"):
        train_on_solutions(net, _solutions(2, 10), steps=1)
    moved = _solutions(2, base.n_weights)
    flat = Solutions(targets=moved.targets[:, :2], mean=moved.mean, var=moved.var,
                     ids=moved.ids)
    with pytest.raises(ValueError, match=r"solutions.targets must have shape \(n, M, P\) = "
                                         r"\(n, 3, 3\)"):
        train_on_solutions(net, flat, steps=1)
    with pytest.raises(TypeError, match="precision must be True or False"):
        train_on_solutions(net, moved, steps=1, precision=1)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """48 iiwa tasks (via points in the training cubes) solved by a many-task run, read
    back from its shards."""
    tasks = iiwa_task_set(48, seed=1000, spread=IIWA_TARGET_RADIUS, settings=SETTINGS)
    out = tmp_path_factory.mktemp("solutions")
    assert not solve_many(tasks, out, batch_size=48).failed
    return read_solutions(tasks, out)


@pytest.mark.outcome
def test_a_network_trained_on_rwpo_solutions_generalises_to_unseen_tasks(iiwa_kin, base,
                                                                         dataset):
    unseen = sample_iiwa_targets(iiwa_kin, 32, generator=torch.Generator().manual_seed(3))
    basis = base.basis(50)
    torch.manual_seed(0)
    net = ViaPointNetwork(base, centre=IIWA_TASK, hidden=64)
    log = train_on_solutions(net, dataset, steps=100, batch_size=32, lr=1e-2,
                             generator=torch.Generator().manual_seed(4))
    with torch.no_grad():
        trained = via_point_distances(net(unseen), unseen, iiwa_kin, basis).sum(0)
    # baselines: the demonstrations' ProMP (the untrained network) and the dataset's
    # average solution, the same weights for every task (measured: the trained network's
    # median summed distance is 0.47 and 0.54 of theirs, and it is closer on 32/32 tasks)
    untrained = via_point_distances(base.mean.expand(32, -1), unseen, iiwa_kin, basis).sum(0)
    average = via_point_distances(dataset.mean.mean(0).expand(32, -1), unseen, iiwa_kin,
                                  basis).sum(0)
    assert bool(torch.isfinite(log.loss).all()) and log.loss[-10:].mean() < log.loss[:10].mean()
    for baseline in (untrained, average):
        assert float(trained.median()) < 0.7 * float(baseline.median()), (
            trained.median(), baseline.median())
        assert int((trained < baseline).sum()) >= 28, (trained, baseline)

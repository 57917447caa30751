"""The seeded task families of bench_quality.py: well formed, seeded, solvable."""

import pytest
import torch

from torch_rwpo import RWPO, ViaPoint
from torch_rwpo.tasks.families import FAMILIES, route_3d


@pytest.mark.parametrize("name", [n for n in FAMILIES if "iiwa" not in n])
def test_every_family_builds_seeded_tasks(name):
    build, seeds = FAMILIES[name]
    task, again = build(seeds[0]), build(seeds[0])
    assert torch.equal(task.promp.mean, again.promp.mean)
    assert all(torch.equal(a.target, b.target) for a, b in
               zip(task.via_points, again.via_points, strict=True))
    assert task.via_points and task.scale > 0 and task.iterations > 0
    assert task.promp.n_dofs == task.demos[0].shape[-1]
    other = build(seeds[1])
    assert not torch.equal(task.promp.mean, other.promp.mean)


def test_route_3d_phases_and_offsets():
    for seed in range(4):
        free, mixed = route_3d(seed, far=True), route_3d(seed, far=True, mixed=True)
        m = 4 + seed % 2
        assert [v.phase for v in free.via_points] == [None] * m
        assert [v.phase for v in mixed.via_points] == [0.0, *([None] * (m - 2)), 1.0]
        mean = free.promp.mean_trajectory(400)
        closest = torch.stack([(mean - v.target).norm(dim=-1).min() for v in free.via_points])
        # 0.1-0.25 m off the path they were placed on, in random directions (some along it)
        assert float(closest.mean()) > 0.05 and bool((closest < 0.3).all())


@pytest.mark.outcome
def test_route_3d_far_tasks_are_reached_at_the_defaults():
    """A rate over seeds, not one seed at its edge: the default route reaches >= 5 of 6 far
    tasks of each kind (bench_quality.py measures 50 of each)."""
    reached = 0
    for seed in range(3):
        for mixed in (False, True):
            task = route_3d(seed, far=True, mixed=mixed)
            opt = RWPO(task.promp, task.objectives, samples=task.samples, n_steps=task.n_steps,
                       generator=torch.Generator().manual_seed(seed))
            report = opt.run(task.iterations).report
            reached += bool((report.distance <= 0.01 * task.scale).all())
            assert all(isinstance(o, ViaPoint) for o in task.objectives)
    assert reached >= 5

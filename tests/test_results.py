"""Results files: round trip, atomic write, clear errors."""

import pytest
import torch

from torch_rwpo import RWPO, __version__
from torch_rwpo.relevance import PCCRelevance
from torch_rwpo.results import load_result, save_result
from torch_rwpo.tasks.scenarios import cartesian_scenario


@pytest.fixture(scope="module")
def result():
    scenario = cartesian_scenario(3)
    opt = RWPO(scenario.promp(), scenario.objectives(), samples=30, n_steps=40,
               relevance=PCCRelevance(samples=200), generator=torch.Generator().manual_seed(0))
    return opt.run(3)


def test_round_trip(result, tmp_path):
    path = save_result(result, tmp_path / "r.pt", config={"scenario": "3D", "beta": 200.0})
    assert not (tmp_path / "r.pt.tmp").exists()
    loaded = load_result(path)
    assert loaded.version == __version__ and loaded.config == {"scenario": "3D", "beta": 200.0}
    r = loaded.result
    assert torch.equal(r.promp.mean, result.promp.mean)
    assert torch.equal(r.promp.cov, result.promp.cov)
    assert r.promp.n_basis == result.promp.n_basis and r.promp.width == result.promp.width
    assert torch.equal(r.relevances, result.relevances)
    assert torch.equal(r.history.distance_mean, result.history.distance_mean)
    assert r.objective_names == result.objective_names and r.iterations == 3
    torch.testing.assert_close(r.promp.mean_trajectory(20), result.promp.mean_trajectory(20))
    # what a reader needs to rebuild the objectives, and how each one ended
    assert r.n_steps == 40 and r.phases == [None, None, None]
    assert all(torch.equal(a, b) for a, b in zip(r.targets, result.targets, strict=True))
    assert torch.equal(r.targets[0], cartesian_scenario(3).via_points[0])
    for field in ("distance", "spread", "tolerance", "reached", "collapsed"):
        assert torch.equal(getattr(r.report, field), getattr(result.report, field))


def test_load_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="result file not found"):
        load_result(tmp_path / "missing.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a torch file")
    with pytest.raises(ValueError, match="is not a torch_rwpo result file"):
        load_result(tmp_path / "junk.pt")
    torch.save({"format": "other"}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="expected 'torch_rwpo.result/2'"):
        load_result(tmp_path / "other.pt")

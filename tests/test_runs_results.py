"""Results files: round trip, atomic write, clear errors."""

import pytest
import torch

from torch_rwpo import RWPO, __version__
from torch_rwpo.relevance import PCCRelevance
from torch_rwpo.runs.results import load_result, save_result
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
    for field in ("distance", "spread", "tolerance", "reached", "collapsed", "stalled"):
        assert torch.equal(getattr(r.report, field), getattr(result.report, field))


def test_a_report_without_stalled_loads_as_not_stalled(result, tmp_path):
    """Result files written before the report had ``stalled`` (torch_rwpo 0.1) load."""
    from torch_rwpo.runs.files import save_checked

    data = _saved_dict(result, tmp_path)
    data["report"].pop("stalled")
    loaded = load_result(save_checked(data, tmp_path / "old_report.pt")).result
    assert loaded.report.stalled.dtype == torch.bool
    assert not bool(loaded.report.stalled.any())
    assert torch.equal(loaded.report.reached, result.report.reached)


def test_load_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="result file not found"):
        load_result(tmp_path / "missing.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a torch file")
    with pytest.raises(ValueError, match="is not a torch_rwpo result file"):
        load_result(tmp_path / "junk.pt")
    torch.save({"format": "other"}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="expected 'torch_rwpo.result/3'"):
        load_result(tmp_path / "other.pt")


def _flip_a_bit(src, dst, member="data/0", byte=2, bit=0x10):
    """Copy a torch zip file with one bit of one stored tensor flipped (the zip's CRC is
    left as it was: torch does not check it)."""
    import struct
    import zipfile

    data = bytearray(src.read_bytes())
    info = next(i for i in zipfile.ZipFile(src).infolist() if i.filename.endswith(member))
    n, m = struct.unpack("<HH", data[info.header_offset + 26:info.header_offset + 30])
    data[info.header_offset + 30 + n + m + byte] ^= bit
    dst.write_bytes(bytes(data))


def test_a_flipped_bit_is_refused_naming_the_file(result, tmp_path):
    path = save_result(result, tmp_path / "r.pt")
    for member in ("data/0", "data/3"):
        bad = tmp_path / f"flipped{member[-1]}.pt"
        _flip_a_bit(path, bad, member)
        # torch itself loads the file without a word (the wrong number comes back)
        assert torch.load(bad, weights_only=True) is not None
        with pytest.raises(ValueError, match=rf"flipped{member[-1]}.pt: the content of this "
                                             r"result file does not match its checksum"):
            load_result(bad)


def _saved_dict(result, tmp_path):
    path = save_result(result, tmp_path / "r.pt", config={"a": 1})
    data = torch.load(path, weights_only=True)
    data.pop("sha256")
    return data


@pytest.mark.parametrize("edit, message", [
    (lambda d: d.update(relevances="junk"),
     r"entry 'relevances' must be a floating tensor of shape \(O, \*batch, N\)"),
    (lambda d: d.update(iterations=-5), r"entry 'iterations' must be an int >= 0, got int -5"),
    (lambda d: d.update(iterations=True), r"entry 'iterations' must be an int"),
    (lambda d: d["history"].update(cost_mean=torch.zeros(2, 3, dtype=torch.float64)),
     r"entry 'history.cost_mean' must be a torch.float64 tensor of shape \(iterations, O, "
     r"\*batch\) = \(3, 3\)"),
    (lambda d: d["history"].pop("cost_max"), r"entry 'history' must have the keys .* missing "
                                             r"\['cost_max'\]"),
    (lambda d: d.update(relevances=d["relevances"] * 2 + 1), r"'relevances' must lie in \[0, 1\]"),
    (lambda d: d["promp"].update(mean=d["promp"]["mean"] * float("nan")),
     r"entry 'promp.mean' holds NaN/Inf"),
    (lambda d: d["promp"].update(n_basis=0), r"entry 'promp.n_basis' must be an int >= 1"),
    (lambda d: d.update(objective_names=["a"]), r"entry 'objective_names' must be a list of 3"),
    (lambda d: d.update(phases=[None, 1.5, None]), r"entry 'phases\[1\]' must be a finite "
                                                   r"number >= 0 <= 1 or None, got float 1.5"),
    (lambda d: d["report"].update(reached=torch.zeros(3)),
     r"entry 'report.reached' must be a torch.bool tensor"),
    (lambda d: d.update(seconds=float("inf")), r"entry 'seconds' must be a finite number"),
    (lambda d: d.update(config=[1]), r"entry 'config' must be a dict"),
    (lambda d: d.pop("n_steps"), r"is an incomplete torch_rwpo result file: it has no entry "
                                 r"'n_steps'"),
])
def test_malformed_content_is_refused_naming_the_entry(result, tmp_path, edit, message):
    from torch_rwpo.runs.files import save_checked

    data = _saved_dict(result, tmp_path)
    edit(data)
    path = save_checked(data, tmp_path / "edited.pt")  # a valid checksum of bad content
    with pytest.raises(ValueError, match=message) as err:
        load_result(path)
    assert str(path) in str(err.value) and "\n" not in str(err.value)


def test_a_checkpoint_or_an_old_result_is_named_for_what_it_is(result, tmp_path):
    from torch_rwpo.runs.files import save_checked

    save_checked({"format": "torch_rwpo.checkpoint/2"}, tmp_path / "ck.pt")
    with pytest.raises(ValueError, match=r"ck.pt is not a torch_rwpo result file: it is a "
                                         r"torch_rwpo.checkpoint/2 file"):
        load_result(tmp_path / "ck.pt")
    data = _saved_dict(result, tmp_path)
    torch.save({**data, "format": "torch_rwpo.result/2"}, tmp_path / "old.pt")
    with pytest.raises(ValueError, match=r"old.pt is not a torch_rwpo result file: it is a "
                                         r"torch_rwpo.result/2 file \(expected "
                                         r"'torch_rwpo.result/3'\)"):
        load_result(tmp_path / "old.pt")

"""Demonstrations: the synthetic generator and the file loaders."""

import numpy as np
import pytest
import torch

from torch_rwpo.demos import cut_demos, load_demos, minimum_jerk, synthetic_demos

WAYPOINTS = torch.tensor([[0.0, 0.0], [1.0, 0.5], [2.0, 0.0]], dtype=torch.float64)


def test_minimum_jerk_profile():
    s = torch.linspace(0, 1, 101, dtype=torch.float64)
    y = minimum_jerk(s)
    assert y[0] == 0 and y[-1] == 1 and y[50] == pytest.approx(0.5)
    assert (torch.diff(y) >= 0).all()
    # the closed form 10 s^3 - 15 s^4 + 6 s^5 at every interior point (numpy's Horner
    # evaluation of the coefficients), which smoothstep 3 s^2 - 2 s^3 is not
    closed_form = np.polyval([6.0, -15.0, 10.0, 0.0, 0.0, 0.0], s.numpy())
    np.testing.assert_allclose(y.numpy(), closed_form, rtol=0, atol=1e-15)
    assert float(minimum_jerk(torch.tensor(0.25, dtype=torch.float64))) == pytest.approx(
        0.103515625, abs=1e-15)  # smoothstep: 0.15625
    # rest to rest: velocity and acceleration vanish at both ends (central differences)
    h = 1e-4
    ends = torch.tensor([h, 1 - h], dtype=torch.float64)
    velocity = (minimum_jerk(ends + h) - minimum_jerk(ends - h)) / (2 * h)
    acceleration = (minimum_jerk(ends + h) - 2 * minimum_jerk(ends)
                    + minimum_jerk(ends - h)) / h**2
    assert float(velocity.abs().max()) < 1e-6 and float(acceleration.abs().max()) < 1e-2
    assert minimum_jerk(torch.tensor([-1.0, 2.0])).tolist() == [0.0, 1.0]


def test_noise_free_demos_start_and_end_at_the_waypoints():
    demos = synthetic_demos(WAYPOINTS, n=3, noise=0.0, lengths=(50, 80),
                            generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    for y in demos:
        assert 50 <= y.shape[0] <= 80 and y.shape[1] == 2
        torch.testing.assert_close(y[0], WAYPOINTS[0])
        torch.testing.assert_close(y[-1], WAYPOINTS[-1])
        # smooth: second differences small compared with the path
        assert torch.diff(y, n=2, dim=0).abs().max() < 0.01
        # passes near the middle waypoint
        assert torch.linalg.vector_norm(y - WAYPOINTS[1], dim=-1).min() < 0.2


def test_demos_vary_with_noise_and_are_reproducible():
    a = synthetic_demos(WAYPOINTS, n=4, generator=torch.Generator().manual_seed(1))
    b = synthetic_demos(WAYPOINTS, n=4, generator=torch.Generator().manual_seed(1))
    assert all(torch.equal(x, y) for x, y in zip(a, b, strict=True))
    assert len({y.shape[0] for y in a}) > 1 or not torch.equal(a[0], a[1])


def test_generator_bad_input():
    with pytest.raises(ValueError, match=r"waypoints must have shape \(M, D\) with M >= 2"):
        synthetic_demos(torch.zeros(1, 3))
    with pytest.raises(ValueError, match="min <= max"):
        synthetic_demos(WAYPOINTS, lengths=(50, 10))
    with pytest.raises(ValueError, match=r"overlap must lie in \[0, 1\)"):
        synthetic_demos(WAYPOINTS, overlap=1.0)


def test_loaders_round_trip(tmp_path):
    demos = [np.random.default_rng(0).normal(size=(n, 3)) for n in (5, 7)]
    np.savez(tmp_path / "d.npz", *demos)
    np.save(tmp_path / "d.npy", np.stack([demos[0], demos[0]]))
    with (tmp_path / "d.csv").open("w") as fh:
        fh.write("demo,x,y,z\n")
        for i, d in enumerate(demos):
            for row in d:
                fh.write(",".join([str(i), *map(str, row.tolist())]) + "\n")
    with (tmp_path / "one.csv").open("w") as fh:
        fh.write("x,y,z\n" + "\n".join(",".join(map(str, r.tolist())) for r in demos[1]))
    for name, expected in [("d.npz", demos), ("d.npy", [demos[0]] * 2), ("d.csv", demos),
                           ("one.csv", [demos[1]])]:
        loaded = load_demos(tmp_path / name, dtype=torch.float64)
        assert len(loaded) == len(expected)
        for got, want in zip(loaded, expected, strict=True):
            np.testing.assert_allclose(got.numpy(), want)


def test_csv_demonstration_ids_are_any_text(tmp_path):
    (tmp_path / "d.csv").write_text("demo,x,y\nleft,0,1\nright,5,5\nleft,1,2\nright,6,6\n"
                                    "run-3,9,9\nrun-3,8,8\n")
    left, right, run3 = load_demos(tmp_path / "d.csv", dtype=torch.float64)
    assert left.tolist() == [[0.0, 1.0], [1.0, 2.0]]  # grouped, in order of first appearance
    assert right.tolist() == [[5.0, 5.0], [6.0, 6.0]] and run3.tolist() == [[9, 9], [8, 8]]
    (tmp_path / "bad.csv").write_text("demo,x\na,1\na,two\n")
    with pytest.raises(ValueError, match="after the header and the demo column must be a "
                                         "number"):
        load_demos(tmp_path / "bad.csv")


def test_loader_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="not found"):
        load_demos(tmp_path / "missing.npy")
    (tmp_path / "d.txt").write_text("1 2 3")
    with pytest.raises(ValueError, match=r"must be \.npy, \.npz or \.csv"):
        load_demos(tmp_path / "d.txt")
    (tmp_path / "bad.csv").write_text("x,y\n1,oops\n")
    with pytest.raises(ValueError, match="must be a number"):
        load_demos(tmp_path / "bad.csv")
    np.save(tmp_path / "nan.npy", np.array([[0.0, np.nan], [1.0, 1.0]]))
    with pytest.raises(ValueError, match="must be finite"):
        load_demos(tmp_path / "nan.npy")


def test_cut_demos_at_the_closest_point():
    t = torch.linspace(0, 1, 101, dtype=torch.float64)[:, None]
    demo = torch.cat([t, 1 - t], -1)  # from (0, 1) to (1, 0)
    target = torch.tensor([0.5, 0.5], dtype=torch.float64)  # reached at step 50
    after = cut_demos([demo], target, margin=0.1)[0]
    before = cut_demos([demo], target, margin=0.1, keep="before")[0]
    torch.testing.assert_close(after, demo[40:])
    torch.testing.assert_close(before, demo[:61])
    # a map: cut where the first coordinate doubled reaches 0.5, i.e. at step 25
    mapped = cut_demos([demo], torch.tensor([0.5], dtype=torch.float64),
                       map=lambda y: 2 * y[:, :1], margin=0.0)[0]
    torch.testing.assert_close(mapped, demo[25:])
    # the cut keeps at least 2 steps
    assert cut_demos([demo], demo[-1], margin=0.0)[0].shape[0] == 2
    with pytest.raises(ValueError, match="keep must be"):
        cut_demos([demo], target, keep="middle")

"""How a run ended: reached, collapsed, stalled, and what the warning advises."""

import pytest
import torch

from torch_rwpo.diagnostics import (
    ObjectiveReport,
    stalled,
    unreached_message,
)


def test_stalled_compares_the_last_quarter_with_the_one_before():
    it = torch.arange(40, dtype=torch.float64)
    improving = (1.0 / (1 + it))[:, None]  # still halving every few iterations
    flat = torch.full((40, 1), 0.3, dtype=torch.float64)
    # the docs' 10%: the last quarter 9.9% better than the one before is stalled, 10.1% not
    edges = [torch.cat([torch.ones(30), torch.full((10,), 1 - gain)]) for gain in (0.099, 0.101)]
    history = torch.cat([improving, flat, torch.stack(edges, 1).double()], 1)  # (40, O = 4)
    assert stalled(history).tolist() == [False, True, True, False]
    # too short a run to tell: never stalled
    assert not bool(stalled(flat[:7]).any())


def test_stalled_only_where_not_reached_and_still_exploring():
    g = torch.Generator().manual_seed(0)
    # objective 0 reached, 1 far and exploring, 2 far and collapsed
    distances = torch.stack([0.001 * torch.rand(500, generator=g),
                             0.4 + 0.2 * torch.rand(500, generator=g),
                             0.4 + 0.001 * torch.rand(500, generator=g)])
    tolerance = torch.full((3,), 0.01)
    flat = torch.full((40, 3), 0.4)
    report = ObjectiveReport.from_distances(distances, tolerance, flat)
    assert report.reached.tolist() == [True, False, False]
    assert report.collapsed.tolist() == [False, False, True]
    assert report.stalled.tolist() == [False, True, False]
    assert [report.state(i) for i in (1, 2)] == ["stalled", "collapsed"]
    message = unreached_message(report, ["a", "b", "c"])
    assert "'b' ended" in message and "a local optimum, which more iterations will not leave" \
        in message and "a phase for a via point without one" in message \
        and "run_restarting runs a stalled task again at phase_gap=0" in message
    assert "'c' ended" in message and "no longer explore" in message
    # without a history nothing is called stalled, and the advice is the plain one
    plain = ObjectiveReport.from_distances(distances, tolerance)
    assert not bool(plain.stalled.any()) and plain.state(1) == "still exploring"
    assert "run more iterations" in unreached_message(plain, ["a", "b", "c"])


def test_printed_distances_carry_the_unit_of_their_task():
    # a task-space via point in metres is printed in mm, a joint-space one in rad, one of
    # unknown unit as a bare number; the warning, the summary and its tolerance agree
    distances = torch.stack([torch.full((10,), 0.387), torch.full((10,), 0.5),
                             torch.full((10,), 2.0)]) + 0.01 * torch.arange(10)
    tolerance = torch.tensor([0.0121, 0.01, 0.1])
    report = ObjectiveReport.from_distances(distances, tolerance)
    message = unreached_message(report, ["a", "b", "c"], ["m", "rad", None])
    assert "'a' ended 432 mm from its target (tolerance 12.1 mm)" in message
    assert "'b' ended 0.545 rad from its target (tolerance 0.01 rad)" in message
    assert "'c' ended 2.04 from its target (tolerance 0.1)" in message
    assert "(spread 30.3 mm)" in message
    lines = report.summary(["a", "b", "c"], ["m", "rad", None])
    assert lines[0].startswith("a: distance 432 mm (tolerance 12.1 mm), NOT reached")
    assert lines[1].startswith("b: distance 0.545 rad (tolerance 0.01 rad)")
    assert lines[2].startswith("c: distance 2.04 (tolerance 0.1)")
    with pytest.raises(ValueError, match=r"units must have one entry per objective \(3\), "
                                         r"got 2"):
        unreached_message(report, ["a", "b", "c"], ["m", "m"])


def test_rwpo_warns_in_mm_for_end_effector_via_points():
    from torch_rwpo.diagnostics import UnreachedWarning
    from torch_rwpo.kinematics import Kinematics
    from torch_rwpo.objectives import ViaPoint
    from torch_rwpo.promp import ProMP
    from torch_rwpo.rwpo import RWPO

    kin = Kinematics.iiwa14()
    assert ViaPoint(torch.zeros(3), map=kin.position).unit == "m"  # from the map
    assert ViaPoint(torch.zeros(7), unit="rad").unit == "rad"
    assert ViaPoint(torch.zeros(7)).unit is None
    with pytest.raises(TypeError, match="unit must be a non-empty string"):
        ViaPoint(torch.zeros(7), unit=3)
    g = torch.Generator().manual_seed(0)
    demos = [0.1 * torch.randn(1, 7, generator=g) + torch.zeros(30, 7) for _ in range(4)]
    promp = ProMP(7, 3).fit(demos)
    far = ViaPoint(torch.tensor([0.0, 0.0, 5.0]), phase=1.0, map=kin.position, name="far")
    opt = RWPO(promp, [far], samples=10, n_steps=20, generator=g)
    with pytest.warns(UnreachedWarning, match=r"'far' ended \d+ mm from its target "
                                              r"\(tolerance [\d.]+ mm\)"):
        result = opt.run(2)
    assert result.units == ["m"] and " mm (tolerance " in repr(result)

"""How a run ended: reached, collapsed, stalled, and what the warning advises."""

import torch

from torch_rwpo.diagnostics import (
    STALL_RATIO,
    ObjectiveReport,
    stalled,
    unreached_message,
)


def test_stalled_compares_the_last_quarter_with_the_one_before():
    it = torch.arange(40, dtype=torch.float64)
    improving = (1.0 / (1 + it))[:, None]  # still halving every few iterations
    flat = torch.full((40, 1), 0.3, dtype=torch.float64)
    edge = torch.cat([torch.ones(20), torch.ones(10),  # improved by just less than the ratio
                      torch.full((10,), 1 - 0.99 * STALL_RATIO)]).to(torch.float64)[:, None]
    history = torch.cat([improving, flat, edge], 1)  # (iterations, O = 3)
    assert stalled(history).tolist() == [False, True, True]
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

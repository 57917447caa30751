"""Relevance coefficients: PCC (closed form for linear objectives), rescaling, sigmoid."""

import pytest
import torch

from torch_rwpo.relevance import (
    PCCRelevance,
    SigmoidRelevance,
    default_chunk,
    pcc_relevance,
    rescale_relevance,
    sigmoid_features,
    uniform_relevance,
)


def linear_objectives(a):
    """``evaluate`` for O linear objectives ``d_o(w) = a_o . w``: ``(R, N) -> (O, R)``."""
    return lambda w: (w @ a.T.to(w.dtype)).movedim(-1, 0)


def test_pcc_of_linear_objective_is_normalised_coefficient(generator):
    # with isotropic noise, corr(w_n, a . w) = a_n / |a|: a closed form
    a = torch.tensor([[3.0, 0.0, -4.0, 0.0], [0.0, 1.0, 0.0, 0.0]], dtype=torch.float64)
    rel = pcc_relevance(torch.zeros(4, dtype=torch.float64), linear_objectives(a),
                        samples=40_000, generator=generator)
    expected = a.abs() / a.norm(dim=1, keepdim=True)
    # standard error of a correlation estimate ~ (1 - rho^2) / sqrt(R) < 0.005
    torch.testing.assert_close(rel, expected, rtol=0, atol=0.02)


def test_pcc_in_float32_matches_float64_around_a_large_mean(generator):
    # perturbations of std 3e-4 around weights of ~1: the float32 estimate must not drown
    a = torch.tensor([[1.0, 2.0, 0.0, 0.5]])
    mean = torch.full((4,), 1.3)
    evaluate = linear_objectives(a)
    r32 = pcc_relevance(mean, evaluate, samples=20_000, generator=generator)
    r64 = pcc_relevance(mean.double(), evaluate, samples=20_000,
                        generator=torch.Generator().manual_seed(7))
    assert r32.dtype == torch.float32
    torch.testing.assert_close(r32.double(), r64, rtol=0, atol=0.03)


def test_pcc_is_zero_not_nan_for_constant_objective(generator):
    rel = pcc_relevance(torch.zeros(3), lambda w: torch.zeros(2, w.shape[0]), samples=100,
                        generator=generator)
    assert torch.equal(rel, torch.zeros(2, 3))


def test_pcc_chunks_give_the_same_result():
    a = torch.tensor([[1.0, -1.0, 0.5]], dtype=torch.float64)
    whole = pcc_relevance(torch.zeros(3, dtype=torch.float64), linear_objectives(a),
                          samples=1000, generator=torch.Generator().manual_seed(3))
    chunked = pcc_relevance(torch.zeros(3, dtype=torch.float64), linear_objectives(a),
                            samples=1000, chunk=64, generator=torch.Generator().manual_seed(3))
    torch.testing.assert_close(whole, chunked)


def test_default_chunk_is_512_samples_for_one_task_and_at_least_128_on_the_cpu():
    assert [default_chunk(b) for b in (1, 2, 4, 8, 32)] == [512, 256, 128, 128, 128]
    assert default_chunk(0) == 512  # an empty batch
    assert default_chunk(1, "cuda") == default_chunk(32, torch.device("cuda:0")) == 2048
    # an empty batch of tasks still evaluates (no chunk given)
    rel = pcc_relevance(torch.zeros(0, 3), lambda w: w.sum(-1, keepdim=True).movedim(-1, 0),
                        samples=10)
    assert rel.shape == (1, 0, 3)


def test_pcc_without_chunk_evaluates_default_chunks():
    shapes = []

    def evaluate(w):  # records the chunks it is asked for
        shapes.append(tuple(w.shape))
        return w.sum(-1, keepdim=True).movedim(-1, 0)

    pcc_relevance(torch.zeros(4, 3), evaluate, samples=300)  # 4 tasks: 128 per call
    assert shapes == [(128, 4, 3)] * 3  # the last one padded
    assert PCCRelevance().chunk_for(4) == 128
    assert PCCRelevance(chunk=7).chunk_for(4) == 7
    with pytest.raises(ValueError, match="chunk"):
        PCCRelevance(chunk=0)


def test_pcc_batched_equals_loop():
    a = torch.tensor([[1.0, 0.0, 2.0]], dtype=torch.float64)
    means = torch.randn(3, 3, dtype=torch.float64, generator=torch.Generator().manual_seed(0))

    def evaluate(w):  # (R, B, N) -> (1, R, B): distance |a.w - 1| per batch entry
        return (w @ a.T - 1).abs().movedim(-1, 0)

    batched = pcc_relevance(means, evaluate, samples=500,
                            generator=torch.Generator().manual_seed(1))
    eps = torch.randn(500, 3, 3, dtype=torch.float64, generator=torch.Generator().manual_seed(1))
    for b in range(3):
        w = means[b] + 1e-7**0.5 * eps[:, b]
        d = (w @ a.T - 1).abs()[:, 0]
        corr = torch.stack([torch.corrcoef(torch.stack([eps[:, b, n], d]))[0, 1]
                            for n in range(3)]).nan_to_num(0.0).abs()
        torch.testing.assert_close(batched[0, b], corr, rtol=0, atol=1e-9)


def test_rescale_modes_closed_form():
    rel = torch.tensor([[0.1, 0.2, 0.05], [0.0, 0.0, 0.0]])
    assert torch.equal(rescale_relevance(rel, "none"), rel)
    torch.testing.assert_close(rescale_relevance(rel, "max"),
                               torch.tensor([[0.5, 1.0, 0.25], [0.0, 0.0, 0.0]]))
    # s = 2 * n_objectives = 4: 0.1 -> 0.4, 0.2 -> 0.8, ...
    torch.testing.assert_close(rescale_relevance(rel, "threshold"),
                               torch.tensor([[0.4, 0.8, 0.2], [0.0, 0.0, 0.0]]))
    torch.testing.assert_close(rescale_relevance(rel, "threshold", scale=8.0),
                               torch.tensor([[0.8, 1.0, 0.4], [0.0, 0.0, 0.0]]))
    with pytest.raises(ValueError, match="rescale must be one of"):
        rescale_relevance(rel, "log")


def test_uniform_relevance():
    assert torch.equal(uniform_relevance(2, torch.zeros(4, 6)), torch.ones(2, 4, 6))


def test_sigmoid_features_make_bumps():
    f = sigmoid_features(6, 7, 1.0, dtype=torch.float64)
    assert f.shape == (7, 6)
    rho = torch.zeros(7, dtype=torch.float64)
    rho[2], rho[4] = 1.0, -1.0  # rise around index 1.5, fall around index 3.5
    bump = (rho @ f).clamp(0, 1)
    assert bump.argmax() in (2, 3) and bump[0] < 0.3 and bump[5] < 0.3


@pytest.mark.parametrize("normalise", [True, False])
def test_sigmoid_relevance_finds_the_relevant_block(normalise, generator):
    k, n_dofs = 8, 2
    mean = torch.zeros(n_dofs * k, dtype=torch.float64)
    var = torch.ones_like(mean)

    def evaluate(w):
        # objective 0 depends on the first half of each DoF's weights, objective 1 on the
        # second half: (R, N) -> (2, R)
        wk = w.unflatten(-1, (n_dofs, k))
        return torch.stack([wk[..., : k // 2].abs().sum((-1, -2)),
                            wk[..., k // 2:].abs().sum((-1, -2))])

    learner = SigmoidRelevance(iterations=15, samples=30, inner_samples=20, beta=5.0,
                               normalise=normalise)
    rel = learner(mean, var, evaluate, n_objectives=2, n_basis=k, generator=generator)
    assert rel.shape == (2, n_dofs * k)
    assert ((rel >= 0) & (rel <= 1)).all()
    per_index = rel.unflatten(-1, (n_dofs, k))
    torch.testing.assert_close(per_index[:, 0], per_index[:, 1])  # shared by every DoF
    assert per_index[0, 0, : k // 2].mean() > per_index[0, 0, k // 2:].mean() + 0.2
    assert per_index[1, 0, k // 2:].mean() > per_index[1, 0, : k // 2].mean() + 0.2


def test_sigmoid_relevance_bad_options():
    with pytest.raises(ValueError, match="samples must be >= 2"):
        SigmoidRelevance(samples=1)
    with pytest.raises(ValueError, match="beta must be a finite number > 0"):
        SigmoidRelevance(beta=0.0)


# ------------------------------------------------------------------ strategies
def test_strategies_check_their_settings():
    from torch_rwpo.relevance import FixedRelevance, PCCRelevance

    with pytest.raises(ValueError, match="rescale must be one of"):
        PCCRelevance(rescale="median")
    with pytest.raises(ValueError, match="samples must be >= 3"):
        PCCRelevance(samples=2)
    with pytest.raises(ValueError, match="variance must be a finite number > 0"):
        PCCRelevance(variance=0.0)
    with pytest.raises(TypeError, match="relevance must be a real tensor"):
        FixedRelevance(torch.ones(2, 3, dtype=torch.bool))
    with pytest.raises(ValueError, match=r"relevance values must lie in \[0, 1\]"):
        FixedRelevance(torch.full((2, 3), 1.5))


def test_pcc_strategy_is_pcc_relevance_rescaled_with_a_relative_variance():
    from torch_rwpo.relevance import PCCRelevance, pcc_relevance, rescale_relevance

    a = torch.tensor([[1.0, 0.0, 0.5, 0.0], [0.0, 2.0, 0.0, 0.1]], dtype=torch.float64)

    def evaluate(w):
        return (w @ a.T).movedim(-1, 0)

    mean = torch.zeros(4, dtype=torch.float64)
    weight_variance = torch.tensor([0.5], dtype=torch.float64)
    strategy = PCCRelevance(samples=500, variance=1e-2, rescale="max")
    got = strategy(mean, torch.ones(4, dtype=torch.float64), evaluate, n_objectives=2,
                   n_basis=4, weight_variance=weight_variance,
                   generator=torch.Generator().manual_seed(0))
    want = rescale_relevance(pcc_relevance(mean, evaluate, samples=500, variance=5e-3,
                                           generator=torch.Generator().manual_seed(0)), "max")
    torch.testing.assert_close(got, want)


def test_fixed_and_uniform_strategies_in_rwpo():
    from torch_rwpo import RWPO, ProMP, ViaPoint
    from torch_rwpo.relevance import FixedRelevance, UniformRelevance

    promp = ProMP(2, 3, batch_shape=(4,))
    objectives = [ViaPoint(torch.zeros(2)), ViaPoint(torch.ones(2), phase=1.0)]
    given = torch.rand(2, 6, generator=torch.Generator().manual_seed(0))
    opt = RWPO(promp, objectives, n_steps=10, relevance=given)
    assert isinstance(opt.relevance, FixedRelevance)
    rel = opt.compute_relevances(promp.mean, torch.ones(4, 6))
    assert rel.shape == (2, 4, 6) and torch.equal(rel[:, 2], given)
    opt = RWPO(promp, objectives, n_steps=10, relevance=UniformRelevance())
    assert torch.equal(opt.compute_relevances(promp.mean, torch.ones(4, 6)),
                       torch.ones(2, 4, 6))
    with pytest.raises(ValueError, match=r"relevance must have shape \(O, N\) = \(2, 6\)"):
        RWPO(promp, objectives, n_steps=10, relevance=torch.ones(3, 6))

"""Short vector norms, denormal flushing and batch-invariant products against torch's and
NumPy's own."""

import numpy as np
import pytest
import torch

from torch_rwpo.numerics import flush_tiny, ordered_bmm, safe_norm, squared_norm


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("dim", [-1, 0, 1])
def test_norms_equal_vector_norm_over_any_dim(dtype, dim):
    x = torch.randn(3, 4, 5, dtype=dtype, generator=torch.Generator().manual_seed(0))
    want = torch.linalg.vector_norm(x, dim=dim)
    torch.testing.assert_close(squared_norm(x, dim=dim), want**2)
    torch.testing.assert_close(safe_norm(x, dim=dim), want)
    assert safe_norm(x, keepdim=True, dim=dim).shape == torch.linalg.vector_norm(
        x, dim=dim, keepdim=True).shape


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("size", [1, 2, 3, 4])
def test_squared_norm_adds_short_dims_in_order_bit_for_bit(dtype, size):
    # short dims are added slice by slice: the same bits as torch's reduction, on
    # contiguous tensors, the coordinate-major layout and strided views of it
    g = torch.Generator().manual_seed(size)
    base = torch.randn(size, 64, 37, dtype=dtype, generator=g) * 100
    for x, dim in ((base, 0), (base.movedim(0, -1), -1), (base.movedim(0, 1), 1),
                   (base.movedim(0, -1).contiguous(), -1), (base.movedim(0, -1)[::2], 2)):
        for keepdim in (False, True):
            assert torch.equal(squared_norm(x, keepdim, dim=dim),
                               (x * x).sum(dim, keepdim=keepdim))
    assert torch.equal(squared_norm(torch.tensor(3.0, dtype=dtype)), torch.tensor(9.0, dtype=dtype))


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("size", [2, 3, 4, 5, 7, 16])
def test_squared_norm_is_the_in_order_sum_of_numpy(dtype, size):
    # the order the docstring gives, x_0^2 + x_1^2 + ..., in numpy's elementwise IEEE
    # arithmetic of the same dtype: a reference that does not depend on torch's reduction
    x = torch.randn(size, 64, 37, dtype=dtype, generator=torch.Generator().manual_seed(7)) * 100
    squares = np.multiply(x.numpy(), x.numpy())
    want = squares[0] + squares[1]
    for part in squares[2:]:
        want = want + part
    assert want.dtype == x.numpy().dtype
    assert torch.equal(squared_norm(x, dim=0), torch.from_numpy(want))
    assert torch.equal(squared_norm(x.movedim(0, -1)), torch.from_numpy(want))


@pytest.mark.parametrize("size", [5, 7, 16])
def test_squared_norm_of_a_row_does_not_depend_on_the_rows_beside_it(size):
    # joint vectors (7 for the iiwa): a row's bits are the same in a batch as alone, on
    # the DoF-major strided views that trajectories are
    x = torch.randn(size, 64, 37, generator=torch.Generator().manual_seed(size)) * 100
    rows = x.movedim(0, -1)  # (64, 37, size), strided
    batch = squared_norm(rows)
    for k in (0, 17, 63):
        assert torch.equal(squared_norm(rows[k:k + 1]), batch[k:k + 1])
        assert torch.equal(squared_norm(rows[k]), batch[k])


def test_squared_norm_of_other_dtypes_is_torch_sum():
    # half precision accumulates in float32, integers and bools sum to int64: torch's sum
    for x in (torch.randn(5, 3).half(), torch.randn(5, 3).bfloat16(),
              torch.randint(0, 100, (5, 3), dtype=torch.int32),
              torch.tensor([[True, False, True]])):
        want = (x * x).sum(-1)
        got = squared_norm(x)
        assert got.dtype == want.dtype and torch.equal(got, want)
    with pytest.raises(IndexError, match="Dimension out of range"):
        squared_norm(torch.zeros(3, 4), dim=5)


def test_squared_norm_gradient():
    x = torch.randn(3, 5, 2, dtype=torch.float64, generator=torch.Generator().manual_seed(0),
                    requires_grad=True)
    for dim in (0, -1, 1):
        assert torch.autograd.gradcheck(lambda x, dim=dim: squared_norm(x, dim=dim), (x,))


def test_safe_norm_of_zero_has_zero_gradient_on_any_dim():
    for dim in (-1, 0):
        x = torch.zeros(3, 2, dtype=torch.float64, requires_grad=True)
        safe_norm(x, dim=dim).sum().backward()
        assert torch.equal(x.grad, torch.zeros_like(x))


def test_flush_tiny_zeroes_denormal_sized_entries_and_keeps_nan():
    tiny = torch.finfo(torch.float32).tiny
    x = torch.tensor([tiny, -tiny, 1e-3, float("nan")])
    out = flush_tiny(x)
    assert out[:2].eq(0).all() and out[2] == x[2] and out[3].isnan()


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_ordered_bmm_is_the_product_and_the_same_bits_in_any_batch(dtype):
    g = torch.Generator().manual_seed(0)
    a = torch.rand(7, 9, 6, 21, generator=g, dtype=dtype)
    b = torch.randn(7, 9, 21, 5, generator=g, dtype=dtype)
    out = ordered_bmm(a, b)
    assert out.shape == (7, 9, 6, 5) and out.dtype == dtype
    # the product, against float64 (rounded once to dtype)
    torch.testing.assert_close(out, (a.double() @ b.double()).to(dtype))
    # a slice of the batch, alone or broadcast, gives the same bits
    assert torch.equal(ordered_bmm(a[2:3, 3:4].clone(), b[2:3, 3:4].clone()), out[2:3, 3:4])
    assert torch.equal(ordered_bmm(a[:, :1], b[:1, :1]).expand(7, 9, 6, 5)[:, 0],
                       ordered_bmm(a[:, 0], b[0, 0].expand(7, 21, 5)))

"""The one check of what a reader read: (T, D) real finite steps, increasing times."""

import numpy as np
import pytest
import torch

from torch_rwpo.data.demonstrations import Demonstrations, episode, step_times


def test_an_episode_is_a_float_tensor_of_its_values():
    a = np.arange(12, dtype=np.float32).reshape(6, 2)
    y = episode(a, "x", dtype=torch.float32)
    assert y.dtype == torch.float32 and torch.equal(y, torch.from_numpy(a))
    assert episode(np.arange(4), "x").shape == (4, 1)  # one dimension per step
    assert episode(np.ones((3, 2), dtype=np.int64), "x", n_dims=2).dtype == \
        torch.get_default_dtype()


@pytest.mark.parametrize(("values", "message"), [
    (np.array([["a", "b"], ["c", "d"]]), r"ep must hold real numbers, got numpy dtype <U1"),
    (np.zeros((1, 3)), r"ep must be \(T, D\) with T >= 2 steps and D >= 1, got shape \(1, 3\)"),
    (np.zeros((2, 3, 4)), r"got shape \(2, 3, 4\)"),
    (np.array([[0.0, np.inf], [1.0, 2.0]]), r"ep holds 1 non-finite values \(NaN or Inf\), "
                                            r"the first at step 0, dimension 1"),
])
def test_bad_values_are_named(values, message):
    with pytest.raises(ValueError, match=message):
        episode(values, "ep")


def test_values_beyond_float32_say_so():
    with pytest.raises(ValueError, match=r"ep holds values beyond torch.float32's range .* "
                                         r"pass dtype=torch.float64"):
        episode(np.array([[1e300], [0.0]]), "ep", dtype=torch.float32)
    assert float(episode(np.array([[1e300], [0.0]]), "ep", dtype=torch.float64)[0, 0]) == 1e300


def test_a_dimension_count_that_differs_from_the_others_is_named():
    with pytest.raises(ValueError, match="ep has 3 dimensions per step, but the others have 2"):
        episode(np.zeros((4, 3)), "ep", n_dims=2)


def test_step_times_start_at_zero_and_must_increase():
    t = step_times([10.5, 10.75, 11.0], "ep", 3)
    assert t.dtype == torch.float64 and t.tolist() == [0.0, 0.25, 0.5]
    with pytest.raises(ValueError, match=r"ep has 2 timestamps for 3 steps"):
        step_times([0.0, 1.0], "ep", 3)
    with pytest.raises(ValueError, match=r"ep: timestamps must be finite and strictly "
                                         r"increasing \(step 2 is not after step 1\)"):
        step_times([0.0, 1.0, 1.0], "ep", 3)
    with pytest.raises(ValueError, match="strictly increasing"):
        step_times([0.0, np.nan, 2.0], "ep", 3)


def test_demonstrations_count_their_episodes():
    d = Demonstrations([torch.zeros(3, 2)] * 4, None, ["a", "b"], list("wxyz"), "src")
    assert len(d) == 4 and d.metadata == {}

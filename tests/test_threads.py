import pytest
import torch

from torch_rwpo.threads import AUTO, available_cores, num_threads, resolve_threads


def test_num_threads_sets_and_restores():
    before = torch.get_num_threads()
    with num_threads(1) as n:
        assert n == 1 and torch.get_num_threads() == 1
    assert torch.get_num_threads() == before
    with pytest.raises(RuntimeError, match="inside"):
        with num_threads(None) as n:
            assert n == AUTO == torch.get_num_threads()
            raise RuntimeError("inside")
    assert torch.get_num_threads() == before  # restored after an error too


def test_resolve_threads():
    assert resolve_threads(None) == AUTO == 1
    assert resolve_threads(available_cores()) == available_cores()
    for bad in (0, -1, 1.5, True, "2"):
        with pytest.raises(ValueError, match="threads must be an integer >= 1"):
            resolve_threads(bad)
    assert 1 <= available_cores() <= (__import__("os").cpu_count() or 1)


def test_more_threads_than_cores_are_capped_with_a_warning():
    # threads = 10000 was accepted and ran 7x slower than one thread
    cores = available_cores()
    with pytest.warns(UserWarning, match=rf"threads = 10000 is more than the {cores} CPU "
                                         rf"cores this process may run on: using {cores}"):
        assert resolve_threads(10000) == cores
    before = torch.get_num_threads()
    with pytest.warns(UserWarning, match="threads = 10000"), num_threads(10000) as n:
        assert n == cores == torch.get_num_threads()
    assert torch.get_num_threads() == before

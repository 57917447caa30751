"""Per-task random streams: a batch of tasks whose random numbers do not depend on the batch.

A batched RWPO run (a ProMP with ``batch_shape`` ``(B,)``) draws its noise for all tasks at
once. With one ``torch.Generator`` task b's noise depends on the tasks beside it (its slice
of one big draw): its result changes when it runs in another batch. :class:`TaskGenerators`
holds one generator per task instead; :func:`normal` draws each task's numbers from its own
generator, in the shape the task alone would draw, so that task b of a batch gets exactly
the numbers of the same task run unbatched with ``generator=TaskGenerators[b]``.

The cost is one draw per task instead of one per batch: the same count of random numbers,
B calls instead of one (docs/performance.md measures it).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import torch

__all__ = ["TaskGenerators", "normal", "task_generators"]


class TaskGenerators(Sequence):
    """One ``torch.Generator`` per task of a batch, in the batch's row-major order.

    Behaves like a generator where RWPO keeps one: :meth:`get_state` and :meth:`set_state`
    read and restore all B states (a checkpoint saves them as one byte tensor), and
    :meth:`initial_seed` gives the B seeds.

    Parameters
    ----------
    generators : iterable of torch.Generator
        At least one, all on one device type.
    """

    def __init__(self, generators: Iterable[torch.Generator]):
        generators = tuple(generators)
        if not generators:
            raise ValueError("TaskGenerators needs at least one generator, got none")
        for i, g in enumerate(generators):
            if not isinstance(g, torch.Generator):
                raise TypeError(f"generator[{i}] must be a torch.Generator, got "
                                f"{type(g).__name__}")
        types = {g.device.type for g in generators}
        if len(types) > 1:
            raise ValueError(f"the task generators must share a device type, got {sorted(types)}")
        self._generators = generators

    @classmethod
    def from_seeds(cls, seeds: Iterable[int], *, device=None) -> TaskGenerators:
        """One generator per seed, ``torch.Generator(device).manual_seed(seed)``."""
        return cls(torch.Generator(device=device if device is not None else "cpu").manual_seed(
            int(s)) for s in seeds)

    def __len__(self) -> int:
        return len(self._generators)

    def __getitem__(self, index):
        if isinstance(index, slice):
            return TaskGenerators(self._generators[index])
        return self._generators[index]

    def __repr__(self) -> str:
        return f"TaskGenerators({len(self)} on {self.device.type})"

    @property
    def device(self) -> torch.device:
        """The device of the first generator (all share its type)."""
        return self._generators[0].device

    def initial_seed(self) -> list[int]:
        """The B seeds, one per task."""
        return [g.initial_seed() for g in self._generators]

    def get_state(self) -> torch.Tensor:
        """All B states, concatenated: a ``(B * L,)`` uint8 tensor (L bytes per state)."""
        return torch.cat([g.get_state() for g in self._generators])

    def set_state(self, state: torch.Tensor) -> None:
        """Restore the B states from :meth:`get_state`'s ``(B * L,)`` tensor."""
        if state.ndim != 1 or state.numel() % len(self):
            raise ValueError(f"state must be a (B * L,) byte tensor for B = {len(self)} "
                             f"generators, got shape {tuple(state.shape)}")
        for g, s in zip(self._generators, state.chunk(len(self)), strict=True):
            g.set_state(s.clone())


def task_generators(generator) -> torch.Generator | TaskGenerators | None:
    """``generator`` as RWPO keeps it: None, a ``torch.Generator``, or a
    :class:`TaskGenerators` (from any sequence of generators); a TypeError otherwise."""
    if generator is None or isinstance(generator, (torch.Generator, TaskGenerators)):
        return generator
    if isinstance(generator, Sequence) and not isinstance(generator, (str, bytes)):
        return TaskGenerators(generator)
    raise TypeError(f"generator must be a torch.Generator, a sequence of them (one per task) "
                    f"or None, got {type(generator).__name__}")


def normal(sample_shape: Sequence[int], batch_shape: Sequence[int], event_shape: Sequence[int],
           *, dtype: torch.dtype, device, generator=None) -> torch.Tensor:
    """Standard normal noise ``(*sample_shape, *batch_shape, *event_shape)``.

    With a :class:`TaskGenerators` of ``prod(batch_shape)`` generators, task b's slice
    ``[..., b, ...]`` is ``torch.randn(*sample_shape, *event_shape)`` drawn from generator b
    alone (what the task draws unbatched); otherwise one ``torch.randn`` from ``generator``
    (a ``torch.Generator`` or None, the default generator).
    """
    sample_shape, batch_shape = tuple(sample_shape), tuple(batch_shape)
    event_shape = tuple(event_shape)
    if not isinstance(generator, TaskGenerators):
        return torch.randn(*sample_shape, *batch_shape, *event_shape, dtype=dtype,
                           device=device, generator=generator)
    n = math.prod(batch_shape)
    if len(generator) != n:
        raise ValueError(f"{len(generator)} task generators for a batch of shape "
                         f"{batch_shape} ({n} tasks): give one generator per task")
    # each task's draw in the shape it has alone, written into its contiguous slice of one
    # (B, *sample, *event) tensor (no copy), seen as (*sample, *batch, *event)
    out = torch.empty(n, *sample_shape, *event_shape, dtype=dtype, device=device)
    for draw, g in zip(out, generator, strict=True):
        torch.randn(*sample_shape, *event_shape, dtype=dtype, device=device, generator=g,
                    out=draw)
    return out.movedim(0, len(sample_shape)).reshape(*sample_shape, *batch_shape,
                                                     *event_shape)  # a view

"""What determines an RWPO run: the settings a checkpoint must share with a run resuming it.

:func:`fingerprint` describes an :class:`~torch_rwpo.rwpo.RWPO` as a flat dict of plain
values, one entry per setting; a checkpoint stores it, and ``run(..., resume=True)``
refuses a checkpoint whose fingerprint differs from its own (:func:`differences` names
each differing setting) or that has none. The entries:

- the objectives: their names; per objective its kind (``ViaPoint``, or the qualified
  name of a user callable), a via point's target (its values, or a SHA-256 for a batched
  one), phase and map (the map's qualified name), and a *probe*: the SHA-256 of the
  objective's costs on 64 fixed trajectories around the initial mean, spread like a run's
  first samples up to 3 prior standard deviations (:func:`probe_trajectories`). Maps and
  user objectives are not compared by identity (an ``id`` means nothing in another
  process) nor by a key the user must remember, nor by their code, but by their name and
  by what they compute on those trajectories: a different robot, target or closure gives
  other probe costs; a change that shows on none of them (an obstacle moved within a
  region no probe reaches) is not seen, and the run resumes;
- the basis: ``n_dofs``, ``n_basis``, the width and ``n_steps``, and the SHA-256 of the
  ``(T, K)`` basis matrix;
- the initial distribution: the SHA-256 of the ProMP's mean and covariance;
- the penalties (``length``, ``jerk``, their map's name and a probe), the relevance
  strategy and each of its settings (a fixed relevance tensor by its SHA-256; PCC's
  ``chunk`` as the samples it evaluates per call, and only where ``relevance_every``
  computes relevances again after a resume: the chunk changes them by rounding only, and
  relevances computed once are in the checkpoint),
  ``relevance_every``, ``samples``, ``beta``, ``temperature``, ``variance_update``,
  ``var_floor``, ``tol``, ``window``, ``phase_gap`` and ``compile`` (compiled and eager
  runs agree to rounding, not bits);
- the seed (the generator's ``initial_seed()``, the default generator's when RWPO has
  none) and the SHA-256 of the generator's state when the RWPO was built;
- the dtype, batch shape and device type.

``reach_tolerance`` is not part of it: it only decides which via points the final report
calls reached, and a resumed run recomputes the report. The comparison is exact (SHA-256
of the bits): the initial distribution and the probes must come out bit for bit the same,
as they do when the same script runs again with the same torch on the same machine.
"""

from __future__ import annotations

import dataclasses
import math
import re

import torch

from torch_rwpo.runs._digest import content_digest

__all__ = ["VERSION", "fingerprint", "differences"]

#: Version of the fingerprint's entries; checkpoints of another version are refused.
VERSION = 1
#: Values of at most this many numbers are stored as they are (readable in messages).
_SHOWN = 16


def _digest(value) -> str:
    return "sha256:" + content_digest(value)


def _values(t: torch.Tensor):
    """A small unbatched tensor as its list of values, anything else as its SHA-256."""
    if t.ndim == 1 and t.numel() <= _SHOWN:
        return [float(v) for v in t.double().tolist()]
    return _digest(t.detach().cpu())


def callable_name(fn) -> str | None:
    """``module.qualname`` of a function, bound method or callable object (None stays
    None)."""
    if fn is None:
        return None
    func = getattr(fn, "__func__", fn)
    qualname = getattr(func, "__qualname__", None)
    if qualname is None:  # a callable object
        func = type(fn)
        qualname = func.__qualname__
    return f"{getattr(func, '__module__', None)}.{qualname}"


#: Probe trajectories per radius of the prior's own spread (:func:`probe_trajectories`).
_PROBES_PER_RADIUS = 20
#: The radii, in the prior's standard deviations per weight, of those probes.
_PROBE_RADII = (1.0, 2.0, 3.0)


def probe_trajectories(promp, basis: torch.Tensor, weight_variance: torch.Tensor):
    """``(64, *batch, T, D)`` fixed trajectories around the initial mean, on which the
    fingerprint evaluates user objectives, maps and penalties.

    - the mean, and the mean moved by one and two standard deviations
      (``sqrt(weight_variance)``, the task's mean variance per weight) along two fixed
      directions;
    - 60 trajectories like a run's first samples: the mean plus ``r * sqrt(diag(cov)) * z``
      for 20 fixed standard normal ``z`` at each radius ``r`` of 1, 2 and 3 prior standard
      deviations (RWPO's first iteration samples ``N(mean, diag(cov) * f)``).

    The directions come from their own seeded generator, not the run's. What differs
    nowhere on these 64 trajectories is not seen: a change of a user callable that shows
    only on trajectories beyond them (e.g. an obstacle moved within a region the prior
    reaches only beyond 3 standard deviations, or where the mean travels during the run)
    is resumed (docs/guarantees.md).
    """
    from torch_rwpo.basis import weights_to_trajectory

    g = torch.Generator(device="cpu").manual_seed(20180516)
    n = promp.n_weights
    direction = torch.randn(2, n, generator=g, dtype=torch.float64)
    direction = direction.to(dtype=promp.dtype, device=promp.device)
    sd = weight_variance.sqrt()  # (*batch, 1)
    fixed = [promp.mean, promp.mean + sd * direction[0],
             promp.mean - 2 * sd * direction[1], promp.mean + 2 * sd * direction[0]]
    z = torch.randn(len(_PROBE_RADII) * _PROBES_PER_RADIUS, n, generator=g,
                    dtype=torch.float64)
    radius = torch.tensor(_PROBE_RADII, dtype=torch.float64).repeat_interleave(
        _PROBES_PER_RADIUS)[:, None]
    z = (radius * z).to(dtype=promp.dtype, device=promp.device)  # (60, N)
    prior_sd = torch.diagonal(promp.cov, dim1=-2, dim2=-1).clamp_min(0).sqrt()  # (*batch, N)
    spread = promp.mean + prior_sd * z.reshape(-1, *(1,) * (promp.mean.ndim - 1), n)
    w = torch.cat([torch.stack(fixed), spread])  # (64, *batch, N)
    return weights_to_trajectory(w, basis)


def fingerprint(opt) -> dict:
    """The fingerprint of the :class:`~torch_rwpo.rwpo.RWPO` ``opt`` (see the module's
    docstring): a flat dict of plain values, in a readable order."""
    from torch_rwpo.objectives import ViaPoint

    p = opt.promp
    out: dict = {"fingerprint": VERSION, "objectives": list(opt.names)}
    out.update({
        "dtype": str(p.dtype), "batch_shape": list(p.batch_shape), "device": p.device.type,
        "n_dofs": p.n_dofs, "n_basis": p.n_basis, "width": p.width, "n_steps": opt.n_steps,
        "basis": _digest(opt.basis),
        "initial mean": _digest(p.mean), "initial cov": _digest(p.cov),
        "samples": opt.samples, "beta": opt.beta, "temperature": opt.temperature,
        "variance_update": opt.variance_update, "var_floor": opt.var_floor,
        "relevance_every": opt.relevance_every, "tol": opt.tol, "window": opt.window,
        "phase_gap": opt.phase_gap, "compile": opt.compile,
    })
    out.update(_relevance(opt.relevance, math.prod(p.batch_shape), p.device,
                          recomputed=opt.relevance_every is not None))
    out.update(opt._seed_fingerprint)
    penalties = opt.penalties
    out["penalties"] = None if penalties is None else callable_name(penalties)
    if penalties is not None:
        out.update({"penalties.length": penalties.length, "penalties.jerk": penalties.jerk,
                    "penalties.map": callable_name(penalties.map)})
    for i, obj in enumerate(opt.objectives):
        key = f"objectives[{i}]"
        if isinstance(obj, ViaPoint):
            out[f"{key}.kind"] = "ViaPoint"
            out[f"{key}.target"] = _values(obj.target)
            out[f"{key}.phase"] = obj.phase
            out[f"{key}.map"] = callable_name(obj.map)
        else:
            out[f"{key}.kind"] = callable_name(obj)
    # last: what the objectives and penalties compute (maps, closures, robots)
    with torch.inference_mode():
        probes = probe_trajectories(p, opt.basis, opt._weight_variance)
        for i, obj in enumerate(opt.objectives):
            out[f"objectives[{i}].probe"] = _digest(obj(probes))
        if penalties is not None:
            out["penalties.probe"] = _digest(penalties(probes))
    return out


def seed_fingerprint(generator: torch.Generator) -> dict:
    """The seed entries of a run whose randomness comes from ``generator``, taken when the
    RWPO is built (a resumed run's generator has moved on by then)."""
    return {"seed": generator.initial_seed(),
            "generator state": _digest(generator.get_state())}


def _relevance(strategy, n_tasks: int, device: torch.device, *, recomputed: bool) -> dict:
    from torch_rwpo.relevance import FixedRelevance, PCCRelevance

    kind = callable_name(strategy)
    if isinstance(strategy, FixedRelevance):
        return {"relevance": kind, "relevance.values": _digest(strategy.relevance)}
    if dataclasses.is_dataclass(strategy):
        settings = {f.name: getattr(strategy, f.name) for f in dataclasses.fields(strategy)}
        if isinstance(strategy, PCCRelevance):  # the chunk: see the module's docstring
            settings["chunk"] = (min(strategy.chunk_for(n_tasks, device), strategy.samples)
                                 if recomputed else None)
        return {"relevance": kind, **{f"relevance.{name}": _plain(value)
                                      for name, value in settings.items()}}
    return {"relevance": kind, "relevance.repr": repr(strategy)}


def _plain(value):
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, torch.Tensor):
        return _digest(value)
    return repr(value)


def differences(stored: dict, mine: dict) -> list[str]:
    """One line per setting where the fingerprint ``stored`` (a checkpoint's) and
    ``mine`` differ, naming it (an objective's setting with the objective's name here);
    empty when they agree. Differing probes are reported only when nothing else differs:
    they follow from any change of the basis, the initial distribution or a target."""
    names = mine.get("objectives") or stored.get("objectives") or []

    def label(key: str) -> str:
        match = re.match(r"objectives\[(\d+)\]", key)
        if match and int(match.group(1)) < len(names):
            return f"{match.group(0)} ({names[int(match.group(1))]!r}){key[match.end():]}"
        return key

    lines, probes = [], []
    for key in list(mine) + [k for k in stored if k not in mine]:
        if key.endswith(".probe"):  # a consequence of any other difference: said last
            if stored.get(key) != mine.get(key):
                probes.append(f"what {label(key[:-len('.probe')])} computes differs (its "
                              f"costs on fixed trajectories around the initial mean)")
            continue
        if key not in stored:
            lines.append(f"{label(key)}: not in the checkpoint, {_shown(mine[key])} here")
        elif key not in mine:
            lines.append(f"{label(key)}: {_shown(stored[key])} in the checkpoint, not set here")
        elif stored[key] != mine[key]:
            if _is_digest(stored[key]) and _is_digest(mine[key]):
                lines.append(f"{label(key)} differs")
            else:
                lines.append(f"{label(key)}: {_shown(stored[key])} in the checkpoint, "
                             f"{_shown(mine[key])} here")
    return lines or probes


def _is_digest(value) -> bool:
    return isinstance(value, str) and value.startswith("sha256:")


def _shown(value) -> str:
    if _is_digest(value):
        return f"a tensor ({value[7:19]}...)"
    return repr(value)

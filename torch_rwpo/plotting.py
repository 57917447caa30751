"""Matplotlib figures of the thesis' kinds; each function returns a ``Figure``.

The figures are built with ``matplotlib.figure.Figure`` (no pyplot state), so they work
headless; save them with ``fig.savefig(path)``. Every figure labels what it draws (a
legend for demonstrations, samples and via points) and takes the unit of its axes
(``unit="m"`` with a robot; the demonstrations' units, unlabelled, by default).
"""

from __future__ import annotations

import textwrap
from collections.abc import Sequence

import torch
from matplotlib import ticker
from matplotlib.figure import Figure

from torch_rwpo._checks import as_float, check_int, check_phase_value
from torch_rwpo.diagnostics import REPORT_SAMPLES
from torch_rwpo.promp import ProMP
from torch_rwpo.rwpo import History, RWPOResult

__all__ = [
    "plot_relevances",
    "plot_trajectories_3d",
    "plot_learning_curves",
    "plot_mean_std",
    "plot_robot_paths",
]


def _names(names: Sequence[str] | None, n: int, prefix: str, arg: str = "names") -> list[str]:
    if names is None:
        return [f"{prefix} {i + 1}" for i in range(n)]
    if isinstance(names, (str, bytes)) or not hasattr(names, "__len__"):
        raise TypeError(f"{arg} must be a sequence of strings, got {type(names).__name__}")
    if len(names) != n:
        raise ValueError(f"{arg} must have one entry per {prefix} ({n}), got {len(names)}")
    return list(names)


def _with_unit(label: str, unit: str) -> str:
    return f"{label} ({unit})" if unit else label


def _points(x, name: str, layout: str, ndim: int, last: int | None = 3) -> torch.Tensor:
    """``x`` as a CPU float64 tensor of ``ndim`` dims (last dim ``last``), or a ValueError."""
    x = as_float(x, name).detach().cpu().double()
    if x.ndim != ndim or (last is not None and x.shape[-1] != last):
        raise ValueError(f"{name} must have shape {layout}, got {tuple(x.shape)}")
    return x


def plot_relevances(relevances: torch.Tensor, *, n_dofs: int,
                    names: Sequence[str] | None = None,
                    dof_names: Sequence[str] | None = None,
                    phases: Sequence[float | None] | None = None,
                    kind: str = "map", title: str = "Relevances") -> Figure:
    """Relevance of each weight per objective (thesis Fig. 2.1, 3.8).

    The weights are DoF-major (``d * K + k``: DoF ``d``, basis function ``k``, centred at
    phase ``k / (K - 1)``). ``kind="map"`` (default) draws one panel per objective, a map
    of DoF by basis function on a shared colour scale from 0 to the largest relevance
    (named on the colour bar), titled with its largest and mean relevance, and a marker
    at the via point's phase where ``phases`` gives one:
    the structure (which DoFs, which part of the motion) is visible at a glance.
    ``kind="lines"`` draws the thesis' figure: every objective's relevances over the
    weight index, dashed lines between the DoFs' blocks, the top axis naming the DoFs.

    Parameters
    ----------
    relevances : torch.Tensor
        ``(O, N)`` relevances, DoF-major weights.
    n_dofs : int
        D >= 1 dividing N, to mark where each DoF's block of weights starts.
    names : sequence of str, optional
        One per objective.
    dof_names : sequence of str, optional
        One per DoF (e.g. ``["x", "y", "z"]`` or a robot's joint names); "DoF 1", ... by
        default.
    phases : sequence of float or None, optional
        One per objective: the via point's phase (None: none), marked on the maps.
    kind : str
        ``"map"`` or ``"lines"``.
    """
    rel = as_float(relevances, "relevances").detach().cpu().double()
    if rel.ndim != 2:
        raise ValueError(f"relevances must have shape (O, N), got {tuple(rel.shape)}; select "
                         f"one batch entry first")
    check_int(n_dofs, "n_dofs", minimum=1)
    if rel.shape[1] % n_dofs:
        raise ValueError(f"relevances (O, N) = {tuple(rel.shape)}: N must be a multiple of "
                         f"n_dofs = {n_dofs} (N = D*K)")
    if kind not in ("map", "lines"):
        raise ValueError(f"kind must be 'map' or 'lines', got {kind!r}")
    dof_names = _names(dof_names, n_dofs, "DoF", "dof_names")
    names = _names(names, rel.shape[0], "objective")
    if phases is not None:
        phases = list(phases)
        if len(phases) != rel.shape[0]:
            raise ValueError(f"phases must have one entry per objective ({rel.shape[0]}), got "
                             f"{len(phases)}")
        phases = [None if z is None else check_phase_value(z, f"phases[{i}]")
                  for i, z in enumerate(phases)]
    n_basis = rel.shape[1] // n_dofs
    if kind == "lines":
        return _relevance_lines(rel, n_basis, names, dof_names, title)
    n_obj = rel.shape[0]
    top = max(float(rel.max()), 1e-6)
    fig = Figure(figsize=(7, 0.9 + n_obj * (0.2 * n_dofs + 0.55)), layout="constrained")
    axes = fig.subplots(n_obj, 1, squeeze=False, sharex=True)[:, 0]
    for o, (ax, name) in enumerate(zip(axes, names, strict=True)):
        image = ax.imshow(rel[o].reshape(n_dofs, n_basis).numpy(), vmin=0.0, vmax=top,
                          cmap="viridis", aspect="auto", interpolation="nearest",
                          extent=(-0.5, n_basis - 0.5, n_dofs - 0.5, -0.5))
        ax.set_yticks(range(n_dofs), labels=dof_names,
                      fontsize="small" if n_dofs <= 4 else "x-small")
        ax.xaxis.set_major_locator(ticker.MaxNLocator(integer=True))
        ax.set_ylabel("DoF", fontsize="small")
        z = phases[o] if phases is not None else None
        if z is not None:
            ax.plot([z * (n_basis - 1)], [-0.5], "v", color="crimson", ms=8, clip_on=False,
                    label="the via point's phase")
        ax.set_title(f"{name}: max {float(rel[o].max()):.2f}, mean {float(rel[o].mean()):.2f}",
                     fontsize="small", loc="left")
    axes[-1].set_xlabel(f"basis function k of each DoF (K = {n_basis}, centred at phase "
                        f"k/{n_basis - 1})")
    fig.colorbar(image, ax=list(axes), label=f"relevance (colours from 0 to the largest, "
                 f"{top:.2f})", shrink=0.9)
    if any(ax.get_legend_handles_labels()[0] for ax in axes):
        handles, labels = next(ax.get_legend_handles_labels() for ax in axes
                               if ax.get_legend_handles_labels()[0])
        fig.legend(handles[:1], labels[:1], loc="outside lower right", fontsize="small")
    fig.suptitle(title)
    return fig


def _relevance_lines(rel: torch.Tensor, n_basis: int, names: list[str],
                     dof_names: list[str], title: str) -> Figure:
    """The ``kind="lines"`` figure of :func:`plot_relevances`."""
    n_dofs = len(dof_names)
    fig = Figure(figsize=(7, 3.8), layout="constrained")
    ax = fig.add_subplot()
    for name, r in zip(names, rel, strict=True):
        ax.plot(range(rel.shape[1]), r.numpy(), marker=".", label=name)
    for d in range(1, n_dofs):
        ax.axvline(d * n_basis - 0.5, color="0.7", lw=0.8, ls="--")
    top = ax.secondary_xaxis("top")
    top.set_xticks([(d + 0.5) * n_basis - 0.5 for d in range(n_dofs)], labels=dof_names,
                   fontsize="small" if n_dofs <= 6 else "x-small")
    top.tick_params(length=0)
    ax.set(xlabel=f"weight index (DoF-major: {n_basis} per DoF, dashed: DoF boundaries)",
           ylabel="relevance", ylim=(-0.02, 1.05), xlim=(-1, rel.shape[1]))
    ax.set_title(title)
    ax.legend(fontsize="small")
    return fig


def plot_trajectories_3d(trajectories: torch.Tensor, *, demos: Sequence[torch.Tensor] = (),
                         via_points: torch.Tensor | None = None, title: str = "Trajectories",
                         label: str = "samples of the ProMP", unit: str = "",
                         via_names: Sequence[str] | None = None, ax=None) -> Figure:
    """Sampled 3D trajectories with demonstrations and via points (thesis Fig. 2.2).

    Parameters
    ----------
    trajectories : torch.Tensor
        ``(S, T, 3)`` trajectories, drawn solid in one colour.
    demos : sequence of torch.Tensor
        ``(T_i, 3)`` demonstrations, drawn transparent grey.
    via_points : torch.Tensor, optional
        ``(M, 3)`` via points (or ``(3,)`` for one), drawn as red dots.
    label : str
        The legend's name of ``trajectories``.
    unit : str
        Unit of the coordinates, for the axes (e.g. ``"m"``).
    via_names : sequence of str, optional
        One per via point, written next to it ("via point 1", ... by default).
    ax : Axes3D, optional
        Draw into this axes (of another figure) instead of a new figure.
    """
    trajectories = _points(trajectories, "trajectories", "(S, T, 3)", 3)
    demos = [_points(d, f"demos[{i}]", "(T_i, 3)", 2) for i, d in enumerate(demos)]
    if via_points is not None:
        via_points = as_float(via_points, "via_points")
        if via_points.shape == (3,):
            via_points = via_points[None]
        via_points = _points(via_points, "via_points", "(M, 3) or (3,)", 2)
        via_names = _names(via_names, len(via_points), "via point", "via_names")
    if ax is None:
        fig = Figure(figsize=(5.5, 5), layout="constrained")
        ax = fig.add_subplot(projection="3d")
    fig = ax.figure
    for i, y in enumerate(demos):
        ax.plot(y[:, 0], y[:, 1], y[:, 2], color="0.5", alpha=0.35, lw=1,
                label=None if i else "demonstrations")
    for i, y in enumerate(trajectories):
        ax.plot(y[:, 0], y[:, 1], y[:, 2], color="C0", alpha=0.8, lw=1.2,
                label=None if i else label)
    if via_points is not None:
        v = via_points
        ax.scatter(v[:, 0], v[:, 1], v[:, 2], s=60, color="crimson", depthshade=False,
                   label="via points")
        for point, name in zip(v, via_names, strict=True):
            ax.text(float(point[0]), float(point[1]), float(point[2]), f"  {name}",
                    color="crimson", fontsize="small", fontweight="bold", zorder=10)
    ax.legend(fontsize="small")
    ax.set(xlabel=_with_unit("x", unit), ylabel=_with_unit("y", unit),
           zlabel=_with_unit("z", unit), title=title)
    return fig


def plot_learning_curves(result, *, names: Sequence[str] | None = None, unit: str = "",
                         scale: float = 1.0, title: str = "RWPO") -> Figure:
    """Distance per objective over the iterations (thesis Fig. 2.3), and the cost when
    penalties add to it.

    The curves are the mean (and the min-max band) over the samples of each objective's
    update, drawn with the relevance-scaled variances: an update varies only the weights
    relevant to its objective. Given an :class:`~torch_rwpo.rwpo.RWPOResult`, a marker
    after the last iteration shows the mean distance of trajectories sampled from the
    optimised distribution (the report, and the command line's table), which varies every
    weight and so can lie above the curve's end; a dotted grey line shows the tolerance (one
    per via point, named, where they differ). Batched results show batch entry 0.

    Parameters
    ----------
    result : RWPOResult or History
    names : sequence of str, optional
        One per objective; the result's objective names by default.
    unit : str
        Unit of the distances after ``scale``, e.g. ``"mm"``; shown on the axes.
    scale : float
        Factor applied to distances and costs (1000 for metres shown in millimetres).
    """
    report = None
    if isinstance(result, RWPOResult):
        history, report = result.history, result.report
        names = result.objective_names if names is None else names
    elif isinstance(result, History):
        history = result
    else:
        raise TypeError(f"result must be an RWPOResult or a History, got "
                        f"{type(result).__name__}")
    n_obj = history.distance_mean.shape[1]
    names = _names(names, n_obj, "objective")
    first = [(x.reshape(x.shape[0], x.shape[1], -1)[..., 0].cpu() * scale) for x in
             (history.distance_mean, history.distance_min, history.distance_max,
              history.cost_mean, history.cost_min, history.cost_max)]
    with_cost = not torch.equal(first[0], first[3])
    fig = Figure(figsize=(9 if with_cost else 5.5, 3.8), layout="constrained")
    axes = fig.subplots(1, 2 if with_cost else 1, squeeze=False)[0]
    suffix = f" ({unit})" if unit else ""
    panels = [("distance", first[:3])] + ([("cost = distance + penalties", first[3:])]
                                          if with_cost else [])
    it = range(1, first[0].shape[0] + 1)
    tolerances = {}
    for ax, (label, (mean, lo, hi)) in zip(axes, panels, strict=True):
        for o, name in enumerate(names):
            line = ax.plot(it, mean[:, o], label=name)[0]
            ax.fill_between(it, lo[:, o], hi[:, o], color=line.get_color(), alpha=0.15)
            if report is not None and label == "distance":
                colour = line.get_color()
                final = float(report.distance[o].reshape(-1)[0]) * scale
                ax.plot([len(it) + 1], [final], "D", color=colour, markeredgecolor="k")
                tolerance = float(report.tolerance[o].reshape(-1)[0]) * scale
                if tolerance == tolerance:  # not NaN: a via point
                    tolerances[name] = tolerance
        if tolerances and label == "distance":
            _tolerance_lines(ax, tolerances, unit)
        ax.set(xlabel="iteration", ylabel=label + suffix, yscale="log",
               title=f"{title}: {label}")
        # plain numbers (0.1, 1, 10; 40, 50 within a decade) instead of powers of ten
        ax.yaxis.set_major_formatter(ticker.FuncFormatter(lambda v, _: f"{v:g}"))
        ax.yaxis.set_minor_formatter(ticker.LogFormatter(labelOnlyBase=False,
                                                         minor_thresholds=(1, 0.4)))
        ax.xaxis.set_major_locator(ticker.MaxNLocator(integer=True))  # whole iterations
    width = 95 if with_cost else 70  # characters of a legend line that fit the figure
    axes[0].plot([], [], color="0.4", label=textwrap.fill(
        "mean (band: min-max) of each update's samples, which vary only the objective's "
        "relevant weights", width))
    if report is not None:
        axes[0].plot([], [], "D", color="w", markeredgecolor="k", label=textwrap.fill(
            f"{REPORT_SAMPLES:,} samples of the optimised distribution, which vary every "
            f"weight (the reported distance; it can lie above the curves)", width))
    handles, labels = axes[0].get_legend_handles_labels()
    n_names = len(names)
    axes[0].legend(handles[:n_names], labels[:n_names], loc="lower left", fontsize="small")
    fig.legend(handles[n_names:], labels[n_names:], loc="outside lower center", ncols=1,
               fontsize="small")
    return fig


#: Tolerances within this fraction of each other are drawn as one line (on a log axis
#: they would overlap, and so would their names).
_ALIKE = 0.1


def _tolerance_lines(ax, tolerances: dict, unit: str) -> None:
    """The via points' tolerances on a distance panel, in a neutral colour: one line when
    they agree within :data:`_ALIKE` (in the legend, with their range), else one per via
    point, named at its right end."""
    values = list(tolerances.values())
    suffix = f" {unit}" if unit else ""
    low, high = min(values), max(values)
    if high - low <= _ALIKE * high:  # one line (at the smallest) on a log axis
        span = f"{low:.3g}" if f"{low:.3g}" == f"{high:.3g}" else f"{low:.3g}-{high:.3g}"
        ax.axhline(low, color="0.25", linestyle=":", linewidth=1.2,
                   label=f"tolerance (reached below): {span}{suffix}")
        return
    for i, (name, value) in enumerate(tolerances.items()):
        ax.axhline(value, color="0.25", linestyle=":", linewidth=1.2,
                   label=None if i else "tolerances (reached below), one per via point")
        ax.annotate(f"{name}: {value:.3g}{suffix}", (1.0, value), xycoords=("axes fraction",
                    "data"), xytext=(-2, 2), textcoords="offset points", ha="right",
                    va="bottom", fontsize="x-small", color="0.25")


def plot_mean_std(promp: ProMP, n_steps: int, *, demos: Sequence[torch.Tensor] = (),
                  via_points: torch.Tensor | None = None,
                  phases: Sequence[float | None] | None = None,
                  dof_names: Sequence[str] | None = None, unit: str = "",
                  via_names: Sequence[str] | None = None, title: str = "ProMP") -> Figure:
    """Mean +- 2 std of each DoF over the phase, with the demonstrations and via points.

    Parameters
    ----------
    promp : ProMP
        Unbatched.
    n_steps : int
        T of the drawn trajectories.
    demos : sequence of torch.Tensor
        ``(T_i, D)`` demonstrations, drawn grey over their phase.
    via_points : torch.Tensor, optional
        ``(M, D)`` via points in the ProMP's space: a dot at its phase, or, for a via
        point without one (the closest point of the trajectory), a dotted line.
    phases : sequence of float or None, optional
        One per via point (None: no phase); all None by default.
    dof_names : sequence of str, optional
        One per DoF; "DoF 1", ... by default.
    unit : str
        Unit of the trajectories, for the y axes.
    via_names : sequence of str, optional
        One per via point, written next to it ("via point 1", ... by default).
    """
    if not isinstance(promp, ProMP):
        raise TypeError(f"promp must be a ProMP, got {type(promp).__name__}")
    if promp.batch_shape:
        raise ValueError(f"plot_mean_std needs an unbatched ProMP, got batch_shape "
                         f"{tuple(promp.batch_shape)}")
    demos = [_points(d, f"demos[{i}]", f"(T_i, D) = (T_i, {promp.n_dofs})", 2, promp.n_dofs)
             for i, d in enumerate(demos)]
    dof_names = _names(dof_names, promp.n_dofs, "DoF", "dof_names")
    if via_points is not None:
        via_points = _points(via_points, "via_points", f"(M, D) = (M, {promp.n_dofs})", 2,
                             promp.n_dofs)
        phases = [None] * len(via_points) if phases is None else list(phases)
        if len(phases) != len(via_points):
            raise ValueError(f"phases must have one entry per via point ({len(via_points)}), "
                             f"got {len(phases)}")
        phases = [None if z is None else check_phase_value(z, f"phases[{i}]")
                  for i, z in enumerate(phases)]
        via_names = _names(via_names, len(via_points), "via point", "via_names")
    mean = promp.mean_trajectory(n_steps).detach().cpu()
    std = promp.std_trajectory(n_steps).detach().cpu()
    z = torch.linspace(0, 1, n_steps)
    cols = min(promp.n_dofs, 4)  # rows of at most 4 DoFs
    rows = -(-promp.n_dofs // cols)
    fig = Figure(figsize=(3.2 * cols, 2.5 * rows + 0.7), layout="constrained")
    grid = fig.subplots(rows, cols, squeeze=False).reshape(-1)
    for ax in grid[promp.n_dofs:]:
        ax.set_visible(False)
    axes = grid[:promp.n_dofs]
    for d, (ax, name) in enumerate(zip(axes, dof_names, strict=True)):
        for i, demo in enumerate(demos):
            ax.plot(torch.linspace(0, 1, demo.shape[0]), demo[:, d].cpu(), color="0.6", lw=0.8,
                    label=None if i else "demonstrations")
        ax.plot(z, mean[:, d], color="C0", label="mean")
        ax.fill_between(z, mean[:, d] - 2 * std[:, d], mean[:, d] + 2 * std[:, d], color="C0",
                        alpha=0.25, label="mean +- 2 std")
        for target, zv, via_name in zip(via_points if via_points is not None else [],
                                        phases or [], via_names or [], strict=True):
            if zv is None:
                ax.axhline(float(target[d]), color="crimson", ls=":", lw=1,
                           label="via point (no phase)")
                ax.annotate(via_name, (0.5, float(target[d])), xycoords=("axes fraction",
                            "data"), xytext=(0, 2), textcoords="offset points", ha="center",
                            va="bottom", fontsize="x-small", color="crimson")
            else:
                ax.plot([zv], [float(target[d])], "o", color="crimson", label="via point")
                ax.annotate(via_name, (zv, float(target[d])), xytext=(0, 5),
                            textcoords="offset points", ha="left" if zv < 0.5 else "right",
                            fontsize="x-small", color="crimson")
        ax.set(xlabel="phase", ylabel=_with_unit(name, unit))
    handles = {}
    for ax in axes:  # one legend entry per kind, from whichever panel has it
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(lab, h)
    labels = list(handles)
    fig.legend([handles[lab] for lab in labels], labels, loc="outside lower center",
               ncols=min(len(labels), 3), fontsize="small")
    fig.suptitle(title)
    return fig


def plot_robot_paths(kinematics, trajectories: torch.Tensor, *,
                     demos: Sequence[torch.Tensor] = (), via_points: torch.Tensor | None = None,
                     phases: Sequence[float] = (0.0, 0.5, 1.0),
                     title: str = "End-effector paths", unit: str = "m",
                     via_names: Sequence[str] | None = None) -> Figure:
    """End-effector paths of joint-space trajectories, with the robot drawn.

    The end-effector paths of ``trajectories`` (solid) and ``demos`` (transparent), the
    via points, and the robot's links (a polyline through its link frames) at ``phases``
    of the first trajectory.

    Parameters
    ----------
    kinematics : Kinematics
        The robot; its pytorch-kinematics chain gives the link frames.
    trajectories : torch.Tensor
        ``(S, T, n_joints)`` joint-space trajectories.
    demos : sequence of torch.Tensor
        ``(T_i, n_joints)`` joint-space demonstrations.
    via_points : torch.Tensor, optional
        ``(M, 3)`` task-space via points.
    phases : sequence of float
        In [0, 1], where the robot is drawn.
    unit : str
        Unit of the robot's lengths, for the axes (metres for a URDF).
    via_names : sequence of str, optional
        One per via point, written next to it.
    """
    n = kinematics.n_joints
    trajectories = as_float(trajectories, "trajectories")
    if trajectories.ndim != 3 or trajectories.shape[-1] != n or trajectories.shape[0] < 1:
        raise ValueError(f"trajectories must have shape (S, T, n_joints) = (S, T, {n}) with "
                         f"S >= 1, got {tuple(trajectories.shape)}")
    phases = [check_phase_value(z, f"phases[{i}]") for i, z in enumerate(phases)]
    with torch.no_grad():
        ee = kinematics.position(trajectories)
        fig = plot_trajectories_3d(ee, demos=[kinematics.position(d) for d in demos],
                                   via_points=via_points, title=title, unit=unit,
                                   via_names=via_names,
                                   label="samples of the ProMP (end effector)")
        ax = fig.axes[0]
        first = trajectories[0]
        steps = [round(z * (first.shape[0] - 1)) for z in phases]
        q = first[steps].to(kinematics.dtype)
        frames = kinematics.chain.forward_kinematics(q, end_only=False)
        links = kinematics.chain.get_link_names()
        points = torch.stack([frames[name].get_matrix()[:, :3, 3] for name in links])
        for c in range(len(steps)):
            p = points[:, c].cpu()
            ax.plot(p[:, 0], p[:, 1], p[:, 2], color="0.15", marker="o", ms=3, lw=2.5,
                    alpha=0.8, label=None if c else "robot at phase " + ", ".join(
                        f"{z:g}" for z in phases) + " (first sample)")
        ax.legend(fontsize="small")
    return fig

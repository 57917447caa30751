"""Plotting: every figure type renders from real results and rejects bad shapes."""

import dataclasses

import pytest
import torch
from matplotlib.figure import Figure

from torch_rwpo import RWPO
from torch_rwpo.kinematics import Kinematics
from torch_rwpo.plotting import (
    plot_learning_curves,
    plot_mean_std,
    plot_relevances,
    plot_robot_paths,
    plot_trajectories_3d,
)
from torch_rwpo.relevance import PCCRelevance
from torch_rwpo.tasks.scenarios import cartesian_scenario


@pytest.fixture(scope="module")
def run():
    scenario = cartesian_scenario(3)
    promp = scenario.promp()
    opt = RWPO(promp, scenario.objectives(), samples=30, n_steps=40,
               relevance=PCCRelevance(samples=200),
               generator=torch.Generator().manual_seed(0))
    return scenario, promp, opt.run(4)


def saved(fig, tmp_path, name):
    assert isinstance(fig, Figure)
    fig.savefig(tmp_path / name)
    return (tmp_path / name).stat().st_size


def test_figures_render(run, tmp_path):
    scenario, promp, result = run
    assert saved(plot_relevances(result.relevances, n_dofs=3), tmp_path, "r.png") > 5000
    fig = plot_trajectories_3d(result.promp.sample(5, 40), demos=scenario.demos,
                               via_points=scenario.via_points)
    assert len(fig.axes[0].lines) == 5 + len(scenario.demos)
    assert saved(fig, tmp_path, "t.png") > 5000
    fig = plot_learning_curves(result, unit="m")
    # no penalties: the distance panel alone; per objective a curve and the report's marker
    n_obj = len(result.objective_names)
    assert len(fig.axes) == 1 and fig.axes[0].get_ylabel() == "distance (m)"
    markers = [ln for ln in fig.axes[0].lines if ln.get_marker() == "D" and len(ln.get_xdata())]
    assert len(markers) == n_obj
    assert float(markers[0].get_ydata()[0]) == float(result.report.distance[0])
    assert saved(fig, tmp_path, "l.png") > 5000
    fig = plot_mean_std(promp, 40, demos=scenario.demos)
    assert len(fig.axes) == 3
    assert saved(fig, tmp_path, "m.png") > 5000


def test_robot_paths_draw_the_robot(tmp_path):
    kin = Kinematics.iiwa14()
    q = kin.home + 0.2 * torch.linspace(0, 1, 30)[:, None] * torch.ones(7)
    fig = plot_robot_paths(kin, q[None].expand(2, 30, 7), via_points=torch.zeros(1, 3))
    # 2 end-effector paths + the robot at 3 phases
    assert len(fig.axes[0].lines) == 5
    assert saved(fig, tmp_path, "robot.png") > 5000


def test_bad_shapes(run):
    _, promp, result = run
    with pytest.raises(ValueError, match=r"relevances must have shape \(O, N\)"):
        plot_relevances(result.relevances[None], n_dofs=3)
    with pytest.raises(ValueError, match="needs an unbatched ProMP"):
        plot_mean_std(promp.expand(2), 10)


def legend_texts(fig) -> list[str]:
    """The labels of every legend of ``fig`` (axes' and figure's)."""
    legends = [ax.get_legend() for ax in fig.axes] + list(fig.legends)
    return [t.get_text() for lg in legends if lg is not None for t in lg.get_texts()]


def test_figures_say_what_they_draw(run):
    scenario, promp, result = run
    fig = plot_trajectories_3d(result.promp.sample(5, 40), demos=scenario.demos,
                               via_points=scenario.via_points, unit="m")
    assert legend_texts(fig) == ["demonstrations", "samples of the ProMP", "via points"]
    assert fig.axes[0].get_xlabel() == "x (m)" and fig.axes[0].get_zlabel() == "z (m)"
    fig = plot_relevances(result.relevances, n_dofs=3, dof_names=["x", "y", "z"],
                          kind="lines")
    (top,) = fig.axes[0].child_axes  # the DoF axis
    assert [t.get_text() for t in top.get_xticklabels()] == ["x", "y", "z"]
    assert "DoF boundaries" in fig.axes[0].get_xlabel()
    fig = plot_relevances(result.relevances, n_dofs=3, kind="lines")
    (top,) = fig.axes[0].child_axes
    assert [t.get_text() for t in top.get_xticklabels()] == ["DoF 1", "DoF 2", "DoF 3"]
    # the map: one panel per objective, DoFs by basis function, the values as drawn
    fig = plot_relevances(result.relevances, n_dofs=3, dof_names=["x", "y", "z"],
                          names=result.objective_names, phases=[0.0, None, 1.0])
    panels = [ax for ax in fig.axes if ax.images]
    assert len(panels) == 3
    for o, ax in enumerate(panels):
        assert [t.get_text() for t in ax.get_yticklabels()] == ["x", "y", "z"]
        assert ax.get_title(loc="left").startswith(result.objective_names[o])
        drawn = torch.as_tensor(ax.images[0].get_array())
        assert torch.allclose(drawn.double(), result.relevances[o].reshape(3, 9).double())
    # the phase markers sit on the basis function centred at that phase (0 and K - 1)
    marks = [float(ln.get_xdata()[0]) for ax in panels for ln in ax.lines]
    assert marks == [0.0, 8.0]
    fig = plot_learning_curves(result, unit="mm", scale=1e3)
    assert fig.axes[0].get_ylabel() == "distance (mm)"
    # tolerances within 10% of each other (12.2 and 12.3 mm here): one grey line at the
    # smallest, the range in the legend
    tolerances = [1e3 * float(t) for t in result.report.tolerance]
    assert max(tolerances) - min(tolerances) < 0.1 * max(tolerances)
    assert (f"tolerance (reached below): {min(tolerances):.3g}-{max(tolerances):.3g} mm"
            in legend_texts(fig))

    def dotted(fig):
        return [ln for ln in fig.axes[0].lines if ln.get_linestyle() == ":"]

    assert len(dotted(fig)) == 1 and float(dotted(fig)[0].get_ydata()[0]) == min(tolerances)
    # tolerances that differ: one grey line each, named at its end, none in a via point's
    # colour
    apart = dataclasses.replace(result, report=dataclasses.replace(
        result.report, tolerance=torch.tensor([0.01, 0.02, 0.04])))
    fig = plot_learning_curves(apart, unit="mm", scale=1e3)
    assert "tolerances (reached below), one per via point" in legend_texts(fig)
    notes = [t.get_text() for t in fig.axes[0].texts]
    for name, t in zip(result.objective_names, ("10", "20", "40"), strict=True):
        assert f"{name}: {t} mm" in notes
    curves = {ln.get_color() for ln in fig.axes[0].lines if ln.get_label() in
              result.objective_names}
    assert len(dotted(fig)) == 3 and not {ln.get_color() for ln in dotted(fig)} & curves
    # tolerances that agree: one line, its value in the legend
    same = dataclasses.replace(result, report=dataclasses.replace(
        result.report, tolerance=torch.full_like(result.report.tolerance, 0.01)))
    fig = plot_learning_curves(same, unit="mm", scale=1e3)
    assert "tolerance (reached below): 10 mm" in legend_texts(fig)
    assert len(dotted(fig)) == 1
    # the joint-space figure: via points at their phase (a dot) or without one (a line)
    via = scenario.via_points
    fig = plot_mean_std(promp, 40, demos=scenario.demos, via_points=via,
                        phases=[0.0, None, 1.0], dof_names=["x", "y", "z"], unit="m")
    assert legend_texts(fig) == ["demonstrations", "mean", "mean +- 2 std", "via point",
                                 "via point (no phase)"]
    assert [ax.get_ylabel() for ax in fig.axes] == ["x (m)", "y (m)", "z (m)"]
    dots = [ln for ln in fig.axes[1].lines if ln.get_marker() == "o"]
    assert [(float(d.get_xdata()[0]), float(d.get_ydata()[0])) for d in dots] == [
        (0.0, float(via[0, 1])), (1.0, float(via[2, 1]))]
    with pytest.raises(ValueError, match="phases must have one entry per via point"):
        plot_mean_std(promp, 40, via_points=via, phases=[0.0])


def _texts(fig) -> list[str]:
    """Every text a reader sees on ``fig``: legends, titles, annotations, tick labels of
    the y axes (DoF names) and axis labels."""
    out = legend_texts(fig) + [t.get_text() for t in fig.texts]
    if fig._suptitle is not None:
        out.append(fig._suptitle.get_text())
    for ax in fig.axes:
        out += [ax.get_title(loc=loc) for loc in ("left", "center", "right")]
        out += [t.get_text() for t in ax.texts] + [ax.get_xlabel(), ax.get_ylabel()]
    return [t for t in out if t]


def check_readable(fig, what: str) -> None:
    """What a reader needs without the code: every axes draws something and labels both
    axes; coordinates and distances name their unit; a legend says what is drawn."""
    assert legend_texts(fig), f"{what}: no legend"
    for ax in fig.axes:
        if not ax.get_visible() or ax.get_label() == "<colorbar>":
            continue
        assert ax.lines or ax.images or ax.collections, f"{what}: an empty axes"
        # panels that share an x axis may leave its label to the bottom one
        xlabel = next((a.get_xlabel() for a in ax.get_shared_x_axes().get_siblings(ax)
                       if a.get_xlabel()), "")
        labels = [xlabel, ax.get_ylabel()] + (
            [ax.get_zlabel()] if hasattr(ax, "get_zlabel") else [])
        assert all(labels), f"{what}: an unlabelled axis: {labels}"
        for label in labels:
            if label.split(" ")[0] in ("x", "y", "z", "distance", "cost"):
                assert label.endswith(("(m)", "(mm)")), f"{what}: {label!r} has no unit"


def test_the_demos_figures_can_be_read_without_the_code(tmp_path):
    """The figures `torch-rwpo demo` writes: readable (check_readable), and every one names
    the config's via points (in a legend, a title or next to the point)."""
    from torch_rwpo.app.cli import run_figures
    from torch_rwpo.app.config import load_config
    from torch_rwpo.app.runner import DEMO_CONFIG, run_config

    config = load_config(DEMO_CONFIG)
    config = dataclasses.replace(config, out=tmp_path,
                                 rwpo={**config.rwpo, "iterations": 12, "samples": 64})
    outcome = run_config(config)
    via = torch.tensor([v.target for v in config.via_points])
    figures = run_figures(outcome, config.rwpo["n_steps"], via, unit="mm", scale=1e3)
    assert set(figures) == {"trajectories.png", "relevances.png", "learning_curves.png"}
    names = [v.name for v in config.via_points]
    assert names == ["start", "grasp", "place"]
    for file, (fig, description) in figures.items():
        assert description
        check_readable(fig, file)
        texts = " | ".join(_texts(fig))
        for name in names:
            assert name in texts, (file, name, texts)
    # the trajectories name each via point next to it, at its position
    ax = figures["trajectories.png"][0].axes[0]
    assert [t.get_text().strip() for t in ax.texts] == names
    assert all(abs(t.get_position()[0] - float(v[0])) < 1e-9
               for t, v in zip(ax.texts, via, strict=True))
    # the relevances: one panel per via point, titled with its name
    fig = figures["relevances.png"][0]
    assert [ax.get_title(loc="left").split(":")[0] for ax in fig.axes if ax.images] == names
    # the learning curves: the 1,000-sample markers are explained, tolerance in grey
    legend = [" ".join(t.split()) for t in legend_texts(figures["learning_curves.png"][0])]
    assert any("vary every weight" in t for t in legend)
    assert any("vary only the objective's relevant weights" in t for t in legend)

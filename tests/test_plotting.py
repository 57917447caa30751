"""Plotting: every figure type renders from real results and rejects bad shapes."""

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
    fig = plot_relevances(result.relevances, n_dofs=3, dof_names=["x", "y", "z"])
    (top,) = fig.axes[0].child_axes  # the DoF axis
    assert [t.get_text() for t in top.get_xticklabels()] == ["x", "y", "z"]
    assert "DoF boundaries" in fig.axes[0].get_xlabel()
    fig = plot_relevances(result.relevances, n_dofs=3)
    (top,) = fig.axes[0].child_axes
    assert [t.get_text() for t in top.get_xticklabels()] == ["DoF 1", "DoF 2", "DoF 3"]
    fig = plot_learning_curves(result, unit="mm", scale=1e3)
    assert fig.axes[0].get_ylabel() == "distance (mm)"
    assert "tolerance (reached below)" in legend_texts(fig)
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

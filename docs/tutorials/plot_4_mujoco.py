"""
Checking trajectories in MuJoCo
===============================

Kinematic distances say nothing about what a real controller does with a trajectory.
:mod:`torch_rwpo.sim` (the optional extra ``sim``) compiles the iiwa from the same URDF
into MuJoCo, tracks joint trajectories with torque-limited position servos in the
thesis' table scene, and reports per trajectory: tracking errors, executed distances to
the via points, contacts, limit violations and stability.
"""

# %%
# A trajectory to check: the mean of an optimised ProMP from the library's iiwa recipe
# (IK conditioning + RWPO, 100 iterations of 256 samples), which reaches all three via
# points (start, grasp, place: the scenario names them).
import torch

from torch_rwpo import Kinematics, ViaPoint
from torch_rwpo.sim import execute, format_reports, render_frames
from torch_rwpo.tasks.iiwa import IIWA_N_STEPS, iiwa_ik_rwpo, iiwa_table_scenario

kin = Kinematics.iiwa14()
scenario = iiwa_table_scenario(kin, seed=0)
result, _ = iiwa_ik_rwpo(kin, scenario)
print(result.objective_names, result.report.reached.tolist())
mean = result.promp.mean_trajectory(IIWA_N_STEPS)  # (T, 7)
via = [ViaPoint(v, phase=z, name=n) for v, z, n in
       zip(scenario.via_points, scenario.phases, scenario.names, strict=True)]

# %%
# Execute it (and a deliberately bad one: the arm swept down through the table) over 5 s:
low = mean.clone()
low[:, 1] = 1.4  # shoulder pitched far forward
reports = execute(torch.stack([mean, low]), duration=5.0, scene="table", via_points=via)
print(format_reports(reports, ["optimised mean", "through the table"]))
for failure in reports[1].failures[:3]:
    print("through the table:", failure)

# %%
# Rendering works headless (EGL); here the optimised mean at its end:
from matplotlib.figure import Figure  # noqa: E402

frame = render_frames(reports[0], [5.0], width=480, height=360)[0]
fig_frame = Figure(figsize=(4.8, 3.6))
ax = fig_frame.add_axes([0, 0, 1, 1])
ax.imshow(frame)
ax.set_axis_off()

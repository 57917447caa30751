"""
Task-space via points on the KUKA iiwa 14
=========================================

The thesis (chapter 4) learns 7-DoF joint-space trajectories but wants them to pass
through 3D points with the end effector. :class:`~torch_rwpo.Kinematics` loads the robot
from its URDF (``torch_rwpo/robots/iiwa14/``) and maps whole batches of trajectories
``(..., T, 7) -> (..., T, 3)`` through the forward kinematics, differentiably, so a via
point objective just composes the trajectory with that map.
"""

# %%
# The robot
# ---------
import torch

from torch_rwpo import RWPO, Kinematics, Penalties, ViaPoint
from torch_rwpo.kinematics.conditioning import condition_on_positions
from torch_rwpo.plotting import plot_robot_paths
from torch_rwpo.tasks.iiwa import (
    IIWA_ITERATIONS,
    IIWA_N_STEPS,
    IIWA_PENALTIES,
    IIWA_SAMPLES,
    iiwa_promp,
    iiwa_table_scenario,
)

kin = Kinematics.iiwa14()
print(kin)
print("joints:", kin.joint_names)
q = torch.zeros(7)
print("end effector at q = 0:", kin.position(q).tolist())
print("batched FK:", tuple(kin.position(torch.zeros(256, 100, 7)).shape))

# %%
# Inverse kinematics (damped least squares, within the joint limits) and the analytic
# Jacobian:
ik = kin.inverse(torch.tensor([[0.6, 0.1, 0.4], [0.4, -0.3, 0.6]]))
print("IK errors (m):", ik.error.tolist())
print("Jacobian:", tuple(kin.jacobian(ik.q).shape))

# %%
# The table task
# --------------
# Ten synthetic joint-space demonstrations move the end effector above a table; the via
# points are 3D: start (phase 0), grasp (closest approach) and place (phase 1). The
# demonstrations miss the grasp by ~8 cm.
scenario = iiwa_table_scenario(kin, seed=0)
promp = iiwa_promp(scenario)  # K = 21, covariance floor 1e-2 rad^2 for exploration
objectives = [ViaPoint(v, phase=z, map=kin.position, name=n) for v, z, n in
              zip(scenario.via_points, scenario.phases, scenario.names, strict=True)]
print([o.name for o in objectives], [o.unit for o in objectives])  # metres: printed in mm

# %%
# IK conditioning, then RWPO
# --------------------------
# The library's recipe (:func:`~torch_rwpo.tasks.iiwa.iiwa_ik_rwpo`): IK turns each 3D via
# point into a joint configuration, Gaussian conditioning pulls the ProMP through them,
# and RWPO then optimises the task-space distances with length and jerk penalties measured
# on the end-effector path (:data:`~torch_rwpo.tasks.iiwa.IIWA_PENALTIES`: a fifth of the
# thesis' 7-DoF weights, whose pull leaves the place via point centimetres short), for the
# recipe's 100 iterations of 256 samples. The report judges each via point against 1% of
# the task's scale (8 mm here); every one is reached, so no ``UnreachedWarning`` is shown.
conditioned, q_via, phases, ik_error = condition_on_positions(
    promp, kin, scenario.via_points, scenario.phases, n_steps=IIWA_N_STEPS)
opt = RWPO(conditioned, objectives, samples=IIWA_SAMPLES, n_steps=IIWA_N_STEPS,
           penalties=Penalties(**IIWA_PENALTIES, map=kin.position),
           generator=torch.Generator().manual_seed(0))
result = opt.run(IIWA_ITERATIONS)
print(result)  # per via point: distance and tolerance in mm, reached or not
assert bool(result.report.reached.all())

# %%
# End-effector paths of sampled trajectories, with the robot drawn along the mean:
gen = torch.Generator().manual_seed(2)
fig_paths = plot_robot_paths(kin, result.promp.sample(8, IIWA_N_STEPS, generator=gen),
                             demos=scenario.demos, via_points=scenario.via_points,
                             via_names=scenario.names)

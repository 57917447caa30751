"""The thesis' experiments, built on the algorithm and the kinematics.

- :mod:`~torch_rwpo.tasks.scenarios`: demonstrations and via points of the 3D experiments;
- :mod:`~torch_rwpo.tasks.iiwa`: the iiwa table task and its task-space recipe;
- :mod:`~torch_rwpo.tasks.disentangling`: the iiwa disentangling task on the table scene,
  clear of the U- and S-shapes;
- :mod:`~torch_rwpo.tasks.ball`: a joint-space task with a ball on the path, the small
  test of the clearance cost in RWPO;
- :mod:`~torch_rwpo.tasks.bar_window`: the bar through the window.
"""

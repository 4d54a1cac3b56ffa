"""Independent references for softrigid (not part of the installed package).

Importable from the repository root as ``validation`` (the tests do so with pytest's
``pythonpath = ["."]``): :mod:`validation.continuum` (elastica and Cosserat continuum
references), :mod:`validation.run` (the convergence study), :mod:`validation.mujoco_statics`
(MuJoCo statics of an exported MJCF), :mod:`validation.mujoco_contact` and
:mod:`validation.mujoco_full_torque` (MuJoCo's grasp of the lumped gripper: contact forces, and at
the full motor torque the largest pull), :mod:`validation.limit_path_pinch` (a closing through a
limit point against position control). The scripts also run as ``python validation/run.py``.
"""

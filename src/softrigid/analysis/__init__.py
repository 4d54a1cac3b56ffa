"""Analysis on top of the solver: gripper-level solves and sweeps, stiffness models, ellipsoids,
grasp matrices and grasp stiffness.
"""

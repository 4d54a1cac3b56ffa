"""Mechanics of one soft-rigid finger: the chain (one flat array layout), kinematics, generalized
forces, and the one equilibrium solver with its backends (numpy reference, numba compiled).
"""

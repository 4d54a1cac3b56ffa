"""softrigid: modelling and design of soft-rigid modular grippers with screw theory.

Layers, each importing only those below it (checked by import-linter, ``tests/test_layers.py``):

* :mod:`softrigid.app` - command line, demo, paper reproduction, plotting
* :mod:`softrigid.io`, :mod:`softrigid.export` - design / target / catalogue / scene files; meshes, 3MF, MJCF
* :mod:`softrigid.design` - targets, catalogue, synthesis
* :mod:`softrigid.analysis` - gripper solves and sweeps, ellipsoids, grasp
* :mod:`softrigid.mechanics` - chain, kinematics, forces, the solver and its backends
* :mod:`softrigid.model` - immutable design descriptions
* :mod:`softrigid.se3` - the Lie-group kernel
* :mod:`softrigid.errors` - error types
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("softrigid")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0+unknown"

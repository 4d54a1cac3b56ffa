"""softrigid: modelling and design of soft-rigid modular grippers with screw theory.

Layers (each uses only those before it): :mod:`softrigid.lie` (SE(3) kernel),
:mod:`softrigid.model` (immutable designs), :mod:`softrigid.chain` (a finger compiled
into arrays), :mod:`softrigid.kinematics`, :mod:`softrigid.statics`,
:mod:`softrigid.gripper`, then :mod:`softrigid.io`, :mod:`softrigid.plotting`,
:mod:`softrigid.cli`.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("softrigid")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0+unknown"

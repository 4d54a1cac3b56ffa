"""Design: from a wanted behaviour to printable joint moduli (targets, catalogue, synthesis), and design-space
exploration (:mod:`softrigid.design.explore`: sampling, chunk evaluation, the Parquet chunk store).

Files are read by :mod:`softrigid.io` (:func:`softrigid.io.targets.load_targets`,
:func:`softrigid.io.catalogue.load_catalogue`); this layer imports nothing from it.
"""

from .catalogue import SAMPLE_CATALOGUE, Catalogue
from .synthesis import DesignResult, analytic_guess, designed_gripper, joint_bounds, synthesize
from .targets import TARGETS, DesignProblem, Target, residuals

__all__ = ["SAMPLE_CATALOGUE", "Catalogue", "DesignResult", "analytic_guess", "designed_gripper", "joint_bounds",
           "synthesize", "TARGETS", "DesignProblem", "Target", "residuals"]

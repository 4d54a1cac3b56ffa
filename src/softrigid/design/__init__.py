"""Design: from a wanted behaviour to printable joint moduli (targets, catalogue, synthesis)."""

from .catalogue import SAMPLE_CATALOGUE, Catalogue, load_catalogue
from .synthesis import DesignResult, analytic_guess, synthesize
from .targets import DesignProblem, Target, load_targets, parse_targets, residuals

__all__ = ["SAMPLE_CATALOGUE", "Catalogue", "load_catalogue", "DesignResult", "analytic_guess", "synthesize",
           "DesignProblem", "Target", "load_targets", "parse_targets", "residuals"]

"""Design sweeps: closing sweeps of many designs of one finger layout in one batch.

A :class:`DesignStack` holds the per-design arrays of chains that share a layout (their
joint values: moduli, spring rates; or whole chains of one layout); :func:`sweep_designs`
solves every design's equilibria along a list of tensions with the finger solver's driver
(:mod:`.statics`' evaluator and settings), continuing each design from its last equilibrium.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import DesignError
from .chain import Chain
from .statics import SolverOptions, residual_scale

Array = NDArray[np.float64]

_SHARED = ("modes", "n_modes", "dof_start", "dof_element", "com_element", "hole_element", "run_start", "run_end",
           "tendon_pulley_dofs", "dof_law")
_STACKED = ("base", "lengths", "rest_twists", "after", "mass_per_length", "com_point", "link_masses", "hole_point",
            "tendon_pulley_arms", "hole_friction")


@dataclass(frozen=True, eq=False)
class DesignStack:
    """B designs of one chain topology, as stacked arrays for :func:`sweep_designs`.

    Build it with :meth:`from_chains` (any designs of one topology: geometry, tendon
    offsets, masses, stiffness may all differ) or :meth:`from_joint_values` (one chain,
    B sets of joint moduli: nothing else is copied). Every per-design array has a
    leading axis of B or 1 (1: shared by all designs).

    Attributes:
        chain: the template; its topology (element modes, tendon route, frames, strain
            reduction) is every design's.
        arrays: ``ChainLayout`` field -> (B | 1, ...) (``base`` (., 4, 4), ``lengths``
            (., E) m, ``after`` (., E, 4, 4), ``hole_point`` (., H, 3) m, ...), and
            ``stiffness`` (., n, n) (N*m per unit of q), ``rest_q`` (., n), ``scale``
            (., n) (the solver's residual scale, see :class:`SolverOptions`),
            ``tip_offset`` (., 4, 4).
        size: B.
    """

    chain: Chain
    arrays: dict
    size: int

    @classmethod
    def from_chains(cls, chains: Sequence[Chain]) -> "DesignStack":
        chains = list(chains)
        if not chains:
            raise DesignError("chains", "needs at least one design")
        first = chains[0]
        for i, c in enumerate(chains[1:], 1):
            for name in _SHARED:
                if not np.array_equal(getattr(c, name), getattr(first, name)):
                    raise DesignError(f"chains[{i}]", f"has another topology than chains[0] ({name} differs); "
                                                      "a stack holds designs of one topology")
            same_reduction = (c.reduction is None and first.reduction is None) or (
                c.reduction is not None and first.reduction is not None and np.array_equal(c.reduction, first.reduction))
            if not same_reduction or c.tip_frame.element != first.tip_frame.element:
                raise DesignError(f"chains[{i}]", "has another strain reduction or fingertip element than chains[0]")
        arrays = {name: np.stack([getattr(c, name) for c in chains]) for name in _STACKED}
        arrays["stiffness"] = np.stack([c.stiffness for c in chains])
        arrays["rest_q"] = np.stack([c.rest_q for c in chains])
        arrays["scale"] = np.stack([residual_scale(c, np.ones(c.dof)) for c in chains])
        arrays["tip_offset"] = np.stack([c.tip_frame.offset for c in chains])
        return cls._checked(first, arrays, len(chains))

    @classmethod
    def from_joint_values(cls, chain: Chain, joint_values: ArrayLike) -> "DesignStack":
        """B designs of ``chain`` that differ in their joints' moduli (Pa) or spring rates
        (N*m/rad): ``joint_values`` (B, n_modules)."""
        values = np.asarray(joint_values, dtype=float)
        if values.ndim != 2:
            raise DesignError("joint_values", f"must have shape (B, {chain.n_modules}), got {values.shape}")
        kscale = chain.stiffness_scale(values)
        arrays = {name: getattr(chain, name)[None] for name in _STACKED}
        arrays["stiffness"] = chain.stiffness[None] * kscale[:, :, None]
        arrays["rest_q"] = chain.rest_q[None]
        arrays["scale"] = residual_scale(chain, kscale)
        arrays["tip_offset"] = chain.tip_frame.offset[None]
        return cls._checked(chain, arrays, values.shape[0])

    @classmethod
    def _checked(cls, chain: Chain, arrays: dict, size: int) -> "DesignStack":
        for name, a in arrays.items():
            if a.shape[0] not in (1, size):
                raise DesignError(name, f"needs a leading axis of {size} or 1, got shape {a.shape}")
            if not np.all(np.isfinite(a)):
                raise DesignError(name, "must be finite")
        return cls(chain, {k: np.ascontiguousarray(v, dtype=float) for k, v in arrays.items()}, size)


@dataclass(frozen=True, eq=False)
class DesignSweep:
    """Result of :func:`sweep_designs`: B designs, S tension steps each.

    Attributes:
        tensions: (B | 1, S) the tensions swept (N).
        q: (B, S, n) joint variables at each step.
        converged: (B, S) whether each step met the tolerance.
        iterations: (B, S) Newton iterations of each step.
        tip_pose: (B, S, 4, 4) fingertip pose in the palm frame (m).
        tendon_travel: (B, S) cable pulled in from the rest shape, ``l(rest) - l(q)`` (m).
        message: why the first failed step failed (empty if all converged).
    """

    tensions: Array
    q: Array
    converged: Array
    iterations: Array
    tip_pose: Array
    tendon_travel: Array
    message: str = ""

    @property
    def tip_position(self) -> Array:
        """(B, S, 3) fingertip position in the palm frame (m)."""
        return self.tip_pose[..., :3, 3]

    @property
    def tip_rotation(self) -> Array:
        """(B, S, 3, 3) fingertip orientation in the palm frame."""
        return self.tip_pose[..., :3, :3]


def sweep_designs(stack: DesignStack, tensions: ArrayLike, gravity: ArrayLike = (0.0, 0.0, 0.0),
                  options: SolverOptions = SolverOptions(), threads: Optional[int] = None) -> DesignSweep:
    """Sweep each of B designs along a tension sequence, each step warm-started from the
    previous ones (the first from the design's rest shape; from the third on, from the
    secant extrapolation of the last two solutions), on the compiled kernel.

    Args:
        stack: the designs (:class:`DesignStack`).
        tensions: (S,) for all designs or (B, S), N, each >= 0.
        gravity: (3,) m/s^2, palm frame.
        options: the solver settings (``backend`` is ignored: always compiled).
        threads: designs run in parallel on this many threads (default:
            ``options.threads``, then the machine's cores).

    Each step is what :func:`solve` returns for that design from the predicted ``q`` (the
    same driver and evaluator; if Newton fails from the prediction, it runs again from
    the previous step's ``q``); a failed step leaves its last accepted state as the next
    step's start and is flagged in ``converged``. ``iterations`` counts both runs.

    Memory: the result holds ``B * S * (n + 16 + 3)`` floats (``q``, tip poses, travel);
    for very many designs call it on slices of the designs (the designs are independent).
    """
    tensions = np.asarray(tensions, dtype=float)
    if tensions.ndim == 1:
        tensions = tensions[None]
    if tensions.ndim != 2 or tensions.shape[0] not in (1, stack.size) or tensions.shape[1] < 1:
        raise DesignError("tensions", f"must have shape (S,) or ({stack.size}, S), got {np.shape(tensions)}")
    if np.any(tensions < 0) or not np.all(np.isfinite(tensions)):
        raise DesignError("tensions", "a tendon can only pull: tensions must be finite and >= 0 N")
    gravity = np.asarray(gravity, dtype=float)
    if gravity.shape != (3,) or not np.all(np.isfinite(gravity)):
        raise DesignError("gravity", f"must be finite with shape (3,), got {gravity.shape}")
    from . import compiled

    chain = stack.chain
    shared = tuple(np.ascontiguousarray(getattr(chain, name)) for name in _SHARED) + (int(chain.tip_frame.element),)
    stacked = tuple(stack.arrays[name] for name in _STACKED + ("stiffness", "rest_q", "scale", "tip_offset"))
    red = np.zeros((0, 0)) if chain.reduction is None else np.ascontiguousarray(chain.reduction)
    q, converged, its, tip, travel = compiled.sweep_designs(shared, stacked, red, np.ascontiguousarray(tensions),
                                                            gravity, options.settings,
                                                            options.threads if threads is None else threads)
    message = ""
    if not np.all(converged):
        k, s = np.unravel_index(np.flatnonzero(~converged)[0], converged.shape)
        message = (f"{int((~converged).sum())} of {converged.size} steps did not converge; the first: design {k}, "
                   f"step {s} (tension {tensions[k if tensions.shape[0] > 1 else 0, s]:.4g} N)")
    return DesignSweep(tensions, q, converged, its, tip, travel, message)

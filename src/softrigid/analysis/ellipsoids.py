"""Fingertip ellipsoids at an equilibrium: manipulability, force and stiffness (eqs. 26-31).

The fingertip Jacobian ``J = [J_w; J_v]`` (6 x n) maps joint rates to the angular
velocity of the fingertip frame and the velocity of the fingertip point, both in the
palm frame (:meth:`~softrigid.kinematics.KinematicState.hybrid_jacobian`).

* manipulability: ``v^T (J_v W^-1 J_v^T)^-1 v = 1`` (and angular), the image of the
  unit ball ``qdot^T W qdot = 1``;
* force: ``P^T (J_v W^-1 J_v^T) P = 1``, the tip forces balanced by unit joint torques;
* stiffness: ``P^T (J_v C_q J_v^T)^2 P = 1``, ``C_q`` the joint-space compliance; the
  semi-axes are the principal stiffnesses (N/m, N*m/rad).

``W`` is the joint metric: ``"angle"`` (default) measures each curvature variable as
the angle it bends its piece through (``kappa * l``, rad) and each linear strain as the
displacement it makes (``eps * l``, m); ``"strain"`` is the paper's raw ``q``.

The joint compliance ``C_q`` has three models:

* ``"paper"``: ``K^-1``, the joint stiffness alone (the paper's ellipsoids);
* ``"tension-held"``: ``K_t^-1`` with ``K_t = -dr/dq`` the tangent stiffness at the
  loaded equilibrium (tendon, gravity and load terms included), the motor holding the
  tension constant;
* ``"length-held"``: the motor holds the tendon length: ``K_t^-1 - K_t^-1 a a^T K_t^-1 /
  (a^T K_t^-1 a)`` with ``a = dl/dq`` (the tension changes to keep ``l``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np
from numpy.typing import NDArray

from ..errors import DesignError, UnstableEquilibriumError
from ..mechanics.kinematics import forward
from ..mechanics.statics import Equilibrium, tendon_gradient

Array = NDArray[np.float64]

STIFFNESS_MODELS = ("paper", "tension-held", "length-held")
JOINT_METRICS = ("angle", "strain")


@dataclass(frozen=True)
class Ellipsoid:
    """``{center + axes @ diag(semi_axes) @ u : |u| <= 1}``.

    Attributes:
        name: e.g. ``"stiffness_linear"``.
        center: (3,) in the palm frame (m); the fingertip.
        semi_axes: (3,) largest first (``inf`` along a direction the model cannot move
            or resist in).
        axes: (3, 3) principal directions as columns, palm frame.
        units: of the semi-axes.
    """

    name: str
    center: Array
    semi_axes: Array
    axes: Array
    units: str

    def projected(self, plane: Array) -> tuple[Array, Array]:
        """Shadow on a plane with orthonormal rows ``plane`` (2, 3): ``(center (2,), shape (2, 2))``.

        The projected ellipse is ``{c + L u : |u| <= 1}`` with ``L L^T = shape``; infinite
        semi-axes are not projectable and raise.
        """
        if not np.all(np.isfinite(self.semi_axes)):
            raise ValueError(f"{self.name}: an infinite semi-axis has no finite projection")
        a = self.axes * self.semi_axes
        return plane @ self.center, plane @ a @ a.T @ plane.T

    def to_dict(self) -> dict:
        fin = lambda x: [None if not np.isfinite(v) else float(v) for v in x]
        return {"center": self.center.tolist(), "semi_axes": fin(self.semi_axes), "axes": self.axes.T.tolist(),
                "units": self.units}


def _principal(matrix: Array) -> tuple[Array, Array]:
    """Eigenvalues (descending) and eigenvectors (columns) of a symmetric 3x3 matrix."""
    w, v = np.linalg.eigh(0.5 * (matrix + matrix.T))
    order = np.argsort(w)[::-1]
    return w[order], v[:, order]


def joint_metric_scale(chain, metric: str) -> Array:
    """Per-variable factor ``s`` with ``q_metric = s q`` (piece length, or 1)."""
    if metric not in JOINT_METRICS:
        raise DesignError("joint_metric", f"unknown metric {metric!r}; use {' or '.join(JOINT_METRICS)}")
    if metric == "strain":
        return np.ones(chain.dof)
    return chain.dof_length.copy()


def joint_compliance(eq: Equilibrium, model: str) -> Array:
    """Joint-space compliance ``C_q`` (n, n) of one equilibrium under a stiffness model."""
    chain = eq.chain
    if model not in STIFFNESS_MODELS:
        raise DesignError("stiffness", f"unknown model {model!r}; use one of {', '.join(STIFFNESS_MODELS)}")
    if np.ndim(eq.q) != 1:
        raise ValueError("joint_compliance takes one equilibrium, not a batch")
    if model == "paper":
        return np.linalg.inv(eq.joint_stiffness)
    kt = eq.tangent_stiffness
    if not eq.stable:
        raise UnstableEquilibriumError(f"{model} compliance", float(eq.min_stiffness_eigenvalue),
                                       f"finger {chain.finger.name!r}")
    c = np.linalg.inv(kt)
    if model == "tension-held":
        return c
    a = tendon_gradient(chain, eq.q)
    ca = c @ a
    return c - np.outer(ca, ca) / (a @ ca)


@dataclass(frozen=True)
class FingertipEllipsoids:
    """The six fingertip ellipsoids of one equilibrium, and what they were computed from."""

    manipulability_linear: Ellipsoid
    manipulability_angular: Ellipsoid
    force_linear: Ellipsoid
    force_angular: Ellipsoid
    stiffness_linear: Ellipsoid
    stiffness_angular: Ellipsoid
    stiffness_model: str
    joint_metric: str
    jacobian: Array  # (6, n) [J_w; J_v], palm frame, at the fingertip
    compliance: Array  # (6, 6) J C_q J^T, [rotation; translation] per [moment; force]

    def all(self) -> dict[str, Ellipsoid]:
        names = ["manipulability_linear", "manipulability_angular", "force_linear", "force_angular",
                 "stiffness_linear", "stiffness_angular"]
        return {n: getattr(self, n) for n in names}

    def to_dict(self) -> dict:
        out = {n: e.to_dict() for n, e in self.all().items()}
        out.update(stiffness_model=self.stiffness_model, joint_metric=self.joint_metric,
                   tip_compliance=self.compliance.tolist())
        return out


def fingertip_ellipsoids(eq: Equilibrium, stiffness: str = "paper", joint_metric: str = "angle",
                         compliance: Optional[Array] = None) -> FingertipEllipsoids:
    """Manipulability, force and stiffness ellipsoids at the fingertip of one equilibrium.

    Args:
        eq: one (unbatched) equilibrium from :func:`softrigid.statics.solve`.
        stiffness: ``"paper"``, ``"tension-held"`` or ``"length-held"`` (module docstring).
        joint_metric: ``"angle"`` or ``"strain"`` for the manipulability and force ellipsoids.
        compliance: a joint compliance (n, n) to use instead of the model's.
    """
    chain = eq.chain
    state = forward(chain, eq.q)
    jac = state.hybrid_jacobian(chain.tip_frame)
    center = state.pose(chain.tip_frame)[:3, 3]
    scale = joint_metric_scale(chain, joint_metric)
    jm = jac / scale  # d(tip)/d(q_metric)
    c_q = joint_compliance(eq, stiffness) if compliance is None else compliance
    tip_compliance = jac @ c_q @ jac.T
    out = {}
    for part, rows, lin_units, ang_units in (("linear", slice(3, 6), "m", "rad"), ("angular", slice(0, 3), "", "")):
        j = jm[rows]
        mm = j @ j.T
        lam, vec = _principal(mm)
        lam = np.clip(lam, 0.0, None)
        unit_rate = "rad" if joint_metric == "angle" else "unit q"
        motion = "m" if part == "linear" else "rad"
        effort = "N" if part == "linear" else "N*m"
        out[f"manipulability_{part}"] = Ellipsoid(f"manipulability_{part}", center, np.sqrt(lam), vec,
                                                  f"{motion} per {unit_rate} of joint motion")
        with np.errstate(divide="ignore"):
            force_axes = np.where(lam > 1e-14 * max(lam.max(), 1e-300), 1.0 / np.sqrt(lam), np.inf)
        order = np.argsort(-force_axes)
        out[f"force_{part}"] = Ellipsoid(f"force_{part}", center, force_axes[order], vec[:, order],
                                         f"{effort} per unit joint torque")
        c = tip_compliance[rows, rows]
        lam_c, vec_c = _principal(c)
        with np.errstate(divide="ignore"):
            stiff = np.where(lam_c > 1e-14 * max(abs(lam_c).max(), 1e-300), 1.0 / lam_c, np.inf)
        order = np.argsort(-stiff)
        out[f"stiffness_{part}"] = Ellipsoid(f"stiffness_{part}", center, stiff[order], vec_c[:, order],
                                             "N/m" if part == "linear" else "N*m/rad")
    return FingertipEllipsoids(**out, stiffness_model=stiffness, joint_metric=joint_metric, jacobian=jac,
                               compliance=tip_compliance)

"""Fingertip ellipsoids at an equilibrium: manipulability, force and stiffness (eqs. 26-31).

The fingertip Jacobian ``J = [J_w; J_v]`` (6 x n) maps joint rates to the angular
velocity of the fingertip frame and the velocity of the fingertip point, both in the
palm frame (:meth:`~softrigid.mechanics.kinematics.KinematicState.hybrid_jacobian`).

* manipulability: ``v^T (J_v W^-1 J_v^T)^-1 v = 1`` (and angular), the image of the
  unit ball ``qdot^T W qdot = 1``;
* force: ``P^T (J_v W^-1 J_v^T) P = 1``, the tip forces balanced by unit joint torques;
* stiffness: ``P^T (J_v C_q J_v^T)^2 P = 1``, ``C_q`` the joint-space compliance; the
  semi-axes are the principal stiffnesses (N/m, N*m/rad).

``W`` is the joint metric, the norm that makes "a unit of joint motion" (and, dually, of
joint torque) comparable across strain modes. ``l`` is the length over which a variable
acts (its piece; the whole joint for a polynomial coefficient; 1 for a revolute angle):

* ``"section"`` (default, dimensionally consistent): every variable as a
  rotation-equivalent angle. A curvature ``kappa`` (kx, ky, kz; 1/m) counts as the angle
  it turns its piece through, ``l * kappa`` rad (a revolute joint: its angle). A linear
  strain ``eps`` (px, py, pz; dimensionless) counts as the displacement it makes,
  ``l * eps`` m, divided by a radius of gyration ``r = sqrt(I / A)`` of the joint's
  section: the one of the bending it pairs with, ``sqrt(I_z / A)`` for the shear py (in
  the x-y plane of kz), ``sqrt(I_y / A)`` for pz (ky), the polar ``sqrt((I_y + I_z) / A)``
  for the stretch px (kx). Then ``A (l eps)^2 = I (l eps / r)^2``: a rad-equivalent of
  shear or stretch moves the section's material as a radian of the paired bending does
  (and costs the same strain energy up to the modulus, E or G). Manipulability in m/rad
  and rad/rad, force in N and N*m per N*m of joint torque.
* ``"angle"``: curvatures as ``l * kappa`` rad, linear strains as ``l * eps`` m (mixed
  units when shear or stretch are free: a metre of shear weighs like a radian of
  bending; equal to ``"section"`` for fingers of bending and torsion modes only).
* ``"energy"``: the energy norm ``dq^T K dq`` (``K`` the joint stiffness; twice the
  strain energy of the increment): the tip motion per unit of joint strain energy,
  ``sqrt(eig(J K^-1 J^T))`` in m/sqrt(J) and rad/sqrt(J); the force ellipsoid is then in
  N/sqrt(J) and N*m/sqrt(J) (the tip loads whose joint torques have ``tau^T K^-1 tau = 1
  J``). It is the square root of the ``"paper"`` stiffness model's compliance ellipsoid.
* ``"paper"``: the paper's raw ``q`` (eqs. 26-27), ``W = I``: curvatures in 1/m, linear
  strains dimensionless (mixed units unless one kind of mode only). ``"strain"`` is
  accepted for it (its former name).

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
JOINT_METRICS = ("section", "angle", "energy", "paper")
_METRIC_ALIASES = {"strain": "paper"}
DEFAULT_JOINT_METRIC = "section"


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


def check_joint_metric(metric: str) -> str:
    """The canonical name of a joint metric (``"strain"`` -> ``"paper"``); raises on unknown ones."""
    metric = _METRIC_ALIASES.get(metric, metric)
    if metric not in JOINT_METRICS:
        raise DesignError("joint_metric", f"unknown metric {metric!r}; use one of {', '.join(JOINT_METRICS)}")
    return metric


def dof_modes(chain) -> np.ndarray:
    """(n,) int: the strain mode (0-5: kx ky kz px py pz) of each generalized variable.

    Read from the chain's element layout (a polynomial coefficient has the mode of the
    element variables it sets); a revolute angle is kz (2).
    """
    local = np.arange(chain.n_element_dof) - chain.dof_start[chain.dof_element]
    element_modes = chain.modes[chain.dof_element, local]
    if chain.reduction is None:
        return element_modes.astype(np.int64)
    red = np.abs(chain.reduction)
    out = element_modes[np.argmax(red, axis=0)].astype(np.int64)
    # a coefficient that sets no element variable (a mean-free field on a coarse grid)
    # moves nothing, so its scale does not matter: call it a curvature or a stretch
    for k in np.flatnonzero(red.max(axis=0) == 0):
        out[k] = 2 if chain.dof_angular[k] else 3
    return out


def section_lengths(chain) -> np.ndarray:
    """(n,) the characteristic length ``c`` (m) of the ``"section"`` metric: the radius of
    gyration paired with each linear strain (px: polar, py: ``sqrt(I_z/A)``, pz:
    ``sqrt(I_y/A)``); 1 for curvature and revolute variables."""
    out = np.ones(chain.dof)
    modes = dof_modes(chain)
    for k in np.flatnonzero(modes >= 3):
        sec = chain.finger.modules[int(chain.stiffness_groups[k])].joint.section
        inertia = {3: sec.second_moment_y + sec.second_moment_z, 4: sec.second_moment_z,
                   5: sec.second_moment_y}[int(modes[k])]
        out[k] = np.sqrt(inertia / sec.area)
    return out


def joint_metric_scale(chain, metric: str) -> Array:
    """Per-variable factor ``s`` with ``q_metric = s q`` of a diagonal metric (``W = diag(s^2)``):
    ``l`` or ``l / r`` (``"section"``), ``l`` (``"angle"``), 1 (``"paper"``).

    The ``"energy"`` metric is not diagonal per variable in general: use
    :func:`joint_metric_factor`.
    """
    metric = check_joint_metric(metric)
    if metric == "energy":
        raise ValueError("the energy metric has no per-variable scale; use joint_metric_factor")
    if metric == "paper":
        return np.ones(chain.dof)
    if metric == "angle":
        return chain.dof_length.copy()
    return chain.dof_length / section_lengths(chain)


def joint_metric_factor(chain, metric: str, stiffness: Optional[Array] = None) -> Array:
    """``F`` (n, n) with ``F F^T = W^-1``: ``J F`` maps the unit ball of the metric to the tip.

    ``stiffness``: the joint stiffness ``K`` of the ``"energy"`` metric (default the
    chain's nominal ``K``); unused by the others.
    """
    metric = check_joint_metric(metric)
    if metric != "energy":
        return np.diag(1.0 / joint_metric_scale(chain, metric))
    k = chain.stiffness if stiffness is None else np.asarray(stiffness, dtype=float)
    low = np.linalg.cholesky(0.5 * (k + k.T))  # K = L L^T, K^-1 = L^-T L^-1
    return np.linalg.inv(low).T


def joint_metric_units(chain, metric: str) -> dict[str, str]:
    """Units of the semi-axes of the manipulability and force ellipsoids under a metric.

    Keys ``manipulability_linear``, ``manipulability_angular``, ``force_linear``,
    ``force_angular``; the mixed metrics say so when the chain mixes curvature and linear
    strain variables.
    """
    metric = check_joint_metric(metric)
    linear_modes = bool(np.any(~chain.dof_angular))
    curvature_modes = bool(np.any(chain.dof_angular))
    if metric == "energy":
        return {"manipulability_linear": "m/sqrt(J) (per unit of dq^T K dq)",
                "manipulability_angular": "rad/sqrt(J) (per unit of dq^T K dq)",
                "force_linear": "N/sqrt(J) (per unit of tau^T K^-1 tau)",
                "force_angular": "N*m/sqrt(J) (per unit of tau^T K^-1 tau)"}
    if metric == "section" or (metric == "angle" and not linear_modes):
        motion = "rad-equivalent" if linear_modes else "rad"
        return {"manipulability_linear": f"m per {motion} of joint motion",
                "manipulability_angular": f"rad per {motion} of joint motion",
                "force_linear": "N per N*m of joint torque", "force_angular": "N*m per N*m of joint torque"}
    if metric == "angle":
        motion = "rad (bending) or m (shear, stretch) of joint motion: mixed"
        torque = "N*m (bending) or N (shear, stretch) of joint load: mixed"
    elif linear_modes and curvature_modes:
        motion = "unit q (1/m curvature, or unit shear/stretch strain): mixed"
        torque = "unit generalized force (N*m^2 per curvature, N*m per strain): mixed"
    elif linear_modes:
        motion, torque = "unit strain", "N*m of generalized force"
    else:
        motion, torque = "1/m of curvature", "N*m^2 of generalized force"
    return {"manipulability_linear": f"m per {motion}", "manipulability_angular": f"rad per {motion}",
            "force_linear": f"N per {torque}", "force_angular": f"N*m per {torque}"}


JOINT_METRIC_DEFINITIONS = {
    "section": "curvatures as bending angles l*k (rad); shear and stretch as l*eps/r (rad-equivalent), "
               "r = sqrt(I/A) the radius of gyration of the section (py: I_z, pz: I_y, px: polar)",
    "angle": "curvatures as bending angles l*k (rad); shear and stretch as displacements l*eps (m)",
    "energy": "energy norm dq^T K dq of the joint stiffness K (J): tip motion per sqrt of joint strain energy",
    "paper": "the paper's raw q (eqs. 26-27): curvatures in 1/m, shear and stretch dimensionless",
}
"""One line per joint metric, for reports."""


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
                   joint_metric_definition=JOINT_METRIC_DEFINITIONS[self.joint_metric],
                   tip_compliance=self.compliance.tolist())
        return out


def fingertip_ellipsoids(eq: Equilibrium, stiffness: str = "paper", joint_metric: str = DEFAULT_JOINT_METRIC,
                         compliance: Optional[Array] = None) -> FingertipEllipsoids:
    """Manipulability, force and stiffness ellipsoids at the fingertip of one equilibrium.

    Args:
        eq: one (unbatched) equilibrium from :func:`softrigid.mechanics.statics.solve`.
        stiffness: ``"paper"``, ``"tension-held"`` or ``"length-held"`` (module docstring).
        joint_metric: ``"section"`` (default), ``"angle"``, ``"energy"`` or ``"paper"``
            (module docstring), for the manipulability and force ellipsoids; the
            ``"energy"`` metric uses the equilibrium's joint stiffness ``K``.
        compliance: a joint compliance (n, n) to use instead of the model's.
    """
    chain = eq.chain
    joint_metric = check_joint_metric(joint_metric)
    state = forward(chain, eq.q)
    jac = state.hybrid_jacobian(chain.tip_frame)
    center = state.pose(chain.tip_frame)[:3, 3]
    k_joint = eq.joint_stiffness if eq.joint_stiffness is not None else chain.stiffness
    jm = jac @ joint_metric_factor(chain, joint_metric, k_joint)  # tip per unit of the metric
    units = joint_metric_units(chain, joint_metric)
    c_q = joint_compliance(eq, stiffness) if compliance is None else compliance
    tip_compliance = jac @ c_q @ jac.T
    out = {}
    for part, rows in (("linear", slice(3, 6)), ("angular", slice(0, 3))):
        j = jm[rows]
        mm = j @ j.T
        lam, vec = _principal(mm)
        lam = np.clip(lam, 0.0, None)
        out[f"manipulability_{part}"] = Ellipsoid(f"manipulability_{part}", center, np.sqrt(lam), vec,
                                                  units[f"manipulability_{part}"])
        with np.errstate(divide="ignore"):
            force_axes = np.where(lam > 1e-14 * max(lam.max(), 1e-300), 1.0 / np.sqrt(lam), np.inf)
        order = np.argsort(-force_axes)
        out[f"force_{part}"] = Ellipsoid(f"force_{part}", center, force_axes[order], vec[:, order],
                                         units[f"force_{part}"])
        c = tip_compliance[rows, rows]
        lam_c, vec_c = _principal(c)
        with np.errstate(divide="ignore"):
            stiff = np.where(lam_c > 1e-14 * max(abs(lam_c).max(), 1e-300), 1.0 / lam_c, np.inf)
        order = np.argsort(-stiff)
        out[f"stiffness_{part}"] = Ellipsoid(f"stiffness_{part}", center, stiff[order], vec_c[:, order],
                                             "N/m" if part == "linear" else "N*m/rad")
    return FingertipEllipsoids(**out, stiffness_model=stiffness, joint_metric=joint_metric, jacobian=jac,
                               compliance=tip_compliance)

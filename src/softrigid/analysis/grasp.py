"""Grasp analysis: grasp matrix, hand Jacobian, grasp stiffness and quality (refs [20]-[22]).

Conventions (the project's everywhere): object twists ``u = [rotation; translation]``
and wrenches ``w = [moment; force]``, both about the object reference point ``o`` in
palm-frame coordinates. For contact ``i`` at point ``c_i``:

* hard finger: 3 force components, ``G_i = [skew(c_i - o); I]`` (6 x 3) so that the
  object wrench is ``w = G lambda``, and ``G_i^T u`` is the contact point's displacement
  when the object moves by ``u``;
* soft finger: a fourth component, the moment about the contact normal ``n_i``:
  ``G_i = [[skew(c_i - o), n_i], [I, 0]]`` (6 x 4).

The hand Jacobian ``J_h`` stacks, for each contact, the velocity of the contact point
on its phalanx (and, soft finger, the angular velocity about ``n_i``) as a function of
all the joint variables of the hand (fingers in order).

Grasp stiffness, contact and joint compliance in series (SynGrasp's formula, ref [21]):
``K_grasp = G (K_c^-1 + J_h C_q J_h^T)^-1 G^T`` with ``delta w_ext = K_grasp delta u``.
``C_q`` is the hand's joint compliance: block-diagonal ``K^-1`` (``"paper"``) or the
tangent compliance (``"tension-held"``); with the motor locked (``"length-held"``) the
tendons constrain the joints: for a differential ``sum_f dl_f/dq_f . dq_f = 0`` (one
motor), for independent motors one constraint per finger, and
``C_q = C - C A (A^T C A)^-1 A^T C``.

SynGrasp orders wrenches ``[force; moment]``: ``P K_grasp P^T`` with
``P = [[0, I], [I, 0]]`` converts.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import block_diag

from ..se3 import lie
from ..mechanics.chain import Frame
from .ellipsoids import DEFAULT_JOINT_METRIC, STIFFNESS_MODELS, joint_compliance, joint_metric_factor
from ..errors import DesignError
from .gripper import CompiledGripper
from ..mechanics.kinematics import forward
from ..mechanics.statics import Equilibrium, tendon_gradient

Array = NDArray[np.float64]

CONTACT_MODELS = ("hard", "soft")


@dataclass(frozen=True)
class Contact:
    """A contact on a phalanx.

    Attributes:
        finger: finger name.
        link: module index of the phalanx (``-1``: the last one).
        fraction: position along the link, 0 (proximal end) to 1 (distal end).
        surface: on the closing-side surface (``y = height / 2``) when true, else on the axis.
    """

    finger: str
    link: int = -1
    fraction: float = 1.0
    surface: bool = True

    def __post_init__(self) -> None:
        if not 0.0 <= self.fraction <= 1.0:
            raise DesignError("contact.fraction", f"must lie in [0, 1], got {self.fraction:g}")

    def label(self) -> str:
        return f"{self.finger}:{self.link}:{self.fraction:g}"


def fingertip_contacts(model: CompiledGripper) -> list[Contact]:
    """One contact at each fingertip pad (pinch grasp, paper Sec. III)."""
    return [Contact(c.finger.name, -1, 1.0) for c in model.chains]


def phalanx_contacts(model: CompiledGripper) -> list[Contact]:
    """The middle of every phalanx and each fingertip (power grasp: 8 contacts for 2 x 3)."""
    out = []
    for c in model.chains:
        out += [Contact(c.finger.name, i, 0.5) for i, m in enumerate(c.finger.modules) if m.link is not None]
        out.append(Contact(c.finger.name, -1, 1.0))
    return out


def parse_contacts(spec: str, model: CompiledGripper) -> list[Contact]:
    """``"fingertips"``, ``"phalanges"`` or a list ``finger:link:fraction[,...]`` (``finger:tip``)."""
    if spec == "fingertips":
        return fingertip_contacts(model)
    if spec == "phalanges":
        return phalanx_contacts(model)
    out = []
    for i, item in enumerate(s.strip() for s in spec.split(",") if s.strip()):
        parts = item.split(":")
        try:
            if len(parts) == 2 and parts[1] == "tip":
                out.append(Contact(parts[0], -1, 1.0))
            elif len(parts) == 3:
                out.append(Contact(parts[0], int(parts[1]), float(parts[2])))
            else:
                raise ValueError
        except ValueError:
            raise DesignError(f"contacts[{i}]", f"{item!r}: use finger:link:fraction or finger:tip") from None
        model.chain(parts[0])
    if not out:
        raise DesignError("contacts", "no contact given")
    return out


def _contact_frame(chain, contact: Contact) -> tuple[Frame, Array]:
    n = chain.n_modules
    link = contact.link if contact.link >= 0 else n + contact.link
    if not 0 <= link < n:
        raise DesignError("contact.link", f"finger {chain.finger.name!r} has modules 0..{n - 1}, got {contact.link}")
    module = chain.finger.modules[link]
    frame = chain.link_frames[link]
    length = module.link.length if module.link is not None else 0.0
    height = module.link.height if module.link is not None else 0.0
    return frame, np.array([contact.fraction * length, height / 2 if contact.surface else 0.0, 0.0])


@dataclass(frozen=True)
class GraspAnalysis:
    """Grasp matrix, hand Jacobian, stiffness and quality of one hand configuration."""

    contacts: tuple[Contact, ...]
    contact_points: Array  # (nc, 3) palm frame
    contact_normals: Array  # (nc, 3)
    object_position: Array  # (3,)
    contact_model: str
    stiffness_model: str
    grasp_matrix: Array  # (6, m)
    hand_jacobian: Array  # (m, N)
    grasp_stiffness: Array  # (6, 6)
    grasp_stiffness_underactuated: Array  # (6, 6), motor locked through the actuation
    singular_values: Array  # of G, descending

    @property
    def min_singular_value(self) -> float:
        return float(self.singular_values[-1])

    @property
    def isotropy(self) -> float:
        return float(self.singular_values[-1] / self.singular_values[0])

    def to_dict(self) -> dict:
        return {
            "contacts": [c.label() for c in self.contacts],
            "contact_points": self.contact_points.tolist(),
            "object_position": self.object_position.tolist(),
            "contact_model": self.contact_model,
            "stiffness_model": self.stiffness_model,
            "ordering": "twists [rotation; translation], wrenches [moment; force], palm frame, about the object point",
            "grasp_matrix": self.grasp_matrix.tolist(),
            "hand_jacobian": self.hand_jacobian.tolist(),
            "grasp_stiffness": self.grasp_stiffness.tolist(),
            "grasp_stiffness_underactuated": self.grasp_stiffness_underactuated.tolist(),
            "quality": {"min_singular_value": self.min_singular_value, "isotropy": self.isotropy,
                        "singular_values": self.singular_values.tolist()},
        }


def grasp_matrix(points: Array, normals: Array, origin: Array, contact_model: str = "hard") -> Array:
    """``G`` (6, 3 nc) or (6, 4 nc) for contacts at ``points`` (nc, 3)."""
    if contact_model not in CONTACT_MODELS:
        raise DesignError("contact_model", f"unknown contact model {contact_model!r}; use hard or soft")
    blocks = []
    for p, n in zip(points, normals):
        g = np.zeros((6, 3))
        g[:3, :] = lie.skew(p - origin)
        g[3:, :] = np.eye(3)
        if contact_model == "soft":
            g = np.hstack([g, np.concatenate([n, np.zeros(3)])[:, None]])
        blocks.append(g)
    return np.hstack(blocks)


def analyze_grasp(model: CompiledGripper, equilibria: dict[str, Equilibrium], contacts: Sequence[Contact],
                  contact_stiffness: float = 1000.0, contact_model: str = "hard",
                  object_position: Optional[ArrayLike] = None, stiffness: str = "paper",
                  torsional_stiffness: Optional[float] = None) -> GraspAnalysis:
    """Grasp analysis of a hand configuration (one equilibrium per finger).

    Args:
        model: the gripper.
        equilibria: by finger name, e.g. from :func:`softrigid.gripper.solve_gripper`.
        contacts: where the object touches the phalanges.
        contact_stiffness: N/m, per force component of each contact.
        contact_model: ``"hard"`` (point contact with friction) or ``"soft"`` finger.
        object_position: reference point of the object (palm frame, m); default the
            centroid of the contact points.
        stiffness: joint compliance model (``"paper"``, ``"tension-held"``, ``"length-held"``).
        torsional_stiffness: N*m/rad about the normal of soft-finger contacts; default
            ``contact_stiffness * (5 mm)^2`` (a contact patch of 5 mm radius).
    """
    if contact_stiffness <= 0:
        raise DesignError("contact_stiffness", f"must be positive, got {contact_stiffness:g} N/m")
    if stiffness not in STIFFNESS_MODELS:
        raise DesignError("stiffness", f"unknown model {stiffness!r}; use one of {', '.join(STIFFNESS_MODELS)}")
    chains = list(model.chains)
    offsets = np.cumsum([0] + [c.dof for c in chains])
    index = {c.finger.name: i for i, c in enumerate(chains)}
    points, normals, rows_v, rows_w = [], [], [], []
    states = {c.finger.name: forward(c, equilibria[c.finger.name].q) for c in chains if c.finger.name in equilibria}
    for contact in contacts:
        if contact.finger not in index:
            model.chain(contact.finger)  # raises, naming the fingers
        i = index[contact.finger]
        chain, state = chains[i], states[contact.finger]
        frame, local = _contact_frame(chain, contact)
        pose = state.pose(frame)
        jac = np.zeros((6, offsets[-1]))
        jac[:, offsets[i]:offsets[i + 1]] = state.hybrid_jacobian(frame, local)
        points.append(lie.transform_points(pose, local))
        normals.append(pose[:3, 1])
        rows_v.append(jac[3:])
        rows_w.append(normals[-1] @ jac[:3])
    points, normals = np.array(points), np.array(normals)
    origin = points.mean(axis=0) if object_position is None else np.asarray(object_position, dtype=float)
    g = grasp_matrix(points, normals, origin, contact_model)
    if contact_model == "hard":
        jh = np.vstack(rows_v)
        kc = np.full(3 * len(points), contact_stiffness)
    else:
        jh = np.vstack([np.vstack([v, w[None]]) for v, w in zip(rows_v, rows_w)])
        kt = contact_stiffness * 0.005**2 if torsional_stiffness is None else torsional_stiffness
        kc = np.tile(np.r_[np.full(3, contact_stiffness), kt], len(points))
    compliances = [joint_compliance(equilibria[c.finger.name], "tension-held" if stiffness == "length-held" else stiffness)
                   for c in chains]
    cq = block_diag(*compliances)
    if stiffness == "length-held":
        cq = _constrained(cq, _tendon_constraints(model, equilibria, offsets))
    k_grasp = _series(g, kc, jh, cq)
    # the underactuated version: the motor locked, through the differential (or each motor)
    if stiffness == "length-held":
        k_locked = k_grasp
    else:
        k_locked = _series(g, kc, jh, _constrained(cq, _tendon_constraints(model, equilibria, offsets)))
    return GraspAnalysis(tuple(contacts), points, normals, origin, contact_model, stiffness, g, jh, k_grasp, k_locked,
                         np.linalg.svd(g, compute_uv=False))


def _series(g: Array, kc: Array, jh: Array, cq: Array) -> Array:
    k_eq = np.linalg.inv(np.diag(1.0 / kc) + jh @ cq @ jh.T)
    k = g @ k_eq @ g.T
    return 0.5 * (k + k.T)


def _tendon_constraints(model: CompiledGripper, equilibria, offsets) -> Array:
    cols = []
    for i, chain in enumerate(model.chains):
        a = np.zeros(offsets[-1])
        a[offsets[i]:offsets[i + 1]] = tendon_gradient(chain, equilibria[chain.finger.name].q)
        cols.append(a)
    if model.gripper.actuation == "differential":
        return np.sum(cols, axis=0)[:, None]
    return np.stack(cols, axis=1)


def _constrained(c: Array, a: Array) -> Array:
    ca = c @ a
    return c - ca @ np.linalg.solve(a.T @ ca, ca.T)


def stiffness_ellipse(k: Array, plane: tuple[int, int] = (0, 1)) -> tuple[Array, Array]:
    """Principal stiffnesses (N/m) and directions (2, 2) of the translational block of
    ``K_grasp`` restricted to two palm axes (the paper's Fig. 3 e, f)."""
    i, j = plane
    block = k[3:, 3:][np.ix_([i, j], [i, j])]
    w, v = np.linalg.eigh(block)
    return w[::-1], v[:, ::-1]


def grasp_manipulability(analysis: GraspAnalysis, model: CompiledGripper, metric: str = DEFAULT_JOINT_METRIC) -> Array:
    """Object twists from unit joint rates through rigid contacts: ``(G^T)^+ J_h W^-1/2``, (6, N).

    Its singular values are the semi-axes of the grasp's manipulability ellipsoid in the
    joint metric ``W`` of :mod:`softrigid.analysis.ellipsoids` (``"section"``, ``"angle"``,
    ``"energy"`` with each finger's nominal joint stiffness, or ``"paper"``).
    """
    factor = block_diag(*[joint_metric_factor(c, metric) for c in model.chains])
    return np.linalg.pinv(analysis.grasp_matrix.T) @ (analysis.hand_jacobian @ factor)

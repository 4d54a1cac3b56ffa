"""Kinematics and geometric Jacobians of soft-rigid chains (eqs. 4-10).

:func:`forward` evaluates a :class:`~softrigid.mechanics.chain.Chain` at joint variables ``q``
(shape ``(..., n)``, any leading batch axes) and returns a :class:`KinematicState`
from which poses and Jacobians of any frame or rod cross-section are read.

Jacobians are *geometric*: the spatial Jacobian ``S`` (6 x n) maps ``dq`` to the
spatial twist ``[w; v]`` of a frame, expressed in the palm frame with ``v`` the
velocity of the point of the moving body at the palm origin
(``hat(S dq) = dg g^-1``). The body Jacobian ``Ad_{g^-1} S`` (eq. 10) gives the
twist in the frame itself. Column ``a`` of ``S``, for a variable of element ``e``,
is ``Ad_{P_e} T(xi_e, X) B_e[:, a]`` (eq. 8 written in the spatial frame), where
``P_e`` is the pose of the element's base and ``X`` its full length, or the
abscissa of the cross-section for the element that holds the frame.

The second derivatives (``dS_a/dq_b = ad(S_b) S_a`` when ``b`` precedes ``a`` in
the chain, the derivative of ``T`` when both belong to one element) are used,
contracted with wrenches, in :mod:`softrigid.mechanics.statics`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..se3 import lie
from .chain import Chain, Frame

Array = NDArray[np.float64]


def _check_q(chain: Chain, q: ArrayLike) -> Array:
    q = np.asarray(q, dtype=float)
    if q.ndim == 0 or q.shape[-1] != chain.dof:
        raise ValueError(f"q must have shape (..., {chain.dof}) for finger {chain.finger.name!r}, got {q.shape}")
    if not np.all(np.isfinite(q)):
        raise ValueError("q must be finite")
    return q


def element_twists(chain: Chain, q: Array) -> Array:
    """Strains ``xi_e = B_e q_e + xibar_e`` of every element, ``(..., E, 6)``, from the
    element variables ``q`` (..., m) (see :meth:`Chain.to_elements`)."""
    out = np.broadcast_to(chain.rest_twists, q.shape[:-1] + chain.rest_twists.shape).copy()
    for e, (basis, s) in enumerate(zip(chain.bases, chain.dof_slices)):
        out[..., e, :] += q[..., s] @ basis.T
    return out


@dataclass(frozen=True, eq=False)
class KinematicState:
    """A chain evaluated at ``q``. Batch shape ``...`` is that of ``q[..., 0]``.

    Attributes:
        chain: the compiled finger.
        q: (..., n) joint variables.
        q_elements: (..., m) element strain variables (``chain.to_elements(q)``).
        twists: (..., E, 6) element strains.
        element_bases: (..., E, 4, 4) poses ``P_e`` of element bases (palm frame).
        element_tips: (..., E, 4, 4) poses of element tips.
        columns: (..., 6, m) spatial Jacobian columns of the element variables, at full
            element lengths (``@ chain.reduction`` gives them for ``q``).
    """

    chain: Chain
    q: Array
    q_elements: Array
    twists: Array
    element_bases: Array
    element_tips: Array
    columns: Array
    _jacobians: dict = field(default_factory=dict, init=False, repr=False)  # element -> its spatial Jacobian

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return self.q.shape[:-1]

    # ------------------------------------------------------------------ frames
    def pose(self, frame: Frame) -> Array:
        """Pose (..., 4, 4) of a frame in the palm frame."""
        if frame.element < 0:
            return np.broadcast_to(self.chain.base @ frame.offset, self.batch_shape + (4, 4))
        return self.element_tips[..., frame.element, :, :] @ frame.offset

    def spatial_jacobian(self, frame: Frame) -> Array:
        """Spatial Jacobian (..., 6, n) of a frame: twist in the palm frame (read-only: that
        of its element, see :meth:`element_jacobian`)."""
        return self.element_jacobian(frame.element)

    def element_jacobian(self, element: int) -> Array:
        """Spatial Jacobian (..., 6, n) of every frame on the tip of ``element`` (-1: the
        base, zero); computed once per state and element, returned read-only."""
        jac = self._jacobians.get(element)
        if jac is None:
            jac = self._reduce(self.columns * (self.chain.dof_element <= element))
            jac.flags.writeable = False
            self._jacobians[element] = jac
        return jac

    def _reduce(self, jacobian: Array) -> Array:
        """Element-variable Jacobian (..., m) to generalized coordinates (..., n)."""
        return jacobian if self.chain.reduction is None else jacobian @ self.chain.reduction

    def body_jacobian(self, frame: Frame) -> Array:
        """Body Jacobian (..., 6, n): twist of the frame expressed in itself (eq. 10)."""
        return lie.adjoint_inverse(self.pose(frame)) @ self.spatial_jacobian(frame)

    def hybrid_jacobian(self, frame: Frame, point: ArrayLike = (0.0, 0.0, 0.0)) -> Array:
        """Jacobian (..., 6, n) of ``[w; v]``: angular velocity and velocity of a point given
        in ``frame``, both in palm-frame coordinates (the fingertip Jacobian of eqs. 26-31)."""
        return np.concatenate([self.spatial_jacobian(frame)[..., :3, :], self.point_jacobian(frame, point)], axis=-2)

    def point_jacobian(self, frame: Frame, point: ArrayLike = (0.0, 0.0, 0.0)) -> Array:
        """Jacobian (..., 3, n) of the palm-frame velocity of a point given in ``frame``."""
        p = lie.transform_points(self.pose(frame), np.asarray(point, dtype=float))
        return _point_jacobian(self.spatial_jacobian(frame), p)

    # ------------------------------------------------------------------ sections
    def section(self, element: int, abscissa: ArrayLike) -> tuple[Array, Array]:
        """Pose and spatial Jacobian of cross-sections of one rod element.

        ``abscissa`` (G,) in m along the element, ``0 <= X <= l_e``. Returns poses
        (..., G, 4, 4) and Jacobians (..., G, 6, n).
        """
        pose, jac = self._section(element, np.atleast_1d(np.asarray(abscissa, dtype=float)))
        return pose, self._reduce(jac)

    def _section(self, element: int, x: Array):
        chain = self.chain
        if not 0 <= element < chain.n_elements:
            raise ValueError(f"element must be in 0..{chain.n_elements - 1}, got {element}")
        length = chain.lengths[element]
        if np.any(x < 0) or np.any(x > length * (1 + 1e-12)):
            raise ValueError(f"abscissa must lie in [0, {length:g}] m for element {element}")
        xi = self.twists[..., element, None, :]  # (..., 1, 6)
        base = self.element_bases[..., element, None, :, :]
        pose = base @ lie.exp(xi, x)
        s = chain.dof_slices[element]
        basis = chain.bases[element]
        own = lie.adjoint(base) @ lie.tangent(xi, x) @ basis  # (..., G, 6, n_e)
        jac = np.broadcast_to(
            (self.columns * (chain.dof_element < element))[..., None, :, :],
            self.batch_shape + (len(x), 6, chain.n_element_dof),
        ).copy()
        jac[..., s] = own
        return pose, jac

    def centerline(self, points_per_element: int = 8) -> Array:
        """Points (..., P, 3) along the finger's axis, base to tip (for drawing).

        Each rod element contributes ``points_per_element`` cross-sections; each link
        its distal end.
        """
        chain = self.chain
        pts = [np.broadcast_to(chain.base[:3, 3], self.batch_shape + (3,))[..., None, :]]
        for e in range(chain.n_elements):
            if not chain.is_revolute[e]:
                x = np.linspace(0.0, chain.lengths[e], points_per_element + 1)[1:]
                pts.append(self.section(e, x)[0][..., :3, 3])
            else:
                pts.append(self.element_tips[..., e, None, :3, 3])
            pts.append(lie.transform_points(self.element_tips[..., e, :, :] @ chain.after[e], np.zeros(3))[..., None, :])
        return np.concatenate(pts, axis=-2)

def _point_jacobian(spatial_jacobian: Array, point: Array) -> Array:
    """``v + w x p`` for every column: (..., 6, n), (..., 3) -> (..., 3, n)."""
    w, v = spatial_jacobian[..., :3, :], spatial_jacobian[..., 3:, :]
    return v - np.cross(point[..., :, None], w, axis=-2)


def forward(chain: Chain, q: ArrayLike) -> KinematicState:
    """Evaluate the chain at ``q`` (..., n)."""
    q = _check_q(chain, q)
    batch = q.shape[:-1]
    qe = chain.to_elements(q)
    twists = element_twists(chain, qe)
    g = lie.exp(twists, chain.lengths)  # (..., E, 4, 4)
    tan = lie.tangent(twists, chain.lengths)  # (..., E, 6, 6)
    n_el = chain.n_elements
    bases = np.empty(batch + (n_el, 4, 4))
    tips = np.empty(batch + (n_el, 4, 4))
    columns = np.empty(batch + (6, chain.n_element_dof))
    current = np.broadcast_to(chain.base, batch + (4, 4))
    for e in range(n_el):
        bases[..., e, :, :] = current
        tips[..., e, :, :] = current @ g[..., e, :, :]
        columns[..., chain.dof_slices[e]] = lie.adjoint(current) @ tan[..., e, :, :] @ chain.bases[e]
        current = tips[..., e, :, :] @ chain.after[e]
    return KinematicState(chain, q, qe, twists, bases, tips, columns)


def closing_angles(chain: Chain, q: ArrayLike) -> Array:
    """Closing angle (rad) of each module's joint, (..., n_modules): the rotation about the
    joint's local z from its base to its tip (positive toward the closing side)."""
    state = forward(chain, q)
    out = []
    for m in range(chain.n_modules):
        elems = chain.joint_elements(m)
        base, tip = state.element_bases[..., elems[0], :, :], state.element_tips[..., elems[-1], :, :]
        rel = np.swapaxes(base[..., :3, :3], -1, -2) @ tip[..., :3, :3]
        out.append(np.arctan2(rel[..., 1, 0], rel[..., 0, 0]))
    return np.stack(out, axis=-1)

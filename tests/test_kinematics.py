"""Poses and geometric Jacobians against finite differences and closed forms."""

import numpy as np
import pytest

from softrigid.mechanics import kinematics
from softrigid.se3 import lie
from softrigid.mechanics.chain import Chain

from conftest import random_q, rod, soft_finger


def fd_spatial_jacobian(chain, q, pose_of, eps=1e-7):
    g0 = pose_of(kinematics.forward(chain, q))
    out = np.zeros((6, chain.dof))
    for a in range(chain.dof):
        dq = np.zeros(chain.dof)
        dq[a] = eps
        gp = pose_of(kinematics.forward(chain, q + dq))
        gm = pose_of(kinematics.forward(chain, q - dq))
        out[:, a] = lie.vee((gp - gm) / (2 * eps) @ lie.inverse(g0))
    return out


# strains of 1/m: 0 straight, 1e-6 near-straight (series branch), 30-60 strongly bent
@pytest.mark.parametrize("scale", [0.0, 1e-6, 30.0, 60.0])
def test_frame_jacobians_match_finite_differences(full_chain, scale):
    q = random_q(full_chain, scale, seed=1)
    state = kinematics.forward(full_chain, q)
    frames = list(full_chain.link_frames) + list(full_chain.link_distal_frames) + [full_chain.tip_frame]
    for frame in frames:
        fd = fd_spatial_jacobian(full_chain, q, lambda s: s.pose(frame))
        spatial = state.spatial_jacobian(frame)
        # central differences with eps=1e-7 on |J| ~ 1e-2..1: error ~1e-9
        assert np.allclose(spatial, fd, atol=1e-8), frame.name
        body = state.body_jacobian(frame)
        assert np.allclose(body, lie.adjoint_inverse(state.pose(frame)) @ fd, atol=1e-8)


def test_section_jacobians_match_finite_differences(full_chain):
    q = random_q(full_chain, 40.0, seed=2)
    state = kinematics.forward(full_chain, q)
    for e in range(full_chain.n_elements):
        x = np.array([0.0, 0.3, 1.0]) * full_chain.lengths[e]
        poses, jacs = state.section(e, x)
        for g, (xg, jac) in enumerate(zip(x, jacs)):
            fd = fd_spatial_jacobian(full_chain, q, lambda s: s.section(e, [xg])[0][0])
            assert np.allclose(jac, fd, atol=1e-8)
        # the end sections are the element's base and tip
        assert np.allclose(poses[0], state.element_bases[e], atol=1e-15)
        assert np.allclose(poses[-1], state.element_tips[e], atol=1e-14)


def test_constant_curvature_rod_is_an_arc():
    # One piece of constant curvature kappa: the tip lies on a circle of radius 1/kappa.
    chain = rod(length=0.1, modes=("kz",))
    for kappa in [1e-9, 1.0, 15.0, 2 * np.pi / 0.1]:
        tip = kinematics.forward(chain, [kappa]).pose(chain.tip_frame)
        angle = kappa * 0.1
        expected = [np.sin(angle) / kappa, 2 * np.sin(angle / 2) ** 2 / kappa, 0.0]  # no cancellation
        assert np.allclose(tip[:3, 3], expected, atol=1e-15 + 1e-12 * 0.1)
        assert np.isclose(np.arctan2(tip[1, 0], tip[0, 0]), np.arctan2(np.sin(angle), np.cos(angle)), atol=1e-12)


def test_straight_finger_geometry_and_base_pose():
    finger = soft_finger(base_position=(-0.03, 0.0, 0.0), base_rpy=(np.pi, 0.0, np.pi / 2))
    chain = Chain.from_finger(finger)
    state = kinematics.forward(chain, chain.rest_q)
    tip = state.pose(chain.tip_frame)
    # 3 modules of 10 mm joint + 25 mm link, pointing along palm +y from x = -30 mm
    assert np.allclose(tip[:3, 3], [-0.03, 0.105, 0.0], atol=1e-15)
    # local y (closing side) points to palm +x, toward the centre of the palm
    assert np.allclose(tip[:3, 1], [1.0, 0.0, 0.0], atol=1e-15)


def test_batched_kinematics_equals_a_loop(full_chain):
    qs = np.stack([random_q(full_chain, s, seed=i) for i, s in enumerate([0.0, 1e-7, 20.0, 50.0])]).reshape(2, 2, -1)
    state = kinematics.forward(full_chain, qs)
    for idx in np.ndindex(2, 2):
        single = kinematics.forward(full_chain, qs[idx])
        assert np.allclose(state.pose(full_chain.tip_frame)[idx], single.pose(full_chain.tip_frame), atol=1e-15)
        assert np.allclose(state.columns[idx], single.columns, atol=1e-15)


def test_bad_q_is_rejected(paper_chain):
    with pytest.raises(ValueError, match=r"q must have shape \(\.\.\., 9\)"):
        kinematics.forward(paper_chain, np.zeros(4))
    with pytest.raises(ValueError, match="finite"):
        kinematics.forward(paper_chain, np.full(9, np.nan))

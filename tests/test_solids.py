"""The one model of a finger's solids (softrigid.model.solids): the start check's rest bodies
(softrigid.model.scene.rest_bodies), contact's bodies (softrigid.contact.finger_bodies /
body_geometry at the rest state, from the kinematics of softrigid.mechanics) and the MJCF
export's boxes (placed by MuJoCo itself at the rest keyframe) are the same boxes.

Independent references: the chain's forward kinematics (the start check composes the rest
arc with se3.exp, contact reads the solved state), MuJoCo's own placement of the exported
geoms, and the design file's section dimensions.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from softrigid.analysis.gripper import CompiledGripper
from softrigid.contact import BodyKind, body_geometry, finger_bodies, joint_section
from softrigid.examples import example_path
from softrigid.geometry import Box
from softrigid.io.design import load_design, loads_design
from softrigid.mechanics.kinematics import forward
from softrigid.model import SoftJoint
from softrigid.model.scene import rest_bodies
from softrigid.model.solids import joint_pieces, joint_section_size

POWER = example_path("paper_power").read_text()
STIFF = 'pieces = 2\n\n[joints.medium]'
MEDIUM = 'section = { shape = "rectangle", width = 0.015, thickness = 0.008 }\nstrain_modes = ["kx", "ky", "kz", ' \
         '"px", "py", "pz"]\npieces = 2\n\n[links'
VARIANTS = {
    "paper_power": POWER,
    # a curved, twisted and sheared rest shape: the pieces follow the rest arc
    "curved": POWER.replace(STIFF, 'pieces = 3\nrest_strain = [4, 0, 20, 1.02, 0.01, 0]\n\n[joints.medium]'),
    # a circle section (its bounding square) and a polynomial strain (its sub-intervals are the pieces)
    "circle, polynomial": POWER.replace(MEDIUM, 'section = { shape = "circle", diameter = 0.009 }\nstrain_modes = '
                                                '["kx", "ky", "kz"]\nstrain_model = "polynomial"\norder = 2\n'
                                                'substeps = 5\n\n[links'),
    # a custom section (no outline): the square of its area
    "custom": POWER.replace(MEDIUM, 'section = { shape = "custom", area = 9e-5, second_moment_y = 1e-9, '
                                    'second_moment_z = 1e-9, torsion_constant = 1e-9 }\nstrain_modes = ["kx", "ky", '
                                    '"kz"]\npieces = 2\n\n[links'),
}


def _contact_boxes(gripper):
    """Contact's finger bodies at the rest state: ``(finger, module, kind, size, pose)``."""
    chains = CompiledGripper.from_gripper(gripper).chains
    out = []
    for body in finger_bodies(chains):
        chain = chains[body.finger]
        shape, pose = body_geometry(body, chain, forward(chain, chain.rest_q), None)
        out.append((chain.finger.name, body.module, "link" if body.kind == BodyKind.LINK else "joint",
                    np.asarray(shape.size, dtype=float), pose))
    return out


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_the_start_check_and_contact_see_the_same_boxes(variant):
    g = loads_design(VARIANTS[variant])
    assert VARIANTS[variant] != POWER or variant == "paper_power"  # the variant's text was found and changed
    start = [b for b in rest_bodies(g) if b.kind != "palm"]
    contact = _contact_boxes(g)
    assert len(start) == len(contact)
    for b, (finger, module, kind, size, pose) in zip(start, contact):
        assert (b.finger, b.module, b.kind) == (finger, module, kind)
        assert isinstance(b.shape, Box)
        # the same boxes: sizes to round-off of the chord (1e-15 m), poses to 1e-12 (two
        # compositions of the rest arc: se3.exp along the joint vs the chain's kinematics)
        np.testing.assert_allclose(b.shape.size, size, rtol=0, atol=1e-15)
        np.testing.assert_allclose(b.pose, pose, rtol=0, atol=1e-12)
    # a joint is cut into the pieces its rod is solved in, as many as the chain's elements
    chains = CompiledGripper.from_gripper(g).chains
    for chain in chains:
        for m, module in enumerate(chain.finger.modules):
            if isinstance(module.joint, SoftJoint):
                assert len(chain.joint_elements(m)) == joint_pieces(module.joint)
                assert sum(1 for b in start if b.finger == chain.finger.name and b.module == m
                           and b.kind == "joint") == joint_pieces(module.joint)


def test_a_joint_section_is_its_outer_size_or_the_square_of_its_area():
    power = load_design("paper_power")
    chain = CompiledGripper.from_gripper(power).chains[0]
    # the design file's 8 mm x 15 mm rectangle, no longer the 10.95 mm square of its area
    for e in chain.joint_elements(1):
        assert joint_section(chain, int(e)) == (0.008, 0.015)
    circle = loads_design(VARIANTS["circle, polynomial"]).fingers[0].modules[1].joint
    assert joint_section_size(circle) == (0.009, 0.009)
    custom = loads_design(VARIANTS["custom"]).fingers[0].modules[1].joint
    side = joint_section_size(custom)[0]
    assert side * side == pytest.approx(9e-5, rel=1e-15) and joint_section_size(custom) == (side, side)
    # a curved joint: its three pieces follow the rest arc; each box is its piece's chord, the
    # translation of scipy's matrix exponential of the rest twist over the piece (3.33 mm)
    g = loads_design(VARIANTS["curved"])
    pieces = [b for b in rest_bodies(g) if b.kind == "joint" and b.module == 0 and b.finger == "left"]
    k0, k1, k2, p0, p1, p2 = 4.0, 0.0, 20.0, 1.02, 0.01, 0.0
    twist = np.array([[0, -k2, k1, p0], [k2, 0, -k0, p1], [-k1, k0, 0, p2], [0, 0, 0, 0]])
    chord = np.linalg.norm(scipy.linalg.expm(twist * 0.010 / 3)[:3, 3])
    assert len(pieces) == 3
    for b in pieces:
        assert b.shape.size[0] == pytest.approx(chord, rel=1e-13)


def test_the_mjcf_export_has_the_same_boxes():
    mujoco = pytest.importorskip("mujoco")
    from softrigid.export.mjcf import mjcf_string

    g = load_design("paper_power")
    model = mujoco.MjModel.from_xml_string(mjcf_string(g))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    start = [b for b in rest_bodies(g) if b.kind != "palm"]
    for finger in g.fingers:
        for m, module in enumerate(finger.modules):
            for kind in ("joint", "link"):
                i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{finger.name}_{kind}{m}")
                size, centre = 2.0 * model.geom_size[i], data.geom_xpos[i]
                rotation = data.geom_xmat[i].reshape(3, 3)
                pieces = [b for b in start if b.finger == finger.name and b.module == m and b.kind == kind]
                # the straight joint's pieces tile MuJoCo's one box: the same section and axes,
                # their lengths summing to its length, their centres averaging to its centre
                # (MuJoCo's placement in float64: to 1e-12 m)
                assert np.allclose([p.shape.size[1:] for p in pieces], size[1:], rtol=0, atol=1e-15)
                assert sum(p.shape.size[0] for p in pieces) == pytest.approx(size[0], abs=1e-12)
                np.testing.assert_allclose(np.mean([p.pose[:3, 3] for p in pieces], axis=0), centre, atol=1e-12)
                for p in pieces:
                    np.testing.assert_allclose(p.pose[:3, :3], rotation, atol=1e-12)

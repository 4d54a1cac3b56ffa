"""MuJoCo on the exported lumped gripper at the full motor torque (125 N per tendon) on the power
scene's cylinder: its contact forces and the largest pull it holds beside softrigid's, on the same
lumped model (issue 22's checks; validation/mujoco_full_torque.py, validation/NOTES.md section 4).

Tolerances, from what each side leaves out (measured values in brackets):

* Normal force per finger: softrigid's incremental Coulomb friction is first order in its load
  steps (1.0e-3 of the normal force at 40 steps on this grasp, validation/mujoco_contact.py: about
  4e-4 at 100), MuJoCo's soft contact ~1e-4 [+4.1e-4]. Bound 2e-3.
* Both end on the friction cone's edge (the fingers slide along the cylinder up to the last
  step): friction / normal = mu on both sides [to 1e-7]. Bound 2e-3.
* Fingertips: MuJoCo's finger sinks into the cylinder by its soft contact's penetration
  ``(1 - d) tc^2 A f`` [15 um at 9 N per contact point], seen at the tip through the finger's
  lever (the contact is on the distal phalanx, near the tip) [23 um: 1.5 times]. Bound: twice MuJoCo's
  deepest penetration.
* The largest pull along the cylinder's axis (palm z, only friction holds): softrigid resolves
  its peak to its displacement step (28.280 N at 1 mm, 28.246 N at 0.2 mm: 0.12 %); MuJoCo's pull
  is a slow dynamic test whose filtered peak moves by 1.6 % between 2.5 and 10 mm/s (28.09 to
  28.55 N; its raw peak, the breakaway's overshoot, by 4.5 %) [-0.6 %]. Bound 3 %.
"""

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from softrigid.io.scene import load_scene  # noqa: E402
from validation.mujoco_contact import MujocoContactSettings, lumped_scene  # noqa: E402
from validation.mujoco_full_torque import (FULL_TORQUE_TENSION, PullSettings, at_tension, mujoco_side,  # noqa: E402
                                           pull_mjcf, softrigid_side)

NORMAL = 2e-3
CONE = 2e-3
PULL = 0.03
AXIS = (0.0, 0.0, 1.0)


@pytest.fixture(scope="module")
def power():
    scene = lumped_scene(at_tension(load_scene("paper_power_cylinder"), FULL_TORQUE_TENSION, 100), "mid")
    return scene, softrigid_side(scene, AXIS, "softrigid lumped"), mujoco_side(scene, FULL_TORQUE_TENSION, AXIS)


def test_full_torque_is_the_motors_stall_torque_through_the_pulley_and_the_differential():
    motor = load_scene("paper_power_cylinder").motor
    assert FULL_TORQUE_TENSION == pytest.approx(motor.stall_torque / motor.pulley_radius / 2)


def test_contact_forces_at_full_torque(power):
    scene, ours, theirs = power
    assert ours.settled, ours.message
    assert theirs.settled, theirs.message
    assert not ours.events  # the lumped hinges have no limit point up to 125 N
    assert [sorted(b) for b in theirs.bodies] == [sorted(b) for b in ours.bodies]
    assert np.all(ours.normal_force > 10.0)  # ~18 N per finger: the full torque's grasp, not the 12 N one
    np.testing.assert_allclose(theirs.normal_force, ours.normal_force, rtol=NORMAL)
    mu = scene.contact.friction
    for side in (ours, theirs):
        np.testing.assert_allclose(side.friction_force / side.normal_force, mu, rtol=CONE)
    assert 0 < theirs.penetration < 1e-4
    assert np.max(np.linalg.norm(theirs.tip_positions - ours.tip_positions, axis=1)) < 2 * theirs.penetration


def test_largest_pull_along_the_cylinders_axis(power):
    _, ours, theirs = power
    assert ours.failure == "slip"
    assert theirs.failure.startswith("force fell")  # MuJoCo's pull went past its peak
    assert theirs.max_force == pytest.approx(ours.max_force, rel=PULL)
    # friction alone holds along the axis: more than the fingers' mu N (the palm's friction adds to it)
    assert ours.max_force > 0.5 * ours.normal_force.sum()


def test_the_pull_model_frees_the_object_as_softrigid_does(power):
    """The object's joints: three slides along the palm axes and a hinge about palm z (softrigid's
    free motions of a released solid), its mass the scene's; the servo acts on the slide along z."""
    scene, _, _ = power
    model = mujoco.MjModel.from_xml_string(pull_mjcf(scene, AXIS, MujocoContactSettings(), PullSettings(), 250.0))
    body = model.body("cylinder")
    assert body.mass[0] == pytest.approx(0.25)
    joints = [model.joint(j) for j in range(model.njnt) if model.jnt_bodyid[j] == body.id]
    assert [int(j.type[0]) for j in joints] == [2, 2, 2, 3]  # slide x3, hinge
    axes = np.array([j.axis for j in joints])  # body frame = palm frame (the cylinder is not rotated)
    np.testing.assert_allclose(axes, [[1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, 1]], atol=1e-15)
    servo = model.actuator("pull")
    assert model.joint(int(servo.trnid[0])).name == "cylinder_z"

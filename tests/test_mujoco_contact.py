"""MuJoCo on the exported lumped gripper closing on the scene's object gives softrigid's contact
forces (validation/mujoco_contact.py; issue 9).

Tolerances, from what each side leaves out (numbers in validation/mujoco_contact.py):

* MuJoCo's soft contact (d = 0.99, tc = 2 ms) lets the finger sink ~1 um into the object,
  ``r = (1 - d) tc^2 A f``; the finger, ~1e2 N/m at the contact, then presses ~``k r`` less:
  about 1e-4 of the normal force (measured -1.2e-4 power, -1e-5 pinch, no friction). Bound: 1e-3.
* With friction, softrigid's incremental Coulomb friction is first order in its load steps:
  at the scene's 40 steps the power grasp's normal and friction forces are 1.0e-3 below their
  step-converged limit (which MuJoCo meets to 1.2e-4). Bound: 5e-3. A friction state lost to
  contact chatter (the failure this guards against; too coarse a MuJoCo time step) moves the
  friction force by 10-70% and the normal force by up to 2.6% (power) / 7% (pinch).
* Fingertips: the ~1 um penetration seen through the finger's lever, plus softrigid's step
  error (~1.5 um power): bound 10 um.
"""

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from softrigid.export.lumped import lumped_gripper  # noqa: E402
from softrigid.export.mjcf import mjcf_string  # noqa: E402
from softrigid.io.scene import load_scene  # noqa: E402
from validation.mujoco_contact import MujocoContactSettings, compare, lumped_scene, scene_mjcf  # noqa: E402

SOFTNESS = 1e-3  # relative normal force, frictionless: MuJoCo's softness (~1e-4) x 10
FRICTIONAL = 5e-3  # relative normal and friction force: softrigid's 40-step friction error (1e-3) x 5
TIP = 10e-6  # m


def test_the_model_is_the_exported_lumped_model():
    """scene_mjcf's gripper: the hinges, masses, tendons and motor of ``mjcf_string(g, hinge="mid")``."""
    scene = load_scene("paper_power_cylinder")
    exported = mujoco.MjModel.from_xml_string(mjcf_string(scene.gripper, hinge="mid"))
    ours = mujoco.MjModel.from_xml_string(scene_mjcf(lumped_scene(scene, "mid")))
    assert (ours.nq, ours.nu, ours.ntendon) == (exported.nq, exported.nu, exported.ntendon)
    for name in ("jnt_stiffness", "qpos_spring", "dof_damping", "actuator_gear", "actuator_trnid"):
        np.testing.assert_allclose(getattr(ours, name), getattr(exported, name), rtol=1e-14, atol=0, err_msg=name)
    for finger in scene.gripper.fingers:
        for i in range(len(finger.modules)):
            a, b = (m.body(f"{finger.name}_link{i}") for m in (exported, ours))
            np.testing.assert_allclose(b.mass, a.mass, rtol=1e-14)
            np.testing.assert_allclose(b.inertia, a.inertia, rtol=1e-12)
            np.testing.assert_allclose(b.ipos, a.ipos, atol=1e-15)
            np.testing.assert_allclose(b.pos, a.pos, atol=1e-15)
    da, db = mujoco.MjData(exported), mujoco.MjData(ours)
    rng = np.random.default_rng(0)
    da.qpos[:] = db.qpos[:] = rng.uniform(0.0, 0.5, exported.nq)
    da.ctrl[:] = db.ctrl[:] = 7.0  # ctrl = tendon tension (N): gear -1 on the differential's summed tendon
    mujoco.mj_forward(exported, da)
    mujoco.mj_forward(ours, db)
    np.testing.assert_allclose(db.ten_length, da.ten_length, atol=1e-15)
    np.testing.assert_allclose(db.qfrc_actuator, da.qfrc_actuator, rtol=1e-14)
    offsets = np.concatenate([f.tendon.offsets for f in lumped_gripper(scene.gripper, "mid").fingers])
    np.testing.assert_allclose(db.qfrc_actuator, 7.0 * offsets, rtol=1e-14)  # T r_i on every hinge
    for finger in scene.gripper.fingers:
        np.testing.assert_allclose(db.site(f"{finger.name}_tip").xpos, da.site(f"{finger.name}_tip").xpos, atol=1e-15)


def _check_common(c):
    assert c.softrigid.settled, c.softrigid.message
    assert c.mujoco.settled, f"MuJoCo not at rest after {c.mujoco.steps} steps"
    assert [sorted(b) for b in c.mujoco.bodies] == [sorted(b) for b in c.softrigid.bodies]
    assert np.all(c.softrigid.normal_force > 0.1)
    assert np.max(c.tip_distance) < TIP
    assert c.mujoco.penetration < 2e-6  # MuJoCo's softness: ~1 um at these forces


def test_power_grasp_frictionless_normal_forces_within_softness():
    c = compare("paper_power_cylinder", friction=0.0)
    _check_common(c)
    assert np.max(np.abs(c.normal_relative)) < SOFTNESS
    # the penetration is MuJoCo's static soft-contact law, (1 - d) tc^2 A f
    assert c.mujoco.penetration == pytest.approx(c.mujoco.predicted_penetration, rel=0.02)
    np.testing.assert_allclose(c.mujoco.friction_force, 0.0, atol=1e-12)


@pytest.mark.parametrize("scene", ["paper_power_cylinder", "paper_pinch_cube"])
def test_grasp_with_the_scenes_friction(scene):
    c = compare(scene)
    assert c.friction == load_scene(scene).contact.friction > 0
    _check_common(c)
    assert np.max(np.abs(c.normal_relative)) < FRICTIONAL
    assert np.max(np.abs(c.friction_relative)) < FRICTIONAL
    # both end slipping: friction on the cone's edge
    np.testing.assert_allclose(c.mujoco.friction_force / c.mujoco.normal_force, c.friction, rtol=FRICTIONAL)


def test_settings_are_documented_defaults():
    s = MujocoContactSettings()
    assert (s.timeconst, s.impedance, s.cone) == (0.002, 0.99, "elliptic")
    assert s.timestep == pytest.approx(s.timeconst / 20) and s.noslip_iterations > 0

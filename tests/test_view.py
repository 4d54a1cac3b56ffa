"""The state behind `softrigid view` (softrigid.app.view_model), without a browser, and the
viewer's files (with viser, on 127.0.0.1).

Independent references: SE(3) frames rebuilt with scipy's matrix exponential (not the
package's closed-form series), the position-control solver (a bordered Newton on the
tendon length) for the travel control, the material rebuilt in the design for a modulus
control, the command line's own message for a refused value, `softrigid grasp`'s closing
for a scene, and the watertight solid's exact volume.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import scipy.linalg
from click.testing import CliRunner

from softrigid.analysis.gripper import CompiledGripper, solve_gripper
from softrigid.app.cli import main
from softrigid.app.view_model import (CONTACT_OFF, Controls, ViewModel, camera_framing, edited_gripper,
                                      ellipsoid_drawing, joint_abscissae, load_view_source, section_outline,
                                      shape_mesh)
from softrigid.errors import DesignError
from softrigid.geometry import Box, Capsule, Cylinder, Sphere, volume
from softrigid.io.design import load_design, loads_design, dump_design
from softrigid.io.scene import load_scene
from softrigid.mechanics.kinematics import element_twists
from softrigid.mechanics.position import solve_at_tendon_length
from softrigid.mechanics.statics import SolverOptions, solve, tendon_length
from softrigid.mechanics.kinematics import forward

trimesh = pytest.importorskip("trimesh")


@pytest.fixture(scope="module")
def power():
    return load_design("paper_power")


@pytest.fixture(scope="module")
def model(power):
    return ViewModel(power)


def _hat(xi):
    k, p = xi[:3], xi[3:]
    out = np.zeros((4, 4))
    out[:3, :3] = [[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]]
    out[:3, 3] = p
    return out


def _frames_by_expm(chain, q):
    """Element bases and the pose of a section ``(e, X)`` by scipy's expm of the strain twists."""
    twists = element_twists(chain, chain.to_elements(q))
    bases, g = [], chain.base.copy()
    for e in range(chain.n_elements):
        bases.append(g.copy())
        g = g @ scipy.linalg.expm(_hat(twists[e]) * chain.lengths[e]) @ chain.after[e]
    return bases, lambda e, x: bases[e] @ scipy.linalg.expm(_hat(twists[e]) * x)


def test_phalanges_are_the_printable_boxes_on_the_solved_link_frames(model, power):
    frame = model.update(Controls(tension=8.0, contact=False))
    assert frame.ok, frame.message
    bodies = {b.name: b for b in model.bodies()}
    for chain, f in zip(model._model(Controls()).chains, frame.fingers):
        q = model._q[model._key(Controls())][[c.finger.name for c in model._model(Controls()).chains].index(f.name)]
        bases, section = _frames_by_expm(chain, q)
        for m, module in enumerate(chain.finger.modules):
            name = f"{chain.finger.name}/link{m}"
            local = bodies[name].vertices
            link = module.link
            # the printable part in its part frame: x from 0 to L, y and z centred (to round-off)
            assert np.allclose(local.min(axis=0), [0, -link.height / 2, -link.width / 2], atol=1e-12)
            assert np.allclose(local.max(axis=0), [link.length, link.height / 2, link.width / 2], atol=1e-12)
            # posed by the solved link frame: the distal section of the joint's last element
            e = int(chain.joint_elements(m)[-1])
            g = section(e, chain.lengths[e])
            posed = local @ frame.link_poses[name][:3, :3].T + frame.link_poses[name][:3, 3]
            # expm and the package's series agree to round-off: 1e-12 m on a 0.1 m finger
            assert np.allclose(posed, local @ g[:3, :3].T + g[:3, 3], atol=1e-12)


def test_soft_joint_sweep_passes_through_the_solved_rod(model):
    frame = model.update(Controls(tension=12.0, tip_force=(0.5, 0.0, 0.3), contact=False))
    assert frame.ok, frame.message
    for chain, q in zip(model._model(Controls()).chains, model._q[model._key(Controls())]):
        _, section = _frames_by_expm(chain, q)
        for m, module in enumerate(chain.finger.modules):
            outline = section_outline(module.joint)
            rings = frame.joint_vertices[f"{chain.finger.name}/joint{m}"].reshape(-1, len(outline), 3)
            centres = [section(e, x) for e, xs in joint_abscissae(chain, m) for x in xs]
            assert len(centres) == len(rings)
            for ring, g in zip(rings, centres):
                # the ring's centroid is the rod's centreline point and its corners are the
                # section's, on the cross-section's plane (1e-12 m: round-off of expm)
                assert np.allclose(ring.mean(axis=0), g[:3, 3], atol=1e-12)
                assert np.allclose((ring - g[:3, 3]) @ g[:3, :3], np.column_stack([np.zeros(len(outline)), outline]),
                                   atol=1e-12)


def test_joint_sweep_is_the_watertight_joint_block_at_rest(power):
    model = ViewModel(power)
    for body in model.bodies():
        mesh = trimesh.Trimesh(body.vertices, body.faces, process=False)
        assert mesh.is_watertight and mesh.is_winding_consistent, body.name
        if body.kind == "joint":
            joint = power.fingers[0].modules[int(body.name[-1])].joint
            # straight at rest: exactly the prism L x thickness x width (round-off 1e-12)
            exact = joint.length * 2 * joint.section.half_height * 2 * joint.section.half_width
            assert mesh.volume == pytest.approx(exact, rel=1e-12)


def test_shape_meshes_have_the_shapes_volumes():
    # inscribed polygons fall short of the round solids by their tessellation: a 24-gon by
    # 1 - 24 sin(2 pi / 24) / (2 pi) = 1.14 %, a 3-subdivision icosphere by 0.86 %, the
    # capsule's 24 x 24 caps by about as much as the prism (1.2 % in all)
    for shape, rel in ((Box((0.1, 0.02, 0.03)), 1e-12), (Cylinder(0.04, 0.1), 0.0115), (Sphere(0.03), 0.009),
                       (Capsule(0.01, 0.05), 0.0125)):
        v, f = shape_mesh(shape)
        mesh = trimesh.Trimesh(v, f, process=False)
        assert mesh.is_watertight
        assert volume(shape) * (1 - rel) < mesh.volume <= volume(shape) * (1 + 1e-12), shape


def test_modulus_control_equals_the_rebuilt_design(power, model):
    values = ((6.22e6, 2.4e6, 1.75e6), (6.22e6, 2.4e6, 1.75e6))
    frame = model.update(Controls(tension=10.0, joint_values=values, contact=False))
    assert frame.ok
    rebuilt = CompiledGripper.from_gripper(edited_gripper(power, Controls(joint_values=values)))
    # the material of the edited joint, not a scaled stiffness: E in the joints themselves
    assert rebuilt.gripper.fingers[0].modules[2].joint.material.youngs_modulus == 1.75e6
    eqs = solve_gripper(rebuilt, 10.0, options=SolverOptions(tolerance=1e-12))
    for f in frame.fingers:
        # both solved to a scaled residual of 1e-10 rad or better: the tips agree to 1e-9 m
        assert np.allclose(f.tip_position, eqs[f.name].tip_position, atol=1e-9)


def test_travel_control_is_the_position_controlled_solve(power):
    model = ViewModel(power)
    assert model.update(Controls(tension=3.0, contact=False)).ok  # warm-started from the last shape and tension
    frame = model.update(Controls(control="travel", travel=0.010, contact=False))
    assert frame.ok, frame.message
    assert not frame.contact
    # the motor holds the sum of the tendon travels: 10 mm, to the travel row's tolerance
    # (1e-9 of its scale, 1e-12 m times the tendon's length over 0.1 m: ~3e-12 m)
    assert frame.motor_travel == pytest.approx(0.010, abs=1e-11)
    # the two fingers are mirror images: they share the travel equally
    assert frame.fingers[0].travel == pytest.approx(0.005, abs=1e-11)
    # the other formulation: each finger solved alone with its tendon at the tension found
    # (the tension-held Newton on q, of scaled residual 1e-12): the same shape, the same
    # travel (the tension's error times the tendon's compliance, about 1e-3 m/N)
    chains = model._model(Controls()).chains
    for chain, f in zip(chains, frame.fingers):
        eq = solve(chain, f.tension, power.gravity, options=SolverOptions(tolerance=1e-12))
        assert bool(eq.converged)
        assert np.allclose(f.tip_position, eq.tip_position, atol=1e-9)
        rest = float(tendon_length(chain, forward(chain, chain.rest_q)))
        assert rest - float(tendon_length(chain, eq.state)) == pytest.approx(f.travel, abs=1e-10)
    # one finger, its tendon's length held: the same solve of one finger
    rest = float(tendon_length(chains[0], forward(chains[0], chains[0].rest_q)))
    eq = solve_at_tendon_length(chains[0], rest - 0.005, power.gravity, tension0=5.0)
    assert bool(eq.converged) and float(eq.tension) == pytest.approx(frame.fingers[0].tension, rel=1e-9)


def _distal_gap(power, frame) -> float:
    """Signed distance (m) between the two fingers' distal phalanges (their boxes) in ``frame``."""
    from softrigid.geometry import distance
    from softrigid.model.solids import link_box_pose

    link = power.fingers[0].modules[2].link
    box = Box((link.length, link.height, link.width))
    poses = [link_box_pose(frame.link_poses[f"{name}/link2"], link.length) for name in ("left", "right")]
    return distance(box, poses[0], box, poses[1]).gap


def test_a_design_closes_with_contact_by_default(power):
    from softrigid.analysis.closing import close_with_contact

    model = ViewModel(power)
    frame = model.update(Controls(tension=10.0))
    assert frame.ok and frame.contact, frame.message
    # `softrigid close`'s closing (the palm and the fingers bodies, friction 0.5) in the same
    # motor steps (0.5 N: CONTACT_STEPS over the 30 N range): the same path, to round-off
    closing = close_with_contact(power, 10.0, 20)
    last = closing.states[-1]
    for f, finger in enumerate(frame.fingers):
        assert np.allclose(finger.tip_position, last.tip_positions[f], atol=1e-12)
    assert len(frame.contacts) == len(last.contacts) == 2  # the fingertips press on each other
    # the distal phalanges touch within the contact's compliance (1e-9 m/N times the 0.07 N
    # normal force: 7e-11 m); without contact they pass 6.3 mm into each other, and say so
    assert -1e-9 * max(c.normal_force for c in frame.contacts) * 1.01 < _distal_gap(power, frame) <= 1e-12
    free = model.update(Controls(tension=10.0, contact=False))
    assert free.ok and not free.contact and _distal_gap(power, free) < -6e-3
    # the design edited in the page: closed again from rest with contact, as the edited design
    values = ((6.22e6, 2.4e6, 1.75e6), (6.22e6, 2.4e6, 1.75e6))
    edited = model.update(Controls(tension=10.0, joint_values=values))
    assert edited.ok and edited.contact
    again = close_with_contact(edited_gripper(power, Controls(joint_values=values)), 10.0, 20).states[-1]
    for f, finger in enumerate(edited.fingers):
        assert np.allclose(finger.tip_position, again.tip_positions[f], atol=1e-12)
    # a fingertip load is for the fingers alone: refused with contact, with the reason
    refused = model.update(Controls(tension=10.0, tip_force=(1.0, 0.0, 0.0)))
    assert refused.status == "bad input" and refused.message.startswith("tip_force:")
    assert "with contact off" in refused.message


def test_contact_off_from_the_start_is_for_designs(power):
    model = ViewModel(power, contact=False)  # `softrigid view DESIGN --no-contact`
    assert not model.frame.contact and not model.frame.controls.contact
    assert not model.update(model.frame.controls).contact
    with pytest.raises(DesignError, match="a scene always has contact"):
        ViewModel(load_scene("paper_power_cylinder"), contact=False)
    result = CliRunner().invoke(main, ["view", "paper_power_cylinder", "--no-contact", "--no-browser"])
    assert result.exit_code == 1 and "--no-contact: a scene's objects are touched" in result.output  # as close's
    assert model.update(Controls(contact="yes")).message.startswith("contact: must be true or false")


def test_travel_control_with_contact_is_the_free_one_before_anything_touches(power):
    model = ViewModel(power)
    for travel in (0.003, 0.006):  # up to 5.4 N: the fingertips have not met (they do by 10 N)
        held = model.update(Controls(control="travel", travel=travel))
        free = model.update(Controls(control="travel", travel=travel, contact=False))
        assert held.ok and free.ok and held.contact and not free.contact
        assert not held.contacts
        # the contact solver's travel row and the free fingers' position solve: the same
        # equilibrium, both to a scaled residual of 1e-9 (measured: 2e-11 m, 1e-8 relative)
        assert held.motor_travel == pytest.approx(travel, abs=1e-11)
        assert held.fingers[0].tension == pytest.approx(free.fingers[0].tension, rel=1e-6)
        for a, b in zip(held.fingers, free.fingers):
            assert np.allclose(a.tip_position, b.tip_position, atol=1e-9)


def test_strain_model_control(model):
    a = model.update(Controls(tension=10.0, strain_model="pcs", strain_order=4, contact=False))
    b = model.update(Controls(tension=10.0, strain_model="polynomial", strain_order=3, contact=False))
    c = model.update(Controls(tension=10.0, contact=False))
    assert a.ok and b.ok and c.ok
    # three discretisations of the same rod: within 0.15 % of the finger's 105 mm length
    # (the design file's statement for 2 pieces; validation/output/report.md)
    for x, y in ((a, b), (a, c)):
        assert np.linalg.norm(x.fingers[0].tip_position - y.fingers[0].tip_position) < 0.0015 * 0.105
    rings = len(a.joint_vertices["left/joint0"]) // 4
    assert rings == 4 * 4 + 1  # 4 pieces of 4 rings and the base


def test_a_refused_control_keeps_the_last_good_shape_with_the_cli_message(model):
    good = model.update(Controls(tension=5.0))
    assert good.ok
    cli = CliRunner().invoke(main, ["solve", "paper_power", "--tension", "-3"])
    assert cli.exit_code == 1
    bad = model.update(Controls(tension=-3.0))
    assert bad.status == "bad input"
    assert f"error: {bad.message}" == cli.output.strip().splitlines()[-1]
    assert bad.link_poses is good.link_poses and bad.controls == good.controls
    values = ((6.22e6, -3.0, 3.02e6), (6.22e6, 3.02e6, 3.02e6))
    assert model.update(Controls(tension=5.0, joint_values=values)).message == \
        "fingers[0].modules[1].joint.youngs_modulus: must be positive, got -3 Pa"
    assert model.update(Controls(tension=5.0, strain_model="pcs", strain_order=0)).message.startswith(
        "fingers[0].modules[0].joint.pieces:")
    assert model.update(Controls(tension=5.0, tip_force=(0.0, float("nan"), 0.0))).message.startswith("tip_force[1]:")
    assert model.update(Controls(control="torque")).message.startswith("control:")
    assert model.frame is good or np.allclose(model.frame.fingers[0].tip_position, good.fingers[0].tip_position)


def test_no_equilibrium_keeps_the_last_good_shape(model):
    good = model.update(Controls(tension=20.0, contact=False))
    assert good.ok
    # past about 46 N the tendon holes of the paper's finger meet (the solver says so)
    bad = model.update(Controls(tension=80.0, contact=False))
    assert bad.status == "no equilibrium"
    assert "tendon holes" in bad.message and "did not converge" in bad.message
    assert bad.controls == good.controls
    for name, pose in good.link_poses.items():
        assert np.array_equal(bad.link_poses[name], pose)
    again = model.update(Controls(tension=20.0, contact=False))
    assert again.ok and np.allclose(again.fingers[0].tip_position, good.fingers[0].tip_position, atol=1e-9)


def test_ellipsoids_on_demand(model):
    frame = model.update(Controls(tension=8.0, ellipsoid="stiffness_linear", contact=False))
    assert set(frame.ellipsoids) == {"left", "right"}
    e = frame.ellipsoids["left"]
    assert np.allclose(e.center, frame.fingers[0].tip_position, atol=1e-12)
    scale, rotation = ellipsoid_drawing(e)
    # drawn: the largest finite semi-axis 20 mm, the others in proportion, along e's axes
    finite = np.isfinite(e.semi_axes)
    assert scale[finite].max() == pytest.approx(0.02, rel=1e-12)
    ratio = scale[finite] / 0.02
    assert np.allclose(ratio, np.maximum(e.semi_axes[finite] / e.semi_axes[finite].max(), 1e-3), rtol=1e-12)
    assert np.linalg.det(rotation) == pytest.approx(1.0, abs=1e-12)
    assert np.allclose(np.abs(rotation), np.abs(e.axes), atol=1e-12)
    assert not model.update(Controls(tension=8.0, contact=False)).ellipsoids


def test_camera_sees_every_body(model):
    frame = model.update(Controls(tension=0.0))
    points = []
    poses = model.static_poses()
    for body in model.bodies():
        pose = frame.link_poses.get(body.name, poses.get(body.name, np.eye(4)))
        v = frame.joint_vertices[body.name] if body.kind == "joint" else body.vertices @ pose[:3, :3].T + pose[:3, 3]
        points.append(v)
    points = np.concatenate(points)
    fov = math.radians(75.0)
    position, look_at = camera_framing(points, fov=fov)
    axis = (look_at - position) / np.linalg.norm(look_at - position)
    rays = points - position
    angles = np.arccos(np.clip(rays @ axis / np.linalg.norm(rays, axis=1), -1, 1))
    # every point within the cone of the vertical field of view (the page is wider than high)
    assert angles.max() < fov / 2
    # and the gripper fills it: the farthest point is beyond 60 % of the half angle
    assert angles.max() > 0.6 * fov / 2


def test_scene_follows_the_grasp_closing():
    from softrigid.analysis.grasping import close_on

    scene = load_scene("paper_power_cylinder")
    model = ViewModel(scene)
    size = scene.motor.tension_max / scene.motor.steps  # the viewer steps no larger than the scene's steps
    assert model.update(Controls(tension=6.0)).ok
    frame = model.update(Controls(tension=7.5))  # on from the state at 6 N
    assert frame.ok, frame.message
    _, grasp = close_on(scene, tension_max=7.5, steps=math.ceil(7.5 / size - 1e-9))
    last = grasp.steps[-1]
    assert grasp.converged
    # the same path (the same motor steps, 6 N being one of them): the same state, to round-off
    for f, finger in enumerate(frame.fingers):
        assert np.allclose(finger.tip_position, last.tip_positions[f], atol=1e-12)
    assert len(frame.contacts) == len(last.contacts) == 4  # as the closing: 4 contacts from 5.1 N on
    for a, b in zip(frame.contacts, last.contacts):
        assert np.allclose(a.force, b.force, atol=1e-9) and np.allclose(a.point, b.point, atol=1e-12)
    assert np.allclose(frame.object_poses["cylinder"], last.solid_poses[0], atol=1e-12)
    # ellipsoids asked for without moving the motor: at the same state, centred on the fingertips
    shown = model.update(Controls(tension=7.5, ellipsoid="stiffness_linear"))
    assert shown.ok and len(shown.contacts) == 4
    for f in shown.fingers:
        assert np.allclose(shown.ellipsoids[f.name].center, f.tip_position, atol=1e-12)
    # reset (Play closing starts so): the next closing starts from rest, as a new grasp does
    model.reset()
    again = model.update(Controls(tension=size))
    _, one = close_on(scene, tension_max=size, steps=1)
    assert again.ok and np.allclose(again.fingers[0].tip_position, one.steps[-1].tip_positions[0], atol=1e-12)
    refused = model.update(Controls(tension=size, tip_force=(1.0, 0.0, 0.0)))
    assert refused.status == "bad input" and refused.message.startswith("tip_force:")


def test_load_view_source_tells_designs_from_scenes(tmp_path):
    scene, name = load_view_source("paper_power_cylinder")
    assert hasattr(scene, "objects") and name == "paper-power-cylinder"
    design, name = load_view_source("paper_power")
    assert not hasattr(design, "objects") and name == "paper-power"
    path = tmp_path / "d.toml"
    path.write_text(dump_design(design))
    assert not hasattr(load_view_source(str(path))[0], "objects")
    result = CliRunner().invoke(main, ["view", "no_such_design", "--no-browser"])
    assert result.exit_code == 1 and "no design file 'no_such_design'" in result.output


def test_viewer_saves_and_exports_the_edited_design(tmp_path, power):
    pytest.importorskip("viser")
    from softrigid.app.viewer import Viewer

    model = ViewModel(power)
    viewer = Viewer(model, "127.0.0.1", 0 or _free_port(), "paper-power", out_dir=tmp_path)
    try:
        values = ((6.22e6, 2.4e6, 1.75e6), (6.22e6, 2.4e6, 1.75e6))
        frame = viewer._apply(Controls(tension=10.0, joint_values=values, contact=False))
        assert frame.ok and viewer.last_frame is frame
        assert "left fingertip:" in viewer._readout.content and "converged" in viewer._readout.content
        assert CONTACT_OFF in viewer._readout.content  # the page says the fingers may pass through each other
        assert viewer.controls().contact  # the page's switch: on by default
        viewer._contact.value = False
        assert not viewer.controls().contact
        viewer._contact.value = True
        viewer._save_as.value = str(tmp_path / "edited.toml")
        [path] = viewer.save_design()
        saved = loads_design(path.read_text())
        assert [m.joint.nominal_value for m in saved.fingers[1].modules] == [6.22e6, 2.4e6, 1.75e6]
        viewer._export_dir.value = str(tmp_path / "out")
        assert len(viewer.export("stl")) == 12  # 2 fingers x (3 joints + 3 links)
        [mjcf] = viewer.export("mjcf")
        assert mjcf.name == "paper-power.xml" and "<mujoco" in mjcf.read_text()
        [tmf] = viewer.export("3mf")
        assert tmf.suffix == ".3mf"
        # the closing played as an animation: PLAY_FRAMES shapes from zero to the slider's 10 N
        from softrigid.app.viewer import PLAY_FRAMES

        viewer._tension.value = 10.0  # set from Python: no update of its own
        count = viewer.updates
        viewer.play()
        assert viewer.updates - count == PLAY_FRAMES
        assert viewer.last_frame.ok and viewer.last_frame.fingers[0].tension == pytest.approx(10.0, abs=1e-12)
        assert viewer._tension.value == pytest.approx(10.0)
        # an infill moved in the page sets the modulus from the catalogue (20 % is the table's
        # 1.75 MPa) and the view follows, on the worker thread
        kind, modulus, infill = viewer._joint_inputs[0][1]
        infill.value = 20.0

        class Event:  # what viser passes for a change made in a page
            client = object()

        viewer._infill_changed(modulus, infill)(Event())
        assert modulus.value == pytest.approx(1.75, abs=1e-12)
        end = time.monotonic() + 30
        while not np.allclose(viewer.last_frame.controls.joint_values[0], (6.22e6, 1.75e6, 3.02e6), rtol=1e-12) \
                and time.monotonic() < end:
            time.sleep(0.05)
        assert np.allclose(viewer.last_frame.controls.joint_values[0], (6.22e6, 1.75e6, 3.02e6), rtol=1e-12)
        viewer._save_as.value = str(tmp_path / "edited.toml" / "inside-a-file.toml")
        viewer._write(viewer.save_design)
        assert viewer._files.content.startswith("error: cannot write")
    finally:
        viewer.close()


def test_the_other_motor_control_follows_the_solved_state(tmp_path, power, monkeypatch):
    pytest.importorskip("viser")
    from softrigid.app.viewer import LOADING, Viewer

    shown = []
    show = Viewer._show

    def record(self, frame):  # what the page says and has when each shape is put on it
        shown.append((self._readout.content, len(self._meshes), hasattr(self, "_travel")))
        return show(self, frame)

    monkeypatch.setattr(Viewer, "_show", record)
    viewer = Viewer(ViewModel(power), "127.0.0.1", _free_port(), "paper-power", out_dir=tmp_path)
    try:
        # until the first shape is on the page, the readout (the page's first element) says it is
        # loading; the scene and the controls are there beneath it; then it says what was solved
        assert shown[0][0] == LOADING and shown[0][1] > 0 and shown[0][2]
        assert viewer._readout.content.startswith("status: **converged**")
        assert "loading" not in viewer._readout.content
        # tension control: the travel slider shows the solved motor travel (the sum of the tendon
        # travels), rounded to the slider's 0.001 mm step
        count = viewer.updates
        frame = viewer._apply(Controls(tension=10.0))
        assert frame.ok and frame.motor_travel > 0.005  # millimetres of travel at 10 N
        assert frame.contact and "with contact" in viewer._readout.content and CONTACT_OFF not in viewer._readout.content
        assert viewer._travel.value == pytest.approx(1e3 * frame.motor_travel, abs=5e-4)
        assert viewer._tension.value == 0.0  # the control in command is the user's (set from Python here)
        # setting it from the server asks for no solve: nothing pending, one update only
        time.sleep(0.5)
        assert viewer._pending is None and viewer.updates == count + 1
        # travel control: the tension slider shows the motor tension found, to its 0.01 N step
        frame = viewer._apply(Controls(control="travel", travel=0.012))
        assert frame.ok and frame.motor_travel == pytest.approx(0.012, abs=1e-9)
        assert viewer._tension.value == pytest.approx(frame.fingers[0].tension, abs=5e-3)
        assert frame.fingers[0].tension > 1.0
        time.sleep(0.5)
        assert viewer._pending is None and viewer.updates == count + 2
        # a refused control changes neither slider (the last good shape stays)
        before = (viewer._tension.value, viewer._travel.value)
        assert not viewer._apply(Controls(tension=-1.0)).ok
        assert (viewer._tension.value, viewer._travel.value) == before
    finally:
        viewer.close()


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_view_without_viser_says_how_to_install_it(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "viser", None)  # an import of viser now fails
    result = CliRunner().invoke(main, ["view", "paper_power", "--no-browser"])
    assert result.exit_code == 3
    assert "pip install 'softrigid[view]'" in result.output

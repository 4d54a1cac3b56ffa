"""Scene files and the palm: built-ins load, every error names its field, start overlaps are refused."""

import math

import numpy as np
import pytest

from softrigid.errors import DesignError
from softrigid.examples import example_path, scene_names, scene_path
from softrigid.geometry import Box, Cylinder, Plane, Sphere, distance, inertia, volume
from softrigid.io.design import dump_design, load_design, loads_design
from softrigid.io.scene import load_scene, loads_scene
from softrigid.model import Palm
from softrigid.model.scene import ContactSettings, Motor, Scene, SceneObject, check_clear, rest_bodies

SCENES = scene_path("paper_power_cylinder").parent
BASE = """
design = "paper_power"
[[objects]]
name = "ball"
shape = "sphere"
radius = 0.02
position = [0.0, 0.06, 0.0]
fixed = false
mass = 0.1
[contact]
friction = 0.5
[motor]
control = "tension"
tension_max = 10.0
"""


def scene(text=BASE, **kw):
    return loads_scene(text, SCENES, **kw)


def error_of(text):
    with pytest.raises(DesignError) as err:
        scene(text)
    return err.value


# ----------------------------------------------------------------------------- built-ins


def test_builtin_scenes_load():
    assert scene_names() == ["paper_pinch_cube", "paper_power_cylinder", "ycb_tuna_can"]
    power = load_scene("paper_power_cylinder")
    can = power.object("cylinder")
    assert isinstance(can.shape, Cylinder) and can.shape.radius == 0.0425 and not can.fixed and can.mass > 0
    assert [f.name for f in power.gripper.fingers] == ["left", "right"]
    assert power.gripper.palm is not None and power.motor.stall_tension == pytest.approx(250.0)
    assert power.contact.friction == 0.5 and power.contact.model == "rigid" and power.motor.control == "tension"
    pinch = load_scene(scene_path("paper_pinch_cube"))  # by path too
    cube = pinch.object("cube")
    assert cube.shape == Box((0.025, 0.025, 0.025)) and not cube.fixed
    np.testing.assert_allclose(cube.inertia_matrix, inertia(cube.shape, cube.mass))


@pytest.mark.parametrize("name, body, gap", [
    ("paper_power_cylinder", 'finger "left" link', 5e-3),
    ("paper_pinch_cube", 'finger "left" link 2', 5e-3),
])
def test_builtin_scenes_leave_the_assumed_clearance(name, body, gap):
    """5 mm between the object and the nearest phalanx face; the cylinder rests on the palm."""
    s = load_scene(name)
    o = s.objects[0]
    gaps = {b.label: distance(b.shape, b.pose, o.shape, o.pose).gap for b in rest_bodies(s.gripper)}
    fingers = min(g for label, g in gaps.items() if label.startswith('finger "left"'))
    assert fingers == pytest.approx(gap, abs=1e-4)
    assert min(g for label, g in gaps.items() if label.startswith(body)) == pytest.approx(gap, abs=1e-4)
    assert min(gaps.values()) >= 0.0
    if name == "paper_power_cylinder":
        assert gaps["palm"] == pytest.approx(0.0, abs=1e-12)


def test_objects_pose_and_defaults():
    s = scene(BASE.replace('position = [0.0, 0.06, 0.0]', 'position = [0.0, 0.06, 0.0]\nrpy = [0.0, 0.0, 1.5707963267948966]'))
    ball = s.objects[0]
    np.testing.assert_allclose(ball.pose[:3, 3], [0.0, 0.06, 0.0])
    np.testing.assert_allclose(ball.pose[:3, :3] @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    assert ball.center_of_mass == (0.0, 0.0, 0.0)
    np.testing.assert_allclose(ball.inertia_matrix, np.eye(3) * 0.4 * 0.1 * 0.02**2)
    assert s.motor.steps == 40 and s.contact.model == "rigid" and s.contact.stiffness is None


def test_mesh_object_relative_to_the_scene(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    trimesh.creation.box((0.02, 0.02, 0.02)).export(tmp_path / "block.stl")
    text = BASE.replace('shape = "sphere"\nradius = 0.02', 'shape = "mesh"\nfile = "block.stl"')
    s = loads_scene(text, tmp_path)
    assert volume(s.objects[0].shape) == pytest.approx(8e-6, rel=1e-6)
    with pytest.raises(DesignError) as err:
        loads_scene(text.replace("block.stl", "nothing.stl"), tmp_path)
    assert err.value.field == "objects[0].file"


def test_design_relative_to_the_scene(tmp_path):
    (tmp_path / "mine.toml").write_text(example_path("paper_pinch").read_text())
    path = tmp_path / "scene.toml"
    path.write_text(BASE.replace('design = "paper_power"', 'design = "mine.toml"'))
    assert load_scene(path).gripper.name == "paper-pinch"
    path.write_text(BASE.replace('design = "paper_power"', 'design = "missing.toml"'))
    with pytest.raises(DesignError) as err:
        load_scene(path)
    assert err.value.field == "design"


def test_unknown_scene():
    with pytest.raises(DesignError, match="built-in scenes"):
        load_scene("no_such_scene")


# ----------------------------------------------------------------------------- errors name their field


@pytest.mark.parametrize("old, new, field, reason", [
    ("radius = 0.02", "radius = -0.02", "objects[0].radius", "must be positive"),
    ("radius = 0.02", "radius = 0.02\nsize = [0.1, 0.1, 0.1]", "objects[0].size", "unknown key"),
    ("radius = 0.02", "", "objects[0].radius", "is required"),
    ('shape = "sphere"', 'shape = "cone"', "objects[0].shape", "unknown shape"),
    ('name = "ball"\n', "", "objects[0].name", "is required"),
    ('name = "ball"', 'name = "left"', "objects[0].name", "name of a finger"),
    ('name = "ball"', 'name = "palm"', "objects[0].name", "reserved"),
    ("mass = 0.1", "", "objects[0].mass", "required for a free object"),
    ("mass = 0.1", "mass = 0.0", "objects[0].mass", "must be positive"),
    ("fixed = false", "fixed = 1", "objects[0].fixed", "true or false"),
    ("position = [0.0, 0.06, 0.0]", "position = [0.0, 0.06]", "objects[0].position", "3 numbers"),
    ("mass = 0.1", "mass = 0.1\ninertia = [[1, 0, 0], [0, 1, 0], [0, 0, -1]]", "objects[0].inertia", "semi-definite"),
    ("mass = 0.1", "mass = 0.1\ninertia = [[1, 0, 0], [0, 1, 0], [0, 0, 3]]", "objects[0].inertia", "triangle"),
    ("mass = 0.1", "mass = 0.1\ninertia = [[1, 2, 0], [0, 1, 0], [0, 0, 1]]", "objects[0].inertia", "symmetric"),
    ("mass = 0.1", "mass = 0.1\ncenter_of_mass = [0, 0]", "objects[0].center_of_mass", "3 numbers"),
    ("mass = 0.1", "mass = 0.1\ncolour = 1", "objects[0].colour", "unknown key"),
    ("friction = 0.5", "friction = -0.5", "contact.friction", "must not be negative"),
    ("friction = 0.5", "", "contact.friction", "is required"),
    ("friction = 0.5", 'friction = 0.5\nmodel = "soft"', "contact.model", "unknown contact model"),
    ("friction = 0.5", 'friction = 0.5\nmodel = "compliant"', "contact.stiffness", "is required"),
    ("friction = 0.5", "friction = 0.5\nstiffness = 1e4", "contact.stiffness", "compliant model only"),
    ("friction = 0.5", "friction = 0.5\ndamping = 1", "contact.damping", "unknown key"),
    ('control = "tension"', 'control = "speed"', "motor.control", "unknown control"),
    ('control = "tension"\ntension_max = 10.0', 'control = "torque"\npulley_radius = 0.01', "motor.torque_max",
     "is required"),
    ('control = "tension"\ntension_max = 10.0', 'control = "torque"\ntorque_max = 2.5', "motor.pulley_radius",
     "is required"),
    ('control = "tension"\ntension_max = 10.0', 'control = "torque"\ntorque_max = -2.5\npulley_radius = 0.01',
     "motor.torque_max", "must be positive"),
    ('control = "tension"\ntension_max = 10.0', 'control = "torque"\ntorque_max = 2.5\npulley_radius = 0.01\n'
     "tension_max = 10.0", "motor.tension_max", "derived"),
    ('control = "tension"\ntension_max = 10.0', 'control = "torque"\ntorque_max = 3.0\npulley_radius = 0.01\n'
     "stall_torque = 2.5", "motor.torque_max", "stall torque"),
    ('control = "tension"\ntension_max = 10.0', 'control = "torque"\ntorque_max = 2.5\npulley_radius = 0.01\n'
     "outputs = 0", "motor.outputs", "whole number"),
    ('control = "tension"\ntension_max = 10.0', 'control = "torque"\ntorque_max = 2.5\npulley_radius = 0.01\n'
     "outputs = 1.5", "motor.outputs", "whole number"),
    ("tension_max = 10.0", "tension_max = 10.0\ntorque_max = 1.0", "motor.torque_max", "not used"),
    ("tension_max = 10.0", "", "motor.tension_max", "is required"),
    ("tension_max = 10.0", "tension_max = 10.0\ntravel_max = 0.01", "motor.travel_max", "not used"),
    ('control = "tension"', 'control = "position"', "motor.tension_max", "not used"),
    ("tension_max = 10.0", "tension_max = 10.0\nsteps = 0", "motor.steps", "whole number"),
    ("tension_max = 10.0", "tension_max = 10.0\nsteps = 2.5", "motor.steps", "whole number"),
    ("tension_max = 10.0", "tension_max = 300.0\npulley_radius = 0.01\nstall_torque = 2.5", "motor.tension_max",
     "stall tension"),
    ("tension_max = 10.0", "tension_max = 10.0\npulley_radius = -0.01", "motor.pulley_radius", "must be positive"),
    ('design = "paper_power"', 'design = "nowhere"', "design", "no design file"),
    ('design = "paper_power"\n', "", "design", "is required"),
    ('design = "paper_power"', 'design = "paper_power"\nobject = 1', "object", "unknown key"),
])
def test_errors_name_their_field(old, new, field, reason):
    assert old in BASE
    err = error_of(BASE.replace(old, new, 1))
    assert err.field == field, str(err)
    assert reason in err.reason, str(err)


def test_more_errors():
    err = error_of(BASE.replace("[contact]\nfriction = 0.5\n", ""))
    assert err.field == "contact" and "required" in err.reason
    err = error_of(BASE + '[[objects]]\nname = "ball"\nshape = "plane"\n')
    assert err.field == "objects[1].name" and "another object" in err.reason
    err = error_of(BASE + '[[objects]]\nname = "floor"\nshape = "plane"\nfixed = false\nmass = 1.0\n')
    assert err.field == "objects[1].fixed"
    err = error_of(BASE.replace('shape = "sphere"\nradius = 0.02', 'shape = "box"\nsize = [0.02, 0.0, 0.02]'))
    assert err.field == "objects[0].size[1]"
    err = error_of("design = \"paper_power\"\n[[objects]\n")
    assert "not valid TOML" in str(err)
    # an error in the design names the design file and its field
    with pytest.raises(DesignError) as e:
        loads_scene(BASE.replace('design = "paper_power"', 'design = "bad.toml"'), SCENES)
    assert e.value.field == "design"


def test_error_in_the_named_design(tmp_path):
    (tmp_path / "bad.toml").write_text(example_path("paper_power").read_text().replace("mass = 0.005", "mass = -1"))
    with pytest.raises(DesignError) as err:
        loads_scene(BASE.replace('design = "paper_power"', 'design = "bad.toml"'), tmp_path)
    assert err.value.field == "design" and "links.phalanx.mass" in err.value.reason


# ----------------------------------------------------------------------------- start overlaps


def test_object_inside_a_finger_is_refused_naming_both():
    # the ball's centre 4 mm from the left finger's first phalanx inner face (x = -0.037): 16 mm overlap
    err = error_of(BASE.replace("position = [0.0, 0.06, 0.0]", "position = [-0.033, 0.0225, 0.0]"))
    assert err.field == "objects[0]"
    assert err.reason.startswith('"ball" starts inside finger "left" link 0 (overlap ')
    overlap = float(err.reason.split("overlap ")[1].split(" mm")[0])
    assert overlap == pytest.approx(16.0, abs=0.01)
    assert str(err).startswith('objects[0]: "ball" starts inside finger "left" link 0')


def test_object_inside_a_soft_joint_the_palm_or_another_object():
    # a 4 mm ball between the right finger's links 0 and 1, 1 mm into the outer face of joint 1 (x = 0.049)
    small = BASE.replace("radius = 0.02", "radius = 0.004")
    err = error_of(small.replace("position = [0.0, 0.06, 0.0]", "position = [0.052, 0.04, 0.0]"))
    # (the joint's first of its two pieces: the bodies contact sees, softrigid.model.solids)
    assert err.reason == '"ball" starts inside finger "right" joint 1 piece 0 (overlap 1 mm)'
    err = error_of(BASE.replace("position = [0.0, 0.06, 0.0]", "position = [0.0, 0.015, 0.0]"))
    assert err.reason == '"ball" starts inside palm (overlap 5 mm)'
    err = error_of(BASE + '[[objects]]\nname = "ball2"\nshape = "sphere"\nradius = 0.01\nposition = [0.0, 0.07, 0.0]\n')
    assert err.field == "objects[1]" and 'inside object "ball"' in err.reason
    # touching is allowed; overlaps are reported only with the check on
    scene(BASE.replace("position = [0.0, 0.06, 0.0]", "position = [0.0, 0.02, 0.0]"))
    s = scene(BASE.replace("position = [0.0, 0.06, 0.0]", "position = [0.0, 0.015, 0.0]"), check_start=False)
    with pytest.raises(DesignError):
        check_clear(s)


def test_builtin_designs_overlap_the_paper_cylinder():
    """Why the scenes have their own designs: the 85 mm cylinder does not fit 90 mm apart fingers."""
    text = BASE.replace('shape = "sphere"\nradius = 0.02', 'shape = "cylinder"\nradius = 0.0425\nlength = 0.1')
    err = error_of(text.replace("position = [0.0, 0.06, 0.0]", "position = [0.0, 0.0425, 0.0]"))
    assert "starts inside finger" in err.reason


def test_rest_bodies_compose_along_the_finger():
    g = load_design("paper_power")
    bodies = {b.label: b for b in rest_bodies(g)}
    assert len(bodies) == 1 + 2 * 9  # the palm; per finger 3 links and 3 joints of 2 pieces
    # right finger: base at x = 0.045, local x = palm +y; joint 10 mm (2 pieces of 5), link 25 mm
    for m in range(3):
        y0 = 0.035 * m
        for k in range(2):
            np.testing.assert_allclose(bodies[f'finger "right" joint {m} piece {k}'].pose[:3, 3],
                                       [0.045, y0 + 0.0025 + 0.005 * k, 0.0], atol=1e-15)
        np.testing.assert_allclose(bodies[f'finger "right" link {m}'].pose[:3, 3], [0.045, y0 + 0.0225, 0.0], atol=1e-15)
    assert bodies['finger "left" link 2'].shape == Box((0.025, 0.016, 0.015))
    size = bodies['finger "left" joint 2 piece 1'].shape.size
    np.testing.assert_allclose(size, (0.005, 0.008, 0.015), rtol=0, atol=1e-17)
    np.testing.assert_allclose(bodies['finger "left" link 2'].pose[:3, 0], [0.0, 1.0, 0.0], atol=1e-15)


def test_rest_bodies_match_the_kinematics_at_rest():
    """Against softrigid.mechanics at q = rest_q, for a joint with a rest curvature."""
    from softrigid.mechanics import kinematics
    from softrigid.mechanics.chain import Chain

    text = example_path("paper_power").read_text().replace(
        'pieces = 2\n\n[joints.medium]', 'pieces = 2\nrest_strain = [0, 0, 20, 1, 0, 0]\n\n[joints.medium]')
    g = loads_design(text)
    finger = g.fingers[1]
    chain = Chain.from_finger(finger)
    state = kinematics.forward(chain, chain.rest_q)
    bodies = [b for b in rest_bodies(g) if b.finger == "right"]
    links = [b for b in bodies if b.kind == "link"]
    for m, frame in enumerate(chain.link_frames):
        expected = state.pose(frame)
        np.testing.assert_allclose(links[m].pose[:3, :3], expected[:3, :3], atol=1e-12)
        np.testing.assert_allclose(links[m].pose[:3, 3], expected[:3, 3] + expected[:3, 0] * 0.0125, atol=1e-12)
    pieces = [b for b in bodies if b.kind == "joint" and b.module == 0]
    # the joint's two rod pieces (its pieces = 2), each along its chord on its mid-section frame
    assert len(pieces) == 2
    for k, (b, e) in enumerate(zip(pieces, chain.joint_elements(0))):
        middle = state.section(int(e), 0.5 * chain.lengths[e])[0][0]
        np.testing.assert_allclose(b.pose[:3, :3], middle[:3, :3], atol=1e-12)
        ends = state.element_bases[e, :3, 3], state.element_tips[e, :3, 3]
        np.testing.assert_allclose(b.pose[:3, 3], 0.5 * (ends[0] + ends[1]), atol=1e-12)
        assert b.shape.size[0] == pytest.approx(np.linalg.norm(ends[1] - ends[0]), rel=1e-12)


# ----------------------------------------------------------------------------- palm


def test_palm_in_design_files():
    g = load_design("paper_power")
    assert g.palm == Palm(Box((0.13, 0.01, 0.04)), (0.0, -0.005, 0.0), (0.0, 0.0, 0.0))
    np.testing.assert_allclose(g.palm.pose[:3, 3], [0.0, -0.005, 0.0])
    assert load_design("paper_pinch").palm == g.palm
    assert loads_design(dump_design(g)).palm == g.palm
    # every finger base sits on the palm's top face, inside its outline
    top = g.palm.position[1] + g.palm.shape.size[1] / 2
    for f in g.fingers:
        assert f.base_position[1] == pytest.approx(top, abs=1e-15)
        assert abs(f.base_position[0]) < g.palm.shape.size[0] / 2
    base = example_path("paper_power").read_text()
    no_palm = base[: base.index("# The palm")]
    assert loads_design(no_palm).palm is None
    for shape in ('shape = "sphere"\nradius = 0.05', 'shape = "plane"', 'shape = "cylinder"\nradius = 0.05\nlength = 0.02'):
        g2 = loads_design(no_palm + "[palm]\n" + shape + "\n")
        assert g2.palm.position == (0.0, 0.0, 0.0) and loads_design(dump_design(g2)).palm == g2.palm


@pytest.mark.parametrize("palm, field", [
    ('shape = "box"\nsize = [0.13, -0.01, 0.04]', "palm.size[1]"),
    ('shape = "box"\nsize = [0.13, 0.01, 0.04]\nradius = 1', "palm.radius"),
    ('shape = "box"', "palm.size"),
    ('shape = "mesh"\nfile = "x.stl"', "palm.shape"),
    ('size = [0.13, 0.01, 0.04]', "palm.shape"),
    ('shape = "box"\nsize = [0.13, 0.01, 0.04]\nposition = [0, 0]', "palm.position"),
    ('shape = "box"\nsize = [0.13, 0.01, 0.04]\nrpy = [0, 0, 90]', "palm.rpy[2]"),
])
def test_palm_errors_name_their_field(palm, field):
    base = example_path("paper_power").read_text()
    with pytest.raises(DesignError) as err:
        loads_design(base[: base.index("# The palm")] + "[palm]\n" + palm + "\n")
    assert err.value.field == field, str(err.value)


# ----------------------------------------------------------------------------- dataclasses


def test_dataclasses_validate_directly():
    g = load_design("paper_power")
    ball = SceneObject("ball", Sphere(0.01), (0, 0.1, 0), fixed=False, mass=0.05)
    s = Scene(g, (ball,), ContactSettings(0.3), Motor("position", travel_max=0.01))
    assert s.motor.travel_max == 0.01 and s.object("ball") is ball
    with pytest.raises(DesignError) as err:
        SceneObject("ball", "sphere")
    assert err.value.field == "shape"
    with pytest.raises(DesignError) as err:
        Palm(Box((1, 1, 1)), rpy=(0, 0, 7))
    assert err.value.field == "rpy[2]"
    with pytest.raises(DesignError) as err:
        Scene(g, (ball, ball), ContactSettings(0.3), Motor("tension", 5.0))
    assert err.value.field == "objects[1].name"
    fixed = SceneObject("floor", Plane(), (0, -0.01, 0), (math.pi / 2, 0, 0))
    assert fixed.mass == 0.0 and fixed.fixed
    with pytest.raises(DesignError):
        s.object("nothing")


# ----------------------------------------------------------------------------- the drive at full torque


def test_torque_control_gives_the_tendon_tension():
    """MX-28T: 2.5 N m stall; r = 10 mm; two fingers, so two outputs: 2.5 / (2 * 0.01) = 125 N a tendon."""
    text = BASE.replace('control = "tension"\ntension_max = 10.0',
                        'control = "torque"\ntorque_max = 2.5\npulley_radius = 0.01\nstall_torque = 2.5')
    s = scene(text)
    m = s.motor
    assert m.control == "torque" and m.outputs == len(s.gripper.fingers) == 2  # the default: one per finger
    assert m.tension_max == pytest.approx(125.0, rel=1e-15) and m.tension_controlled
    assert m.tension_for(2.5) == pytest.approx(125.0) and m.torque_for(125.0) == pytest.approx(2.5)
    for torque in (0.0, 0.3, 1.7):  # the two conversions are inverse
        assert m.torque_for(m.tension_for(torque)) == pytest.approx(torque, abs=1e-15)
    three = scene(text.replace("stall_torque = 2.5", "outputs = 3"))
    assert three.motor.outputs == 3 and three.motor.tension_max == pytest.approx(2.5 / 0.03)


def test_motor_without_a_scene():
    m = Motor("torque", torque_max=2.5, pulley_radius=0.01)
    assert m.outputs is None and m.tension_max is None  # until a Scene sets the outputs
    with pytest.raises(DesignError) as err:
        m.tension_for(1.0)
    assert err.value.field == "outputs"
    m = Motor("torque", torque_max=1.0, pulley_radius=0.02, outputs=1)
    assert m.tension_max == pytest.approx(50.0)
    # a resolved motor round-trips through dataclasses.replace (its derived tension_max is accepted)
    import dataclasses
    assert dataclasses.replace(m, steps=10).tension_max == pytest.approx(50.0)
    assert Motor("tension", 10.0).tension_controlled and not Motor("position", travel_max=0.01).tension_controlled
    with pytest.raises(DesignError) as err:
        Motor("tension", 10.0).torque_for(10.0)
    assert err.value.field == "pulley_radius"


def test_rotation_from_rpy_is_scipys_zyx_euler_rotation():
    """``rotation_from_rpy`` written out (scipy's rotations cost a third of a second to import at
    every command's start) against scipy's intrinsic ZYX Euler angles (yaw, pitch, roll), at
    random angles past +-pi: round-off (1e-15)."""
    from scipy.spatial.transform import Rotation

    from softrigid.model import rotation_from_rpy

    rng = np.random.default_rng(1)
    for _ in range(200):
        rpy = rng.uniform(-4.0, 4.0, 3)
        want = Rotation.from_euler("ZYX", rpy[::-1]).as_matrix()
        assert np.abs(rotation_from_rpy(rpy) - want).max() < 1e-15

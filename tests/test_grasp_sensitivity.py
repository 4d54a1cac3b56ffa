"""Exact sensitivities of a grasp and of its holding force (design.grasp_sensitivity: the
derivatives carried along the contact solver's path) against central finite differences of
whole runs on the built-in power scene, and the command lines' JSON.

The reference: central differences of whole closings (``close_on``) and pulls (``resist``)
at a relative step H = 1e-3 of the field (the derivatives carried use forward differences
of the residual at 1e-4 of the field: measured within 3e-5 of the central ones on the
benchmark's ten fields). Their truncation is about H^2 relative for an
output whose scale of variation is the field's size (1e-6); the contact solver's tolerance
(a residual of about 1e-10 of the loads) over 2 H adds about 1e-7. Measured agreement: 2e-5
(normal force and fingertips to the friction and to a modulus), 1.5e-5 (the largest pull
force to the friction). The tests assert 1e-3, ten times below the 1 % asked.
"""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from softrigid.analysis.grasping import close_on, resist
from softrigid.app.cli import main
from softrigid.app.scene_fields import scene_fields
from softrigid.design.grasp_sensitivity import grasp_sensitivities, resist_sensitivities
from softrigid.errors import DesignError

H = 1e-3
SCENE = "paper_power_cylinder"
FIELDS = ["scene.contact.friction", "materials.tpu_302.youngs_modulus"]


def _outputs(grasp, name="cylinder"):
    s = grasp.steps[-1]
    assert s.converged
    force = sum(c.normal_force for c in s.contacts if c.finger and c.object == name)
    return force, np.asarray(s.tip_positions)


@pytest.fixture(scope="module")
def power():
    fields = scene_fields(SCENE, FIELDS)
    return fields, grasp_sensitivities(fields, FIELDS)


@pytest.mark.parametrize("name", FIELDS)
def test_grasp_sensitivities_match_differences_of_whole_closings(power, name):
    fields, (grasp, _, sens) = power
    s = next(s for s in sens if s.field == name)
    assert s.d_normal_force is not None, s.reason
    v = fields.values[name]
    (fp, tp), (fm, tm) = [_outputs(close_on(fields.scene({name: v + k * H * v}))[1]) for k in (1, -1)]
    fd_force, fd_tips = (fp - fm) / (2 * H * v), (tp - tm) / (2 * H * v)
    assert s.normal_force["cylinder"] == pytest.approx(_outputs(grasp)[0], rel=1e-9)
    assert s.d_normal_force["cylinder"] == pytest.approx(fd_force, rel=1e-3)
    tips = np.array([s.d_tip_position[f] for f in grasp.finger_names])
    assert np.max(np.abs(tips - fd_tips)) <= 1e-3 * np.max(np.abs(fd_tips))


PINCH = ["fingers[*].tendon_offset", "links.phalanx.length", "scene.objects[0].position[0]"]


@pytest.fixture(scope="module")
def pinch():
    fields = scene_fields("paper_pinch_cube", PINCH)
    return fields, grasp_sensitivities(fields, PINCH)


@pytest.mark.parametrize("name", PINCH)
def test_pinch_sensitivities_match_differences_of_whole_closings(pinch, name):
    """The cube pinched between the fingertips (line contacts on its faces, all sliding): the
    routing, a length and the cube's sideways position (a field at 0: a step of 1e-4 m)."""
    fields, (grasp, _, sens) = pinch
    s = next(s for s in sens if s.field == name)
    assert s.d_normal_force is not None, s.reason
    v = fields.values[name]
    h = H * v if v else 1e-4
    (fp, tp), (fm, tm) = [_outputs(close_on(fields.scene({name: v + k * h}))[1], "cube") for k in (1, -1)]
    fd_force, fd_tips = (fp - fm) / (2 * h), (tp - tm) / (2 * h)
    tips = np.array([s.d_tip_position[f] for f in grasp.finger_names])
    assert np.max(np.abs(tips - fd_tips)) <= 1e-3 * np.max(np.abs(fd_tips))
    if abs(fd_force) > 1e-6:
        assert s.d_normal_force["cube"] == pytest.approx(fd_force, rel=1e-3)
    else:
        # the cube's sideways position leaves the symmetric grip unchanged (1e-15 by whole
        # closings); the carried derivative gives 2e-9 N/m (the same at steps of 1e-4 and
        # 1e-6 m of the residual's forward difference), 1e-11 of the 1e2..1e3 N/m of the
        # fields that matter: zero below the 1e-6 N/m this test takes as zero above
        assert abs(s.d_normal_force["cube"]) < 1e-6


@pytest.mark.parametrize("name", FIELDS)
def test_resist_sensitivity_of_the_largest_force_matches_differences_of_whole_pulls(name):
    """Through the closing, the release (its ramped reaction) and the pull to its largest force
    (measured: 1.5e-5 for the friction, 1.5e-4 for the modulus)."""
    fields = scene_fields(SCENE, [name])
    result, (s,) = resist_sensitivities(fields, [name], [1.0, 0.0, 0.0])
    assert s.d_max_force is not None, s.reason
    v = fields.values[name]
    plus, minus = [resist(fields.scene({name: v + k * H * v}), [1.0, 0.0, 0.0]) for k in (1, -1)]
    assert plus.peak_displacement == minus.peak_displacement == result.peak_displacement  # the same sample
    assert s.d_max_force == pytest.approx((plus.max_force - minus.max_force) / (2 * H * v), rel=1e-3)
    assert s.max_force == result.max_force > 0


def test_grasp_command_gives_the_sensitivity_records():
    out = CliRunner().invoke(main, ["grasp", SCENE, "--sensitivity", "scene.contact.friction", "--json"])
    assert out.exit_code == 0, out.output
    (record,) = json.loads(out.stdout)["sensitivity"]
    assert record["field"] == "scene.contact.friction" and record["value"] == 0.5 and record["differentiable"]
    assert set(record["d_normal_force"]) == {"cylinder"}
    assert set(record["d_tip_position"]) == {"left", "right"}
    assert all(len(v) == 3 for v in record["d_tip_position"].values())


def test_a_field_the_scene_does_not_have_is_named():
    with pytest.raises(DesignError, match=r"scene.contact.frixion"):
        scene_fields(SCENE, ["scene.contact.frixion"])
    with pytest.raises(DesignError, match=r"materials.tpu_999"):
        scene_fields(SCENE, ["materials.tpu_999.youngs_modulus"])
    # a motor field the scene's control does not have: the fields it has are named
    with pytest.raises(DesignError, match=r"scene.motor.torque_max: .*control = 'tension'\) has tension_max"):
        scene_fields(SCENE, ["scene.motor.torque_max"])


def test_a_designed_gripper_holds_the_asked_force_in_its_scene(tmp_path):
    """The hold target (paper_power_hold: 9 N sideways on the power scene's cylinder, 8.03 N
    as designed in the paper) designed, then checked by an independent run: designed.toml as
    the scene's gripper, pulled by ``resist``."""
    out = CliRunner().invoke(main, ["design", "paper_power_hold", "--out", str(tmp_path), "--json"])
    assert out.exit_code == 0, out.output
    record = json.loads(out.output.strip().splitlines()[-1])
    (target,) = record["targets"]
    assert target["type"] == "hold" and target["achieved"] >= 9.0
    from softrigid.io.scene import resolve_scene_path

    text = resolve_scene_path(SCENE).read_text()
    lines = [f'design = "{tmp_path / "designed.toml"}"' if line.startswith("design =") else line
             for line in text.splitlines()]
    (tmp_path / "scene.toml").write_text("\n".join(lines))
    pulled = CliRunner().invoke(main, ["resist", str(tmp_path / "scene.toml"), "--direction", "1", "0", "0", "--json"])
    assert pulled.exit_code == 0, pulled.output
    held = json.loads(pulled.stdout)["max_force"]
    assert held >= 9.0
    assert held == pytest.approx(target["achieved"], rel=1e-9)  # designed.toml reproduces the design


def test_bad_hold_targets_are_named():
    from softrigid.io.targets import parse_targets

    table = {"type": "hold", "scene": "paper_power_cylinder", "direction": [1.0, 0.0, 0.0], "force": 9.0}
    problem = parse_targets({"design": "paper_power", "targets": [table]})
    assert problem.targets[0].force == 9.0 and problem.targets[0].scene.objects[0].name == "cylinder"
    both = parse_targets({"design": "paper_power", "targets": [{**table, "scene": [SCENE, "ycb_tuna_can"]}]})
    assert [s.name for s in both.targets[0].scenes] == ["paper-power-cylinder", "ycb-tuna-can"]  # the worst counts
    for change, where in (({"force": -1.0}, r"targets\[0\]\.force"), ({"direction": [0.0, 0.0, 0.0]},
                          r"targets\[0\]\.direction"), ({"scene": "no_such_scene"}, r"targets\[0\]\.scene"),
                          ({"object": "cube"}, r"targets\[0\]\.object")):
        with pytest.raises(DesignError, match=where):
            parse_targets({"design": "paper_power", "targets": [{**table, **change}]})


def _torque_scene(tmp_path):
    """The power scene driven by torque: 0.24 N*m on a 10 mm pulley through the two-output
    differential, 12 N a tendon (the tension-controlled scene's largest)."""
    from softrigid.io.scene import resolve_scene_path

    path = resolve_scene_path(SCENE)
    text = path.read_text()
    head = text.rsplit("[motor]", 1)[0]  # (the last: the comments name it too)
    head = head.replace('design = "designs/', f'design = "{path.parent}/designs/')
    motor = ('[motor]\ncontrol = "torque"\ntorque_max = 0.24\npulley_radius = 0.01\nstall_torque = 2.5\n'
             'steps = 40\n')
    (tmp_path / "torque.toml").write_text(head + motor)
    return str(tmp_path / "torque.toml")


MOTOR = ["scene.motor.torque_max", "scene.motor.pulley_radius"]


def test_motor_fields_match_differences_of_whole_closings(tmp_path):
    """The motor's torque and pulley radius set every tendon's tension (torque / (outputs *
    radius)), which the closing steps to: their derivatives carried as the tensions'."""
    scene = _torque_scene(tmp_path)
    fields = scene_fields(scene, MOTOR)
    _, _, sens = grasp_sensitivities(fields, MOTOR)
    for s in sens:
        assert s.d_normal_force is not None, s.reason
        v = fields.values[s.field]
        fp, fm = [_outputs(close_on(fields.scene({s.field: v + k * H * v}))[1])[0] for k in (1, -1)]
        assert s.d_normal_force["cylinder"] == pytest.approx((fp - fm) / (2 * H * v), rel=1e-3)
    torque, radius = sens
    # d/dr = -(torque / r) d/dtorque: the tension is all they change
    assert radius.d_normal_force["cylinder"] == pytest.approx(
        -torque.value / radius.value * torque.d_normal_force["cylinder"], rel=1e-4)


def test_the_motor_tension_given_to_the_closing_leaves_the_motor_field_out():
    """``grasp --tension-max``: the closing steps to the given tension, so the motor's own
    largest tension changes nothing (exactly 0), where the scene's closing follows it."""
    name = "scene.motor.tension_max"
    fields = scene_fields(SCENE, [name])
    _, _, (given,) = grasp_sensitivities(fields, [name], closing={"tension_max": 12.0})
    assert given.d_normal_force == {"cylinder": 0.0} and not np.any(given.d_tip_position["left"])
    result, (own,) = resist_sensitivities(fields, [name], [1.0, 0.0, 0.0])
    v = fields.values[name]
    plus, minus = [resist(fields.scene({name: v + k * H * v}), [1.0, 0.0, 0.0]) for k in (1, -1)]
    assert plus.peak_displacement == minus.peak_displacement == result.peak_displacement
    assert own.d_max_force == pytest.approx((plus.max_force - minus.max_force) / (2 * H * v), rel=1e-3)

"""Printable catalogue, synthesis from behavioural targets, design files written back."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from softrigid.mechanics.chain import Chain
from softrigid.app.cli import main
from softrigid.design import SAMPLE_CATALOGUE, Catalogue, residuals, synthesize
from softrigid.design.synthesis import analytic_guess
from softrigid.mechanics.kinematics import closing_angles
from softrigid.errors import DesignError
from softrigid.examples import target_path
from softrigid.io.design import dump_design, load_design, loads_design
from softrigid.io.targets import load_targets, parse_targets
from softrigid.mechanics import statics

PAPER_THREE = Catalogue(SAMPLE_CATALOGUE.setting, SAMPLE_CATALOGUE.youngs_modulus, printable=[20, 40, 100],
                        name="the paper's three printable moduli")


def test_sample_catalogue_holds_the_papers_moduli_and_never_extrapolates():
    assert np.allclose(SAMPLE_CATALOGUE.modulus([20, 40, 100]), [1.75e6, 3.02e6, 6.22e6], rtol=1e-12)
    assert np.allclose(SAMPLE_CATALOGUE.setting_for([1.75e6, 3.02e6, 6.22e6]), [20, 40, 100], rtol=1e-12)
    grid = np.linspace(10, 100, 500)
    assert np.all(np.diff(SAMPLE_CATALOGUE.modulus(grid)) > 0)  # PCHIP keeps it monotone
    assert "SAMPLE" in SAMPLE_CATALOGUE.note
    with pytest.raises(DesignError, match="outside the printable range"):
        SAMPLE_CATALOGUE.setting_for(8e6)
    with pytest.raises(DesignError, match="no extrapolation"):
        SAMPLE_CATALOGUE.modulus(120)
    with pytest.raises(DesignError, match="strictly monotone"):
        Catalogue(np.array([10.0, 20, 30]), np.array([1e6, 3e6, 2e6]))


def test_analytic_route_inverts_the_lumped_model():
    # posture target: the lumped planar model gives k_i = T r_i / theta_i exactly
    problem = parse_targets({"design": "paper_power", "targets": [
        {"type": "posture", "tension": 8.0, "angles": [0.2, 0.4, 0.4]}]})
    e = analytic_guess(problem, (1e5, 1e8))
    joint = problem.chain.finger.modules[0].joint
    k = e * joint.section.second_moment_z / joint.length
    assert np.allclose(k * np.array([0.2, 0.4, 0.4]), 8.0 * 0.006, rtol=1e-12)


def test_the_papers_power_moduli_come_out_of_their_fingertip_path():
    result = synthesize(load_targets(target_path("paper_power_target")), PAPER_THREE)
    assert np.allclose(result.discrete, [6.22e6, 3.02e6, 3.02e6])
    # the path was made by this design and rounded to 10 um in the file: 9 residuals of at most
    # 5e-6 m over the 1.05 mm length scale cost at most 9/2 (5e-6/1.05e-3)^2 = 1e-4
    assert result.discrete_cost < 1e-4
    # the rounded points leave a shallow valley: the continuous optimum lands within 2%
    assert np.allclose(result.continuous, [6.22e6, 3.02e6, 3.02e6], rtol=2e-2)
    assert result.method.startswith("exhaustive") and not result.interrupted


def test_the_papers_pinch_moduli_come_out_of_the_pinch_behaviour():
    result = synthesize(load_targets(target_path("paper_pinch_target")), PAPER_THREE)
    assert np.allclose(result.discrete, [1.75e6, 6.22e6, 6.22e6])
    assert np.allclose(result.infill(), [20, 100, 100])


def test_posture_target_is_met_by_the_continuous_optimum():
    problem = parse_targets({"design": "paper_power", "targets": [
        {"type": "posture", "tension": 8.0, "angles": [0.25, 0.45, 0.4]}]})
    result = synthesize(problem, SAMPLE_CATALOGUE)
    eq = statics.solve(problem.chain, 8.0, problem.gravity, joint_values=result.continuous)
    assert np.allclose(closing_angles(problem.chain, eq.q), [0.25, 0.45, 0.4], atol=1e-4)


def test_bad_targets_are_named():
    with pytest.raises(DesignError, match=r"targets\[0\]\.type"):
        parse_targets({"design": "paper_power", "targets": [{"type": "grasp everything"}]})
    with pytest.raises(DesignError, match=r"targets\[0\]\.angles"):
        parse_targets({"design": "paper_power", "targets": [{"type": "posture", "tension": 1.0, "angles": [0.1]}]})
    with pytest.raises(DesignError, match=r"targets\[0\]\.points"):
        parse_targets({"design": "paper_power", "targets": [
            {"type": "fingertip_path", "tensions": [1.0, 2.0], "points": [[0, 0.1, 0]]}]})


def test_design_files_round_trip():
    gripper = load_design("paper_pinch")
    again = loads_design(dump_design(gripper))
    for a, b in zip(gripper.fingers, again.fingers):
        ca, cb = Chain.from_finger(a), Chain.from_finger(b)
        assert np.array_equal(ca.stiffness, cb.stiffness) and np.array_equal(ca.base, cb.base)
        qa = statics.solve(ca, 5.0, gripper.gravity).q
        qb = statics.solve(cb, 5.0, again.gravity).q
        assert np.array_equal(qa, qb)


def test_design_and_export_commands(tmp_path):
    cat = tmp_path / "cat.toml"
    cat.write_text("setting = [20.0, 40.0, 100.0]\nyoungs_modulus = [1.75e6, 3.02e6, 6.22e6]\n")
    res = CliRunner().invoke(main, ["design", "paper_power_target", "--catalogue", str(cat), "--out", str(tmp_path),
                                    "--json"])
    assert res.exit_code == 0, res.output
    record = json.loads(res.stdout)
    assert np.allclose(record["moduli_MPa"], [6.22, 3.02, 3.02]) and np.allclose(record["fill_density"], [100, 40, 40])
    designed = tmp_path / "designed.toml"
    assert designed.exists() and (tmp_path / "print_settings.csv").read_text().count("\n") == 7
    res = CliRunner().invoke(main, ["export", str(designed), "--mjcf", "--out", str(tmp_path / "sim")])
    assert res.exit_code == 0, res.output
    res = CliRunner().invoke(main, ["export", str(designed), "--out", str(tmp_path)])
    assert res.exit_code != 0 and "choose one of" in res.output


def test_analytic_sensitivities_match_finite_differences():
    from softrigid.design.targets import residual_jacobian, residuals

    problem = parse_targets({"design": "paper_power", "targets": [
        {"type": "fingertip_path", "tensions": [3.0, 6.0], "points": [[-0.03, 0.1, 0.0], [-0.01, 0.09, 0.0]]},
        {"type": "posture", "tension": 5.0, "angles": [0.1, 0.2, 0.2], "weight": 2.0}]})
    x = np.log([5e6, 2.5e6, 3.5e6])
    analytic = residual_jacobian(problem, np.exp(x))
    h = 1e-5
    fd = np.stack([(residuals(problem, np.exp(x + h * e)[None])[0][0] - residuals(problem, np.exp(x - h * e)[None])[0][0])
                   / (2 * h) for e in np.eye(3)], axis=1)
    # central differences of solves converged to 1e-10: error ~1e-10/h + h^2
    assert np.allclose(analytic, fd, atol=1e-4 * np.abs(fd).max())


def test_stiffness_target_vanishes_at_the_designs_own_stiffness():
    from softrigid.design.targets import residuals
    from softrigid.analysis.ellipsoids import fingertip_ellipsoids

    gripper = load_design("paper_power")
    chain = Chain.from_finger(gripper.fingers[0])
    moduli = np.array([[5e6, 2.5e6, 3.5e6], [2e6, 4e6, 6e6]])
    batch = statics.solve(chain, 8.0, gripper.gravity, joint_values=moduli)
    for b in range(2):
        # a member of a batched result is the single solve of that design
        single = statics.solve(chain, 8.0, gripper.gravity, joint_values=moduli[b])
        assert np.allclose(batch.member(b).q, single.q, atol=1e-8)
    own = fingertip_ellipsoids(statics.solve(chain, 8.0, gripper.gravity, joint_values=moduli[0]),
                               "tension-held").stiffness_linear.semi_axes
    problem = parse_targets({"design": "paper_power", "targets": [
        {"type": "stiffness", "tension": 8.0, "principal": own.tolist()}]})
    r, achieved = residuals(problem, moduli)
    assert np.allclose(r[0], 0.0, atol=1e-6)  # log ratios of equal stiffnesses
    assert np.all(np.abs(r[1]) > 1e-2)  # another design has another stiffness
    assert np.allclose(achieved[0][0], own, rtol=1e-6)


PIN_FINGER = """
name = "pins"
gravity = [0.0, -9.81, 0.0]
[joints.pin]
type = "revolute"
stiffness = 0.05
[links.phalanx]
length = 0.03
mass = 0.005
[[fingers]]
name = "left"
base_position = [-0.045, 0.0, 0.0]
base_rpy = [3.141592653589793, 0.0, 1.5707963267948966]
modules = [{ joint = "pin", link = "phalanx" }, { joint = "pin", link = "phalanx" }, { joint = "pin", link = "phalanx" }]
tendon_offset = 0.006
"""


def test_design_of_a_finger_with_revolute_joints(tmp_path):
    # a new user's first try: `softrigid design` on pins with springs used to fail in the analytic
    # guess (AttributeError: 'RevoluteJoint' object has no attribute 'section')
    from softrigid.design import designed_gripper, joint_bounds
    from softrigid.design.synthesis import SPRING_RATE_RANGE

    (tmp_path / "pins.toml").write_text(PIN_FINGER)
    target = tmp_path / "target.toml"
    target.write_text('design = "pins.toml"\n[[targets]]\ntype = "posture"\ntension = 2.0\nangles = [0.2, 0.4, 0.4]\n')
    problem = load_targets(target)
    lo, hi = joint_bounds(problem, SAMPLE_CATALOGUE)
    np.testing.assert_allclose([lo, hi], [[0.05 / SPRING_RATE_RANGE] * 3, [0.05 * SPRING_RATE_RANGE] * 3])
    # the lumped model k_i theta_i = T r_i gives the spring rates themselves
    np.testing.assert_allclose(analytic_guess(problem, (lo, hi)), 2.0 * 0.006 / np.array([0.2, 0.4, 0.4]), rtol=1e-12)
    result = synthesize(problem, SAMPLE_CATALOGUE)
    # no catalogue holds spring rates: they stay continuous, and meet the posture under gravity
    np.testing.assert_array_equal(result.discrete, result.continuous)
    eq = statics.solve(problem.chain, 2.0, problem.gravity, joint_values=result.discrete)
    assert np.allclose(closing_angles(problem.chain, eq.q), [0.2, 0.4, 0.4], atol=1e-6)
    assert np.all(np.isnan(result.infill()))
    gripper, rows = designed_gripper(result)
    assert rows == []  # nothing to print
    assert [m.joint.stiffness for m in gripper.fingers[0].modules] == pytest.approx(result.discrete.tolist())
    res = CliRunner().invoke(main, ["design", str(target), "--json", "--out", str(tmp_path / "out")])
    assert res.exit_code == 0, res.output
    record = json.loads(res.stdout)
    assert record["joint_units"] == ["N*m/rad"] * 3 and record["moduli_MPa"] == [None] * 3
    assert np.allclose(record["joint_values"], result.discrete, rtol=1e-6)
    again = load_design(tmp_path / "out" / "designed.toml")
    assert [m.joint.stiffness for m in again.fingers[0].modules] == pytest.approx(result.discrete.tolist(), rel=1e-6)


def test_every_target_kind_is_a_registered_class():
    from softrigid.design import TARGETS, Target
    from softrigid.design.targets import SENSITIVE_TARGETS, TARGET_TYPES

    assert TARGET_TYPES == ("fingertip_path", "fingertip_position", "posture", "pinch", "power", "stiffness", "hold")
    assert SENSITIVE_TARGETS == ("fingertip_path", "fingertip_position", "posture", "hold")
    assert all(issubclass(cls, Target) and cls.kind == kind for kind, cls in TARGETS.items())
    tables = {
        "fingertip_path": {"tensions": [3.0, 6.0], "points": [[-0.03, 0.1, 0.0], [-0.01, 0.09, 0.0]]},
        "fingertip_position": {"tension": 5.0, "point": [-0.02, 0.1, 0.0]},
        "posture": {"tension": 5.0, "angles": [0.1, 0.2, 0.2]},
        "pinch": {"height": 0.1},
        "power": {"tension": 8.0, "radius": 0.04},
        "stiffness": {"tension": 8.0, "principal": [30.0, 5000.0, 30.0]},
    }
    # (the hold target's residual is a closing and a pull: tests/test_grasp_sensitivity.py)
    assert set(tables) == set(TARGETS) - {"hold"}
    problem = parse_targets({"design": "paper_power", "targets": [
        {"type": kind, "weight": 0.5 + i, **t} for i, (kind, t) in enumerate(tables.items())]})
    assert [type(t) for t in problem.targets] == [TARGETS[k] for k in tables]
    assert [t.weight for t in problem.targets] == [0.5 + i for i in range(len(tables))]
    assert all(isinstance(t.describe(), str) and t.describe() for t in problem.targets)
    assert problem.targets[-1].principal.tolist() == [5000.0, 30.0, 30.0]  # sorted, largest first
    r, achieved = residuals(problem, np.array([[6.22e6, 3.02e6, 3.02e6], [3e6, 3e6, 3e6]]))
    # 2 x 3 path, 3 position, 3 posture, 2 pinch, 4 + 1 power, 3 stiffness residuals per design
    assert r.shape == (2, 6 + 3 + 3 + 2 + 5 + 3) and np.all(np.isfinite(r))
    assert set(achieved) == set(range(len(tables)))

"""Closing on objects through the differential, and the loads a grasp holds (softrigid.analysis.grasping)."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from softrigid.analysis.grasping import close_on, resist
from softrigid.app.cli import main
from softrigid.examples import scene_path
from softrigid.io.scene import load_scene, loads_scene


def off_centre_scene(dx: float, control: str = "tension") -> object:
    """The built-in power cylinder scene, its cylinder moved ``dx`` toward the left finger and held."""
    text = scene_path("paper_power_cylinder").read_text()
    text = text.replace("position = [0.0, 0.0425, 0.0]", f"position = [{dx}, 0.0425, 0.0]")
    text = text.replace('design = "designs/paper_power_wide.toml"',
                        f'design = "{scene_path("paper_power_cylinder").parent / "designs" / "paper_power_wide.toml"}"')
    if control == "position":
        text = text.replace('control = "tension"', 'control = "position"').replace("tension_max = 12.0", "travel_max = 0.012")
    return loads_scene(text)


def test_grasp_json_follows_the_contract():
    res = CliRunner().invoke(main, ["grasp", "paper_power_cylinder", "--tension-max", "8", "--steps", "8", "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    step = data["steps"][-1]
    assert set(step) >= {"tension", "converged", "fingers", "contacts", "objects"}
    assert set(step["fingers"][0]) == {"name", "tension", "tendon_travel", "q", "tip_position", "links"}
    assert step["contacts"], "the fingers reach the cylinder by 8 N"
    assert set(step["contacts"][0]) == {"finger", "body", "object", "point", "normal", "gap", "normal_force",
                                        "friction_force", "state"}
    assert set(step["objects"][0]) == {"name", "position", "rotation"}
    for c in step["contacts"]:
        assert c["gap"] > -1e-6 and c["normal_force"] > 0 and c["friction_force"] <= 0.5 * c["normal_force"] * (1 + 1e-9)
        assert c["body"].split(":")[0] in ("link", "joint") and c["object"] == "cylinder"


def test_grasp_release_lets_the_cylinder_go_onto_the_palm():
    """``grasp --release``: the cylinder, free once both fingers touch it, rests on the palm
    (a contact of the object on the palm, carrying its weight and the fingers' push down);
    held (the default), no such contact (two fixed solids)."""
    args = ["grasp", "paper_power_cylinder", "--tension-max", "8", "--steps", "16", "--json"]
    held, released = (json.loads(CliRunner().invoke(main, args + extra).stdout)["steps"][-1] for extra in ([], ["--release"]))
    assert not [c for c in held["contacts"] if c["object"] == "palm"]
    palm = [c for c in released["contacts"] if c["object"] == "palm"]
    assert len(palm) == 1 and palm[0]["finger"] == "" and palm[0]["body"] == "cylinder"
    assert 0.25 * 9.81 < palm[0]["normal_force"] < 0.25 * 9.81 + 2.0
    assert {c["finger"] for c in released["contacts"] if c["object"] == "cylinder"} == {"left", "right"}


def test_differential_off_centre_object_is_met_by_one_finger_then_both():
    """Tension control: every tendon carries the motor's tension; the finger that meets
    the object first stops (its travel grows less), the other goes on closing."""
    _, grasp = close_on(off_centre_scene(-0.004), tension_max=12.0, steps=24)
    assert grasp.converged
    first = [next((k for k, s in enumerate(grasp.steps) if any(c.finger == f for c in s.contacts)), None)
             for f in grasp.finger_names]
    left, right = first
    assert left is not None and right is not None and left < right
    for s in grasp.steps:
        assert np.allclose(s.finger_tensions, s.tension)  # the differential: equal tensions
        assert s.max_penetration < 1e-6
    last = grasp.steps[-1]
    assert last.tendon_travel[0] < last.tendon_travel[1]  # the blocked finger travels less


def test_position_control_shares_the_travel_by_equilibrium():
    _, grasp = close_on(off_centre_scene(-0.004, "position"), steps=12)
    assert grasp.converged and grasp.control == "position"
    for k, s in enumerate(grasp.steps, start=1):
        assert abs(s.tendon_travel.sum() - 0.012 * k / 12) < 1e-9  # the motor holds the sum
        assert np.allclose(s.finger_tensions, s.finger_tensions[0]) and s.finger_tensions[0] > 0
    assert grasp.steps[-1].finger_tensions[0] > grasp.steps[0].finger_tensions[0]


def test_a_pinch_pulled_out_of_its_plane_holds_at_most_friction_times_the_normal_forces():
    """The bound of Coulomb friction: along the fingers' width (palm z), nothing but the
    friction forces resist, so the force held never exceeds mu * sum of normal forces."""
    scene = load_scene("paper_pinch_cube")
    held = resist(scene, (0.0, 0.0, 1.0), force_step=0.1, resolution=0.02, control="force")
    assert held.failure == "slip" and held.max_force > 0
    last = held.history[-1]["contacts"]
    normal = sum(c["normal_force"] for c in last if c["finger"])
    assert held.max_force <= scene.contact.friction * normal * (1 + 1e-6)
    # pulled under displacement control the cube slides at the largest force: every finger
    # contact slips, and the force is what the cones hold beside the cube's weight (which
    # friction carries too: less than mu times the normal forces), the friction LP's bracket
    # at that state
    pulled = resist(scene, (0.0, 0.0, 1.0))
    assert pulled.certified and pulled.failure == "slip" and pulled.capacity is not None
    at = next(h for h in pulled.history if h["force"] == pulled.max_force)["contacts"]
    normal = sum(c["normal_force"] for c in at if c["finger"])
    assert all(c["state"] == "slip" for c in at if c["finger"])
    assert pulled.capacity[0] * (1 - 1e-6) <= pulled.max_force <= pulled.capacity[1] * (1 + 1e-6)
    assert pulled.max_force < scene.contact.friction * normal
    assert pulled.max_force >= held.max_force - 0.05


def test_table_one_reports_measured_predicted_and_ratio(monkeypatch):
    """The report section's arithmetic at the scenes' own tension (the predictions themselves
    are the resist tests above; the full-torque part is tests/test_table1.py)."""
    from softrigid.app import table1, table1_band

    def fake(scene, direction, tension, friction=None):
        return {"tension": tension, "friction": 0.5 if friction is None else friction,
                "max_force": 2.0 * tension, "failure": "slip"}

    def full(variant, steps):
        return [{"row": key, "assumption": None, "value": None, "label": "nominal", "max_force": 30.0,
                 "failure": "slip", "tension": 125.0, "torque": 2.5, "pulley_radius": 0.01, "outputs": 2,
                 "closing": {"converged": True, "events": [], "free_finger_limit_tensions": [None, None],
                             "reached": {"tension": 125.0, "torque": 2.5}, "message": ""}} for key in variant.rows]

    monkeypatch.setattr(table1, "_predict", fake)
    monkeypatch.setattr(table1_band, "run_variant", full)
    table = table1.predict_table_one(echo=lambda _: None, band_values=False)
    keys = [r["key"] for r in table["rows"]]
    assert keys == ["power_payload", "power_horizontal", "pinch_horizontal", "power_in_plane"]
    power = table["rows"][0]
    assert [p["tension"] for p in power["tension_sweep"]] == [12.0, 24.0, 48.0]
    assert [p["friction"] for p in power["friction_sweep"]] == [0.3, 0.8]
    assert power["predicted"]["tension"] == 125.0 and power["at_scene_tension"]["tension"] == 12.0
    text = table1.table_one_markdown(table)
    assert "| power grasp, payload (pull away from the palm) | 43 | 24 | 0.558 | slip | - | 12 | 0.24 |" in text
    assert "0.12 / 0.24 / 0.48" in text  # the motor torque of 12 N per tendon, 2 outputs, on 5, 10, 20 mm pulleys


def _record(obj, point, normal, lam_n, finger="f", body="link:0", other=None):
    from softrigid.contact import ContactRecord

    return ContactRecord(finger, body, other or obj, tuple(point), tuple(normal), 0.0, lam_n, 0.0, "stick")


def test_friction_capacity_is_mu_times_the_normal_forces_for_a_pull_across_the_normals():
    """The closed form of a pull along z with every normal in the x-y plane and no other
    load: mu * sum(lambda_n) (each friction force all along z). The LP's inscribed and
    circumscribed 64-gons bracket it, within 1/cos(pi/64)^2 - 1 = 0.24 % of each other (each
    polygon's support function is within a factor cos(pi/64) of the circle's)."""
    from softrigid.analysis.grasping import friction_capacity

    mu, pose = 0.5, np.eye(4)
    contacts = [_record("box", (-0.01, 0.0, 0.0), (1.0, 0.0, 0.0), 2.0),
                _record("box", (0.01, 0.0, 0.0), (-1.0, 0.0, 0.0), 2.0),
                # the object on a plate below it: the contact's normal from the object to the plate
                _record("box", (0.0, -0.01, 0.0), (0.0, -1.0, 0.0), 3.0, finger="", body="box", other="palm")]
    weight = np.array([0.0, -3.0, 0.0])  # balanced by the plate's 3 N
    lower, upper, work = friction_capacity(contacts, "box", pose, np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 1.0]),
                                           weight, np.zeros(3), mu)
    exact = mu * (2.0 + 2.0 + 3.0)
    assert work == 0.0
    assert lower <= exact * (1 + 1e-9) and upper >= exact * (1 - 1e-9)
    assert upper / lower <= 1 / np.cos(np.pi / 64) ** 2 * (1 + 1e-9)
    # a weight the plate does not carry needs friction in-plane first: sqrt((mu N)^2 - w^2) per contact pair
    lower, upper, _ = friction_capacity(contacts[:2], "box", pose, np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 1.0]),
                                        np.array([0.0, -1.2, 0.0]), np.zeros(3), mu)
    exact = 2 * np.sqrt((mu * 2.0) ** 2 - 0.6 ** 2)  # each side carries 0.6 N of the weight (the moment balance)
    assert lower <= exact * (1 + 1e-9) <= upper * (1 + 2e-9) and upper / lower <= 1 / np.cos(np.pi / 64) ** 2 * (1 + 1e-9)
    # the normal forces of a solved state balance to the solver's tolerance, not exactly: a
    # residual of 1e-8 N along x, which no friction force (all in the y-z planes) can take,
    # is the state's and leaves the bounds as they were (the pinch across the plane at 20 N
    # had no bound from it: HiGHS found 0 = 1e-8 infeasible); 1e-3 N is a real imbalance
    for residual, holds in ((1e-8, True), (1e-3, False)):
        uneven = [_record("box", (-0.01, 0.0, 0.0), (1.0, 0.0, 0.0), 2.0 + residual), contacts[1]]
        out = friction_capacity(uneven, "box", pose, np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 1.0]),
                                np.array([0.0, -1.2, 0.0]), np.zeros(3), mu)
        if holds:
            assert out is not None and out[0] <= exact * (1 + 1e-6) <= out[1] * (1 + 1e-6)
        else:
            assert out is None


def test_power_pull_across_the_plane_is_bracketed_by_a_certified_failure():
    """Issue 9: the largest force held is an equilibrium, and the next load tried is above
    what friction can hold at that state's normal forces (the LP bound), within the search's
    resolution: a physical failure, not a stalled Newton. Doubling the Newton budget of a
    load step changes nothing."""
    scene = load_scene("paper_power_cylinder")
    out = []
    for budget in (100, 200):
        out.append(resist(scene, (0.0, 0.0, 1.0), budget=budget, control="force"))
    held = out[0]
    assert held.certified and held.failure == "slip" and held.max_force > 0
    lower, upper = held.capacity
    # held <= what friction holds at its own normal forces (its friction forces are a feasible point
    # of the program), and the failed load above the circumscribed bound: the bracket
    assert held.max_force <= upper * (1 + 1e-9) < held.failed_at
    assert held.failed_at - held.max_force <= max(0.05, 0.01 * held.max_force) * 2 * (1 + 1e-12)
    again = out[1]
    assert (again.max_force, again.failure, again.certified, again.failed_at) == \
        (held.max_force, held.failure, held.certified, held.failed_at)
    # pulled under displacement control the path ends sliding at what friction holds at its
    # normal forces (the LP's bounds at that state), above the force search's held load
    pulled = resist(scene, (0.0, 0.0, 1.0))
    assert pulled.certified and pulled.failure == "slip" and pulled.capacity is not None
    assert pulled.capacity[0] * (1 - 1e-9) <= pulled.max_force <= pulled.capacity[1] * (1 + 1e-9)
    assert held.max_force <= pulled.max_force <= held.failed_at + 0.05


def _forces_on(step, name: str) -> np.ndarray:
    """The sum (3,) N of the contact forces on the solid ``name`` at a step (a record's
    ``force`` is on its ``object``; on its ``body`` where that is the solid)."""
    total = np.zeros(3)
    for c in step.contacts:
        if c.object == name:
            total += c.force
        elif c.body == name:
            total -= c.force
    return total


def test_closing_on_a_free_cylinder_releases_it_where_both_fingers_touch_it():
    """close_on(release=True): the cylinder is held until both fingers touch it (before
    that it may roll on the palm: no unique rest), then the fingers close on with it free
    on the palm, a step by Newton within 4 evaluations (the cylinder's moment rows had a
    wrong derivative: 250 to 1500 evaluations a step). Independent of the solver's
    equations: at every free step the records' contact forces on the cylinder carry its
    weight (2.4525 N) within 1e-6 N, and by symmetry it stays centred."""
    scene = load_scene("paper_power_cylinder")
    weight = 0.25 * 9.81
    solver, grasp = close_on(scene, release=True)
    assert grasp.converged and len(grasp.steps) == scene.motor.steps and solver.problem.free == [0]
    first = next(k for k, s in enumerate(grasp.steps) if {c.finger for c in s.contacts if c.object == "cylinder"} ==
                 {"left", "right"})
    # the closing with the cylinder held to the end (no release) first touches it with both
    # fingers at the same step: the release waited for that, no longer
    _, held = close_on(scene)
    assert first == next(k for k, s in enumerate(held.steps) if {c.finger for c in s.contacts if c.object == "cylinder"}
                         == {"left", "right"})
    assert grasp.released == (("cylinder", first),) and grasp.held == ()
    evaluations = solver.problem.evaluations
    for s in grasp.steps[first + 1:]:
        assert s.solved_by == "newton" and s.max_penetration < 1e-6
        balance = _forces_on(s, "cylinder") + np.array([0.0, -weight, 0.0])
        assert np.abs(balance).max() < 1e-6
        assert abs(s.solid_poses[0][0, 3]) < 1e-9
        assert {c.object for c in s.contacts} == {"cylinder", "palm"}
    # the free steps' evaluations: those of the whole closing less those of the closing up
    # to the release (the same first steps)
    free_steps = len(grasp.steps) - first - 1
    solver3, _ = close_on(scene, release=True, tension_max=grasp.steps[first].tension, steps=first + 1)
    assert (evaluations - solver3.problem.evaluations) <= 4 * free_steps


def test_closing_on_a_pinched_cube_releases_it_once_friction_can_carry_it():
    """The pinched cube is in the air: released at first touch it would drop. close_on
    lets it go at the first step where it finds an equilibrium free: there the friction
    forces carry its weight (0.147 N) within 1e-6 N, which needs mu * (sum of the normal
    forces) >= the weight (mu 0.5), and the grasp holds it to the end."""
    scene = load_scene("paper_pinch_cube")
    weight = 0.015 * 9.81
    solver, grasp = close_on(scene, release=True)
    assert grasp.converged and solver.problem.free == [0]
    free = [k for k, s in enumerate(grasp.steps) if abs(s.solid_poses[0][1, 3] - grasp.steps[0].solid_poses[0][1, 3]) > 0]
    assert free and grasp.released == (("cube", free[0]),) and grasp.held == ()
    for s in grasp.steps[free[0]:]:
        normal = sum(c.normal_force for c in s.contacts if c.object == "cube")
        assert 0.5 * normal >= weight * (1 - 1e-9)
        assert np.abs(_forces_on(s, "cube") + np.array([0.0, -weight, 0.0])).max() < 1e-6
    # touched by both fingers well before: held on while the grip was too weak
    touched = next(k for k, s in enumerate(grasp.steps) if len({c.finger for c in s.contacts}) == 2)
    assert touched < free[0]


def test_a_payload_pull_step_with_every_contact_slipping_is_solved_by_newton():
    """Pulled out between the phalanges (the payload pull), the cylinder slips at every
    contact along its turn: its turn is neutral (any spin holds the same forces) and the
    exact tangent singular. The tangent's damping of a smooth solid's turn
    (ContactOptions.turn_damping) gives Newton its step: the first pull step converges within
    resist's budget of 30 evaluations, every contact slipping, at the same force as the
    exact inner solve's on the same step (an independent algorithm: cone programs, no
    tangent), to the solves' tolerance; without the damping Newton fails there."""
    from dataclasses import replace as _replace

    from softrigid.contact import TURN_DAMPING

    scene = load_scene("paper_power_cylinder")
    results = {}
    for damping in (TURN_DAMPING, 0.0, "exact"):
        solver, _ = close_on(scene)
        assert solver.release(["cylinder"]).converged
        o = solver.problem.options
        solver.problem.options = _replace(o, exact_first=True, turn_damping=TURN_DAMPING) if damping == "exact" \
            else _replace(o, exact=False, solver=_replace(o.solver, max_evaluations=30), turn_damping=damping)
        step = solver.step(tensions=solver.finger_tensions.copy(), pull=(0, (0.0, 1.0, 0.0), 2e-4))
        results["exact" if solver.problem.options.exact_first else damping] = step
    damped, bare, exact = results[TURN_DAMPING], results[0.0], results["exact"]
    assert damped.converged and damped.solved_by == "newton"
    assert exact.converged and exact.solved_by == "exact"
    assert all(c.state == "slip" for c in damped.contacts if c.object == "cylinder")
    # the same step's force, N: the solves stop at 1e-9 in the scaled residual
    assert abs(damped.pull_force - exact.pull_force) < 1e-6 * abs(exact.pull_force)
    assert not bare.converged


def test_an_off_centre_cylinder_let_go_rolls_toward_the_middle_and_is_held():
    """The differential's case with the cylinder let go (close_on(release=True)): 4 mm off
    centre, the left finger meets it first and both hold it; let go, it rolls toward the
    middle in the first step of its release (an exact inner solve: millimetres of rolling
    at a stick/slip change) and the fingers close on it free. Independent of the solver:
    at every free step the records' forces on it carry its weight (1e-6 N) and the palm's
    friction stays within its cone."""
    scene = off_centre_scene(-0.004)
    weight = 0.25 * 9.81
    solver, grasp = close_on(scene, release=True)
    assert grasp.converged and grasp.held == () and len(grasp.released) == 1
    k = grasp.released[0][1]
    both = next(j for j, s in enumerate(grasp.steps) if {c.finger for c in s.contacts if c.object == "cylinder"} ==
                {"left", "right"})
    assert k >= both
    assert -0.0035 < grasp.steps[k].solid_poses[0][0, 3] < -0.0005  # it rolled toward the middle (1.5 mm)
    for s in grasp.steps[k:]:
        assert np.abs(_forces_on(s, "cylinder") + np.array([0.0, -weight, 0.0])).max() < 1e-6
        palm = [c for c in s.contacts if c.object == "palm"]
        assert len(palm) == 1 and palm[0].friction_force <= 0.5 * palm[0].normal_force * (1 + 1e-9)


def test_the_closing_predictor_is_quadratic_and_moves_only_newtons_start():
    # along the power closing on the held cylinder, both fingers touching it (constant
    # 0.3 N steps): the predicted start from the last three states (the quadratic) is
    # closer to the step's solution than the secant from the last two by a factor of ten
    # (its error is third order in the step, the secant's second; measured ~50), and the
    # step solved from either start is the same equilibrium (within Newton's tolerance,
    # 1e-9 of the scaled residual: a few 1e-9 of the strains, curvatures of about 30 1/m
    # here; 1e-7 allows for the conditioning)
    from softrigid.analysis.grasping import solver_for
    from softrigid.contact.load import StepLoad

    scene = load_scene("paper_power_cylinder")
    solver = solver_for(scene)
    solver.hold(True)
    for tension in np.arange(1, 31) * 0.3:  # to 9 N: both fingers touch from 5.4 N
        assert solver.step(tensions=tension).converged
    touching = solver.step(tensions=9.3).contacts
    assert {c.finger for c in touching if c.object == "cylinder"} == {f.name for f in scene.gripper.fingers}
    p = solver.problem
    held = solver._held_load()
    step = StepLoad(held.tensions, np.full(len(p.chains), 9.6), held.external, held.external, held.moment, held.moment)
    load = step.vector()
    start = solver._x(p.candidates, step)
    quadratic = solver._predicted(start, load)
    secant_solver = solver.snapshot()
    secant_solver._previous = None
    secant = secant_solver._predicted(start, load)
    assert quadratic is not None and secant is not None
    one = solver.step(tensions=9.6)
    other = secant_solver.step(tensions=9.6)
    assert one.converged and other.converged
    solution = np.concatenate(one.q)
    moved = np.abs(solution - start[:p.n_q]).max()
    err_quadratic = np.abs(quadratic[:p.n_q] - solution).max()
    err_secant = np.abs(secant[:p.n_q] - solution).max()
    assert err_secant < 0.05 * moved  # the secant is a fair predictor already (q moves by ~1 1/m)
    assert err_quadratic < 0.1 * err_secant
    assert np.abs(np.concatenate(other.q) - solution).max() < 1e-7

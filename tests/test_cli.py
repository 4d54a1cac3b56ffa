"""The command line, driven as a user would (click's runner)."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from softrigid.app.cli import main
from softrigid.examples import example_path


def run(*args):
    return CliRunner().invoke(main, list(args))


def test_solve_json_has_the_documented_keys_and_agrees_with_the_library():
    res = run("solve", "paper_power", "--tension", "15", "--json")
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert [f["name"] for f in out["fingers"]] == ["left", "right"]
    left, right = out["fingers"]
    assert set(left) == {"name", "tension", "q", "tip_position", "tip_rotation", "converged", "iterations",
                         "residual", "stable"}
    assert left["converged"] and left["stable"] and len(left["q"]) == 36  # 3 joints x 2 pieces x 6 modes
    rot = np.array(left["tip_rotation"])
    assert np.allclose(rot @ rot.T, np.eye(3), atol=1e-12)
    # the two fingers are mirror images about the palm's x = 0 plane
    assert np.allclose(left["tip_position"], np.array(right["tip_position"]) * [-1, 1, 1], atol=1e-12)


def test_solve_with_tip_load_and_one_finger():
    res = run("solve", "paper_pinch", "--tension", "5", "--tip-force", "0", "-0.5", "0", "--tip-moment", "0", "0.05", "0",
              "--finger", "right", "--no-gravity", "--json")
    assert res.exit_code == 0, res.output
    fingers = json.loads(res.stdout)["fingers"]
    assert [f["name"] for f in fingers] == ["right"]
    # a lateral moment twists the finger out of its plane
    assert abs(fingers[0]["tip_position"][2]) > 1e-4


def test_close_json_and_plot(tmp_path):
    plot = tmp_path / "closing.png"
    res = run("close", "paper_power", "--tension-max", "10", "--steps", "5", "--json", "--plot", str(plot))
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    steps = out["fingers"][0]["steps"]
    assert np.allclose([s["tension"] for s in steps], [0.0, 2.0, 4.0, 6.0, 8.0, 10.0], rtol=0, atol=1e-14)
    assert all(s["converged"] for s in steps)
    assert plot.exists() and plot.with_suffix(".svg").exists()


def test_validate_reports_a_summary_or_the_error(tmp_path):
    res = run("validate", "paper_pinch")
    assert res.exit_code == 0 and "valid design" in res.output and "E 1.75 MPa" in res.output
    bad = tmp_path / "bad.toml"
    bad.write_text(example_path("paper_power").read_text().replace("youngs_modulus = 6.22e6", "youngs_modulus = -1"))
    res = run("validate", str(bad))
    assert res.exit_code == 1
    assert "materials.tpu_622.youngs_modulus: must be positive" in res.output


def test_non_converged_solve_exits_2_and_says_where():
    res = run("solve", "paper_pinch", "--tension", "60", "--finger", "left")
    assert res.exit_code == 2
    assert "did not converge" in res.output and "nearly meet" in res.output


def _free_meeting(example: str, tensions):
    """Where the contact-free closing of ``example`` (both fingers, no contact, the old
    demo's solve) first overlaps, and where the old demo cut it.

    The two fingers are mirror images about the palm's x = 0 plane (checked), so two of
    their convex solids overlap exactly when the left one reaches x >= 0: the first step at
    which a left solid's corner does is where the closing with contact must first find
    the fingers touching (before it the two closings are the same equilibria). The old
    cut (:func:`fingertips_meet`: the fingertip points one phalanx height ``h`` apart)
    comes at or before it: a tip point at ``x = -a`` with its pad normal ``n`` has its
    distal corners at ``x = -a + (h/2) |n_x|``, which reach 0 only once ``2a <= h``.
    Returns (first overlapping step, cut step, the contact-free sweeps)."""
    from softrigid.analysis.gripper import CompiledGripper, close_gripper, fingertips_meet
    from softrigid.analysis.view import pad_gap
    from softrigid.app.plotting import finger_solids
    from softrigid.io.design import load_design
    from softrigid.mechanics.statics import SolverOptions

    model = CompiledGripper.from_gripper(load_design(example))
    options = SolverOptions(backend="compiled")
    # (it stops where a finger finds no equilibrium, bent far past the meeting: the steps before)
    free = close_gripper(model, tensions, options=options)
    left, right = free["left"], free["right"]
    done = int(np.argmin(left.converged & right.converged)) if not (left.all_converged and right.all_converged) \
        else len(left.tensions)
    assert np.allclose(left.tip_positions[:done] * [-1, 1, 1], right.tip_positions[:done], atol=1e-9, rtol=0)
    reach = [max(s.corners[..., 0].max() for s in finger_solids(left.chain, q)) for q in left.q[:done]]
    assert max(reach) >= 0.0
    overlap = int(np.argmax(np.array(reach) >= 0.0))
    assert reach[overlap] >= 0.0 and max(reach[:overlap]) < 0.0
    cut = close_gripper(model, tensions, until=fingertips_meet(pad_gap(model.chains[0])), options=options)
    return overlap, len(cut["left"].tensions) - 1, free


def _on_surface(contact, obj, shape):
    """The distance (m) of the object's side of ``contact`` (its point moved by the gap
    along the normal) from the surface of the object, ``obj`` its pose as closing.json
    gives it, ``shape`` the scene's (cylinder along its local z, or box)."""
    point = np.array(contact["point"]) + contact["gap"] * np.array(contact["normal"])
    local = np.array(obj["rotation"]).T @ (point - np.array(obj["position"]))
    if hasattr(shape, "radius"):
        assert abs(local[2]) <= 0.5 * shape.length + 1e-9
        return abs(np.hypot(local[0], local[1]) - shape.radius)
    half = 0.5 * np.array(shape.size)
    assert np.all(np.abs(local) <= half + 1e-9)
    return float(np.min(half - np.abs(local)))


def test_demo_writes_figures_data_and_report(tmp_path):
    """The demo closes power and pinch with contact to the last tension (the fingers meet
    and press instead of being cut at the meeting) and adds the grasps of the two built-in
    scenes; checked against the contact-free closing (the old demo's, independent of the
    contact solver) and the scenes' object geometry."""
    res = run("demo", "--out", str(tmp_path))  # the defaults: 30 N in 60 steps
    assert res.exit_code == 0, res.output
    for name in ("closing.png", "closing.svg", "closing.json", "report.md", "report.html",
                 "paper_power_cylinder/grasp.json", "paper_power_cylinder/grasp.png",
                 "paper_pinch_cube/grasp.json", "paper_pinch_cube/grasp.png"):
        assert (tmp_path / name).exists(), name
    summary = json.loads((tmp_path / "closing.json").read_text())
    tensions = np.linspace(0.0, 30.0, 61)
    for label, example in (("power", "paper_power"), ("pinch", "paper_pinch")):
        s = summary[label]
        # the closing goes to tension_max, every step converged, with no penetration to speak of
        assert s["all_converged"] and s["reached_tension_max"] and s["failure"] is None
        for f in s["fingers"]:
            assert np.allclose(f["tension"], tensions, atol=1e-12, rtol=0) and all(f["converged"])
        assert len(s["steps"]) == 61 and all(st["converged"] for st in s["steps"])
        assert all(st["max_penetration_m"] < 1e-6 for st in s["steps"]) and s["max_penetration_m"] < 1e-6
        assert s["tension_at_end"] == pytest.approx(30.0)
        # the fingertips meet where the contact-free closing first overlaps, exactly, and at
        # the old demo's cut or one step after it: the cut looks at the tip points only (one
        # phalanx height h apart), contact at the solids, whose tilted distal corners reach
        # the mirror plane when the tip points are h |n_x| apart (12 mm for the power tips,
        # curled ~41 deg); the power tips close 4.1 mm in the step past the cut, more than
        # the 3.9 mm between the two criteria: one step (the pinch tips, less curled, meet at it)
        overlap, cut, free = _free_meeting(example, tensions)
        m = s["meeting_step"]
        assert s["fingertips_meet"] and m == overlap
        assert s["tension_at_meeting"] == pytest.approx(tensions[m], abs=1e-12)
        assert s["contact_free_cut"]["tension"] == pytest.approx(tensions[cut], abs=1e-12)
        assert cut <= m <= cut + 1
        # before they meet the closing with contact is the contact-free one
        for f, name in enumerate(("left", "right")):
            assert np.allclose(np.array(s["fingers"][f]["tip_position"])[:m], free[name].tip_positions[:m],
                               atol=1e-7, rtol=0)
        assert all(st["between_fingers"] == 0 for st in s["steps"][:m])
        # from the meeting on they touch, and press harder as the tension rises
        assert all(st["between_fingers"] >= 1 for st in s["steps"][m:])
        assert s["force_between_fingers_at_end_N"] > 10 * s["steps"][m]["force_between_fingers_N"] > 0
        ends = {(c["finger"], c["body"], c["object"]) for c in s["contacts_at_end"]}
        assert ends == {("left", "link:2", "right")}, ends
    p, q = summary["power"], summary["pinch"]
    # the paper's verdict where they meet: the power tips lower and more curled
    assert p["tip_height_at_meeting_mm"] < q["tip_height_at_meeting_mm"]
    assert p["tip_curl_at_meeting_deg"] > q["tip_curl_at_meeting_deg"]
    assert "as in the paper" in res.output and "NOT as in the paper" not in res.output

    from softrigid.io.scene import load_scene

    for name in ("paper_power_cylinder", "paper_pinch_cube"):
        g = summary["grasps"][name]
        scene = load_scene(name)
        assert g["all_converged"] and g["tension_at_end"] == pytest.approx(scene.motor.tension_max)
        steps = json.loads((tmp_path / name / "grasp.json").read_text())["steps"]
        assert len(steps) == scene.motor.steps and len(steps[-1]["contacts"]) == g["contacts_at_end"]
        # every contact at the end is a finger on the object, on its surface (to 1e-6 m)
        obj = scene.objects[0]
        (pose,) = g["object_poses_at_end"]
        assert g["contacts_at_end"] >= 2 and len(g["contacts"]) == g["contacts_at_end"]
        for c in g["contacts"]:
            assert c["object"] == obj.name and c["finger"] in ("left", "right") and c["normal_force"] > 0
            assert _on_surface(c, pose, obj.shape) < 1e-6
            assert c["gap"] > -1e-6
        forces = g["normal_force_at_end_N"]
        assert forces["left"] > 0 and forces["left"] == pytest.approx(forces["right"], rel=1e-6)  # mirror images
        assert g["max_penetration_m"] < 1e-6
        assert f"{name} (" in res.output
    from test_figures import check_html_report

    # the closing figure and one grasp figure per scene, embedded
    assert len(check_html_report(tmp_path).images) == 3


def test_demo_bad_options_are_bad_input(tmp_path):
    for option, value in (("--tension-max", "-1"), ("--tension-max", "nan"), ("--tension-max", "0")):
        res = run("demo", "--out", str(tmp_path), option, value)
        assert res.exit_code == 1 and "tension_max" in res.output, (value, res.output)
    res = run("demo", "--out", str(tmp_path), "--steps", "1")
    assert res.exit_code == 1 and "--steps" in res.output


def test_analyze_json_holds_ellipsoids_and_grasp(tmp_path):
    res = run("analyze", "paper_power", "--tension", "8", "--contacts", "phalanges", "--contact-stiffness", "1500",
              "--stiffness", "tension-held", "--json", "--out", str(tmp_path))
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["stiffness_model"] == "tension-held" and len(out["contacts"]) == 8
    finger = out["fingers"][0]
    for key in ("manipulability_linear", "manipulability_angular", "force_linear", "force_angular",
                "stiffness_linear", "stiffness_angular"):
        assert len(finger[key]["semi_axes"]) == 3 and np.array(finger[key]["axes"]).shape == (3, 3)
    k = np.array(out["grasp_stiffness"])
    assert k.shape == (6, 6) and np.allclose(k, k.T) and np.linalg.eigvalsh(k).min() > -1e-9
    assert np.array(out["grasp_matrix"]).shape == (6, 24) and np.array(out["hand_jacobian"]).shape == (24, 72)
    assert out["quality"]["isotropy"] <= 1.0
    assert (tmp_path / "analysis.json").exists() and (tmp_path / "analysis.png").exists()


def test_paper_regenerates_section_three(tmp_path):
    res = run("paper", "--out", str(tmp_path), "--no-table-1")
    assert res.exit_code == 0, res.output
    for name in ("fig3cd_ellipsoids.png", "fig3ef_grasp_stiffness.png", "fig4_twist.png", "report.md", "section3.json"):
        assert (tmp_path / name).exists(), name
    from test_figures import check_html_report

    assert len(check_html_report(tmp_path).images) == 3  # Fig. 3 c-d, 3 e-f and 4, embedded
    summary = json.loads((tmp_path / "section3.json").read_text())
    assert summary["fig3_power_grasp"]["contacts"] == 8 and summary["fig3_pinch_grasp"]["contacts"] == 2
    twist = summary["fig4_twist"]
    assert [round(r["torque"], 3) for r in twist] == [0.0, 0.05, 0.1, 0.15, 0.2]
    # the twisting torque turns the fingertip monotonically
    assert np.all(np.diff([r["tip_twist_deg"] for r in twist]) > 0)


def test_close_respects_contact_by_default_and_says_when_it_does_not():
    """``close`` closes with contact (issue 21): the palm and the other finger are bodies, so
    the power fingertips that meet at about 9 N press on each other instead of passing (the
    contact-free sweep puts the left tip tens of mm past the right one at 30 N), and the
    output says which closing it is."""
    res = run("close", "paper_power", "--tension-max", "30", "--steps", "60", "--json")
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["contact"] is True
    left, right = (f["steps"] for f in out["fingers"])
    assert all(s["converged"] for s in left + right)
    # mirror images about x = 0: the left tip point never passes the right one (c lambda ~ 1e-9 m)
    assert all(a["tip_position"][0] <= b["tip_position"][0] + 1e-6 for a, b in zip(left, right))
    pressed = [s for s in left if any(c["object"] == "right" for c in s["contacts"])]
    assert pressed and pressed[-1]["tension"] == 30.0 and len(pressed) >= 40  # from ~9 N to the end
    free = run("close", "paper_power", "--tension-max", "30", "--steps", "60", "--no-contact", "--json")
    tips = [f["steps"][-1]["tip_position"][0] for f in json.loads(free.stdout)["fingers"]]
    assert json.loads(free.stdout)["contact"] is False and tips[0] > tips[1] + 0.02  # crossed by > 20 mm
    text = run("close", "paper_power", "--tension-max", "5", "--steps", "2", "--no-contact")
    assert text.exit_code == 0 and "contact-free sweep (--no-contact)" in text.output
    assert "with contact" in run("close", "paper_power", "--tension-max", "5", "--steps", "2").output


def test_grasp_json_gives_each_phalanx_as_its_posed_box():
    """``grasp --json``'s ``links`` (issue 22): each phalanx's box (centre, rotation, full edge
    lengths), the contact solver's body. Checked against the fingers' kinematics from the
    step's q: the box's distal face centre is the link's distal frame (forward kinematics of
    the design), its size the design's phalanx, its rotation a rotation."""
    from softrigid.io.scene import load_scene
    from softrigid.mechanics.gripper import CompiledGripper
    from softrigid.mechanics.kinematics import forward

    res = run("grasp", "paper_power_cylinder", "--tension-max", "3", "--steps", "3", "--json")
    assert res.exit_code == 0, res.output
    step = json.loads(res.stdout)["steps"][-1]
    scene = load_scene("paper_power_cylinder")
    model = CompiledGripper.from_gripper(scene.gripper)
    for f, finger in enumerate(step["fingers"]):
        chain = model.chains[f]
        state = forward(chain, np.array(finger["q"]))
        links = [m for m in chain.finger.modules if m.link is not None]
        assert len(finger["links"]) == len(links) == len(chain.link_distal_frames)
        for box, module, distal in zip(finger["links"], links, chain.link_distal_frames):
            rot, centre = np.array(box["rotation"]), np.array(box["center"])
            assert np.allclose(rot @ rot.T, np.eye(3), atol=1e-12)
            assert np.allclose(box["size"], [module.link.length, module.link.height, module.link.width], atol=1e-15)
            end = centre + rot[:, 0] * box["size"][0] / 2
            assert np.allclose(end, state.pose(distal)[:3, 3], atol=1e-12)

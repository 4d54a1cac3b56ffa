"""The command line, driven as a user would (click's runner)."""

import json

import numpy as np
from click.testing import CliRunner

from softrigid.app.cli import main
from softrigid.examples import example_path


def run(*args):
    return CliRunner().invoke(main, list(args))


def test_solve_json_has_the_documented_keys_and_agrees_with_the_library():
    res = run("solve", "paper_power", "--tension", "15", "--json")
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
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
    fingers = json.loads(res.output)["fingers"]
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


def test_demo_writes_figures_data_and_report(tmp_path):
    res = run("demo", "--out", str(tmp_path), "--steps", "30")
    assert res.exit_code == 0, res.output
    for name in ("closing.png", "closing.svg", "closing.json", "report.md"):
        assert (tmp_path / name).exists(), name
    summary = json.loads((tmp_path / "closing.json").read_text())
    assert summary["power"]["all_converged"] and summary["pinch"]["all_converged"]
    from test_figures import check_html_report

    assert len(check_html_report(tmp_path).images) == 1  # the closing figure, embedded
    assert "as in the paper" in res.output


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

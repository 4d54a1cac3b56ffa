"""Table I at the full motor torque (app/table1_band.py, app/table1.py): the drive, the
variants' scenes, the band's jobs and arithmetic, the chart and the report text.

The full-torque predictions themselves are slow (a closing to 125 N); they are timed and
printed by benchmarks/bench_table1.py. Here a variant is checked against the scene's own
closing and pull at the same tension (the same numbers, by two paths), and the process pool
against the sequential run."""

import json

import numpy as np
import pytest

from softrigid.app import table1, table1_band as band
from softrigid.errors import DesignError
from softrigid.io.scene import load_scene


def test_full_torque_drive_is_torque_over_outputs_times_radius():
    """2.5 N*m on a 10 mm pulley, shared by 2 outputs: 125 N per tendon (the issue's figure);
    the tension override keeps the pulley, so that its torque is known."""
    scene = band.full_torque_scene(load_scene("paper_power_cylinder"), steps=7)
    m = scene.motor
    assert (m.control, m.torque_max, m.pulley_radius, m.outputs, m.steps) == ("torque", 2.5, 0.01, 2, 7)
    assert m.tension_max == pytest.approx(125.0, rel=1e-12)
    wide = band.full_torque_scene(load_scene("paper_power_cylinder"), 7, band.Assumption.PULLEY_RADIUS, 0.015)
    assert wide.motor.tension_max == pytest.approx(2.5 / (2 * 0.015), rel=1e-12)
    held = band.full_torque_scene(load_scene("paper_pinch_cube"), 7, tension=40.0)
    assert held.motor.control == "tension" and held.motor.tension_max == 40.0
    assert held.motor.torque_for(40.0) == pytest.approx(40.0 * 2 * 0.01, rel=1e-12)
    # the built-in scenes keep their own fast drive (the tests' 12 N / 10 N)
    assert load_scene("paper_power_cylinder").motor.tension_max == 12.0
    assert load_scene("paper_pinch_cube").motor.control == "tension"


def test_each_variant_changes_its_assumption_only():
    power, pinch = load_scene("paper_power_cylinder"), load_scene("paper_pinch_cube")
    nominal = band.full_torque_scene(power)
    # finger spacing: a 10 mm gap moves each base 5 mm outward (55.5 + 5 mm from the centre)
    wide = band.full_torque_scene(power, assumption=band.Assumption.FINGER_SPACING, value=0.010)
    assert [f.base_position[0] for f in wide.gripper.fingers] == pytest.approx([-0.0605, 0.0605], abs=1e-12)
    narrow = band.full_torque_scene(pinch, assumption=band.Assumption.FINGER_SPACING, value=0.002)
    assert [f.base_position[0] for f in narrow.gripper.fingers] == pytest.approx([-0.0225, 0.0225], abs=1e-12)
    # joint section: a 6 mm thick, 15 mm wide rectangle, I_z = w t^3 / 12
    thin = band.full_torque_scene(power, assumption=band.Assumption.JOINT_SECTION, value=0.006)
    for f in thin.gripper.fingers:
        for m in f.modules:
            assert m.joint.section.second_moment_z == pytest.approx(0.015 * 0.006**3 / 12, rel=1e-12)
            assert m.joint.section.second_moment_y == pytest.approx(0.006 * 0.015**3 / 12, rel=1e-12)
    assert nominal.gripper.fingers[0].modules[0].joint.section.second_moment_z == pytest.approx(
        0.015 * 0.008**3 / 12, rel=1e-12)
    rough = band.full_torque_scene(power, assumption=band.Assumption.TENDON_FRICTION, value=0.2)
    assert [f.tendon.friction for f in rough.gripper.fingers] == [0.2, 0.2]
    assert [f.tendon.friction for f in nominal.gripper.fingers] == [0.0, 0.0]
    slippery = band.full_torque_scene(power, assumption=band.Assumption.FRICTION, value=0.3)
    assert (slippery.contact.friction, nominal.contact.friction) == (0.3, 0.5)
    assert slippery.gripper == nominal.gripper and rough.contact == nominal.contact


def test_band_jobs_share_a_closing_per_scene_and_check_their_input():
    jobs = band.band_variants()
    per_scene = sum(len(r.values) for r in band.RANGES)
    assert len(jobs) == 2 * per_scene  # power and pinch: the power rows pulled from one closing
    assert {j.rows for j in jobs} == {("power_payload", "power_horizontal"), ("pinch_horizontal",)}
    assert len(band.band_variants(["pinch_horizontal"], [band.Assumption.FRICTION])) == 2
    with pytest.raises(DesignError, match="rows"):
        band.Variant(("power_payload", "pinch_horizontal"))
    with pytest.raises(DesignError, match="unknown Table I row"):
        band.Variant(("payload",))
    with pytest.raises(DesignError, match="value"):
        band.Variant(("pinch_horizontal",), band.Assumption.FRICTION)
    with pytest.raises(DesignError, match="workers"):
        band.run_variants([], workers=0)


def _result(row, assumption=None, value=None, force=10.0, failure="slip"):
    return {"row": row, "assumption": assumption, "value": value, "label": f"{assumption}={value}",
            "max_force": force, "failure": failure, "certified": force is not None, "control": "displacement",
            "peak_displacement": 1e-3, "capacity": None, "message": "" if force else "no equilibrium at 90 N",
            "tension": 125.0, "torque": 2.5, "pulley_radius": 0.01, "outputs": 2, "steps": 100,
            "closing": {"converged": True, "reached": {"tension": 125.0, "torque": 2.5}, "events": [],
                        "free_finger_limit_tensions": [None, None], "message": ""}}


def _fake_table(monkeypatch):
    forces = {None: 20.0, 0.3: 12.0, 0.8: 30.0, 0.0075: None, 0.015: 15.0}

    def fake(variant, steps):
        return [_result(key, None if variant.assumption is None else variant.assumption.value, variant.value,
                        forces.get(variant.value, 20.0), "closing failed" if forces.get(variant.value, 1) is None
                        else "slip") for key in variant.rows]

    monkeypatch.setattr(band, "run_variant", fake)
    return table1.predict_table_one(echo=lambda _: None, sensitivity=False, rows=["pinch_horizontal"],
                                    assumptions=[band.Assumption.FRICTION, band.Assumption.PULLEY_RADIUS])


def test_band_ratio_and_tornado_from_the_variants(monkeypatch, tmp_path):
    table = _fake_table(monkeypatch)
    row = table["rows"][0]
    b = row["band"]
    # the band spans the predictions found (the failed 7.5 mm pulley is not a number)
    assert (b["low"], b["high"]) == (12.0, 30.0)
    assert b["ratio"] == pytest.approx(20.0 / 10.5) and b["ratio_high"] == pytest.approx(30.0 / 10.5)
    assert b["failed"] == ["pulley_radius=0.0075"]
    assert [bar["assumption"] for bar in b["tornado"]] == ["friction", "pulley_radius"]  # by swing: 18 N, 5 N
    assert b["tornado"][0]["swing"] == pytest.approx(18.0) and b["tornado"][1]["swing"] == pytest.approx(5.0)
    assert table["drive"] == {"control": "torque", "torque_max": 2.5, "pulley_radius": 0.01, "outputs": 2,
                              "tension": 125.0}
    assert "limit_tension" in row and row["limit_tension"] is None and "at_limit" not in row
    json.dumps(table)
    text = table1.table_one_markdown(table)
    assert ("| pinch grasp, horizontal resistive force (along palm z) | 10.5 | 20 | 12 - 30 | 1.9 | 1.14 - 2.86 | "
            "slip |") in text
    assert "| 2.5 | 125 |" in text  # the motor torque beside the tension
    assert "* pinch_horizontal, pulley_radius=0.0075: closing failed: no equilibrium at 90 N" in text
    assert "| pinch_horizontal | pulley_radius | 7.5 mm | 125 | 2.5 | failed | closing failed |" in text
    for r in band.RANGES[:2]:
        assert r.why in text
    written = band.plot_tornado(table, tmp_path / "table1_tornado.png")
    assert written[0].stat().st_size > 10_000


def test_a_limit_below_full_torque_is_said_and_predicted_below_it(monkeypatch):
    calls = []

    def fake(variant, steps):
        calls.append(variant)
        out = [_result(key) for key in variant.rows]
        for r in out:
            r["tension"] = 125.0 if variant.tension is None else variant.tension
            r["closing"]["events"] = [{"tension": 80.0, "torque": 1.6, "target": 82.0, "tip_jump": 0.004,
                                       "cause": "joint 0 of finger left"}]
        return out

    monkeypatch.setattr(band, "run_variant", fake)
    table = table1.predict_table_one(echo=lambda _: None, sensitivity=False, band_values=False,
                                     rows=["pinch_horizontal"])
    assert [c.tension for c in calls] == [None, pytest.approx(table1.LIMIT_MARGIN * 80.0)]
    text = table1.table_one_markdown(table)
    assert "passed a limit point at 80 N per tendon (1.6 N*m)" in text
    assert "what holds then: just below the first limit (or the last equilibrium), at 78.4 N per tendon" in text


def test_a_closing_that_stops_is_failed_and_predicted_at_its_last_equilibrium(monkeypatch):
    calls = []

    def fake(variant, steps):
        calls.append(variant)
        out = [_result(key, force=None if variant.tension is None else 3.0,
                       failure="closing failed" if variant.tension is None else "slip") for key in variant.rows]
        for r in out:
            if variant.tension is not None:
                r["tension"], r["torque"] = variant.tension, variant.tension * 2 * 0.01
            r["closing"]["converged"] = variant.tension is not None
            r["closing"]["reached"] = {"tension": 82.5, "torque": 1.65}
            r["closing"]["message"] = "Newton did not converge"
            r["message"] = "the closing stopped at 82.5 N (1.65 N*m) of 125 N: Newton did not converge"
        return out

    monkeypatch.setattr(band, "run_variant", fake)
    table = table1.predict_table_one(echo=lambda _: None, sensitivity=False, band_values=False,
                                     rows=["pinch_horizontal"])
    assert [c.tension for c in calls] == [None, pytest.approx(table1.LIMIT_MARGIN * 82.5)]
    assert table["rows"][0]["predicted"]["max_force"] is None
    text = table1.table_one_markdown(table)
    assert "| failed (closing failed: the closing stopped at 82.5 N (1.65 N*m) of 125 N: Newton did not converge)" in text
    assert "the closing found no equilibrium beyond 82.5 N (1.65 N*m): Newton did not converge" in text
    assert "at 80.85 N per tendon" in text and "holds 3 N (slip)" in text


def test_a_variant_is_the_scenes_own_closing_and_pull_at_the_same_tension():
    """The variant's path (the torque drive replaced by tension control to 10 N, the scene's
    own) against close_on + resist on the unchanged scene: the same equilibria, so the same
    force to round-off."""
    from softrigid.analysis.grasping import close_on, resist

    scene = load_scene("paper_pinch_cube")
    (got,) = band.run_variant(band.Variant(("pinch_horizontal",), tension=10.0), steps=40)
    own = resist(scene, (0.0, 0.0, 1.0), closing=close_on(scene))
    assert got["max_force"] == pytest.approx(own.max_force, rel=1e-9)
    assert got["failure"] == own.failure
    assert got["torque"] == pytest.approx(10.0 * 2 * 0.01)
    assert got["closing"]["free_finger_limit_tensions"] == [None, None]  # no buckling of a free finger to 10 N


def test_the_pool_gives_the_sequential_results():
    jobs = [band.Variant(("pinch_horizontal",), band.Assumption.FRICTION, mu, tension=10.0) for mu in (0.3, 0.8)]
    seq = band.run_variants(jobs, steps=10, echo=lambda _: None)
    pool = band.run_variants(jobs, steps=10, workers=2, echo=lambda _: None)
    assert [r["max_force"] for r in pool] == [r["max_force"] for r in seq]
    assert seq[0]["max_force"] < seq[1]["max_force"]  # more friction holds more across the plane
    assert np.isfinite(seq[0]["max_force"])


def test_the_paper_command_passes_the_table_one_options(monkeypatch, tmp_path):
    from click.testing import CliRunner

    from softrigid.app import paper
    from softrigid.app.cli import main

    seen = {}
    monkeypatch.setattr(paper, "run_paper", lambda out, echo, table_one, table_one_options: seen.update(
        table_one=table_one, **table_one_options))
    res = CliRunner().invoke(main, ["paper", "--out", str(tmp_path), "--table-1-steps", "25", "--no-band",
                                    "--workers", "2"])
    assert res.exit_code == 0, res.output
    assert seen == {"table_one": True, "steps": 25, "band_values": False, "workers": 2}


def test_run_paper_writes_the_chart_and_names_it_in_the_report_and_json(monkeypatch, tmp_path):
    """The paper command's Table I output (the closings stood in for: their arithmetic is
    tested above, the closings against the scenes' own)."""
    from softrigid.app.paper import run_paper

    def fake(variant, steps):
        return [_result(key, None if variant.assumption is None else variant.assumption.value, variant.value,
                        15.0 if variant.value == 0.8 else 10.0) for key in variant.rows]

    monkeypatch.setattr(band, "run_variant", fake)
    summary = run_paper(tmp_path, echo=lambda _: None, table_one_options={
        "sensitivity": False, "rows": ["pinch_horizontal"], "assumptions": [band.Assumption.FRICTION]})
    data = json.loads((tmp_path / "table1.json").read_text())
    assert data["figures"] == ["table1_tornado.png", "table1_tornado.svg"]
    assert (tmp_path / "table1_tornado.png").stat().st_size > 10_000
    assert data["rows"][0]["band"]["high"] == 15.0 and summary["table1"]["drive"]["tension"] == 125.0
    report = (tmp_path / "report.md").read_text()
    assert "![Table I tornado](table1_tornado.png)" in report and "| 2.5 | 125 |" in report

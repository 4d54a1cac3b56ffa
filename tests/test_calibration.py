"""Calibration: design fields fitted to measured fingertip positions on the full model, with intervals.

The data are made by the model from a design with known values (paper_power with a softer
medium joint and another tendon offset), plus Gaussian noise of known sigma; the fit must give
the values back within its 95 % intervals, the noise back as sigma, and exact values for
noise-free data.
"""

import json
import time

import numpy as np
import pytest
from click.testing import CliRunner

from softrigid.app.cli import main
from softrigid.design.calibration import (FieldSpace, FreeField, Measurements, calibrate, predict,
                                          residual_jacobian)
from softrigid.errors import DesignError
from softrigid.io.vary import field_space, parse_vary
from softrigid.io.measurements import parse_measurements
from softrigid.io.variables import DesignDocument

E_FIELD = "materials.tpu_302.youngs_modulus"
R_FIELD = "fingers[*].tendon_offset"
TRUTH = {E_FIELD: 2.7e6, R_FIELD: 0.0055}
TENSIONS = (2.0, 4.0, 6.0, 8.0, 10.0, 12.0)
NOISE = 2e-4  # m: a camera's 0.2 mm


@pytest.fixture(scope="module")
def doc():
    return DesignDocument.load("paper_power")


@pytest.fixture(scope="module")
def exact(doc):
    """Noise-free fingertip positions of the true design (both fingers, six tensions)."""
    fingers = ("left",) * len(TENSIONS) + ("right",) * len(TENSIONS)
    tensions = np.array(TENSIONS * 2)
    blank = Measurements(fingers, tensions, np.zeros((len(fingers), 3)), np.zeros((len(fingers), 3)))
    pos, ok = predict(doc.assign(TRUTH).gripper(), blank)
    assert ok.all()
    return fingers, tensions, pos


def planar(exact, seed, noise=NOISE):
    """Camera data: x and y with noise, no z."""
    fingers, tensions, pos = exact
    pos = pos + np.random.default_rng(seed).normal(0.0, noise, pos.shape)
    pos[:, 2] = np.nan
    return Measurements(fingers, tensions, pos, np.zeros_like(pos))


def space(doc, *options):
    return field_space(doc, [parse_vary(doc, o) for o in options])


OPTIONS = (E_FIELD, R_FIELD + "=0.004:0.0075")


def test_jacobian_of_the_full_model_matches_central_differences(doc, exact):
    s = space(doc, *OPTIONS)
    data = planar(exact, 0)
    u = s.start_u
    forward = residual_jacobian(s, data, u)  # the fit's: forward differences, step 1e-5 in u
    central = residual_jacobian(s, data, u, step=1e-4, central=True)
    # forward differences err by ~h/2 |r''| ~ 1e-5 * 0.03 m; the solver's 1e-10 tolerance adds ~1e-12 m / 1e-5
    # = 1e-7 m; entries are ~1e-2 m per unit log: 2e-4 of the largest entry bounds both with margin
    assert np.abs(forward).max() > 1e-3
    assert np.allclose(forward, central, atol=2e-4 * np.abs(central).max(), rtol=0)


def test_noise_free_data_give_the_true_values_back(doc, exact):
    data = planar(exact, 0, noise=0.0)
    fit = calibrate(space(doc, *OPTIONS), data)
    # exact data from the same model: only the optimiser's tolerances (1e-10 in x) and the solver's remain
    assert fit.values == pytest.approx([TRUTH[E_FIELD], TRUTH[R_FIELD]], rel=1e-5)
    assert fit.residual_rms < 1e-8


def test_noisy_data_give_the_values_back_within_their_intervals(doc, exact):
    data = planar(exact, 3)
    fit = calibrate(space(doc, *OPTIONS), data)
    for name, v, lo, hi in zip((E_FIELD, R_FIELD), fit.values, fit.low, fit.high):
        assert lo < TRUTH[name] < hi, name
        assert lo < v < hi
        assert (hi - lo) / v < 0.2  # informative: 24 coordinates at 0.2 mm pin both within ~10 %
    # log-scale fields: the interval is symmetric in log, so asymmetric in the value
    assert np.log(fit.high[0] / fit.values[0]) == pytest.approx(np.log(fit.values[0] / fit.low[0]), rel=1e-9)
    # s estimates the noise: sqrt(chi2_22 / 22) lies within [0.7, 1.3] with 95 % probability
    assert 0.7 * NOISE < fit.sigma < 1.3 * NOISE
    assert fit.dof == 24 - 2 and not fit.at_bound.any()


def test_interval_coverage_over_seeds_is_plausible(doc, exact):
    # 20 independent noisy data sets; each 95 % interval should hold the truth with probability ~0.95:
    # P(at most 15 of 20 | p = 0.95) = 1.6 %, so >= 16 is required of each field (fixed seeds: deterministic)
    s = space(doc, *OPTIONS)
    hits = np.zeros(2, dtype=int)
    start = time.monotonic()
    for seed in range(20):
        fit = calibrate(s, planar(exact, 100 + seed))
        hits += [(lo < TRUTH[n] < hi) for n, lo, hi in zip((E_FIELD, R_FIELD), fit.low, fit.high)]
        assert time.monotonic() - start < 600, "coverage loop over its time budget"
    assert np.all(hits >= 16), hits


def test_only_one_coordinate_measured(doc, exact):
    fingers, tensions, pos = exact
    y_only = pos.copy()
    y_only[:, [0, 2]] = np.nan  # heights only
    data = Measurements(fingers, tensions, y_only + 1e-5, np.zeros_like(pos))  # 10 um off: a residual to estimate
    fit = calibrate(space(doc, E_FIELD), data)
    assert fit.data.count == 12 and fit.dof == 11
    # the offset was not fitted (it stays 6 mm): E absorbs it, theta ~ r / E: E ~ 2.7 * 6 / 5.5 MPa, within 5 %
    assert fit.values[0] == pytest.approx(2.7e6 * 0.006 / 0.0055, rel=0.05)


def test_force_deflection_points(doc):
    # fingertip deflections under dead tip forces at a fixed tension, z not measured
    truth = {E_FIELD: 3.4e6}
    forces = np.array([[0.0, 0.0, 0.0], [0.2, 0.0, 0.0], [0.4, 0.0, 0.0], [0.0, -0.3, 0.0], [0.0, -0.6, 0.0]])
    n = len(forces)
    blank = Measurements(("right",) * n, np.full(n, 3.0), np.zeros((n, 3)), forces)
    pos, ok = predict(doc.assign(truth).gripper(), blank)
    assert ok.all() and np.linalg.norm(pos[2] - pos[0]) > 1e-3  # the force moves the fingertip by mm
    pos[:, 2] = np.nan
    fit = calibrate(space(doc, E_FIELD), Measurements(("right",) * n, np.full(n, 3.0), pos, forces))
    assert fit.values[0] == pytest.approx(3.4e6, rel=1e-5)


def test_calibrated_design_file_reproduces_the_fit(doc, exact, tmp_path):
    fit = calibrate(space(doc, *OPTIONS), planar(exact, 3))
    fitted = doc.assign(dict(zip((E_FIELD, R_FIELD), fit.values)))
    path = tmp_path / "calibrated.toml"
    path.write_text(fitted.dumps("a header\nof two lines"))
    again = DesignDocument.load(path)
    assert again.get(E_FIELD) == [pytest.approx(fit.values[0], rel=1e-15)]
    pos, ok = predict(again.gripper(), fit.data)
    # TOML keeps every float exactly (repr): the same model, the same solves
    assert ok.all() and np.allclose(pos, fit.predicted, atol=1e-12, rtol=0)


def test_fields_that_do_not_exist_or_leave_the_design_are_refused_by_name(doc):
    with pytest.raises(DesignError, match=r"^materials.tpu_62.youngs_modulus: no such field"):
        parse_vary(doc, "materials.tpu_62.youngs_modulus")
    with pytest.raises(DesignError, match=r"^fingers\[\*\].tendon_offset: the value 0.008 is refused.*leaves the section"):
        parse_vary(doc, "fingers[*].tendon_offset=0.004:0.008")
    with pytest.raises(DesignError, match=r"default range .* give one"):
        parse_vary(doc, "fingers[*].tendon_offset")  # 6 mm x 3 leaves the 16 mm high phalanx
    with pytest.raises(DesignError, match=r"rest_strain\[2\]: its value 0 gives no default range"):
        parse_vary(doc, "joints.medium.rest_strain[2]")
    with pytest.raises(DesignError, match=r"LOW:HIGH"):
        parse_vary(doc, "joints.medium.length=0.01-0.02")
    with pytest.raises(DesignError, match=r"continuous value"):
        field_space(doc, [parse_vary(doc, "joints.medium.length=0.008,0.01")])
    assert parse_vary(doc, "materials.tpu_302.infill").endpoints == (10.0, 100.0)  # the catalogue's range
    assert parse_vary(doc, "joints.medium.rest_strain[2]=-20:20").scale == "linear"


def test_too_few_measurements_and_unknown_fingers_are_refused(doc, exact):
    one = Measurements(("left",), [4.0], [[0.0, np.nan, np.nan]], [[0.0, 0.0, 0.0]], source="m.csv")
    with pytest.raises(DesignError, match="1 measured coordinates cannot fit 1 fields"):
        calibrate(space(doc, E_FIELD), one)
    bad = Measurements(("left", "middle"), [4.0, 4.0], np.zeros((2, 3)), np.zeros((2, 3)), rows=(2, 3),
                       source="m.csv")
    with pytest.raises(DesignError, match=r"^m.csv row 3, column finger: unknown finger 'middle'; the design has left, right"):
        calibrate(space(doc, E_FIELD), bad)


@pytest.mark.parametrize("text, match", [
    ("finger,x,y\nleft,0.1,0.2\n", r"m.csv column 'tension': is required"),
    ("finger,tension\nleft,2\n", r"m.csv columns x, y, z: at least one"),
    ("finger,tension,x,y\nleft,2,0.1,0.2\nleft,4,0.1,abc\n", r"^m.csv row 3, column y: must be a number, got 'abc'"),
    ("finger,tension,x,y\nleft,2,0.1\n", r"^m.csv row 2: has 3 cells; the header has 4"),
    ("finger,tension,x,y,colour\nleft,2,0.1,0.1,red\n", r"m.csv column 'colour': unknown column"),
    ("finger,tension,x,y\nleft,-2,0.1,0.1\n", r"m.csv row 2, column tension: a tendon can only pull"),
    ("finger,tension,x,y\nleft,2,,\n", r"m.csv row 2: measures no coordinate"),
    ("# only a comment\n", r"m.csv: is empty"),
])
def test_bad_measurement_files_are_refused_naming_row_and_column(text, match):
    with pytest.raises(DesignError, match=match):
        parse_measurements(text, "m.csv")


def test_measurement_file_with_comments_missing_z_and_empty_cells():
    data = parse_measurements("# synthetic\nfinger,tension,x,y,fy\nleft,2,0.1,0.2,\n\nright,4,,0.3,-0.5\n", "m.csv")
    assert data.rows == (3, 5) and data.count == 3
    assert np.isnan(data.position[1, 0]) and data.position[1, 1] == 0.3
    assert data.force.tolist() == [[0.0, 0.0, 0.0], [0.0, -0.5, 0.0]]


def test_free_field_bounds_and_scales():
    f = FreeField("x", 2.0, 1.0, 8.0, log=True)
    assert f.from_u(f.to_u(3.0)) == pytest.approx(3.0, rel=1e-15)
    g = FreeField("y", 0.0, -20.0, 20.0)
    assert g.to_u(20.0) == pytest.approx(0.5) and g.from_u(-0.5) == pytest.approx(-20.0)
    for kwargs, match in [(dict(start=9.0, low=1.0, high=8.0), "outside its range"),
                          (dict(start=0.5, low=0.0, high=1.0, log=True), "positive range"),
                          (dict(start=1.0, low=2.0, high=1.0), "low < high")]:
        with pytest.raises(DesignError, match=match):
            FreeField("z", **kwargs)
    with pytest.raises(DesignError, match="named twice"):
        FieldSpace((FreeField("a", 1.0, 0.0, 2.0), FreeField("a", 1.0, 0.0, 2.0)), lambda v: None)


# ============================================================================ the command
def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def test_calibrate_command_json_and_files(exact, tmp_path):
    data = planar(exact, 3)
    lines = ["finger,tension,x,y"] + [f"{f},{t:g},{float(p[0])!r},{float(p[1])!r}" for f, t, p in
                                      zip(data.finger, data.tension, data.position)]
    csv = tmp_path / "m.csv"
    csv.write_text("\n".join(lines) + "\n")
    res = run("calibrate", "paper_power", csv, "--vary", E_FIELD, "--vary", OPTIONS[1], "--json", "--out",
              tmp_path / "out")
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert [f["field"] for f in out["fields"]] == [E_FIELD, R_FIELD]
    for f in out["fields"]:
        assert {"field", "value", "low", "high"} <= set(f) and f["low"] < TRUTH[f["field"]] < f["high"]
    assert len(out["points"]) == 12 and out["points"][0]["residual"][2] is None  # z not measured
    rms = np.sqrt(np.mean([r ** 2 for p in out["points"] for r in p["residual"][:2]]))
    assert out["residual_rms"] == pytest.approx(rms, rel=1e-9)
    assert "Gaussian" in out["intervals"]
    for name in ("calibration.json", "calibration.png", "calibrated.toml"):
        assert (tmp_path / "out" / name).stat().st_size > 100
    assert DesignDocument.load(tmp_path / "out" / "calibrated.toml").get(E_FIELD) == [
        pytest.approx(out["fields"][0]["value"], rel=1e-15)]


def test_calibrate_command_errors_and_exit_codes(tmp_path):
    csv = tmp_path / "m.csv"
    csv.write_text("finger,tension,x,y\nleft,4,-0.027,0.1026\nthumb,8,-0.01,0.095\n")
    res = run("calibrate", "paper_power", csv, "--vary", E_FIELD)
    assert res.exit_code == 1 and "m.csv row 3, column finger: unknown finger 'thumb'" in res.output
    res = run("calibrate", "paper_power", csv, "--vary", "joints.medium.lenght")
    assert res.exit_code == 1 and "joints.medium.lenght: no such field" in res.output and "did you mean" in res.output
    res = run("calibrate", "paper_power", tmp_path / "absent.csv", "--vary", E_FIELD)
    assert res.exit_code == 1 and "absent.csv: cannot be read" in res.output
    res = run("calibrate", "paper_power", csv)
    assert res.exit_code == 1 and "--vary" in res.output


# ============================================================================ catalogue fits
from softrigid.design.calibration import fit_bending, fit_tensile  # noqa: E402
from softrigid.io.catalogue import load_catalogue  # noqa: E402

SETTINGS = np.array([20.0, 40.0, 70.0, 100.0])
MODULI = np.array([1.75e6, 3.02e6, 4.65e6, 6.22e6])


def tensile_data(noise, seed=0, plastic=True):
    """Each setting: strains 0..10 %, linear to 5 % then softening (a plateau), a 0.02 MPa preload."""
    rng = np.random.default_rng(seed)
    rows = []
    for s, e in zip(SETTINGS, MODULI):
        strain = np.linspace(0.0, 0.10, 21)
        stress = e * strain + 2e4
        if plastic:
            stress = np.where(strain > 0.05, e * 0.05 + 2e4 + 0.2 * e * (strain - 0.05), stress)
        rows += [(s, a, b) for a, b in zip(strain, stress + rng.normal(0.0, noise, strain.shape))]
    return np.array(rows).T


def test_tensile_fit_gives_the_initial_slope():
    setting, strain, stress = tensile_data(noise=0.0)
    fit = fit_tensile(setting, strain, stress, max_strain=0.05)
    # exact linear data below 5 %: the closed-form slope to rounding
    assert fit.modulus == pytest.approx(MODULI, rel=1e-10)
    assert fit.points.tolist() == [11] * 4
    # past the linear part the slope is lower: including it must bias the modulus down (the limit matters)
    assert np.all(fit_tensile(setting, strain, stress, max_strain=0.10).modulus < 0.9 * MODULI)
    noisy = fit_tensile(*tensile_data(noise=5e3, seed=1))
    # 20 data sets x 4 settings: P(at most 70 of 80 intervals hold the truth | p = 0.95) = 0.7 %, fixed seeds
    hits = sum(int(np.sum((f.low < MODULI) & (MODULI < f.high)))
               for f in (fit_tensile(*tensile_data(noise=5e3, seed=k)) for k in range(20)))
    assert hits >= 71, hits
    # the width a 5 kPa noise gives: 2 t_{0.975, 9} sigma / sqrt(Sxx), Sxx of the 11 strains 0..5 %; the estimated
    # s of 9 degrees of freedom lies within [0.36, 1.8] sigma with 99.9 % probability (sqrt of chi2_9 / 9)
    sxx = np.sum((np.linspace(0.0, 0.05, 11) - 0.025) ** 2)
    expected = 2 * 2.2622 * 5e3 / np.sqrt(sxx)
    assert np.all((0.36 * expected < noisy.high - noisy.low) & (noisy.high - noisy.low < 1.8 * expected))


def test_bending_fit_is_the_three_point_closed_form():
    rows = []
    for s, e in zip(SETTINGS, MODULI):
        for span, b, h in [(0.04, 0.01, 0.004), (0.05, 0.012, 0.003)]:  # two specimen geometries per setting
            d = np.linspace(2e-4, 2e-3, 6)
            force = 48 * e * (b * h**3 / 12) * d / span**3  # F = 48 E I d / L^3
            rows += [(s, span, b, h, f, dd) for f, dd in zip(force, d)]
    cols = np.array(rows).T
    fit = fit_bending(*cols)
    assert fit.modulus == pytest.approx(MODULI, rel=1e-12)
    # one point by hand: E = F L^3 / (48 I d)
    s, span, b, h, f, d = cols[:, 0]
    assert f * span**3 / (48 * (b * h**3 / 12) * d) == pytest.approx(MODULI[0], rel=1e-12)
    # coverage of the 95 % intervals over 20 noisy data sets x 4 settings (force noise of 0.5 % of the largest
    # force, constant as the fit assumes): P(at most 70 of 80 | p = 0.95) = 0.7 %, fixed seeds
    hits = 0
    for seed in range(20):
        noisy = cols.copy()
        noisy[4] += np.random.default_rng(seed).normal(0.0, 0.005 * cols[4].max(), noisy.shape[1])
        nf = fit_bending(*noisy)
        hits += int(np.sum((nf.low < MODULI) & (MODULI < nf.high)))
    assert hits >= 71, hits


def test_catalogue_fit_refuses_non_monotone_moduli_and_bad_data():
    setting, strain, stress = tensile_data(noise=0.0)
    swap = setting.copy()
    swap[setting == 40.0], swap[setting == 70.0] = 70.0, 40.0  # 40 % now stiffer than 70 %
    with pytest.raises(DesignError, match=r"fill_density 70: the fitted modulus 3.02 MPa breaks the monotone order"):
        fit_tensile(swap, strain, stress).catalogue()
    with pytest.raises(DesignError, match=r"setting 20: needs at least 3 points with strain <= 0.001"):
        fit_tensile(setting, strain, stress, max_strain=0.001)
    with pytest.raises(DesignError, match="at least two print settings"):
        fit_tensile(np.full(5, 20.0), strain[:5], stress[:5])
    with pytest.raises(DesignError, match="span: must be positive"):
        fit_bending([20, 40], [0.0, 0.04], [0.01] * 2, [0.004] * 2, [1.0] * 2, [1e-3] * 2)


def test_catalogue_fit_command_writes_a_loadable_catalogue(tmp_path):
    setting, strain, stress = tensile_data(noise=5e3, seed=4)
    tests = tmp_path / "tensile.csv"
    tests.write_text("infill,strain,stress\n" + "".join(f"{a:g},{b!r},{c!r}\n" for a, b, c in
                                                        zip(setting, strain.tolist(), stress.tolist())))
    res = run("catalogue", "fit", tests, "--kind", "tensile", "--out", tmp_path / "cat.toml", "--json")
    assert res.exit_code == 0, res.output
    levels = json.loads(res.stdout)["levels"]
    cat = load_catalogue(tmp_path / "cat.toml")
    assert cat.setting.tolist() == SETTINGS.tolist()
    assert cat.youngs_modulus.tolist() == [lv["youngs_modulus"] for lv in levels]
    assert cat.youngs_modulus == pytest.approx(MODULI, rel=0.03)  # 5 kPa noise on ~100 kPa stresses
    res = run("catalogue", "fit", tests, "--kind", "bending")
    assert res.exit_code == 1 and "column 'span': is required for bending tests" in res.output
    tests.write_text("infill,strain,stress\n20,0.01,x\n")
    res = run("catalogue", "fit", tests, "--kind", "tensile")
    assert res.exit_code == 1 and "tensile.csv row 2, column stress: must be a number" in res.output


def test_shipped_synthetic_examples_give_their_known_values_back(tmp_path):
    # made by tools/gen_calibration_examples.py from known values (its docstring); each must lie in its interval
    res = run("calibrate", "paper_power", "paper_power_camera", "--vary", E_FIELD, "--vary", OPTIONS[1], "--json")
    assert res.exit_code == 0, res.output
    for f in json.loads(res.stdout)["fields"]:
        assert f["low"] < TRUTH[f["field"]] < f["high"], f
    for kind in ("tensile", "bending"):
        res = run("catalogue", "fit", f"tpu_{kind}", "--kind", kind, "--json")
        assert res.exit_code == 0, res.output
        for level, e in zip(json.loads(res.stdout)["levels"], MODULI):
            assert level["low"] < e < level["high"], (kind, level)


def test_an_infill_level_is_fitted_through_the_catalogue(doc, exact):
    # the data's medium joints are 2.7 MPa: the sample catalogue's setting for it (between 30 % and 40 %)
    from softrigid.design.catalogue import SAMPLE_CATALOGUE

    fit = calibrate(space(doc, "materials.tpu_302.infill", R_FIELD + "=0.004:0.0075"), planar(exact, 3))
    want = float(SAMPLE_CATALOGUE.setting_for(2.7e6))
    assert 30.0 < want < 40.0 and fit.low[0] < want < fit.high[0]
    assert not fit.fields[0].log  # an infill setting is searched linearly
    fitted = doc.assign({"materials.tpu_302.infill": fit.values[0]})
    assert fitted.get(E_FIELD)[0] == pytest.approx(float(SAMPLE_CATALOGUE.modulus(fit.values[0])), rel=1e-12)


def test_calibrate_output_that_cannot_be_written_exits_4(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    res = run("calibrate", "paper_power", "paper_power_camera", "--vary", E_FIELD, "--out", blocker / "sub")
    assert res.exit_code == 4 and "the folder cannot be made" in res.output

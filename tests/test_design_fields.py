"""The synthesis choosing other design fields with the moduli: a rest curvature and a tendon offset
recovered from targets made by designs that have them."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from softrigid.analysis.gripper import CompiledGripper, closing_sweep
from softrigid.app.cli import main
from softrigid.design import SAMPLE_CATALOGUE, Catalogue, synthesize
from softrigid.errors import DesignError
from softrigid.io.targets import load_target_fields, load_targets
from softrigid.io.variables import DesignDocument

PAPER_THREE = Catalogue(SAMPLE_CATALOGUE.setting, SAMPLE_CATALOGUE.youngs_modulus, printable=[20, 40, 100],
                        name="the paper's three printable moduli")
KZ = "joints.medium.rest_strain[2]"


def path_of(assignments, tensions):
    """The left fingertip's path (S, 3) of paper_power with ``assignments``, as a target would hold it."""
    g = DesignDocument.load("paper_power").assign(assignments).gripper()
    model = CompiledGripper.from_gripper(g)
    sweep = closing_sweep(model.chain("left"), np.r_[0.0, tensions], g.gravity)
    assert sweep.all_converged
    return sweep.tip_positions[1:]


def target_file(tmp_path, tensions, points, variables=""):
    rows = ", ".join(f"[{p[0]!r}, {p[1]!r}, {p[2]!r}]" for p in points.tolist())
    path = tmp_path / "target.toml"
    path.write_text(f'design = "paper_power"\nfinger = "left"\n{variables}\n[[targets]]\ntype = "fingertip_path"\n'
                    f"tensions = {list(map(float, tensions))}\npoints = [{rows}]\n")
    return path


def test_rest_curvature_and_moduli_recovered_from_a_path_made_with_them(tmp_path):
    # the medium joints bent at rest by 8 rad/m (about 4.6 deg over each 10 mm joint); the path starts at 0 N, which
    # sees the rest shape alone, and rises to 12 N, which sees the moduli
    tensions = [0.0, 4.0, 8.0, 12.0]
    path = target_file(tmp_path, tensions, path_of({KZ: 8.0}, tensions),
                       f'[[variables]]\nfield = "{KZ}"\nrange = [-20.0, 20.0]\n')
    fields = load_target_fields(path, catalogue=PAPER_THREE)
    assert fields.names == (KZ,) and fields.fields[0].start == 0.0  # the base design is straight
    result = synthesize(load_targets(path), PAPER_THREE, fields=fields)
    # exact targets of a printable design: the printable search finds the paper's moduli, and the continuous
    # search the curvature to its tolerance (1e-8 in a variable scaled by the 40 rad/m range: far below 1e-3)
    assert np.allclose(result.discrete, [6.22e6, 3.02e6, 3.02e6])
    assert result.continuous_field_values[0] == pytest.approx(8.0, abs=1e-3)
    assert result.field_values[0] == pytest.approx(8.0, abs=1e-5)  # refitted with the printable moduli
    assert result.discrete_cost < 1e-8
    g = result.problem.model.gripper
    assert g.finger("left").modules[1].joint.rest_strain[2] == pytest.approx(8.0, abs=1e-3)
    assert g.finger("left").modules[0].joint.rest_strain[2] == 0.0  # the stiff joint stays straight
    record = result.to_dict()
    assert record["fields"][0]["field"] == KZ and record["fields"][0]["start"] == 0.0


def test_tendon_offset_chosen_from_a_list_through_the_command(tmp_path):
    # a path made with 5 mm offsets and the paper's moduli: offset and moduli trade off (the joints bend by about
    # T r / k), but only 5 mm with printable moduli of the paper's three makes the path exactly
    tensions = [3.0, 6.0, 9.0]
    path = target_file(tmp_path, tensions, path_of({"fingers[*].tendon_offset": 0.005}, tensions))
    cat = tmp_path / "cat.toml"
    cat.write_text("setting = [10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0]\n"
                   "youngs_modulus = [1.10e6, 1.75e6, 2.40e6, 3.02e6, 3.60e6, 4.15e6, 4.65e6, 5.15e6, 5.70e6, 6.22e6]\n"
                   "printable = [20.0, 40.0, 100.0]\n")
    res = CliRunner().invoke(main, ["design", str(path), "--catalogue", str(cat), "--vary",
                                    "fingers[*].tendon_offset=0.004,0.005,0.006,0.007", "--json", "--out",
                                    str(tmp_path / "out")])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    (field,) = out["fields"]
    assert field["field"] == "fingers[*].tendon_offset" and field["value"] == 0.005
    assert field["values"] == [0.004, 0.005, 0.006, 0.007]
    assert np.allclose(out["moduli_MPa"], [6.22, 3.02, 3.02])
    assert out["cost"] < 1e-8  # the very design that made the path
    designed = (tmp_path / "out" / "designed.toml").read_text()
    assert "0.005" in designed


def test_design_fields_are_refused_by_name(tmp_path):
    path = target_file(tmp_path, [4.0], path_of({}, [4.0]))
    with pytest.raises(DesignError, match=r"^materials.tpu_302.infill: the synthesis designs every joint's modulus"):
        load_target_fields(path, ["materials.tpu_302.infill"])
    with pytest.raises(DesignError, match=r"^joints.medium.lenght: no such field"):
        load_target_fields(path, ["joints.medium.lenght=0.01:0.02"])
    bad = target_file(tmp_path, [4.0], path_of({}, [4.0]),
                      '[[variables]]\nfield = "links.phalanx.length"\nrange = [-0.01, 0.03]\n')
    with pytest.raises(DesignError, match=r"^links.phalanx.length: the value -0.01 is refused"):
        load_target_fields(bad)
    assert load_target_fields(target_file(tmp_path, [4.0], path_of({}, [4.0]))) is None
    res = CliRunner().invoke(main, ["design", str(path), "--vary", "fingers[9].tendon_offset=0.004:0.006"])
    assert res.exit_code == 1 and "fingers[9].tendon_offset: index 9 is out of range" in res.output

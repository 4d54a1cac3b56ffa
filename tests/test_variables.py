"""Design variables: field paths into design files, values set and validated by the design's own rules."""

import math

import numpy as np
import pytest

from softrigid.design.catalogue import SAMPLE_CATALOGUE
from softrigid.errors import DesignError
from softrigid.io.design import load_design
from softrigid.io.variables import DesignDocument, Variable, format_field, parse_field


@pytest.fixture(scope="module")
def doc():
    return DesignDocument.load("paper_power")


@pytest.mark.parametrize("path, keys", [
    ("materials.tpu_622.youngs_modulus", ("materials", "tpu_622", "youngs_modulus")),
    ("fingers[*].tendon_offset[2]", ("fingers", "*", "tendon_offset", 2)),
    ("joints.medium.section.thickness", ("joints", "medium", "section", "thickness")),
    ("fingers[1].base_position[0]", ("fingers", 1, "base_position", 0)),
])
def test_field_paths_round_trip(path, keys):
    assert parse_field(path) == keys
    assert format_field(keys) == path


@pytest.mark.parametrize("bad", ["", "a..b", "fingers[x].name", "fingers[0]tendon", ".a"])
def test_malformed_paths_are_refused(bad):
    with pytest.raises(DesignError, match="field path"):
        parse_field(bad)


def test_unchanged_document_gives_the_design(doc):
    g0, g1 = load_design("paper_power"), doc.assign({}).gripper()
    assert g1.fingers[0].modules[0].joint.material.youngs_modulus == g0.fingers[0].modules[0].joint.material.youngs_modulus


def test_star_expands_to_every_finger_and_sets_every_entry(doc):
    assert doc.resolve("fingers[*].tendon_offset") == [("fingers", 0, "tendon_offset"), ("fingers", 1, "tendon_offset")]
    g = doc.assign({"fingers[*].tendon_offset": 0.0045}).gripper()
    for f in g.fingers:
        assert f.tendon.offsets == (0.0045,) * 3


def test_one_entry_of_a_list_field(doc):
    d = doc.assign({"fingers[0].tendon_offset": [0.006, 0.005, 0.004]})
    g = d.assign({"fingers[0].tendon_offset[2]": 0.003}).gripper()
    assert g.fingers[0].tendon.offsets == (0.006, 0.005, 0.003)
    assert g.fingers[1].tendon.offsets == (0.006,) * 3
    with pytest.raises(DesignError, match=r"fingers\[0\].tendon_offset: needs 3 values"):
        d.assign({"fingers[0].tendon_offset": [0.1, 0.2]})


def test_geometry_fields_reach_the_model(doc):
    g = doc.assign({"joints.medium.section.thickness": 0.006, "links.phalanx.length": 0.03}).gripper()
    j = g.fingers[0].modules[1].joint
    assert j.section.half_height == pytest.approx(0.003, rel=1e-12)  # thickness 6 mm -> half 3 mm
    assert j.section.area == pytest.approx(0.015 * 0.006, rel=1e-12)  # the 15 x 6 mm rectangle
    assert g.fingers[0].modules[0].link.length == 0.03
    assert g.fingers[0].modules[0].joint.section.half_height == pytest.approx(0.004)  # "stiff" joint untouched


def test_infill_goes_through_the_catalogue(doc):
    assert doc.get("materials.tpu_302.infill") == [pytest.approx(40.0, abs=1e-9)]  # 3.02 MPa is 40 % in the sample
    g = doc.assign({"materials.tpu_302.infill": 70.0}).gripper()
    assert g.fingers[0].modules[1].joint.material.youngs_modulus == pytest.approx(4.65e6, rel=1e-12)
    with pytest.raises(DesignError, match="no extrapolation"):
        doc.assign({"materials.tpu_302.infill": 120.0})


def test_unknown_fields_are_refused_by_name_with_a_suggestion(doc):
    with pytest.raises(DesignError, match=r"^materials.tpu_62.youngs_modulus: no such field.*did you mean materials.tpu_622"):
        doc.resolve("materials.tpu_62.youngs_modulus")
    with pytest.raises(DesignError, match=r"fingers\[5\].tendon_offset: index 5 is out of range: fingers has 2"):
        doc.resolve("fingers[5].tendon_offset")
    with pytest.raises(DesignError, match="is text, not a number"):
        doc.resolve("fingers[0].name")


def test_values_the_design_refuses_are_named(doc):
    with pytest.raises(DesignError, match=r"^materials.tpu_622.youngs_modulus: the value -1 is refused.*must be positive"):
        doc.check([Variable("materials.tpu_622.youngs_modulus", -1.0, 5e6)])
    with pytest.raises(DesignError, match=r"joints.medium.pieces: is a whole number"):
        doc.assign({"joints.medium.pieces": 2.5})
    doc.check([Variable("joints.medium.pieces", values=(1, 2, 3))])  # counts are fine


def test_variable_ranges_and_sampling():
    v = Variable("x", 1e6, 8e6, scale="log")
    assert v.at(np.array([0.0, 1.0])) == pytest.approx([1e6, 8e6], rel=1e-14)
    assert v.at(0.5) == pytest.approx(math.sqrt(8e12), rel=1e-14)  # log scale: the middle is the geometric mean
    assert Variable("x", 0.0, 2.0).at(0.25) == pytest.approx(0.5)
    w = Variable("y", values=(0.004, 0.005, 0.006))
    assert list(w.at(np.array([0.0, 0.34, 0.99, 1.0]))) == [0.004, 0.005, 0.006, 0.006]
    assert list(v.grid(4)) == pytest.approx([1e6, 2e6, 4e6, 8e6], rel=1e-12)
    for kwargs, match in [(dict(low=2.0, high=1.0), "low < high"), (dict(low=-1.0, high=1.0, scale="log"), "positive"),
                          (dict(), "exactly one"), (dict(values=()), "non-empty"), (dict(low=0.0, high=1.0, scale="cubic"),
                                                                                      "linear")]:
        with pytest.raises(DesignError, match=match):
            Variable("z", **kwargs)


def test_variable_from_a_space_file_table():
    v = Variable.from_table({"field": "materials.tpu_622.youngs_modulus", "range": [1e6, 8e6], "scale": "log"})
    assert (v.low, v.high, v.scale) == (1e6, 8e6, "log")
    with pytest.raises(DesignError, match=r"variables\[0\].bounds: unknown key"):
        Variable.from_table({"field": "a", "bounds": [1, 2]})


def test_rest_curvature_is_a_variable_even_where_the_file_leaves_it_out(doc):
    # paper_power writes no rest_strain: it defaults to the straight, unstretched joint [k; p] = [0 0 0 1 0 0]
    assert doc.get("joints.medium.rest_strain") == [[0.0, 0.0, 0.0, 1.0, 0.0, 0.0]]
    g = doc.assign({"joints.medium.rest_strain[2]": 5.0}).gripper()  # kz: 5 rad/m of rest bending
    assert g.fingers[0].modules[1].joint.rest_strain[2] == 5.0
    assert g.fingers[0].modules[0].joint.rest_strain[2] == 0.0

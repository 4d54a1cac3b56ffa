"""Design files: the built-in examples load, and bad input is named field by field."""

import numpy as np
import pytest

from softrigid.errors import DesignError
from softrigid.examples import example_names, example_path
from softrigid.io.design import load_design, loads_design

BASE = example_path("paper_power").read_text()


def with_change(old, new):
    assert old in BASE, old
    return BASE.replace(old, new, 1)


def test_builtin_examples_have_the_papers_moduli():
    assert {"paper_power", "paper_pinch"} <= set(example_names())
    power, pinch = load_design("paper_power"), load_design("paper_pinch")
    for gripper, moduli in ((power, [6.22e6, 3.02e6, 3.02e6]), (pinch, [1.75e6, 6.22e6, 6.22e6])):
        assert [f.name for f in gripper.fingers] == ["left", "right"]
        for finger in gripper.fingers:
            assert [m.joint.material.youngs_modulus for m in finger.modules] == moduli
            assert finger.modules[0].joint.strain_modes == ("kx", "ky", "kz", "px", "py", "pz")
        assert gripper.actuation == "differential" and gripper.gravity == (0.0, -9.81, 0.0)
    # the two fingers face each other: local y (closing side) points to the palm centre
    left, right = power.fingers
    assert np.allclose(left.base_pose[:3, 1], [1, 0, 0], atol=1e-12)
    assert np.allclose(right.base_pose[:3, 1], [-1, 0, 0], atol=1e-12)


@pytest.mark.parametrize("old, new, field, reason", [
    ("youngs_modulus = 6.22e6", "youngs_modulus = -6.22e6", "materials.tpu_622.youngs_modulus", "must be positive"),
    ("poisson_ratio = 0.45\ndensity = 1200.0\n\n[materials.tpu_302]", "poisson_ratio = 0.7\ndensity = 1200.0\n\n[materials.tpu_302]",
     "materials.tpu_622.poisson_ratio", "(-1, 0.5]"),
    ('strain_modes = ["kx", "ky", "kz", "px", "py", "pz"]', 'strain_modes = ["kx", "kq"]', "joints.stiff.strain_modes[1]", "unknown strain mode 'kq'"),
    ('material = "tpu_622"', 'material = "tpu_999"', "joints.stiff.material", "unknown material 'tpu_999'"),
    ('modules = [{ joint = "stiff"', 'modules = [{ joint = "stif"', "fingers[0].modules[0].joint", "unknown joint 'stif'"),
    ("tendon_offset = 0.006", "tendon_offset = 0.009", "fingers[0].tendon_offset[0]", "leaves the section of link 0"),
    ("tendon_offset = 0.006", "tendon_offset = 0.0", "fingers[0].tendon_offset", "no moment arm"),
    ("tendon_offset = 0.006", "tendon_offset = []", "fingers[0].tendon_offset", "routed through nothing"),
    ("width = 0.015, thickness = 0.008", "width = 0.015, thickness = 0.0", "joints.stiff.section.thickness", "must be positive"),
    ("pieces = 2", "pieces = 0", "joints.stiff.pieces", "whole number >= 1"),
    ('type = "soft"', 'type = "hinge"', "joints.stiff.type", "unknown joint type 'hinge'"),
    ('mode = "differential"', 'mode = "magic"', "actuation.mode", "unknown mode 'magic'"),
    ("mass = 0.005", "mas = 0.005", "links.phalanx.mas", "unknown key"),
    ('name = "right"', 'name = "left"', "fingers[1].name", "used by another finger"),
])
def test_bad_fields_are_named(old, new, field, reason):
    with pytest.raises(DesignError) as err:
        loads_design(with_change(old, new))
    assert err.value.field == field
    assert reason in err.value.reason


def test_revolute_joints_and_custom_sections_load():
    text = """
    [materials.m]
    youngs_modulus = 2e6
    shear_modulus = 0.7e6
    [joints.pin]
    type = "revolute"
    stiffness = 0.05
    rest_angle = 0.1
    [joints.rod]
    material = "m"
    length = 0.02
    section = { shape = "custom", area = 1e-5, second_moment_y = 2e-11, second_moment_z = 1e-11, torsion_constant = 3e-11 }
    strain_modes = ["kz", "px"]
    pieces = 2
    [links.l]
    length = 0.03
    [[fingers]]
    name = "f"
    modules = [{ joint = "pin", link = "l" }, { joint = "rod" }]
    tendon_offset = [0.004, 0.0]
    """
    g = loads_design(text)
    j0, j1 = g.fingers[0].modules[0].joint, g.fingers[0].modules[1].joint
    assert j0.stiffness == 0.05 and j0.rest_angle == 0.1
    assert j1.dof == 4 and j1.section.second_moment_z == 1e-11
    assert j1.material.poisson_ratio == pytest.approx(2e6 / 1.4e6 - 1)


def test_invalid_toml_and_missing_file_are_reported():
    with pytest.raises(DesignError, match="not valid TOML"):
        loads_design("[[fingers]\n")
    with pytest.raises(DesignError, match="no design file"):
        load_design("no/such/file.toml")


def test_toml_writer_round_trips_and_keeps_number_arrays_on_one_line():
    import numpy as np

    from softrigid.errors import DesignError
    from softrigid.io._fields import dumps_toml
    from softrigid.io.design import tomllib  # the standard library's, or tomli before Python 3.11

    tables = {"a": np.array([1.5, -2.0]), "m": [[1, 0], [0, 1]], "s": ["x[y", "z"], "t": {"k": (0.1, np.float64(2))}}
    text = dumps_toml(tables, "two\nlines")
    assert text.startswith("# two\n# lines\n")
    assert "a = [1.5, -2.0]\n" in text and "k = [0.1, 2.0]\n" in text
    assert tomllib.loads(text) == {"a": [1.5, -2.0], "m": [[1, 0], [0, 1]], "s": ["x[y", "z"], "t": {"k": [0.1, 2.0]}}
    with pytest.raises(DesignError, match="non-finite"):
        dumps_toml({"e": float("nan")})

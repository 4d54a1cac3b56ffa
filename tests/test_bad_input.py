"""Bad input gets a clear error naming what is wrong, never a traceback: in the library
(the error types of softrigid.errors) and on the command line (``error: ...`` and the
documented exit codes)."""

import sys

import pytest
from click.testing import CliRunner

from softrigid.app import cli
from softrigid.app.cli import main
from softrigid.errors import (
    DesignError,
    MissingDependencyError,
    OutputError,
    UnstableEquilibriumError,
)
from softrigid.examples import example_path
from softrigid.io.design import load_design, loads_design

BASE = example_path("paper_power").read_text()
MODULE = '{ joint = "medium", link = "phalanx" }, { joint = "medium", link = "phalanx" }]'


def changed(old, new, count=1):
    assert old in BASE, old
    return BASE.replace(old, new, count)


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.mark.parametrize("old, new, field, reason", [
    # names must be names: these were TypeError: unhashable type 'list' / 'dict'
    (MODULE, '{ joint = ["medium"], link = "phalanx" }, { joint = "medium", link = "phalanx" }]',
     "fingers[0].modules[1].joint", "must be a joint name, got a list"),
    (MODULE, '{ joint = "medium", link = { name = "phalanx" } }, { joint = "medium", link = "phalanx" }]',
     "fingers[0].modules[1].link", "must be a link name, got a table"),
    ('material = "tpu_622"', 'material = ["tpu_622"]', "joints.stiff.material", "must be a material name, got a list"),
    ('name = "left"', 'name = ["left"]', "fingers[0].name", "must be a finger name, got a list"),
    ('type = "soft"', 'type = { kind = "soft" }', "joints.stiff.type", "got a table"),
    ('mode = "differential"', 'mode = ["differential"]', "actuation.mode", "got a list"),
    ('strain_modes = ["kx", "ky", "kz", "px", "py", "pz"]', 'strain_modes = ["kx", ["ky"]]',
     "joints.stiff.strain_modes[1]", "must be a strain mode name"),
    ('name = "paper-power"', "name = 3", "name", "must be text, got a number"),
    # numbers must be numbers, not text or booleans (they were silently converted)
    ("length = 0.010", 'length = "0.010"', "joints.stiff.length", "must be a number in m, got text"),
    ("mass = 0.005", "mass = true", "links.phalanx.mass", "must be a number in kg, got a boolean"),
    ("pieces = 2", "pieces = true", "joints.stiff.pieces", "whole number"),
    ("tendon_offset = 0.006", "tendon_offset = [0.006, [0.006], 0.006]", "fingers[0].tendon_offset[1]", "must be a number"),
    ("base_position = [-0.045, 0.0, 0.0]", "base_position = [-0.045, 0.0]", "fingers[0].base_position",
     "must be a list of 3 numbers, got a list of 2"),
    # huge and tiny numbers: this one was an OverflowError in the rectangle section
    ("width = 0.015, thickness", "width = 1e300, thickness", "joints.stiff.section.width", "too large"),
    ("width = 0.015, thickness", "width = 5e-324, thickness", "joints.stiff.section.width", "too small"),
    ("youngs_modulus = 6.22e6", "youngs_modulus = 1e300", "materials.tpu_622.youngs_modulus", "too large"),
    ("base_position = [-0.045, 0.0, 0.0]", "base_position = [-0.045, 1.7e308, 0.0]", "fingers[0].base_position[1]",
     "out of range"),
    ("base_rpy = [3.141592653589793, 0.0, 1.5707963267948966]", "base_rpy = [180.0, 0.0, 90.0]",
     "fingers[0].base_rpy[0]", "at most 6.28319 rad"),
    ("pieces = 2", "pieces = 9223372036854775807", "joints.stiff.pieces", "at most 100"),
    ("gravity = [0.0, -9.81, 0.0]", "gravity = [0.0, -1e300, 0.0]", "gravity[1]", "out of range"),
    ("length = 0.025", "length = 0.025\ninertia = [[1, 0, 0], [0, 1], [0, 0, 1]]", "links.phalanx.inertia[1]",
     "must be a list of 3 numbers"),
    # the field path is given once (it was links.phalanx.links.phalanx.length)
    ("length = 0.025\n", "\n", "links.phalanx.length", "is required"),
    ("materials.tpu_622]", "materials.tpu_622]\ndescription = 1", "materials.tpu_622.description", "must be text"),
])
def test_bad_values_are_named_with_their_field(old, new, field, reason):
    with pytest.raises(DesignError) as err:
        loads_design(changed(old, new))
    assert err.value.field == field, str(err.value)
    assert reason in err.value.reason, str(err.value)


def test_a_top_level_table_of_the_wrong_type_and_an_unreadable_file(tmp_path):
    with pytest.raises(DesignError, match=r"^materials: must be a table of named materials.*got a number"):
        loads_design("materials = 1.5\n" + BASE.split("[materials.tpu_622]")[0])
    with pytest.raises(DesignError, match="cannot read"):
        load_design(tmp_path)  # a folder
    binary = tmp_path / "design.toml"
    binary.write_bytes(b"\xff\xfe\x00name")
    with pytest.raises(DesignError, match="not a text"):
        load_design(binary)


def test_validate_prints_error_with_the_field_path_and_exits_1(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(changed(MODULE, '{ joint = ["medium"], link = "phalanx" }, { joint = "medium", link = "phalanx" }]'))
    res = run("validate", bad)
    assert res.exit_code == cli.EXIT_BAD_INPUT == 1
    assert res.exception is None or isinstance(res.exception, SystemExit)
    assert f"error: {bad}: fingers[0].modules[1].joint: must be a joint name, got a list" in res.stderr
    assert "Traceback" not in res.output


def test_usage_errors_and_bad_values_on_the_command_line_exit_1():
    res = run("solve", "paper_power", "--tension", "-1")
    assert res.exit_code == 1 and "error: tension: a tendon can only pull" in res.stderr
    res = run("solve", "paper_power", "--tension", "ten")
    assert res.exit_code == 1 and "Invalid value for '--tension'" in res.stderr
    assert run("no-such-command").exit_code == 1
    res = run("solve", "no_such_design")
    assert res.exit_code == 1 and "error: no_such_design: no design file 'no_such_design'" in res.stderr


def test_export_into_a_folder_that_cannot_be_made_exits_4(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    res = run("export", "paper_pinch", "--stl", "--out", blocker / "parts")
    assert res.exit_code == cli.EXIT_OUTPUT == 4
    assert f"error: cannot write {blocker / 'parts'}: the folder cannot be made" in res.stderr
    assert "Traceback" not in res.output
    res = run("analyze", "paper_power", "--tension", "5", "--out", blocker / "analysis")
    assert res.exit_code == 4 and "error: cannot write" in res.stderr


def test_the_library_exports_raise_output_errors(tmp_path):
    from softrigid.export import export_3mf, export_mjcf, export_stl

    blocker = tmp_path / "a_file"
    blocker.write_text("")
    g = load_design("paper_pinch")
    for write in (lambda: export_stl(g, blocker), lambda: export_3mf(g, blocker / "x"),
                  lambda: export_mjcf(g, blocker / "x" / "g.xml")):
        with pytest.raises(OutputError) as err:
            write()
        assert isinstance(err.value, OSError) and str(blocker) in err.value.path


def test_stl_export_without_manifold3d_refuses_instead_of_writing_links_without_channels(tmp_path, monkeypatch):
    import softrigid.export.meshes as meshes

    monkeypatch.setattr(meshes, "boolean_engine_available", lambda: False)
    out = tmp_path / "parts"
    res = run("export", "paper_pinch", "--stl", "--out", out)
    assert res.exit_code == cli.EXIT_MISSING_DEPENDENCY == 3
    assert "error: " in res.stderr and "needs the package 'manifold3d'" in res.stderr
    assert "pip install manifold3d" in res.stderr
    assert not list(out.glob("*.stl"))  # nothing half-done
    with pytest.raises(MissingDependencyError) as err:
        meshes.part_meshes(load_design("paper_pinch"))
    assert err.value.package == "manifold3d" and err.value.install_hint == "pip install manifold3d"
    assert isinstance(err.value, ImportError)
    # asking for no channels on purpose still works
    assert meshes.part_meshes(load_design("paper_pinch"), cut_holes=False)


def test_mesh_export_without_trimesh_gives_the_pip_command(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "trimesh", None)  # import trimesh raises ImportError
    res = run("export", "paper_pinch", "--3mf", "--out", tmp_path)
    assert res.exit_code == 3 and "pip install trimesh manifold3d" in res.stderr


def unstable_design(tmp_path):
    # heavy phalanges balanced upright at zero tension: an equilibrium, but an unstable one
    path = tmp_path / "top_heavy.toml"
    path.write_text(changed("mass = 0.005", "mass = 2.0"))
    return path


def test_ellipsoids_of_an_unstable_equilibrium_have_their_own_error(tmp_path):
    from softrigid.analysis.ellipsoids import fingertip_ellipsoids
    from softrigid.analysis.gripper import CompiledGripper, solve_gripper

    model = CompiledGripper.from_gripper(load_design(unstable_design(tmp_path)))
    eq = solve_gripper(model, 0.0)["left"]
    assert eq.converged and not eq.stable
    with pytest.raises(UnstableEquilibriumError) as err:
        fingertip_ellipsoids(eq, "tension-held")
    assert err.value.quantity == "tension-held compliance" and err.value.min_eigenvalue < 0
    assert "finger 'left': the equilibrium is unstable" in str(err.value)
    fingertip_ellipsoids(eq, "paper")  # the joint stiffness alone needs no stable equilibrium


def test_analyze_an_unstable_equilibrium_exits_5(tmp_path):
    res = run("analyze", unstable_design(tmp_path), "--tension", "0", "--stiffness", "length-held")
    assert res.exit_code == cli.EXIT_UNSTABLE == 5
    assert "error: finger 'left': the equilibrium is unstable" in res.stderr
    assert "no length-held compliance" in res.stderr


def test_wide_links_pass_the_mesh_check():
    # the boolean's float32 vertices put 2e-8 of the volume off on a 16 cm link: within the check now
    from softrigid.export import part_meshes

    g = loads_design(changed("width = 0.015\n", "width = 0.1625449708940091\n"))
    links = [p for p in part_meshes(g) if p.kind == "link"]  # check=True
    assert links and all(h.cut for p in links for h in p.holes)

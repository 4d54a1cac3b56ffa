"""Exports: lumped gripper, printable meshes (STL, 3MF for PrusaSlicer), MuJoCo model (MJCF)."""

import math
import warnings
import zipfile
import xml.etree.ElementTree as ET
from dataclasses import replace

import numpy as np
import pytest

from softrigid.mechanics import statics
from softrigid.mechanics.chain import Chain
from softrigid.errors import DesignError
from softrigid.export import (
    cylinder_volume_deficit,
    export_3mf,
    export_mjcf,
    export_stl,
    lumped_gripper,
    lumped_stiffness,
    mjcf_string,
    part_meshes,
    resolve_infill,
)
from softrigid.export.meshes import MODEL_FILE, PRUSA_CONFIG_FILE
from softrigid.io.design import load_design
from softrigid.model import Finger, Gripper, Material, Module, RevoluteJoint, RigidLink, Section, SoftJoint, Tendon
from validation.mujoco_statics import mujoco_equilibrium, mujoco_settle

DESIGNS = ("paper_power", "paper_pinch")
TENSIONS = (2.0, 5.0, 8.0)
NS = {"m": "http://schemas.microsoft.com/3dmanufacturing/core/2015/02"}
TIGHT = statics.SolverOptions(tolerance=1e-14)


@pytest.fixture(scope="module", params=DESIGNS)
def design(request):
    return load_design(request.param)


def small_gripper(section=None, modes=("kx", "ky", "kz"), rest_strain=None, link=True, offsets=(0.003,)):
    """One finger, two modules, for edge cases."""
    tpu = Material.from_poisson("tpu", 3e6, 0.45, 1200.0)
    kwargs = {} if rest_strain is None else {"rest_strain": rest_strain}
    joint = SoftJoint(0.01, section or Section.rectangle(0.015, 0.008), tpu, modes, **kwargs)
    modules = (Module(joint, RigidLink(0.02, 0.004) if link else None), Module(joint, RigidLink(0.02, 0.004)))
    return Gripper((Finger("f", modules, Tendon(offsets)),), name="small")


# ============================================================================ lumped
def test_lumped_gripper_keeps_lengths_masses_and_tendon(design):
    lumped = lumped_gripper(design)
    assert lumped.gravity == design.gravity and lumped.actuation == design.actuation
    for soft, hinge in zip(design.fingers, lumped.fingers):
        assert hinge.length == pytest.approx(soft.length, rel=1e-15)
        assert hinge.tendon == soft.tendon
        np.testing.assert_array_equal(hinge.base_pose, soft.base_pose)
        for ms, mh in zip(soft.modules, hinge.modules):
            j = ms.joint
            assert isinstance(mh.joint, RevoluteJoint)
            assert mh.joint.stiffness == pytest.approx(j.material.youngs_modulus * j.section.second_moment_z / j.length,
                                                       rel=1e-15)
            assert mh.joint.stiffness == lumped_stiffness(j) == pytest.approx(j.bending_stiffness)
            assert mh.link.length == pytest.approx(j.length + ms.link.length)
            assert mh.link.mass == ms.link.mass
            np.testing.assert_allclose(mh.link.center_of_mass, np.add(ms.link.center_of_mass, (j.length, 0, 0)))
            assert (mh.link.height, mh.link.width) == (ms.link.height, ms.link.width)
            np.testing.assert_array_equal(mh.link.inertia, ms.link.inertia)


def test_lumped_closing_without_gravity_is_the_pulley_formula(design):
    """q_i = T r_i / k_i exactly for hinges crossed at a constant moment arm."""
    for finger in lumped_gripper(design).fingers:
        eq = statics.solve(Chain.from_finger(finger), 5.0, (0.0, 0.0, 0.0), options=TIGHT)
        k = np.array([m.joint.stiffness for m in finger.modules])
        np.testing.assert_allclose(eq.q, 5.0 * np.asarray(finger.tendon.offsets) / k, rtol=1e-12, atol=0)


def test_lumped_mid_hinge_and_joint_mass():
    g = load_design("paper_power")
    mid = lumped_gripper(g, hinge="mid", include_joint_mass=True)
    for soft, hinge in zip(g.fingers, mid.fingers):
        lj = [m.joint.length for m in soft.modules]
        # the base moves by half the first joint, the finger still ends at the same place
        shift = soft.base_pose[:3, :3] @ np.array([lj[0] / 2, 0, 0])
        np.testing.assert_allclose(hinge.base_pose[:3, 3], soft.base_pose[:3, 3] + shift, atol=1e-15)
        assert hinge.length + lj[0] / 2 == pytest.approx(soft.length)
        joint_mass = sum(m.joint.mass_per_length * m.joint.length for m in soft.modules)
        total = sum(m.link.mass for m in hinge.modules)
        # the first half of joint 0 rides on the palm
        assert total == pytest.approx(sum(m.link.mass for m in soft.modules) + joint_mass - joint_mass / 6)
        assert [m.link.length for m in hinge.modules] == pytest.approx([0.005 + 0.025 + 0.005] * 2 + [0.030])


def test_lumped_errors_name_the_field():
    with pytest.raises(DesignError, match=r"fingers\[0\]\.modules\[0\]\.joint\.strain_modes.*no kz"):
        lumped_gripper(small_gripper(modes=("kx", "ky")))
    with pytest.raises(DesignError, match=r"fingers\[0\]\.modules\[0\]\.joint\.rest_strain.*kx"):
        lumped_gripper(small_gripper(rest_strain=(0.5, 0, 0, 1, 0, 0)))
    with pytest.raises(DesignError, match=r"^hinge: unknown"):
        lumped_gripper(small_gripper(), hinge="tip")
    curved = lumped_gripper(small_gripper(rest_strain=(0, 0, 2.0, 1, 0, 0)))
    assert curved.fingers[0].modules[0].joint.rest_angle == pytest.approx(0.02)


# ============================================================================ meshes
@pytest.fixture
def need_trimesh():
    return pytest.importorskip("trimesh")


def test_meshes_are_watertight_with_the_analytic_volume(need_trimesh, design):
    parts = part_meshes(design)  # check=True: PartMesh.check on every part
    modules = sum(len(f.modules) for f in design.fingers)
    assert len(parts) == 2 * modules
    assert len({p.name for p in parts}) == len(parts)
    for p in parts:
        assert p.mesh.is_watertight and p.mesh.is_winding_consistent
        finger = design.finger(p.finger)
        module = finger.modules[p.module]
        if p.kind == "joint":
            s = module.joint.section
            exact = module.joint.length * 2 * s.half_height * 2 * s.half_width * 1e9
            assert p.analytic_volume == pytest.approx(exact, rel=1e-12)
            assert abs(p.volume_error) <= 1e-9 * exact
            np.testing.assert_allclose(p.mesh.extents, np.array([module.joint.length, 2 * s.half_height,
                                                                 2 * s.half_width]) * 1e3, rtol=1e-12)
        else:
            link = module.link
            r, length = 0.75, link.length * 1e3
            box = length * link.height * link.width * 1e6
            assert p.analytic_volume == pytest.approx(box - math.pi * r * r * length, rel=1e-12)
            deficit = cylinder_volume_deficit(r, length, 64)
            # the 64-gon channel is smaller than the circle by exactly this much ...
            assert p.mesh.volume - p.analytic_volume == pytest.approx(deficit, rel=1e-4)
            # ... which is the derived tolerance: (2 pi^3 / 3) r^2 L / n^2, 1.2e-5 of the part
            assert deficit == pytest.approx(2 * math.pi**3 / 3 * r * r * length / 64**2, rel=1e-3)
            assert abs(p.volume_error) <= p.volume_tolerance
            (hole,) = p.holes
            assert hole.cut and hole.y == pytest.approx(finger.tendon.offsets[p.module] * 1e3)
            # the channel opens on both end faces: a 64-gon of radius r around (y, z) at x = 0 and x = L
            v = p.mesh.vertices
            on_circle = np.abs(np.hypot(v[:, 1] - hole.y, v[:, 2] - hole.z) - r) < 1e-6  # mm; boolean round-off ~1e-7
            for x in (0.0, length):
                assert np.count_nonzero(on_circle & (np.abs(v[:, 0] - x) < 1e-6)) == 64


def test_circle_joint_and_uncut_holes(need_trimesh):
    g = small_gripper(section=Section.circle(0.008), link=False, offsets=(0.002,))
    joint, *_ = part_meshes(g, sections=32)
    r, length = 4.0, 10.0
    assert joint.analytic_volume == pytest.approx(math.pi * r * r * length)
    assert joint.volume_error == pytest.approx(-cylinder_volume_deficit(r, length, 32), rel=1e-9)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # cut_holes=False is asked for: no warning
        uncut = part_meshes(small_gripper(), cut_holes=False)
    link = [p for p in uncut if p.kind == "link"][0]
    assert not link.holes[0].cut and link.mesh.volume == pytest.approx(20 * 16 * 15)


def test_mesh_errors_name_the_field(need_trimesh):
    custom = Section(1e-4, 1e-9, 1e-9, 1e-9)
    with pytest.raises(DesignError, match=r"fingers\[0\]\.modules\[0\]\.joint\.section\.shape.*'custom'"):
        part_meshes(small_gripper(section=custom))
    with pytest.raises(DesignError, match=r"fingers\[0\]\.tendon_offset\[0\].*breaks through"):
        part_meshes(small_gripper(offsets=(0.0075,)))
    with pytest.raises(DesignError, match=r"sections"):
        part_meshes(small_gripper(), sections=3)


def test_export_stl_writes_one_file_per_part_in_mm(need_trimesh, tmp_path):
    trimesh = need_trimesh
    g = load_design("paper_power")
    paths = export_stl(g, tmp_path / "stl")
    names = [p.name for p in paths]
    assert names[:2] == ["left_joint0.stl", "left_link0.stl"] and len(paths) == 12
    joint = trimesh.load(paths[0])
    np.testing.assert_allclose(joint.extents, (10.0, 8.0, 15.0), rtol=1e-6)  # mm
    link = trimesh.load(paths[1])
    assert link.is_watertight and link.volume == pytest.approx(25 * 16 * 15 - math.pi * 0.75**2 * 25, rel=2e-5)


# ============================================================================ 3MF
def _read_3mf(path):
    with zipfile.ZipFile(path) as z:
        names = set(z.namelist())
        model = ET.fromstring(z.read(MODEL_FILE))
        config = ET.fromstring(z.read(PRUSA_CONFIG_FILE))
    return names, model, config


def test_3mf_holds_every_part_with_its_infill(need_trimesh, tmp_path, design):
    parts = part_meshes(design)
    calibration = lambda e: 10.0 * e / 1e6  # noqa: E731 - the caller's modulus -> infill map
    path = export_3mf(design, tmp_path, infill={"right_link2": 50}, joint_infill=calibration, link_infill=80)
    names, model, config = _read_3mf(path)
    assert {"[Content_Types].xml", "_rels/.rels", MODEL_FILE, PRUSA_CONFIG_FILE} <= names
    assert model.get("unit") == "millimeter"
    objects = model.findall("m:resources/m:object", NS)
    assert len(objects) == len(parts)
    items = model.findall("m:build/m:item", NS)
    assert [i.get("objectid") for i in items] == [o.get("id") for o in objects]
    for obj, part in zip(objects, parts):
        assert obj.get("name") == part.name
        vertices = obj.findall("m:mesh/m:vertices/m:vertex", NS)
        triangles = obj.findall("m:mesh/m:triangles/m:triangle", NS)
        assert len(vertices) == len(part.mesh.vertices) and len(triangles) == len(part.mesh.faces)
        xyz = np.array([[float(v.get(a)) for a in "xyz"] for v in vertices])
        np.testing.assert_allclose(xyz, part.mesh.vertices, atol=1e-6)  # mm, 9 significant digits
    # parts lie on the bed (z >= 0) and do not overlap
    boxes = []
    for item, part in zip(items, parts):
        t = np.array(item.get("transform").split(), dtype=float)[9:]
        lo, hi = part.mesh.bounds + t
        assert lo[2] == pytest.approx(0.0, abs=1e-9)
        boxes.append((lo, hi))
    for a in range(len(boxes)):
        for b in range(a):
            overlap = np.minimum(boxes[a][1], boxes[b][1]) - np.maximum(boxes[a][0], boxes[b][0])
            assert np.any(overlap[:2] <= 0)
    # PrusaSlicer's per-object config
    cfg = config.findall("object")
    assert [c.get("id") for c in cfg] == [o.get("id") for o in objects]
    for c, part in zip(cfg, parts):
        meta = {m.get("key"): m.get("value") for m in c.findall("metadata") if m.get("type") == "object"}
        assert meta["name"] == part.name
        if part.name == "right_link2":
            expected = 50.0
        elif part.kind == "joint":
            expected = calibration(part.youngs_modulus)
        else:
            expected = 80.0
        assert meta["fill_density"].endswith("%") and float(meta["fill_density"][:-1]) == pytest.approx(expected)
        (volume,) = c.findall("volume")
        assert (volume.get("firstid"), volume.get("lastid")) == ("0", str(len(part.mesh.faces) - 1))
        vmeta = {m.get("key"): m.get("value") for m in volume.findall("metadata")}
        assert vmeta["volume_type"] == "ModelPart"


def test_3mf_default_infill_and_settings(need_trimesh, tmp_path):
    g = load_design("paper_pinch")
    path = export_3mf(g, tmp_path, infill={0: 25}, settings={"joint": {"fill_pattern": "gyroid"},
                                                            "left_link0": {"perimeters": 4}}, filename="p.3mf")
    _, _, config = _read_3mf(path)
    meta = {c.find("metadata[@key='name']").get("value"): {m.get("key"): m.get("value") for m in c.findall("metadata")}
            for c in config.findall("object")}
    assert meta["left_joint0"]["fill_density"] == "25%" and meta["right_joint0"]["fill_density"] == "25%"
    assert meta["left_joint1"]["fill_density"] == "100%" and meta["left_link1"]["fill_density"] == "100%"
    assert meta["left_joint2"]["fill_pattern"] == "gyroid" and "fill_pattern" not in meta["left_link2"]
    assert meta["left_link0"]["perimeters"] == "4"
    # sparse parts must not be filled solid by PrusaSlicer's small-area rule
    assert meta["left_joint0"]["solid_infill_below_area"] == "0"
    assert "solid_infill_below_area" not in meta["left_joint1"]


def test_prusaslicer_reads_the_per_object_infill(need_trimesh, tmp_path):
    """Round trip through PrusaSlicer's own 3MF reader and writer, where it is installed."""
    import shutil
    import subprocess

    exe = shutil.which("prusa-slicer")
    if exe is None:
        pytest.skip("prusa-slicer is not installed")
    path = export_3mf(load_design("paper_power"), tmp_path, infill={0: 40, "right_link2": 55}, joint_infill=lambda e: 20)
    out = tmp_path / "resaved.3mf"
    run = subprocess.run([exe, "--export-3mf", "--output", str(out), str(path)], capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 0, run.stderr[-2000:]
    _, model, config = _read_3mf(out)
    fills = {c.find("metadata[@key='name']").get("value"): c.find("metadata[@key='fill_density']").get("value")
             for c in config.findall("object")}
    assert fills["left_joint0"] == fills["right_joint0"] == "40%"
    assert fills["left_joint1"] == "20%" and fills["right_link2"] == "55%" and fills["left_link0"] == "100%"
    assert len(model.findall("m:resources/m:object", NS)) == 12


def test_infill_errors_name_the_field(need_trimesh):
    parts = part_meshes(small_gripper())
    with pytest.raises(DesignError, match=r"infill\[0\]: 150% is outside 0-100%"):
        resolve_infill(parts, {0: 150})
    with pytest.raises(DesignError, match=r"infill\['f_joint9'\]: names no part"):
        resolve_infill(parts, {"f_joint9": 20})
    with pytest.raises(DesignError, match=r"infill\[5\]: names no soft joint"):
        resolve_infill(parts, {5: 20})
    with pytest.raises(DesignError, match=r"link_infill: -1% is outside"):
        resolve_infill(parts, link_infill=-1)
    with pytest.raises(DesignError, match=r"joint_infill.*outside"):
        resolve_infill(parts, joint_infill=lambda e: e)


# ============================================================================ MJCF
def _softrigid_solution(lumped, tension):
    return {f.name: statics.solve(Chain.from_finger(f), tension, lumped.gravity, options=TIGHT) for f in lumped.fingers}


@pytest.mark.parametrize("hinge", ["base", "mid"])
def test_mjcf_static_closing_equals_softrigid_lumped(tmp_path, design, hinge):
    mujoco = pytest.importorskip("mujoco")
    path = export_mjcf(design, tmp_path / "gripper.xml", hinge=hinge)
    model = mujoco.MjModel.from_xml_path(str(path))
    n = sum(len(f.modules) for f in design.fingers)
    assert (model.nq, model.nu, model.ntendon) == (n, 1, len(design.fingers) + 1)
    np.testing.assert_allclose(model.opt.gravity, design.gravity)
    lumped = lumped_gripper(design, hinge=hinge)
    for tension in TENSIONS:
        eq = mujoco_equilibrium(model, tension)
        assert eq.converged and eq.residual < 1e-12
        ref = _softrigid_solution(lumped, tension)
        for name, sol in ref.items():
            assert sol.converged
            np.testing.assert_allclose(eq.finger_q[name], sol.q, rtol=0, atol=1e-10)
            np.testing.assert_allclose(eq.tip_positions[name], sol.tip_position, rtol=0, atol=1e-10)


def test_mjcf_model_contents():
    mujoco = pytest.importorskip("mujoco")
    g = load_design("paper_power")
    model = mujoco.MjModel.from_xml_string(mjcf_string(g))
    lumped = lumped_gripper(g)
    for finger in lumped.fingers:
        for i, m in enumerate(finger.modules):
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{finger.name}_hinge{i}")
            assert model.jnt_stiffness[jid] == pytest.approx(m.joint.stiffness, rel=1e-15)
            body = model.jnt_bodyid[jid]
            assert model.body_mass[body] == pytest.approx(m.link.mass)
            np.testing.assert_allclose(model.body_ipos[body], m.link.center_of_mass, atol=1e-15)
            np.testing.assert_allclose(np.sort(model.body_inertia[body]), np.sort(np.diag(m.link.inertia)), rtol=1e-12)
        tid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TENDON, f"{finger.name}_tendon")
        d = mujoco.MjData(model)
        mujoco.mj_forward(model, d)
        assert model.tendon_num[tid] == len(finger.modules)
    # one motor on the summed tendon: equal tension T in both tendons
    d = mujoco.MjData(model)
    d.ctrl[0] = 3.0
    mujoco.mj_forward(model, d)
    np.testing.assert_allclose(d.qfrc_actuator, 3.0 * 0.006, rtol=1e-15)


def test_mjcf_independent_actuation_and_settling():
    mujoco = pytest.importorskip("mujoco")
    g = replace(load_design("paper_pinch"), actuation="independent")
    model = mujoco.MjModel.from_xml_string(mjcf_string(g))
    assert model.nu == 2
    eq = mujoco_equilibrium(model, [2.0, 6.0])
    lumped = lumped_gripper(g)
    for finger, tension in zip(lumped.fingers, (2.0, 6.0)):
        sol = statics.solve(Chain.from_finger(finger), tension, lumped.gravity, options=TIGHT)
        np.testing.assert_allclose(eq.finger_q[finger.name], sol.q, atol=1e-10)
    settled = mujoco_settle(model, [2.0, 6.0])  # damped mj_step to rest
    assert settled.converged
    np.testing.assert_allclose(settled.q, eq.q, atol=1e-8)


def test_mjcf_errors():
    with pytest.raises(DesignError, match=r"fingers\[0\]\.modules\[0\]\.joint: is a soft joint"):
        mjcf_string(load_design("paper_power"), lumped=False)
    with pytest.raises(DesignError, match=r"^hinge"):
        mjcf_string(load_design("paper_power"), hinge="tip")
    mujoco = pytest.importorskip("mujoco")
    model = mujoco.MjModel.from_xml_string(mjcf_string(load_design("paper_power")))
    with pytest.raises(DesignError, match="tension"):
        mujoco_equilibrium(model, -1.0)
    with pytest.raises(DesignError, match="one tension"):
        mujoco_equilibrium(model, [1.0, 2.0])

"""softrigid explore with contact: rows against per-design `close` runs (the contact solver's
closing built from the design file), the first-contact check against the posed bodies, every
metric of a three-finger space, and a Pareto front of physically valid rows only."""

import json

import numpy as np
import pytest

pa = pytest.importorskip("pyarrow")

from softrigid.analysis.closing import close_with_contact
from softrigid.analysis.exploration import LIMIT_TENSION_MAX, Behaviour
from softrigid.analysis.exploration_contact import PENETRATION_TOLERANCE
from softrigid.analysis.grasping import link_boxes
from softrigid.design.explore import evaluate_chunk
from softrigid.examples import example_path
from softrigid.geometry import Box, distance
from softrigid.io.space import parse_space
from softrigid.mechanics.limits import limit_tension

# stiff joints: the closings with contact take ~1 s each (the softest corner of the paper's
# space, E(tpu_302) < 2 MPa, takes ~90 s a design in today's contact solver)
STIFF = [{"field": "materials.tpu_622.youngs_modulus", "range": [4.0e6, 8.0e6], "scale": "log"},
         {"field": "materials.tpu_302.youngs_modulus", "range": [4.0e6, 8.0e6], "scale": "log"}]


def space(contact=True, samples=3, metrics=None, steps=20, tension_max=20.0, design="paper_power", folder="."):
    b = {"tension_max": tension_max, "steps": steps, "contact": contact}
    if metrics is not None:
        b["metrics"] = metrics
    return parse_space({"design": design, "sampling": "sobol", "samples": samples, "seed": 1, "variables": STIFF,
                        "behaviour": b}, folder)


@pytest.fixture(scope="module")
def rows():
    s = space(samples=3)
    return s, evaluate_chunk(s, 0, 3)


def test_rows_with_contact_are_the_close_commands_closing(rows):
    s, got = rows
    for i in range(3):
        # `softrigid close` of the design built in full from its document (no modulus shortcut)
        g = s.gripper_for(dict(zip(s.fields, map(float, s.values(i, i + 1)[0]))))
        ref = close_with_contact(g, 20.0, 20)
        assert ref.converged and got["converged"][i] and got["physical"][i]
        first = next(k for k, st in enumerate(ref.states) if any(c.state != "open" for c in st.contacts))
        # the free path's first touching step is the step at which the contact solver finds contact
        assert got["contact_tension"][i] == ref.states[first].tension
        assert got["contact_bodies"][i] == "left.link:2 / right.link:2"  # the fingertips meet first
        last = ref.states[-1]
        for f, name in enumerate(("left", "right")):
            # the same equilibria, each solved to the contact solver's tolerance (1e-9 of scaled
            # residual) from joint values that differ by the rounding of E / E_nominal: ~1e-9 m
            np.testing.assert_allclose([got[f"{name}.tip_{a}"][i] for a in "xyz"], last.tip_positions[f], atol=2e-8)
        assert got["penetration"][i] == pytest.approx(max(st.max_penetration for st in ref.states), abs=1e-12)
        assert got["penetration"][i] <= PENETRATION_TOLERANCE


def test_the_same_rows_closed_free_pass_through_each_other(rows):
    s, with_contact = rows
    free = evaluate_chunk(space(contact=False, samples=3), 0, 3)
    for i in range(3):
        assert free["contact_tension"][i] == with_contact["contact_tension"][i]  # one free path, one check
        assert not free["physical"][i] and free["penetration"][i] > 1e-4  # a millimetre-scale overlap
        # the free fingertips cross the mid-plane (x = 0): the left one ends at x > 0
        assert free["left.tip_x"][i] > 0 > with_contact["left.tip_x"][i]


def test_the_first_contact_check_reads_the_posed_bodies():
    """On the free path of a design, the check's first touching step is where the fingertips'
    phalanx boxes (posed independently, link_boxes) first overlap (coal's/our box distance)."""
    from softrigid.analysis.exploration import free_sweeps

    s = space(contact=False, samples=1, metrics=["tip_position"])
    g, chains = s.base
    b = Behaviour(20.0, 20, ("tip_position",), False)
    sweeps = free_sweeps(list(chains), b, np.asarray(g.gravity), [None, None])
    got = evaluate_chunk(parse_space({"design": "paper_power", "sampling": "grid", "samples": 1, "variables": [
        {"field": "materials.tpu_622.youngs_modulus", "values": [6.22e6]}],
        "behaviour": {"contact": False, "metrics": ["tip_position"]}}), 0, 1)

    def gap(k):
        a, c = (link_boxes(ch, sw.q[k])[-1] for ch, sw in zip(chains, sweeps))
        pose = lambda box: np.block([[np.array(box["rotation"]), np.array(box["center"])[:, None]], [np.zeros(3), 1.0]])
        return distance(Box(tuple(a["size"])), pose(a), Box(tuple(c["size"])), pose(c)).gap

    first = next(k for k in range(21) if gap(k) <= 0.0)
    assert gap(first - 1) > 0.0
    assert got["contact_tension"][0] == b.tensions[first]


def three_finger(tmp_path):
    text = example_path("paper_power").read_text()
    head, tail = text.split("[[fingers]]", 1)[0], text.split("[actuation]", 1)[1]
    modules = '[{ joint = "stiff", link = "phalanx" }, { joint = "medium", link = "phalanx" }, ' \
              '{ joint = "medium", link = "phalanx" }]'
    fingers = ""
    for name, phi in (("a", 0.0), ("b", 2 * np.pi / 3), ("c", 4 * np.pi / 3)):
        # local x up (+y), local y toward the palm's centre: R = Ry(-phi) Rz(pi/2) as roll, pitch, yaw
        from scipy.spatial.transform import Rotation

        rpy = Rotation.from_matrix(Rotation.from_euler("y", -phi).as_matrix()
                                   @ Rotation.from_euler("z", np.pi / 2).as_matrix()).as_euler("xyz")
        x, z = float(0.045 * np.cos(phi)), float(0.045 * np.sin(phi))
        roll, pitch, yaw = (float(v) for v in rpy)
        fingers += (f'[[fingers]]\nname = "{name}"\nbase_position = [{x!r}, 0.0, {z!r}]\n'
                    f'base_rpy = [{roll!r}, {pitch!r}, {yaw!r}]\n'
                    f'modules = {modules}\ntendon_offset = 0.006\n\n')
    tail = tail.replace("size = [0.13, 0.01, 0.04]", "size = [0.13, 0.01, 0.13]")
    (tmp_path / "three.toml").write_text(head + fingers + "[actuation]" + tail)
    return "three.toml"


def test_a_three_finger_space_gives_every_metric(tmp_path):
    from softrigid.analysis.exploration import KNOWN_METRICS, metric_columns

    metrics = [m for m in KNOWN_METRICS if m != "grasp"]
    s = space(samples=1, metrics=metrics, steps=12, tension_max=12.0, design=three_finger(tmp_path),
              folder=tmp_path)
    got = evaluate_chunk(s, 0, 1)
    g, chains = s.base
    names = metric_columns(chains, chains, s.behaviour)
    assert {"meeting_tension", "meeting_height", "a.limit_tension", "c.stiffness_linear_2"} <= set(names)
    assert set(names) <= set(got)
    for name in names:
        if not name.endswith("limit_tension"):
            assert np.all(np.isfinite(np.asarray(got[name], dtype=float))), name
    assert got["physical"][0] and got["converged"][0]
    # the three fingertips meet: the contact stops them at the centre, all three at one height
    assert 0.0 < got["meeting_tension"][0] <= 12.0 and got["contact_bodies"][0].count("link:2") == 2
    tips = np.array([[got[f"{n}.tip_{a}"][0] for a in "xyz"] for n in "abc"])
    assert np.ptp(tips[:, 1]) < 1e-6  # by symmetry (1e-9 solver tolerance, a 120 deg pattern)
    # the limit tension of each finger is limit_tension's on that finger with the design's moduli
    e = s.values(0, 1)[0]
    point = limit_tension(chains[0], g.gravity, LIMIT_TENSION_MAX, [e[0], e[1], e[1]])
    ref = np.nan if point is None else point.tension
    np.testing.assert_allclose(got["a.limit_tension"][0], ref, rtol=1e-9)


@pytest.mark.parametrize("contact", [False, True])
def test_the_pareto_front_holds_no_penetrating_design(tmp_path, contact):
    from softrigid.app.explore import run_exploration

    # the fingertip farthest across (x, left finger) and lowest: unconstrained, the front would be
    # the designs whose fingertips pass through each other
    s = parse_space({"design": "paper_power", "sampling": "sobol", "samples": 8 if contact else 32, "seed": 0,
                     "variables": STIFF + [{"field": "fingers[*].tendon_offset", "values": [0.004, 0.006]}],
                     "behaviour": {"tension_max": 12.0, "steps": 12, "contact": contact, "metrics": ["tip_position"]},
                     "figures": {"pareto": {"x": "left.tip_x", "y": "left.tip_y", "goals": ["max", "min"]}}})
    summary = run_exploration(s, tmp_path / "o")
    t = pa.parquet.read_table(tmp_path / "o" / "chunks").to_pydict()
    assert summary["contact"]["mode"] == ("contact" if contact else "contact-free")
    assert json.loads((tmp_path / "o" / "manifest.json").read_text())["contact"] is contact
    front = summary["pareto"]["design_ids"]
    ids = t["design_id"]
    if not contact:  # some free paths touch before 12 N, some do not
        assert 0 < summary["contact"]["physical"] < len(ids)
    assert front
    for d in front:
        i = ids.index(d)
        assert t["physical"][i] and t["converged"][i] and t["penetration"][i] <= PENETRATION_TOLERANCE
    # the front is the front of the physical rows (no physical design dominates a front design)
    good = [i for i in range(len(ids)) if t["physical"][i] and t["converged"][i]]
    for d in front:
        i = ids.index(d)
        assert not any(t["left.tip_x"][j] > t["left.tip_x"][i] and t["left.tip_y"][j] < t["left.tip_y"][i]
                       for j in good)
    if not contact:  # and it differs from the front of every row, which holds designs passing through
        from softrigid.design.explore import pareto_front

        every = pareto_front(np.array(t["left.tip_x"]), np.array(t["left.tip_y"]), ("max", "min"))
        assert any(not t["physical"][i] for i in every)

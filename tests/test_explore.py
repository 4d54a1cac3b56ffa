"""softrigid explore: sampling by design id, the batched modulus shortcut against the full per-design
build, the metrics against independent computations, the chunk store, resume, and Dask runs on a
real LocalCluster (loopback only) equal to local runs, including a worker killed mid-run."""

import itertools
import json
import os
import signal
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

pa = pytest.importorskip("pyarrow")

from softrigid.analysis.ellipsoids import fingertip_ellipsoids
from softrigid.analysis.exploration import Behaviour, meeting, meeting_gap, sweep_batch, sweep_metrics
from softrigid.analysis.gripper import CompiledGripper, close_gripper, closing_sweep, fingertips_meet
from softrigid.design.explore import (ChunkStore, chunk_ranges, evaluate_chunk, grid_points, pareto_front,
                                      unit_points)
from softrigid.errors import DesignError
from softrigid.io.design import load_design
from softrigid.io.space import load_space, parse_space
from softrigid.mechanics import statics
from softrigid.mechanics.chain import Chain

RUN_TIMEOUT = 240.0  # s: every run below is a few dozen designs (~10 ms each) plus process start-up


def space(**over):
    t = {"design": "paper_power", "sampling": "random", "samples": 24, "seed": 3,
         "variables": [{"field": "materials.tpu_622.youngs_modulus", "range": [2.0e6, 8.0e6], "scale": "log"},
                       {"field": "materials.tpu_302.youngs_modulus", "range": [1.5e6, 6.0e6]},
                       {"field": "fingers[*].tendon_offset", "values": [0.005, 0.006]}],
         "behaviour": {"tension_max": 20.0, "steps": 20, "contact": False}}
    t.update(over)
    if "behaviour" in over:  # the chunking, resume and metric checks here are of the contact-free closing
        t["behaviour"] = {"contact": False, **over["behaviour"]}  # (tests/test_explore_contact.py: with contact)
    return parse_space(t)


def run_bounded(fn, *args, **kwargs):
    """fn(*args, **kwargs) in a thread, failing the test if it takes longer than RUN_TIMEOUT."""
    with ThreadPoolExecutor(1) as pool:
        return pool.submit(fn, *args, **kwargs).result(timeout=RUN_TIMEOUT)


# ----------------------------------------------------------------------------- sampling
@pytest.mark.parametrize("sampling", ["random", "sobol"])
def test_points_depend_on_the_design_id_alone(sampling):
    whole = unit_points(sampling, 7, 5, 0, 100)
    parts = np.vstack([unit_points(sampling, 7, 5, a, b) for a, b in [(0, 13), (13, 64), (64, 99), (99, 100)]])
    assert np.array_equal(whole, parts)  # bit for bit: chunking never changes a design
    assert not np.array_equal(whole, unit_points(sampling, 8, 5, 0, 100))  # the seed matters


def test_sobol_is_scipys_scrambled_sequence():
    from scipy.stats import qmc

    ref = qmc.Sobol(3, scramble=True, seed=5).random(64)
    assert np.array_equal(unit_points("sobol", 5, 3, 20, 64), ref[20:])


def test_random_points_are_uniform():
    u = unit_points("random", 0, 3, 0, 20000)
    # mean of U(0,1): 0.5 with standard error 0.289 / sqrt(20000) = 0.002; 5 sigma
    assert np.all(np.abs(u.mean(axis=0) - 0.5) < 0.01)
    assert u.min() >= 0.0 and u.max() < 1.0
    assert abs(np.corrcoef(u.T)[0, 1]) < 0.03  # independent columns: |r| ~ N(0, 0.007)


def test_grid_is_the_cartesian_product():
    levels = [np.array([1.0, 2.0]), np.array([10.0, 20.0, 30.0]), np.array([5.0, 6.0])]
    ref = np.array(list(itertools.product(*levels)))
    assert np.array_equal(grid_points(levels, 0, 12), ref)
    assert np.array_equal(grid_points(levels, 5, 9), ref[5:9])
    s = space(sampling="grid", samples=50)  # lists 2 x ranges n x n <= 50: n = 5
    assert s.design_count == 50 and [len(x) for x in s.sampling_levels] == [5, 5, 2]


def test_chunks_cover_every_design_once():
    r = chunk_ranges(103, 16)
    assert r[0] == (0, 16) and r[-1] == (96, 103)
    assert np.array_equal(np.concatenate([np.arange(a, b) for a, b in r]), np.arange(103))


# ----------------------------------------------------------------------------- the shortcut
def _full_build(s, row):
    """The metrics of one design built in full: every value set on the document, the gripper
    validated and compiled, its fingers swept with their own moduli (no joint_values)."""
    g = s.gripper_for({f: float(v) for f, v in zip(s.fields, row)})
    chains = [Chain.from_finger(f) for f in g.fingers]
    return sweep_metrics(chains, chains, s.behaviour, np.asarray(g.gravity), [None] * len(chains), 1)


def test_modulus_shortcut_equals_the_full_build():
    s = space(variables=[
        {"field": "materials.tpu_622.youngs_modulus", "range": [2.0e6, 8.0e6], "scale": "log"},
        {"field": "materials.tpu_302.infill", "range": [25.0, 90.0]},
        {"field": "fingers[*].tendon_offset", "values": [0.005, 0.006]},
        {"field": "joints.medium.length", "range": [0.008, 0.012]}], samples=6)
    assert s.modulus_targets[0] == ((0, 0), (1, 0))  # the stiff joints of both fingers
    assert s.modulus_targets[1] == ((0, 1), (0, 2), (1, 1), (1, 2))
    assert s.modulus_targets[2] is None and s.modulus_targets[3] is None  # layout: built in full
    fast = evaluate_chunk(s, 0, 6)
    for i in range(6):
        ref = _full_build(s, s.values(i, i + 1)[0])
        for name, col in ref.items():
            # both solve the same equilibria to the solver's tolerance (1e-10 rad of scaled residual);
            # K differs only by the rounding of E / E_nominal (1e-16), so metrics agree to ~1e-9
            np.testing.assert_allclose(fast[name][i], col[0], rtol=1e-7, atol=1e-10, err_msg=name)


def test_a_modulus_variable_shares_one_chain_and_matches_a_direct_batched_sweep():
    s = space(variables=[{"field": "materials.tpu_302.youngs_modulus", "range": [1.5e6, 6.0e6]}], samples=5,
              finger="left", behaviour={"tension_max": 15.0, "steps": 10, "metrics": ["tip_path"]})
    got = evaluate_chunk(s, 0, 5)
    g = load_design("paper_power")
    chain = Chain.from_finger(g.fingers[0])
    e = s.values(0, 5)[:, 0]
    jv = np.stack([np.full(5, 6.22e6), e, e], axis=-1)
    ref = closing_sweep(chain, np.linspace(0, 15, 11), g.gravity, joint_values=jv,
                        options=statics.SolverOptions(backend="numpy"))  # the numpy reference backend
    np.testing.assert_allclose(got["left.tip_path"], np.swapaxes(ref.tip_positions, 0, 1).reshape(5, -1),
                               atol=1e-9)  # m: two backends and two warm starts, each to the solver's
    # tolerance (1e-10 of scaled residual): the equilibria agree to ~1e-8 in q, ~1e-10 m at the tip


# ----------------------------------------------------------------------------- the metrics
@pytest.fixture(scope="module")
def power():
    g = load_design("paper_power")
    return g, [Chain.from_finger(f) for f in g.fingers]


def test_ellipsoid_axes_equal_fingertip_ellipsoids(power):
    g, chains = power
    jv = np.array([[6.22e6, 3.02e6, 3.02e6], [2.0e6, 5.0e6, 1.7e6]])
    b = Behaviour(12.0, 6, ("manipulability", "stiffness"))
    got = sweep_metrics(chains[:1], chains, b, np.asarray(g.gravity), [jv], 2)
    sw = sweep_batch(chains[0], b.tensions, np.asarray(g.gravity), jv)
    for i in range(2):
        eq = statics.solve(chains[0], 12.0, g.gravity, joint_values=jv[i], q0=sw.q[-1, i])
        ell = fingertip_ellipsoids(eq, "paper", "section")
        for k in range(3):
            assert got[f"left.manipulability_linear_{k}"][i] == pytest.approx(ell.manipulability_linear.semi_axes[k],
                                                                              rel=1e-8)
            assert got[f"left.stiffness_linear_{k}"][i] == pytest.approx(ell.stiffness_linear.semi_axes[k], rel=1e-8)


def test_meeting_brackets_the_step_where_close_gripper_stops(power):
    g, chains = power
    b = Behaviour(20.0, 20, ("meeting_tension", "meeting_height"))
    got = sweep_metrics(chains, chains, b, np.asarray(g.gravity), [None, None], 1)
    gap = meeting_gap(chains)
    assert gap == pytest.approx(0.016)  # the phalanx height
    sweeps = close_gripper(CompiledGripper.from_gripper(g), b.tensions, until=fingertips_meet(gap))
    t_stop = sweeps["left"].tensions[-1]
    t = got["meeting_tension"][0]
    assert t_stop - 1.0 < t <= t_stop  # within the last step (1 N) before close_gripper stopped
    # a 20x finer sweep: linear interpolation in a 1 N step is within 1 % of the meeting tension
    fine = sweep_metrics(chains, chains, Behaviour(20.0, 400, b.metrics), np.asarray(g.gravity), [None, None], 1)
    assert t == pytest.approx(fine["meeting_tension"][0], rel=1e-2)
    assert got["meeting_height"][0] == pytest.approx(fine["meeting_height"][0], abs=5e-4)  # m


def test_one_finger_meets_the_mid_plane_as_the_pair_meets(power):
    g, chains = power
    b = Behaviour(20.0, 20, ("meeting_tension", "meeting_height"))
    both = sweep_metrics(chains, chains, b, np.asarray(g.gravity), [None, None], 1)
    for c in chains:  # the paper's gripper is mirror-symmetric: each fingertip meets the mid-plane then
        one = sweep_metrics([c], chains, b, np.asarray(g.gravity), [None], 1)
        assert one["meeting_tension"][0] == pytest.approx(both["meeting_tension"][0], rel=1e-9)
        assert one["meeting_height"][0] == pytest.approx(both["meeting_height"][0], rel=1e-9)


def test_curl_and_path_match_the_demo(power):
    from softrigid.app.demo import _tip_curl

    g, chains = power
    b = Behaviour(10.0, 5, ("curl", "path_length", "tip_position"))
    got = sweep_metrics(chains[:1], chains, b, np.asarray(g.gravity), [None], 1)
    sw = closing_sweep(chains[0], b.tensions, g.gravity)
    assert got["left.curl"][0] == pytest.approx(_tip_curl(sw, -1), rel=1e-9)
    tips = sw.tip_positions
    assert got["left.path_length"][0] == pytest.approx(sum(np.linalg.norm(tips[k + 1] - tips[k]) for k in range(5)),
                                                       rel=1e-9)
    np.testing.assert_allclose([got[f"left.tip_{a}"][0] for a in "xyz"], tips[-1], atol=1e-12)


def test_pareto_front_is_the_brute_force_one():
    rng = np.random.default_rng(1)
    x, y = rng.random(300), rng.random(300)
    x[5] = np.nan
    for goals in [("min", "min"), ("min", "max"), ("max", "max")]:
        sx, sy = (1 if goals[0] == "min" else -1), (1 if goals[1] == "min" else -1)
        a, b = sx * x, sy * y
        ref = [i for i in range(300) if np.isfinite(a[i]) and not any(
            (a[j] <= a[i]) & (b[j] <= b[i]) & ((a[j] < a[i]) | (b[j] < b[i])) for j in range(300))]
        assert sorted(pareto_front(x, y, goals).tolist()) == ref


def test_a_refused_combination_is_marked_by_name():
    s = space(variables=[{"field": "links.phalanx.height", "values": [0.016, 0.013]},
                         {"field": "fingers[*].tendon_offset", "values": [0.005, 0.007]}],
              sampling="grid", samples=4)
    cols = evaluate_chunk(s, 0, 4)
    assert list(cols["invalid"][:3]) == [None, None, None]  # (16, 5), (16, 7), (13, 5) mm
    assert "tendon_offset[0]: 7 mm leaves the section of link 0" in cols["invalid"][3]
    assert not cols["converged"][3] and np.isnan(cols["meeting_tension"][3])
    assert cols["converged"][:3].all()


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("over, field", [
    ({"variables": [{"field": "materials.tpu_622.youngs_modulu", "range": [1e6, 2e6]}]},
     "materials.tpu_622.youngs_modulu"),
    ({"variables": [{"field": "fingers[*].tendon_offset", "range": [0.004, 0.009]}]}, "fingers[*].tendon_offset"),
    ({"variables": [{"field": "materials.tpu_622.youngs_modulus", "range": [-1e6, 2e6]}]},
     "materials.tpu_622.youngs_modulus"),
    ({"sampling": "latin"}, "sampling"),
    ({"samples": 0}, "samples"),
    ({"finger": "thumb"}, ""),
    ({"behaviour": {"metrics": ["grip"]}}, "behaviour.metrics[0]"),
    ({"behaviour": {"steps": 0}}, "behaviour.steps"),
    ({"sampling": "grid", "samples": 3}, "samples"),
    ({"colour": 1}, "colour"),
])
def test_bad_spaces_are_refused_by_name(over, field):
    with pytest.raises(DesignError) as err:
        space(**over)
    assert err.value.field.startswith(field)


# ----------------------------------------------------------------------------- runs and the store
def table(out):
    from softrigid.design.explore import ChunkStore

    t = ChunkStore(Path(out)).table()
    return t.sort_by("design_id")


def test_local_runs_equal_whatever_the_chunks_and_workers(tmp_path):
    from softrigid.app.explore import run_exploration

    a = run_bounded(run_exploration, space(chunk_size=7), tmp_path / "a")
    b = run_bounded(run_exploration, space(chunk_size=24), tmp_path / "b")
    c = run_bounded(run_exploration, space(chunk_size=5), tmp_path / "c", workers=2)
    ta, tb, tc = table(tmp_path / "a"), table(tmp_path / "b"), table(tmp_path / "c")
    assert ta.equals(tb) and ta.equals(tc)  # bit for bit
    assert ta.column("design_id").to_pylist() == list(range(24))
    assert a["converged"] == 24 and c["run"]["workers"] == 2
    assert (tmp_path / "a" / "scatter_matrix.png").stat().st_size > 0 and (tmp_path / "a" / "pareto.png").exists()
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    front = summary["pareto"]["design_ids"]
    t = ta.to_pydict()
    for i in front:  # no design beats a front design on both: lower meeting tension and higher meeting
        assert not any(t["meeting_tension"][j] < t["meeting_tension"][i] and t["meeting_height"][j] > t["meeting_height"][i]
                       for j in range(24))


def test_interrupted_run_resumes_without_loss_or_duplicates(tmp_path):
    from softrigid.app.explore import run_exploration

    ref = run_bounded(run_exploration, space(chunk_size=4), tmp_path / "ref")
    calls = []

    def stop_after_two_chunks(done, total):
        calls.append(done)
        if len(calls) == 3:  # the initial report, then two chunks
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_bounded(run_exploration, space(chunk_size=4), tmp_path / "cut", progress=stop_after_two_chunks)
    assert len(list((tmp_path / "cut" / "chunks").glob("*.parquet"))) == 2
    (tmp_path / "cut" / "chunks" / "designs-000000000008-000000000012.parquet.999.tmp").write_bytes(b"half")
    again = run_bounded(run_exploration, space(chunk_size=4), tmp_path / "cut")
    assert again["run"]["chunks_kept"] == 2 and again["run"]["chunks_computed"] == 4
    assert table(tmp_path / "cut").equals(table(tmp_path / "ref"))
    assert not list((tmp_path / "cut" / "chunks").glob("*.tmp"))
    del ref


def test_a_changed_space_is_refused(tmp_path):
    from softrigid.app.explore import run_exploration

    run_bounded(run_exploration, space(samples=8), tmp_path / "o")
    with pytest.raises(DesignError, match="another exploration") as err:
        run_exploration(space(samples=8, seed=4), tmp_path / "o")
    assert err.value.field == "out"


def test_a_missing_chunk_is_reported(tmp_path):
    s = space(samples=8, chunk_size=4)
    store = ChunkStore.open(tmp_path, s.manifest())
    store.write(4, 8, evaluate_chunk(s, 4, 8))
    from softrigid.errors import OutputError

    with pytest.raises(OutputError, match="designs 0..3 are missing"):
        store.table(8)


# ----------------------------------------------------------------------------- Dask
@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    c = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                 dashboard_address=None)
    client = distributed.Client(c, timeout="60s")
    yield client
    client.close()
    c.close()


def test_dask_run_equals_the_local_run(tmp_path, cluster):
    from softrigid.app.explore import run_exploration

    s = space(chunk_size=4)
    run_bounded(run_exploration, s, tmp_path / "local")
    got = run_bounded(run_exploration, s, tmp_path / "dask", scheduler=cluster.scheduler.address)
    assert got["run"]["where"] == "dask" and got["run"]["workers"] == 2
    assert table(tmp_path / "dask").equals(table(tmp_path / "local"))


def test_dask_run_survives_a_killed_worker(tmp_path, cluster):
    from softrigid.app.explore import run_exploration

    s = space(samples=32, chunk_size=4)
    run_bounded(run_exploration, s, tmp_path / "local")
    killed = []

    pids = cluster.run(os.getpid)  # {worker address: its process id}, all on this machine

    def kill_one_worker(done, total):
        if done and not killed:  # a chunk is in: kill a worker process while chunks are still running
            worker = sorted(pids)[0]
            killed.append(worker)
            os.kill(pids[worker], signal.SIGKILL)

    got = run_bounded(run_exploration, s, tmp_path / "dask", client=cluster, progress=kill_one_worker)
    assert killed and got["designs"] == 32
    t = table(tmp_path / "dask")
    assert t.column("design_id").to_pylist() == list(range(32))  # none lost, none twice
    assert t.equals(table(tmp_path / "local"))
    deadline = time.monotonic() + 60  # the nanny restarts the killed worker
    while len(cluster.scheduler_info()["workers"]) < 2 and time.monotonic() < deadline:
        time.sleep(0.5)


# ----------------------------------------------------------------------------- the command line
def test_cli_explore_json_and_exit_codes(tmp_path):
    from click.testing import CliRunner

    from softrigid.app.cli import main

    spec = tmp_path / "s.toml"
    spec.write_text('design = "paper_power"\nfinger = "left"\nsamples = 8\n[[variables]]\n'
                    'field = "materials.tpu_302.youngs_modulus"\nrange = [2.0e6, 5.0e6]\n'
                    '[behaviour]\nsteps = 10\nmetrics = ["curl", "tip_position"]\n')
    r = CliRunner().invoke(main, ["explore", str(spec), "--out", str(tmp_path / "o"), "--json", "--no-contact"])
    assert r.exit_code == 0, r.output
    summary = json.loads(r.stdout.strip().splitlines()[-1])
    assert summary["contact"]["mode"] == "contact-free"
    assert json.loads((tmp_path / "o" / "manifest.json").read_text())["contact"] is False
    assert summary["designs"] == 8 and set(summary["metrics"]) == {"left.tip_x", "left.tip_y", "left.tip_z",
                                                                   "left.curl", "contact_tension", "penetration"}
    bad = tmp_path / "bad.toml"
    bad.write_text(spec.read_text().replace("tpu_302", "tpu_999"))
    r = CliRunner().invoke(main, ["explore", str(bad), "--out", str(tmp_path / "o2")])
    assert r.exit_code == 1 and "materials.tpu_999.youngs_modulus: no such field" in r.output
    (tmp_path / "file").write_text("")
    r = CliRunner().invoke(main, ["explore", str(spec), "--out", str(tmp_path / "file")])
    assert r.exit_code == 4 and "is a file" in r.output


def test_built_in_space_loads():
    s = load_space("paper_power_moduli")
    assert s.design_count == 4096 and s.sampling == "sobol" and s.modulus_targets[2] is None


PIN_FINGER = """
name = "pins"
gravity = [0.0, -9.81, 0.0]
[joints.pin]
type = "revolute"
stiffness = 0.05
[links.phalanx]
length = 0.03
mass = 0.005
[[fingers]]
name = "left"
modules = [{ joint = "pin", link = "phalanx" }, { joint = "pin", link = "phalanx" }, { joint = "pin", link = "phalanx" }]
tendon_offset = 0.006
"""


def test_a_spring_rate_is_a_modulus_variable_and_matches_the_full_build(tmp_path):
    (tmp_path / "pins.toml").write_text(PIN_FINGER)
    s = parse_space({"design": "pins.toml", "samples": 4, "variables": [
        {"field": "joints.pin.stiffness", "range": [0.02, 0.1], "scale": "log"}],
        "behaviour": {"tension_max": 2.0, "steps": 8, "contact": False}}, tmp_path)
    assert s.modulus_targets == (((0, 0), (0, 1), (0, 2)),)
    fast = evaluate_chunk(s, 0, 4)
    assert "meeting_tension" not in fast  # one finger in the gripper: nothing to meet
    for i in range(4):
        for name, col in _full_build(s, s.values(i, i + 1)[0]).items():
            np.testing.assert_allclose(fast[name][i], col[0], rtol=1e-7, atol=1e-10, err_msg=name)  # as above


def test_a_material_with_its_own_shear_modulus_is_built_in_full(tmp_path):
    from softrigid.examples import example_path

    text = example_path("paper_power").read_text().replace("poisson_ratio = 0.45", "shear_modulus = 2.1e6", 1)
    (tmp_path / "g.toml").write_text(text)
    s = parse_space({"design": "g.toml", "samples": 3, "finger": "left", "variables": [
        {"field": "materials.tpu_622.youngs_modulus", "range": [3e6, 6e6]},
        {"field": "materials.tpu_302.youngs_modulus", "range": [2e6, 4e6]}],
        "behaviour": {"tension_max": 10.0, "steps": 5, "contact": False}}, tmp_path)
    # E no longer scales G: the stiffness rows do not scale as one, so the shortcut does not apply
    assert s.modulus_targets[0] is None and s.modulus_targets[1] == ((0, 1), (0, 2), (1, 1), (1, 2))
    fast = evaluate_chunk(s, 0, 3)
    for i in range(3):
        ref = _full_build(s, s.values(i, i + 1)[0])
        np.testing.assert_allclose(fast["left.tip_x"][i], ref["left.tip_x"][0], rtol=1e-7, atol=1e-10)


def test_a_killed_command_resumes_where_it_stopped(tmp_path):
    import subprocess
    import sys

    spec = tmp_path / "s.toml"
    spec.write_text('design = "paper_power"\nfinger = "left"\nsamples = 48\nchunk_size = 4\nseed = 2\n'
                    '[[variables]]\nfield = "materials.tpu_302.youngs_modulus"\nrange = [2.0e6, 5.0e6]\n'
                    '[behaviour]\nsteps = 10\ncontact = false\n')
    cmd = [sys.executable, "-m", "softrigid.app.cli", "explore", str(spec), "--out", str(tmp_path / "o")]
    import softrigid  # the child imports the softrigid imported here (its numba cache is warm)

    root = str(Path(softrigid.__file__).resolve().parents[1])
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [root, os.environ.get("PYTHONPATH")])))
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    chunks = tmp_path / "o" / "chunks"
    deadline = time.monotonic() + RUN_TIMEOUT
    while time.monotonic() < deadline and proc.poll() is None and len(list(chunks.glob("*.parquet"))) < 2:
        time.sleep(0.05)
    proc.kill()  # SIGKILL: no clean-up of any kind
    proc.wait(timeout=30)
    before = len(list(chunks.glob("*.parquet")))
    assert 2 <= before < 12, "the run should have been killed part-way"
    r = subprocess.run(cmd + ["--json"], env=env, capture_output=True, text=True, timeout=RUN_TIMEOUT)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout.strip().splitlines()[-1])
    assert summary["run"]["chunks_kept"] == before and summary["designs"] == 48
    from softrigid.app.explore import run_exploration

    run_bounded(run_exploration, load_space(spec), tmp_path / "ref")
    assert table(tmp_path / "o").equals(table(tmp_path / "ref"))


def _per_step_sweep(chain, tensions, gravity, joint_values, options=None, stability=True):
    """The previous exploration sweep, kept as the reference: one ``statics.solve`` of the whole batch
    per tension step (numpy-side warm start: the quadratic extrapolation of the last three states),
    stability from each step's own solve (whatever ``stability``)."""
    from softrigid.analysis.exploration import EXPLORE_SOLVER
    from softrigid.analysis.gripper import ClosingSweep

    options = options or EXPLORE_SOLVER
    tensions = np.asarray(tensions, dtype=float)
    steps, qs = [], []
    for k, t in enumerate(tensions):
        q0 = None
        if k:
            ts, prev = tensions[max(0, k - 3):k], qs[max(0, k - 3):k]
            q0 = prev[-1] if len(ts) == 1 else sum(
                np.prod([(t - tj) / (ti - tj) for j, tj in enumerate(ts) if j != i]) * qi
                for i, (ti, qi) in enumerate(zip(ts, prev)))
        eq = statics.solve(chain, t, gravity, (), joint_values, q0=q0, options=options)
        ok = eq.converged[..., None] & np.isfinite(eq.q)
        qs.append(np.where(ok, eq.q, chain.rest_q if not qs else qs[-1]))
        steps.append(eq)
    return ClosingSweep(chain, tensions, np.stack([e.q for e in steps]), np.stack([e.converged for e in steps]),
                        np.stack([e.stable for e in steps]), np.stack([e.iterations for e in steps]),
                        np.stack([e.tip_position for e in steps]), tuple(e.message for e in steps))


def test_the_design_sweep_path_equals_the_per_step_solve_path(monkeypatch):
    """A mixed space (two moduli, a tendon-offset list and a continuous joint length: layout groups of
    one design and of several) through sweep_designs, against the same chunk through the previous
    path (a batched statics.solve per tension step): every metric column."""
    import softrigid.analysis.exploration as exploration

    s = space(variables=[{"field": "materials.tpu_622.youngs_modulus", "range": [2.0e6, 8.0e6], "scale": "log"},
                         {"field": "materials.tpu_302.youngs_modulus", "range": [1.5e6, 6.0e6]},
                         {"field": "fingers[*].tendon_offset", "values": [0.005, 0.006]}], samples=12)
    s2 = space(variables=s.tables["variables"] + [{"field": "joints.medium.length", "range": [0.008, 0.012]}],
               samples=4)
    for sp, n in ((s, 12), (s2, 4)):
        fast = evaluate_chunk(sp, 0, n)
        with monkeypatch.context() as m:
            m.setattr(exploration, "sweep_batch", _per_step_sweep)
            ref = evaluate_chunk(sp, 0, n)
        assert fast.keys() == ref.keys()
        assert np.all(fast["converged"]) and np.all(ref["converged"])
        for name, col in ref.items():
            if name in ("invalid", "contact_bodies"):
                assert list(fast[name]) == list(col)
            elif col.dtype == bool:  # converged and stable flags
                assert np.array_equal(fast[name], col), name
            else:
                # both meet the solver's tolerance (1e-10 rad of scaled residual per step) from other
                # starts (secant vs quadratic prediction): the equilibria agree to ~1e-9 in q, i.e.
                # ~1e-11 m at a 0.1 m fingertip; 1e-9 m and 1e-7 relative leave room for the metrics
                # taken off q (semi-axes, interpolated meeting) while a wrong step (~1e-3 m) fails
                np.testing.assert_allclose(fast[name], col, rtol=1e-7, atol=1e-9, err_msg=name)


def test_the_exploration_budget_changes_only_when_a_failing_step_gives_up(power):
    """EXPLORE_SOLVER's 40 evaluations per step against the default 2000, on designs of which some
    have no equilibrium near 20 N (soft stiff joint, 6 mm tendon offset: they fail from ~15 N on):
    the same designs converge, with the same bits, and the same steps fail."""
    from dataclasses import replace

    from softrigid.analysis.exploration import EXPLORE_SOLVER

    s = space(variables=[{"field": "fingers[*].tendon_offset", "values": [0.006]}], samples=1)
    gripper = s.gripper_for({"fingers[*].tendon_offset": 0.006})
    chain = Chain.from_finger(gripper.fingers[0])
    jv = np.repeat(chain.nominal_joint_values[None], 10, axis=0)
    jv[:, 0] = np.geomspace(1.0e6, 8.0e6, 10)
    tensions = np.linspace(0.0, 20.0, 21)
    fast = sweep_batch(chain, tensions, np.asarray(gripper.gravity), jv)
    full = sweep_batch(chain, tensions, np.asarray(gripper.gravity), jv, replace(EXPLORE_SOLVER, max_evaluations=2000))
    ok = full.converged.all(axis=0)
    assert 0 < ok.sum() < len(ok)  # the case holds failures and successes
    assert np.array_equal(fast.converged, full.converged)
    assert np.array_equal(fast.q[:, ok], full.q[:, ok])  # bit for bit: the budget is never reached there
    assert np.array_equal(fast.stable[-1], full.stable[-1])


def test_the_opt_in_grasp_metric_is_the_grasp_commands_closing():
    from softrigid.analysis.grasping import close_on
    from softrigid.examples import scene_path
    from softrigid.io.scene import load_scene

    designs = scene_path("paper_power_cylinder").parent / "designs"
    s = parse_space({"design": "paper_power_wide.toml", "samples": 2, "sampling": "grid", "finger": "left",
                     "variables": [{"field": "materials.tpu_302.youngs_modulus", "values": [3.02e6, 2.2e6]}],
                     "behaviour": {"tension_max": 12.0, "steps": 12, "metrics": ["grasp"], "contact": False,
                                   "scene": "paper_power_cylinder"}}, designs)
    got = evaluate_chunk(s, 0, 2)
    # design 0 is the scene's own design: the closing of `softrigid grasp` on the scene file
    _, grasp = close_on(load_scene("paper_power_cylinder"), tension_max=12.0, steps=12)
    last = grasp.steps[-1]
    touching = [c for c in last.contacts if c.finger and c.object == "cylinder" and c.state != "open"]
    assert grasp.converged and got["grasp_converged"][0]
    assert got["grasp_contacts"][0] == len(touching) > 0
    # the same contact solve on the same gripper, reached once through the moduli shortcut: equal
    # to the contact solver's tolerance (normal forces of a few N to ~1e-9 N)
    assert got["grasp_normal_force"][0] == pytest.approx(sum(c.normal_force for c in touching), rel=1e-7)
    # design 1, built in full from its document, as `softrigid grasp` would build it
    from softrigid.model.scene import Scene

    scene = load_scene("paper_power_cylinder")
    g = s.gripper_for({"materials.tpu_302.youngs_modulus": 2.2e6})
    _, grasp = close_on(Scene(g, scene.objects, scene.contact, scene.motor), tension_max=12.0, steps=12)
    touching = [c for c in grasp.steps[-1].contacts if c.finger and c.object == "cylinder" and c.state != "open"]
    assert got["grasp_normal_force"][1] == pytest.approx(sum(c.normal_force for c in touching), rel=1e-7)
    with pytest.raises(DesignError, match="needs a scene") as err:
        space(behaviour={"metrics": ["grasp"]})
    assert err.value.field == "behaviour.scene"


def test_the_million_design_space_is_the_papers_model_finger():
    # the benchmark space of the 10^6-design target: the paper's model (kx ky kz, one piece: 9 variables)
    from softrigid.mechanics.chain import Chain

    s = load_space("paper_model_million")
    assert s.design_count == 1_000_000 and s.sampling == "random"
    finger = s.document.gripper().fingers[0]
    assert Chain.from_finger(finger).rest_q.shape == (9,)

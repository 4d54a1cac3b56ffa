"""The validation suite: softrigid against closed forms, continuum solutions and peers.

    python validation/run.py [--out validation/output] [--no-pyelastica]

Writes ``report.md`` (tables), ``convergence.png``/``.svg`` and ``results.json`` into the
output folder. References: ``validation/continuum.py`` (elliptic-integral elastica and a
shooting solution of the shearable, extensible Cosserat rod with a linear law, both to
~1e-12), PyElastica (``validation/pyelastica_cantilever.py``), and soromox (the same
finger, ``tests/test_peers.py``). A fast subset runs in ``tests/test_validation.py``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from softrigid.io.design import load_design
from softrigid.mechanics import statics
from softrigid.mechanics.chain import Chain
from softrigid.model import Finger, Material, Module, Section, SoftJoint, Tendon

try:  # imported as the package: ``import validation.run`` (the tests), ``python -m validation.run``
    from . import continuum
except ImportError:  # run as a script, ``python validation/run.py``: its folder is sys.path[0]
    import continuum

HERE = Path(__file__).resolve().parent

ALL = ("kx", "ky", "kz", "px", "py", "pz")
BENDING = ("kx", "ky", "kz")
FAST = statics.SolverOptions(backend="compiled")


def rod_chain(problem: dict, modes, model: str, n: int, substeps: int = 64) -> Chain:
    """A clamped rod along +x (one soft joint, no link) for a continuum.py problem."""
    material = Material.from_poisson("m", problem["E"], problem["nu"], 0.0)
    section = Section(problem["A"], problem["Iy"], problem["Iz"], problem["J"])
    if model == "pcs":
        joint = SoftJoint(problem["L"], section, material, tuple(modes), pieces=n)
    else:
        joint = SoftJoint(problem["L"], section, material, tuple(modes), strain_model="polynomial", order=n - 1,
                          substeps=substeps)
    return Chain.from_finger(Finger("rod", (Module(joint, None),), Tendon((1e-6,))))


def tip(chain: Chain, force=(0.0, 0.0, 0.0), moment=(0.0, 0.0, 0.0)) -> np.ndarray:
    eq = statics.solve(chain, loads=[statics.Wrench(chain.tip_frame, force=force, moment=moment)], options=FAST)
    return eq.raise_if_failed().tip_position


def time_per_solve(chain: Chain, force, repeats: int = 7) -> float:
    load = [statics.Wrench(chain.tip_frame, force=force)]
    statics.solve(chain, loads=load, options=FAST)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        statics.solve(chain, loads=load, options=FAST)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def error(got: np.ndarray, ref: np.ndarray, length: float) -> float:
    """Tip error relative to the tip displacement from the straight rod."""
    straight = np.array([length, 0.0, 0.0])
    return float(np.linalg.norm(got - ref) / np.linalg.norm(ref - straight))


def elastica_study(ns=(1, 2, 4, 8, 16), orders=(1, 2, 3, 4)) -> dict:
    strip = continuum.slender_strip()
    out = {}
    for alpha in continuum.ELASTICA_ALPHAS:
        x, y = continuum.elastica_tip(alpha)
        ref = np.array([x, y, 0.0]) * strip["L"]
        force = (0.0, continuum.alpha_force(strip, alpha), 0.0)
        row = {}
        for n in ns:
            row[f"pcs{n}"] = error(tip(rod_chain(strip, BENDING, "pcs", n), force), ref, strip["L"])
        for k in orders:
            row[f"poly{k}"] = error(tip(rod_chain(strip, BENDING, "polynomial", k + 1), force), ref, strip["L"])
        out[float(alpha)] = row
    return out


def stubby_study(ns=(1, 2, 4, 8), orders=(1, 2, 3)) -> dict:
    joint = continuum.tpu_joint()
    cases = [("force", f) for f in (1.0, 5.0, 10.0, 20.0)] + [("moment", m) for m in (0.05, 0.2)]
    out = {}
    for kind, value in cases:
        force = np.array([0.0, value, 0.0]) if kind == "force" else np.zeros(3)
        moment = np.array([0.0, 0.0, value]) if kind == "moment" else np.zeros(3)
        ref, _ = continuum.cosserat_tip(joint["L"], joint["A"], joint["Iy"], joint["Iz"], joint["J"], joint["E"],
                                        joint["nu"], force, moment)
        row = {"paper model (kx ky kz, 1 piece)": error(tip(rod_chain(joint, BENDING, "pcs", 1), force, moment), ref,
                                                       joint["L"])}
        for n in ns:
            row[f"pcs{n}"] = error(tip(rod_chain(joint, ALL, "pcs", n), force, moment), ref, joint["L"])
        for k in orders:
            row[f"poly{k}"] = error(tip(rod_chain(joint, ALL, "polynomial", k + 1), force, moment), ref, joint["L"])
        out[f"{kind} {value:g}"] = row
    return out


def convergence_study() -> dict:
    """Error and cost against unknowns per strain mode: elastica alpha = 2, stubby joint 10 N."""
    strip, joint = continuum.slender_strip(), continuum.tpu_joint()
    x, y = continuum.elastica_tip(2.0)
    problems = {
        "elastica PL^2/EI = 2": (strip, BENDING, np.array([0.0, continuum.alpha_force(strip, 2.0), 0.0]),
                                 np.array([x, y, 0.0]) * strip["L"]),
        "stubby TPU joint, 10 N": (joint, ALL, np.array([0.0, 10.0, 0.0]),
                                   continuum.cosserat_tip(joint["L"], joint["A"], joint["Iy"], joint["Iz"], joint["J"],
                                                          joint["E"], joint["nu"], np.array([0.0, 10.0, 0.0]),
                                                          np.zeros(3))[0]),
    }
    out = {}
    for name, (problem, modes, force, ref) in problems.items():
        rows = []
        for model, sizes in (("pcs", (1, 2, 4, 8, 16, 32)), ("polynomial", (1, 2, 3, 4, 5))):
            for n in sizes:
                chain = rod_chain(problem, modes, model, n)
                rows.append({"model": model, "unknowns_per_mode": n,
                             "error": error(tip(chain, force), ref, problem["L"]),
                             "seconds": time_per_solve(chain, force)})
        out[name] = rows
    return out


def finger_defaults() -> dict:
    """Tip error of the built-in finger's strain model at working tensions, against the
    converged shearable, extensible model (degree-3 polynomials, 64 sub-intervals)."""
    gripper = load_design("paper_power")
    finger = gripper.fingers[0]

    def variant(**kw):
        return Chain.from_finger(replace(finger, modules=tuple(replace(m, joint=replace(m.joint, **kw))
                                                               for m in finger.modules)))

    reference = variant(strain_modes=ALL, strain_model="polynomial", order=3, substeps=64)
    models = {"built-in default (6 modes, 2 pieces)": Chain.from_finger(finger),
              "paper (kx ky kz, 1 piece)": variant(strain_modes=BENDING, pieces=1),
              "6 modes, 1 piece": variant(pieces=1)}
    out = {}
    rest = statics.solve(reference, 0.0, gripper.gravity).tip_position
    for tension in (4.0, 8.0, 12.0):
        ref = statics.solve(reference, tension, gripper.gravity).raise_if_failed().tip_position
        row = {}
        for name, chain in models.items():
            got = statics.solve(chain, tension, gripper.gravity).raise_if_failed().tip_position
            row[name] = float(np.linalg.norm(got - ref) / np.linalg.norm(ref - rest))
        out[tension] = row
    return out


def softrigid_at_accuracy(problem: dict, modes, force: np.ndarray, ref: np.ndarray, target: float = 1e-3) -> dict:
    """The cheapest model (pieces, then polynomial order) within ``target``, and its time."""
    best = None
    for model, sizes in (("pcs", (1, 2, 4, 8, 16, 32)), ("polynomial", (2, 3, 4, 5))):
        for n in sizes:
            chain = rod_chain(problem, modes, model, n)
            err = error(tip(chain, force), ref, problem["L"])
            if err < target:
                seconds = time_per_solve(chain, force)
                if best is None or seconds < best["seconds"]:
                    best = {"model": model, "unknowns_per_mode": n, "error": err, "seconds": seconds}
                break
    return best


def pyelastica_study() -> dict:
    """Wall time for PyElastica to come within 1% of the continuum solution of its own law,
    against softrigid's cheapest model within 0.1% of the linear-law continuum."""
    try:
        from . import pyelastica_cantilever as pe
    except ImportError:  # run as a script
        import pyelastica_cantilever as pe

    strip, joint = continuum.slender_strip(), continuum.tpu_joint()
    ours_by_case = {0: (strip, ALL), 1: (joint, ALL)}
    out = {}
    for i, (name, problem, damping) in enumerate(pe.CASES):
        refs = pe.references(problem)
        res = pe.time_to_accuracy(problem, refs["pyelastica"], 0.01, damping=damping)
        ours, modes = ours_by_case.get(i, (None, None))
        force = np.array([0.0, problem["force"], 0.0])
        out[name] = {"pyelastica": {k: res.get(k) for k in ("n_elements", "wall_time", "steps", "simulated_time")},
                     "softrigid": None if ours is None else
                     softrigid_at_accuracy(ours, modes, force, np.asarray(refs["linear"]))}
    return out


def plot(conv: dict, path: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.4), constrained_layout=True)
    for name, rows in conv.items():
        for model, marker in (("pcs", "o-"), ("polynomial", "s--")):
            r = [x for x in rows if x["model"] == model]
            label = f"{name}: {'constant-strain pieces' if model == 'pcs' else 'Legendre order + 1'}"
            axes[0].loglog([x["unknowns_per_mode"] for x in r], [max(x["error"], 1e-12) for x in r], marker,
                           label=label)
            axes[1].loglog([max(x["error"], 1e-12) for x in r], [x["seconds"] * 1e3 for x in r], marker, label=label)
    axes[0].axhline(1e-3, color="0.5", lw=1, ls=":")
    axes[0].set_xlabel("unknowns per strain mode")
    axes[0].set_ylabel("tip error / tip displacement")
    axes[0].set_title("convergence")
    axes[1].axvline(1e-3, color="0.5", lw=1, ls=":")
    axes[1].set_xlabel("tip error / tip displacement")
    axes[1].set_ylabel("time per equilibrium (ms)")
    axes[1].set_title("cost of accuracy")
    for a in axes:
        a.grid(alpha=0.3, which="both")
        a.legend(fontsize=7)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    fig.savefig(path.with_suffix(".svg"))
    plt.close(fig)
    return [path, path.with_suffix(".svg")]


def _table(rows: dict, first: str) -> list[str]:
    cols = list(next(iter(rows.values())).keys())
    lines = [f"| {first} | " + " | ".join(cols) + " |", "|---" * (len(cols) + 1) + "|"]
    for key, row in rows.items():
        lines.append(f"| {key} | " + " | ".join(f"{row[c] * 100:.3g}%" for c in cols) + " |")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=HERE / "output")
    parser.add_argument("--no-pyelastica", action="store_true")
    args = parser.parse_args()
    t0 = time.perf_counter()
    results = {"elastica": elastica_study(), "stubby": stubby_study(), "convergence": convergence_study(),
               "finger": finger_defaults()}
    if not args.no_pyelastica:
        try:
            results["pyelastica"] = pyelastica_study()
        except ImportError as err:
            results["pyelastica"] = {"skipped": f"PyElastica not installed ({err})"}
    figures = plot(results["convergence"], args.out / "convergence.png")
    (args.out / "results.json").write_text(json.dumps(results, indent=1, default=float))
    lines = ["# softrigid validation report", "",
             "Tip errors relative to the tip displacement. References: the elliptic-integral elastica and a",
             "shooting solution (rtol 1e-12) of the shearable, extensible Cosserat rod with a linear law",
             "(`validation/continuum.py`, checked to ~1e-13 against Bisshopp-Drucker, the exact arc, Timoshenko",
             "and an independent BVP). `pcsN`: N constant-strain pieces; `polyK`: Legendre polynomials of degree",
             "K per mode (K + 1 unknowns per mode), kinematics over 64 sub-intervals.", "",
             "## Inextensible elastica (15 x 4 mm TPU strip, L = 100 mm, modes kx ky kz)", ""]
    lines += _table({f"PL^2/EI = {a:g}": r for a, r in results["elastica"].items()}, "load")
    lines += ["", "## Stubby TPU joint (10 mm long, 10 x 10 mm, E = 6.22 MPa, nu = 0.45), shear and stretch", "",
              "Against the shearable, extensible continuum; the paper's model (inextensible, unshearable) shows",
              "what neglecting shear and stretch costs.", ""]
    lines += _table(results["stubby"], "end load (N, N*m)")
    lines += ["", "## Convergence and cost", "", "![convergence](convergence.png)", ""]
    for name, rows in results["convergence"].items():
        lines += [f"**{name}**", "", "| model | unknowns per mode | error | time per equilibrium |", "|---|---|---|---|"]
        lines += [f"| {r['model']} | {r['unknowns_per_mode']} | {r['error'] * 100:.3g}% | {r['seconds'] * 1e3:.3g} ms |"
                  for r in rows]
        lines.append("")
    lines += ["## The built-in finger at working loads", "",
              "Fingertip error of each strain model against the converged one (all six modes, degree 3, 64",
              "sub-intervals), `paper_power` left finger with gravity:", ""]
    lines += _table({f"{t:g} N": r for t, r in results["finger"].items()}, "tension")
    worst = max(r["built-in default (6 modes, 2 pieces)"] for r in results["finger"].values())
    lines += ["", f"The built-in default stays within {worst * 100:.3g}% (target: 0.5%).", ""]
    pe = results.get("pyelastica", {})
    lines += ["## PyElastica", ""]
    if "skipped" in pe or not pe:
        lines += [pe.get("skipped", "not run"), ""]
    else:
        lines += ["PyElastica integrates the dynamics to rest; its law is not linear in the strains (it divides by",
                  "the dilatation), and it assumes a disc section: its stiffness matrices were overwritten with the",
                  "rectangle's, and the comparison is at small strains (see `validation/NOTES.md`).", "",
                  "| problem | PyElastica: wall time to reach 1% | softrigid: cheapest model within 0.1%, time per equilibrium | ratio |",
                  "|---|---|---|---|"]
        for name, r in pe.items():
            p, ours = r["pyelastica"], r["softrigid"]
            if p.get("wall_time") and ours:
                lines.append(f"| {name} | {p['n_elements']} elements, {p['wall_time']:.3g} s | "
                             f"{ours['model']} {ours['unknowns_per_mode']}: {ours['error'] * 100:.3g}%, "
                             f"{ours['seconds'] * 1e3:.3g} ms | {p['wall_time'] / ours['seconds']:,.0f}x |")
            else:
                lines.append(f"| {name} | did not reach 1% | {ours} | n/a |")
        lines.append("")
    lines += ["## soromox", "", "The same tendon-driven three-module finger (PCS, tendon hole to hole, gravity):",
              "tips agree to 1e-9 m (`tests/test_peers.py`); speed in `benchmarks/bench_core.py`.", "",
              f"Suite run time: {time.perf_counter() - t0:.0f} s.", ""]
    (args.out / "report.md").write_text("\n".join(lines))
    print("\n".join(lines))
    print(f"wrote {args.out / 'report.md'}, {', '.join(map(str, figures))}, {args.out / 'results.json'}")


if __name__ == "__main__":
    main()

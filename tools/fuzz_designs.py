"""Random mutations of the built-in designs, through load, compile and solve.

Every mutation must end in one of the expected outcomes:

* ``design-error``: a :class:`~softrigid.errors.DesignError` that names a field path
  (raised while loading, compiling or solving);
* ``converged``: every finger's equilibrium converged, with a finite state;
* ``not-converged``: some finger did not converge, and says why (``eq.message``).

Anything else is a failure: ``traceback`` (any other exception), ``design-error-no-field``
(a DesignError without a field path), ``design-error-bad-field`` (a field path that
does not lead into the design: e.g. a prefix given twice), ``converged-non-finite`` (a result that says
converged with a non-finite ``q``, pose or residual) and ``not-converged-silent`` (a
failure without a message).

Mutations are deterministic: mutation ``i`` of seed ``s`` depends only on ``(s, i)``,
so ``--seed s --index i`` replays it alone. Usage::

    python tools/fuzz_designs.py --count 10000 --seed 0          # summary and every failure
    python tools/fuzz_designs.py --seed 0 --index 123 --show     # one mutation, its TOML text

As a module (``tests/test_fuzz.py``): :func:`mutations`, :func:`run_one`, :func:`campaign`.
"""

from __future__ import annotations

import argparse
import copy
import math
import random
import sys
import time
import traceback
from collections import Counter
from dataclasses import dataclass, field
from typing import Any, Iterator, Optional

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

EXPECTED = ("design-error", "converged", "not-converged")
FAILURES = ("traceback", "design-error-no-field", "design-error-bad-field", "converged-non-finite",
            "not-converged-silent")

Path_ = tuple  # a path into the nested design: keys (str) and list indices (int)


# ---------------------------------------------------------------------------- base designs
def _builtin(name: str) -> dict:
    from softrigid.examples import example_path

    return tomllib.loads(example_path(name).read_text())


def _extended() -> dict:
    """paper_power with every optional key of the format present, so that each can be mutated."""
    d = _builtin("paper_power")
    d["description"] = "fuzz base: every key"
    d["materials"]["abs"] = {"youngs_modulus": 2.0e9, "shear_modulus": 0.7e9, "density": 1050.0,
                             "description": "shear modulus given"}
    d["joints"]["pin"] = {"type": "revolute", "stiffness": 0.05, "rest_angle": 0.01, "description": "a pin"}
    d["joints"]["poly"] = {"type": "soft", "length": 0.010, "material": "tpu_302",
                           "section": {"shape": "circle", "diameter": 0.008},
                           "strain_modes": ["kx", "ky", "kz"], "strain_model": "polynomial",
                           "order": {"kz": 2, "kx": 1}, "substeps": 8, "rest_strain": [0, 0, 0, 1, 0, 0]}
    d["joints"]["custom"] = {"type": "soft", "length": 0.010, "material": "tpu_622",
                             "section": {"shape": "custom", "area": 1.2e-4, "second_moment_y": 2.25e-9,
                                         "second_moment_z": 6.4e-10, "torsion_constant": 1.8e-9},
                             "pieces": 1}
    d["links"]["tip"] = {"length": 0.02, "mass": 0.004, "center_of_mass": [0.01, 0.0, 0.0],
                         "inertia": [[1e-7, 0, 0], [0, 2e-7, 0], [0, 0, 2e-7]], "height": 0.016, "width": 0.015}
    left, right = d["fingers"]
    left["modules"] = [{"joint": "stiff", "link": "phalanx"}, {"joint": "poly", "link": "phalanx"},
                       {"joint": "pin", "link": "tip"}]
    left["tendon_offset"] = [0.006, 0.006, 0.005]
    left["tendon_guide"] = [0.0, 0.006, 0.0]
    left["tendon_anchor"] = 2
    right["modules"] = [{"joint": "custom", "link": "phalanx"}, {"joint": "medium", "link": "phalanx"},
                        {"joint": "medium"}]
    right["tendon_offset"] = [0.006, 0.006, 0.003]
    d["actuation"] = {"mode": "differential"}
    return d


def base_designs() -> dict[str, dict]:
    """The designs mutated: the built-in examples, and one holding every optional key."""
    return {"paper_power": _builtin("paper_power"), "paper_pinch": _builtin("paper_pinch"),
            "every_key": _extended()}


# ---------------------------------------------------------------------------- TOML text
def _key(k: str) -> str:
    return k if k and all(c.isalnum() or c in "_-" for c in k) else '"' + k.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + " }" if v else "{}"
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"no TOML for {type(v).__name__}")  # pragma: no cover


def to_toml(design: dict) -> str:
    """TOML text of a (mutated) design: every top-level key as ``key = <inline value>``."""
    return "".join(f"{_key(k)} = {_value(v)}\n" for k, v in design.items())


# ---------------------------------------------------------------------------- mutations
HUGE = (1e300, 1.7e308, 1e30, 1e154)
TINY = (1e-300, 5e-324, 1e-30, 1e-12)
HUGE_INT = (10**9, 2**63 - 1, 10**6)


def _paths(node: Any, path: Path_ = ()) -> Iterator[tuple[Path_, Any]]:
    yield path, node
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, path + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, path + (i,))


def _get(root: Any, path: Path_) -> Any:
    for p in path:
        root = root[p]
    return root


def _set(root: Any, path: Path_, value: Any) -> None:
    _get(root, path[:-1])[path[-1]] = value


def _fmt(path: Path_) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out or "<root>"


def _number(rng: random.Random, v: Any) -> tuple[str, Any]:
    if rng.random() < 0.3:  # a legal but unusual value: most reach the solver
        if isinstance(v, int) and not isinstance(v, bool):
            return "scale", max(0, v + rng.choice([-2, -1, 1, 2, 5]))
        return "scale", float(v) * 10.0 ** rng.uniform(-3.0, 3.0)
    kind = rng.choice(["nan", "inf", "-inf", "zero", "negative", "huge", "tiny", "string", "bool", "list", "dict",
                       "fraction", "huge-int", "negative-huge"])
    x = float(v) if not isinstance(v, bool) else 1.0
    if kind == "nan":
        return kind, math.nan
    if kind in ("inf", "-inf"):
        return kind, math.inf if kind == "inf" else -math.inf
    if kind == "zero":
        return kind, 0 if isinstance(v, int) and rng.random() < 0.5 else 0.0
    if kind == "negative":
        return kind, -v if x != 0 else -1.0
    if kind == "huge":
        return kind, rng.choice(HUGE) * (1.0 if rng.random() < 0.8 else -1.0)
    if kind == "negative-huge":
        return kind, -rng.choice(HUGE)
    if kind == "tiny":
        return kind, rng.choice(TINY)
    if kind == "string":
        return kind, rng.choice([str(v), "", "abc", "1e-3 m"])
    if kind == "bool":
        return kind, rng.random() < 0.5
    if kind == "list":
        return kind, rng.choice([[v], [], [v, v]])
    if kind == "dict":
        return kind, rng.choice([{"value": v}, {}])
    if kind == "fraction":
        return kind, x + 0.5
    return kind, rng.choice(HUGE_INT) * (1 if rng.random() < 0.8 else -1)


def _string(rng: random.Random, v: str) -> tuple[str, Any]:
    kind = rng.choice(["name-list", "name-dict", "unknown-name", "empty", "number", "bool", "nested-list"])
    if kind == "name-list":
        return kind, [v]
    if kind == "name-dict":
        return kind, {"name": v}
    if kind == "unknown-name":
        return kind, v + "_x"
    if kind == "empty":
        return kind, ""
    if kind == "number":
        return kind, rng.choice([0, 1, -1, 2.5, math.nan])
    if kind == "bool":
        return kind, True
    return kind, [[v]]


def _list(rng: random.Random, v: list) -> tuple[str, Any]:
    kind = rng.choice(["short", "long", "empty", "ragged", "element-type", "element-nan", "as-dict", "as-scalar",
                       "as-string", "drop-element"])
    v = copy.deepcopy(v)
    if kind == "short":
        return kind, v[: max(0, len(v) - rng.randint(1, max(1, len(v))))]
    if kind == "long":
        return kind, v + [copy.deepcopy(v[-1]) if v else 0.0] * rng.randint(1, 3)
    if kind == "empty":
        return kind, []
    if kind == "ragged":
        if v:
            i = rng.randrange(len(v))
            v[i] = [v[i], v[i]] if not isinstance(v[i], list) else v[i][:1]
            return kind, v
        return kind, [[0.0], [0.0, 1.0]]
    if kind == "element-type":
        if v:
            v[rng.randrange(len(v))] = rng.choice(["x", True, {}, [], {"a": 1}])
        return kind, v
    if kind == "element-nan":
        if v:
            v[rng.randrange(len(v))] = rng.choice([math.nan, math.inf, 1e308, -1e308])
        return kind, v
    if kind == "as-dict":
        return kind, {str(i): x for i, x in enumerate(v)}
    if kind == "as-scalar":
        return kind, rng.choice([0.0, 1, -1.0, math.nan])
    if kind == "as-string":
        return kind, "[0, 0, 0]"
    if v:
        del v[rng.randrange(len(v))]
    return kind, v


def _table(rng: random.Random, v: dict) -> tuple[str, Any]:
    kind = rng.choice(["unknown-key", "empty", "as-list", "as-scalar", "as-string", "nested"])
    v = copy.deepcopy(v)
    if kind == "unknown-key":
        v[rng.choice(["bogus", "Length", "youngs modulus", "typo_key"])] = rng.choice([1.0, "x", [1], {}])
        return kind, v
    if kind == "empty":
        return kind, {}
    if kind == "as-list":
        return kind, [v] if rng.random() < 0.5 else list(v.values())
    if kind == "as-scalar":
        return kind, rng.choice([0, 1.5, math.nan, True])
    if kind == "as-string":
        return kind, "table"
    return kind, {"inner": v}


@dataclass(frozen=True)
class Mutation:
    """One mutated design and what was done to it."""

    seed: int
    index: int
    base: str
    changes: tuple[str, ...]
    design: dict = field(repr=False, compare=False)

    @property
    def text(self) -> str:
        return to_toml(self.design)

    def describe(self) -> str:
        return f"seed {self.seed} index {self.index} ({self.base}): " + "; ".join(self.changes)


def _mutate_once(rng: random.Random, design: dict) -> str:
    paths = [(p, v) for p, v in _paths(design) if p]
    path, value = rng.choice(paths)
    parent = _get(design, path[:-1])
    if rng.random() < 0.2:  # delete the key / element
        if isinstance(parent, dict):
            del parent[path[-1]]
        else:
            del parent[path[-1]]
        return f"{_fmt(path)}: deleted"
    if isinstance(value, bool):
        kind, new = rng.choice([("number", 1), ("string", "true"), ("list", [value])])
    elif isinstance(value, (int, float)):
        kind, new = _number(rng, value)
    elif isinstance(value, str):
        kind, new = _string(rng, value)
    elif isinstance(value, list):
        kind, new = _list(rng, value)
    else:
        kind, new = _table(rng, value)
    _set(design, path, new)
    return f"{_fmt(path)}: {kind} -> {_value(new)[:80]}"


def mutation(seed: int, index: int, bases: Optional[dict[str, dict]] = None) -> Mutation:
    """Mutation ``index`` of ``seed``: one to three random changes of a base design."""
    bases = base_designs() if bases is None else bases
    rng = random.Random(seed * 1_000_003 + index)
    name = rng.choice(sorted(bases))
    design = copy.deepcopy(bases[name])
    count = rng.choice([1, 1, 1, 1, 2, 2, 3])
    changes = []
    for _ in range(count):
        changes.append(_mutate_once(rng, design))
        if not design:
            break
    return Mutation(seed, index, name, tuple(changes), design)


def mutations(count: int, seed: int = 0, start: int = 0) -> Iterator[Mutation]:
    bases = base_designs()
    for i in range(start, start + count):
        yield mutation(seed, i, bases)


# ---------------------------------------------------------------------------- running one
@dataclass(frozen=True)
class Outcome:
    mutation: Mutation
    kind: str  # one of EXPECTED or FAILURES
    stage: str  # load, compile, solve
    detail: str = ""

    @property
    def failed(self) -> bool:
        return self.kind in FAILURES


def _segments(field_path: str) -> list:
    out = []
    for part in field_path.split("."):
        head, *indices = part.split("[")
        if head:
            out.append(head)
        out += [int(i.rstrip("]")) if i.rstrip("]").isdigit() else i.rstrip("]") for i in indices]
    return out


def _field_leads_into(field_path: str, design: dict) -> bool:
    """Whether an error's field path follows the design: every segment but the last two
    (a missing key; an index into a value given once for all) must exist."""
    from softrigid.io import design as io

    segments = _segments(field_path)
    top = getattr(io, "_TOP_KEYS", set()) | {"name", "description", "gravity", "materials", "joints", "links",
                                              "fingers", "actuation"}
    if segments[0] not in top:
        return False
    node, found = design, 0
    for s in segments:
        try:
            node = node[s]
        except (KeyError, IndexError, TypeError):
            break
        found += 1
    return found >= len(segments) - 2


def _finite_equilibrium(eq) -> bool:
    import numpy as np

    return bool(np.all(np.isfinite(eq.q)) and np.all(np.isfinite(eq.tip_pose)) and np.all(np.isfinite(eq.residual)))


def solver_options(backend: str = "numpy", load_steps: int = 6, iterations: int = 15):
    """Solver settings of the campaign: few load steps, so that a design the solver cannot
    close is given up quickly (it is then ``not-converged``, an expected outcome)."""
    from softrigid.mechanics.statics import SolverOptions

    return SolverOptions(backend=backend, max_load_steps=load_steps, max_iterations=iterations)


def _export(gripper) -> Optional[str]:
    """Lumped model, MJCF text and printable meshes of a design that loaded: ``None`` if each
    worked or refused with a DesignError naming a field, else the traceback."""
    from softrigid.errors import DesignError
    from softrigid.export import lumped_gripper, mjcf_string, part_meshes

    for build in (lambda: mjcf_string(lumped_gripper(gripper)), lambda: part_meshes(gripper)):
        try:
            build()
        except DesignError as err:
            if not err.field:
                return f"DesignError without a field: {err}"
        except Exception:  # noqa: BLE001
            return traceback.format_exc()
    return None


def run_one(m: Mutation, tension: float = 5.0, options=None, export: bool = False) -> Outcome:
    """Load (from its TOML text), compile and solve one mutation; classify what happened.
    With ``export``, a design that loads is also exported (lumped MJCF and meshes)."""
    import numpy as np

    from softrigid.analysis.gripper import CompiledGripper, solve_gripper
    from softrigid.errors import DesignError
    from softrigid.io.design import loads_design

    options = options or solver_options()
    stage = "load"
    try:
        gripper = loads_design(m.text, f"<mutation {m.index}>")
        stage = "compile"
        model = CompiledGripper.from_gripper(gripper)
        stage = "solve"
        with np.errstate(all="ignore"):
            results = solve_gripper(model, tension, options=options)
    except DesignError as err:
        if not err.field:
            return Outcome(m, "design-error-no-field", stage, str(err))
        if not _field_leads_into(err.field, m.design):
            return Outcome(m, "design-error-bad-field", stage, str(err))
        return Outcome(m, "design-error", stage, str(err))
    except Exception:  # noqa: BLE001 - classifying every failure is the point
        return Outcome(m, "traceback", stage, traceback.format_exc())
    if export:
        failure = _export(gripper)
        if failure is not None:
            return Outcome(m, "traceback", "export", failure)
    for name, eq in results.items():
        converged = bool(np.all(eq.converged))
        if converged and not _finite_equilibrium(eq):
            return Outcome(m, "converged-non-finite", stage, f"finger {name}: q {eq.q}")
        if not converged:
            if not eq.message:
                return Outcome(m, "not-converged-silent", stage, f"finger {name}")
            return Outcome(m, "not-converged", stage, f"finger {name}: {eq.message}")
    return Outcome(m, "converged", stage)


@dataclass
class Summary:
    counts: Counter
    stages: Counter
    failures: list
    seconds: float

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def report(self, show_all: bool = True) -> str:
        lines = [f"{self.total} mutations in {self.seconds:.1f} s"]
        for kind in EXPECTED + FAILURES:
            lines.append(f"  {kind:24s} {self.counts.get(kind, 0):6d}")
        lines.append("  design errors by stage: " + ", ".join(f"{s} {n}" for s, n in sorted(self.stages.items())))
        for o in self.failures if show_all else self.failures[:20]:
            lines.append("")
            lines.append(f"--- {o.kind} at {o.stage}: {o.mutation.describe()}")
            lines.append(o.detail.rstrip())
        return "\n".join(lines)


def campaign(count: int, seed: int = 0, tension: float = 5.0, options=None, start: int = 0,
             progress=None, export: bool = False) -> Summary:
    """Run ``count`` mutations; the counts per outcome and every failure."""
    counts, stages, failures = Counter(), Counter(), []
    t0 = time.perf_counter()
    for k, m in enumerate(mutations(count, seed, start)):
        o = run_one(m, tension, options, export)
        counts[o.kind] += 1
        if o.kind == "design-error":
            stages[o.stage] += 1
        if o.failed:
            failures.append(o)
        if progress is not None and (k + 1) % 1000 == 0:
            progress(f"{k + 1} done, {len(failures)} failures, {time.perf_counter() - t0:.0f} s")
    return Summary(counts, stages, failures, time.perf_counter() - t0)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--count", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--start", type=int, default=0, help="first mutation index")
    parser.add_argument("--index", type=int, default=None, help="run only this mutation")
    parser.add_argument("--tension", type=float, default=5.0, help="tendon tension of the solve (N)")
    parser.add_argument("--backend", default="numpy", choices=["numpy", "compiled", "auto"],
                        help="solver backend (compiled: numba, faster once compiled)")
    parser.add_argument("--load-steps", type=int, default=6, help="solver load steps before giving up")
    parser.add_argument("--iterations", type=int, default=15, help="Newton iterations per load step")
    parser.add_argument("--show", action="store_true", help="with --index: print the mutated TOML")
    parser.add_argument("--export", action="store_true", help="also export each design that loads (MJCF, meshes)")
    args = parser.parse_args(argv)
    options = solver_options(args.backend, args.load_steps, args.iterations)
    if args.index is not None:
        m = mutation(args.seed, args.index)
        print(m.describe())
        if args.show:
            print(m.text)
        o = run_one(m, args.tension, options, args.export)
        print(f"{o.kind} at {o.stage}: {o.detail}")
        return 1 if o.failed else 0
    summary = campaign(args.count, args.seed, args.tension, options, args.start,
                       progress=lambda s: print(s, file=sys.stderr, flush=True), export=args.export)
    print(summary.report())
    return 1 if summary.failures else 0


if __name__ == "__main__":
    sys.exit(main())

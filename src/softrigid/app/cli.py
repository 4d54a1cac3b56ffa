"""Command line: ``softrigid solve | close | demo | validate``.

A design argument is a TOML file or the name of a built-in example
(``paper_power``, ``paper_pinch``). A failure prints ``error: ...`` (a design error
``error: DESIGN: field.path: reason``) and exits with one of the codes below (also in
README.md): a design or command-line error 1, no equilibrium 2, a missing optional
dependency 3, an output that cannot be written 4, a quantity that needs a stable
equilibrium asked of an unstable one 5.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Optional, Sequence

import click
import numpy as np

from ..errors import ConvergenceError, DesignError, MissingDependencyError, OutputError, UnstableEquilibriumError

EXIT_BAD_INPUT = 1
"""A design error (the design file, or a value given on the command line) or a usage error."""
EXIT_NO_EQUILIBRIUM = 2
"""A solve or a sweep did not converge."""
EXIT_MISSING_DEPENDENCY = 3
"""An optional package the command needs is not installed (the message gives the pip command)."""
EXIT_OUTPUT = 4
"""An output folder or file cannot be written."""
EXIT_UNSTABLE = 5
"""A quantity that exists only at a stable equilibrium (tension- or length-held compliance)
was asked of an unstable one."""


class _Failure(click.ClickException):
    """``error: message`` on stderr and exit ``code``."""

    def __init__(self, message: str, code: int):
        super().__init__(message)
        self.exit_code = code

    def show(self, file=None) -> None:
        click.echo(f"error: {self.format_message()}", err=True, file=file)


def _load(design: str):
    from ..analysis.gripper import CompiledGripper
    from ..io.design import load_design

    try:
        return CompiledGripper.from_gripper(load_design(design))
    except DesignError as err:
        raise _Failure(f"{design}: {err}", EXIT_BAD_INPUT) from None


def _out_dir(path: Path) -> Path:
    """``path`` as an output folder, made if needed (an OutputError if it cannot be)."""
    from ..export import output_dir

    return output_dir(path)


class _Group(click.Group):
    def parse_args(self, ctx, args):
        try:
            return super().parse_args(ctx, args)
        except click.UsageError as err:
            err.exit_code = EXIT_BAD_INPUT
            raise

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except click.UsageError as err:  # bad options or arguments: bad input, like a bad design
            err.exit_code = EXIT_BAD_INPUT
            raise
        except DesignError as err:
            raise _Failure(str(err), EXIT_BAD_INPUT) from None
        except ConvergenceError as err:
            raise _Failure(str(err), EXIT_NO_EQUILIBRIUM) from None
        except MissingDependencyError as err:
            raise _Failure(str(err), EXIT_MISSING_DEPENDENCY) from None
        except UnstableEquilibriumError as err:
            raise _Failure(str(err), EXIT_UNSTABLE) from None
        except OutputError as err:
            raise _Failure(str(err), EXIT_OUTPUT) from None
        except OSError as err:  # a file operation that failed past the checks (disk full, permissions)
            where = f"{err.filename}: " if err.filename else ""
            raise _Failure(f"{where}{err.strerror or err}", EXIT_OUTPUT) from None


@click.group(cls=_Group)
@click.version_option(package_name="softrigid", prog_name="softrigid", message="%(prog)s %(version)s")
def main() -> None:
    """Modelling and design of soft-rigid modular grippers with screw theory."""
    from .compiling import announce_compilation

    announce_compilation()  # a first run compiles numba kernels for minutes: say so on stderr


def _finger_record(name, eq) -> dict:
    pose = eq.tip_pose
    return {
        "name": name,
        "tension": float(eq.tension),
        "q": eq.q.tolist(),
        "tip_position": pose[:3, 3].tolist(),
        "tip_rotation": pose[:3, :3].tolist(),
        "converged": bool(eq.converged),
        "iterations": int(eq.iterations),
        "residual": float(eq.residual),
        "stable": bool(eq.stable),
    }


@main.command()
@click.argument("design")
@click.option("--tension", type=float, default=10.0, show_default=True, help="Tendon tension (N).")
@click.option("--tip-force", nargs=3, type=float, default=None, metavar="FX FY FZ",
              help="Dead force at each fingertip, palm frame (N).")
@click.option("--tip-moment", nargs=3, type=float, default=None, metavar="MX MY MZ",
              help="Dead moment at each fingertip, palm frame (N*m).")
@click.option("--finger", default=None, help="Solve only this finger.")
@click.option("--no-gravity", is_flag=True, help="Leave gravity out.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--sensitivity", "sensitivity_fields", multiple=True, metavar="FIELD",
              help="Also the exact derivatives of each fingertip position and tendon travel with respect to this "
                   "design field, by its field path (repeat for several).")
def solve(design: str, tension: float, tip_force, tip_moment, finger: Optional[str], no_gravity: bool,
          as_json: bool, sensitivity_fields: tuple) -> None:
    """Static equilibrium of every finger of DESIGN at one tension."""
    from ..analysis.gripper import solve_gripper

    model = _load(design)
    results = solve_gripper(model, tension, tip_force or None, tip_moment or None, finger, not no_gravity)
    sensitivities = []
    if sensitivity_fields:
        from ..design.sensitivity import equilibrium_sensitivities

        sensitivities = equilibrium_sensitivities(_field_design(design, sensitivity_fields), tension,
                                                  sensitivity_fields, tip_force or None, tip_moment or None, finger,
                                                  not no_gravity, equilibria=results, model=model)
    if as_json:
        record = {"fingers": [_finger_record(n, eq) for n, eq in results.items()]}
        if sensitivity_fields:
            record["sensitivity"] = [s.to_dict() for s in sensitivities]
        click.echo(json.dumps(record))
    else:
        for name, eq in results.items():
            chain = eq.chain
            tip = eq.tip_position * 1e3
            from ..mechanics.kinematics import closing_angles

            angles = ", ".join(f"{np.degrees(a):.2f}" for a in closing_angles(chain, eq.q))
            click.echo(f"finger {name}: tension {float(eq.tension):.4g} N, "
                       f"{'converged' if eq.converged else 'NOT converged'} in {int(eq.iterations)} iterations, "
                       f"residual {float(eq.residual):.2e}, {'stable' if eq.stable else 'UNSTABLE'}")
            click.echo(f"  fingertip (mm): x {tip[0]:8.3f}  y {tip[1]:8.3f}  z {tip[2]:8.3f}")
            click.echo(f"  joint closing angles (deg): {angles}")
        if sensitivities:
            from ..design.sensitivity import sensitivity_table

            click.echo(sensitivity_table(sensitivities))
    failed = [(n, eq) for n, eq in results.items() if not eq.converged]
    if failed:
        for n, eq in failed:
            click.echo(f"error: finger {n}: {eq.message}", err=True)
        sys.exit(2)


def _field_design(design: str, names: Sequence[str]):
    """The design of ``solve --sensitivity``, addressed by the named fields: a field's value is
    its entries' mean, and a new value shifts every entry by the same amount (so that the design
    at the field's value is the design loaded, whatever its entries)."""
    from ..design.sensitivity import FieldDesign
    from ..io.variables import DesignDocument, format_field, parse_field
    from ..io.vary import field_start

    doc = DesignDocument.load(design)
    values = {name: field_start(doc, name) for name in names}
    entries = {name: doc.get(name) for name in names}

    def build(changes):
        assign = {}
        for name, value in changes.items():
            shift = float(value) - values[name]
            flat = np.concatenate([np.ravel(np.asarray(v, dtype=float)) for v in entries[name]])
            if shift == 0.0:
                continue
            if parse_field(name)[-1] == "infill" or np.all(flat == flat[0]):
                assign[name] = float(value)
                continue
            for path, old in zip(doc.resolve(name), entries[name]):
                assign[format_field(path)] = (np.asarray(old, dtype=float) + shift).tolist()
        return doc.assign(assign).gripper()

    return FieldDesign(build, values)


@main.command()
@click.argument("design")
@click.option("--tension-max", type=float, required=True, help="Last tension of the sweep (N).")
@click.option("--steps", type=click.IntRange(1, 100000), default=50, show_default=True, help="Tension steps after 0.")
@click.option("--finger", default=None, help="Report only this finger (with contact every finger is solved).")
@click.option("--no-gravity", is_flag=True, help="Leave gravity out.")
@click.option("--no-contact", is_flag=True,
              help="The contact-free sweep: each finger alone, passing through the palm and the other fingers.")
@click.option("--friction", type=float, default=None,
              help="Coulomb coefficient between the fingers and the palm (default 0.5).")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--plot", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Write a figure of the closing motion (PNG, and SVG beside it).")
def close(design: str, tension_max: float, steps: int, finger: Optional[str], no_gravity: bool, no_contact: bool,
          friction: Optional[float], as_json: bool, plot: Optional[Path]) -> None:
    """Closing sweep: equilibria of DESIGN under a tension rising from 0.

    By default with contact: the palm and the other fingers are bodies (fingertips that
    meet press on each other, a fingertip rests on the palm). --no-contact: every finger
    alone, as if nothing else were there."""
    from ..analysis.closing import DEFAULT_FRICTION, as_sweeps, close_with_contact
    from ..analysis.gripper import closing_sweep
    from .cli_grasp import _event_line

    if tension_max < 0:
        raise click.BadParameter("a tendon can only pull: must be >= 0 N", param_hint="--tension-max")
    if friction is not None and not (np.isfinite(friction) and friction >= 0):
        raise click.BadParameter("must be finite and >= 0", param_hint="--friction")
    if no_contact and friction is not None:
        raise click.BadParameter("friction is a contact setting: not with --no-contact", param_hint="--friction")
    model = _load(design)
    gravity = np.zeros(3) if no_gravity else np.asarray(model.gripper.gravity)
    tensions = np.linspace(0.0, tension_max, steps + 1)
    contacts, events = None, ()
    selected = [c.finger.name for c in model.selected(finger)]
    if no_contact:
        sweeps = [closing_sweep(c, tensions, gravity) for c in model.selected(finger)]
        what = "contact-free sweep (--no-contact): each finger alone; fingers may pass through each other and the palm"
    else:
        closing = close_with_contact(model.gripper, tension_max, steps, gravity=not no_gravity,
                                     friction=DEFAULT_FRICTION if friction is None else friction)
        states = closing.states
        everyone = as_sweeps(closing.solver.problem.chains, states, tensions[:len(states)])
        sweeps = [s for s in everyone if s.chain.finger.name in selected]
        contacts = [s.contacts for s in states]
        events = closing.grasp.events
        what = (f"with contact: the palm and the other fingers are bodies (friction {closing.friction:g}; "
                "--no-contact for the contact-free sweep)")
    if as_json:
        out = {"contact": not no_contact, "events": [e.as_dict() for e in events], "fingers": [{"name": s.chain.finger.name, "steps": [
            {"tension": float(t), "q": q.tolist(), "tip_position": p.tolist(), "converged": bool(c),
             **({} if contacts is None else {"contacts": [r.as_dict() for r in contacts[k]
                                                          if s.chain.finger.name in (r.finger, r.object)]})}
            for k, (t, q, p, c) in enumerate(zip(s.tensions, s.q, s.tip_positions, s.converged))]} for s in sweeps]}
        click.echo(json.dumps(out))
    else:
        click.echo(f"closing {what}")
        for s in sweeps:
            name = s.chain.finger.name
            click.echo(f"finger {name}")
            click.echo("  tension (N)   tip x (mm)   tip y (mm)   tip z (mm)   " +
                       ("iterations" if contacts is None else "contacts (N)"))
            for k, (t, p, c, it) in enumerate(zip(s.tensions, s.tip_positions * 1e3, s.converged, s.iterations)):
                if contacts is None:
                    tail = f"{int(it):6d}"
                else:
                    mine = [r for r in contacts[k] if name in (r.finger, r.object)]
                    tail = ", ".join(f"{r.object if r.finger == name else r.finger} {r.normal_force:.3g}"
                                     for r in mine) or "-"
                click.echo(f"  {t:11.4g}  {p[0]:11.3f}  {p[1]:11.3f}  {p[2]:11.3f}  {tail}{'' if c else '  NOT converged'}")
        for e in events:
            click.echo(_event_line(e))
    if plot is not None:
        _out_dir(plot.parent)
        from .plotting import Closing, closing_view, plot_closing_comparison

        view = closing_view(sweeps, model.chains)  # the whole gripper's view, even for one finger
        panel = Closing(model.gripper.name or design, sweeps, model.gripper.palm, view, contacts=contacts or (),
                        contact=not no_contact)
        paths = plot_closing_comparison([panel], plot)
        click.echo(f"wrote {', '.join(map(str, paths))}", err=as_json)
    failures = [(s.chain.finger.name, s.first_failure()) for s in sweeps if not s.all_converged]
    for name, why in failures:
        click.echo(f"error: finger {name}: sweep stopped {why}", err=True)
    if failures:
        sys.exit(2)


@main.command()
@click.argument("design")
def validate(design: str) -> None:
    """Check DESIGN and print what is wrong, or a summary of it."""
    model = _load(design)
    g = model.gripper
    click.echo(f"{design}: valid design{(' ' + repr(g.name)) if g.name else ''}")
    click.echo(f"  gravity {list(g.gravity)} m/s^2, actuation {g.actuation}")
    for chain in model.chains:
        f = chain.finger
        click.echo(f"  finger {f.name}: {len(f.modules)} modules, {chain.dof} joint variables, "
                   f"length {f.length * 1e3:.1f} mm, base at {[round(x * 1e3, 2) for x in f.base_position]} mm")
        for i, m in enumerate(f.modules):
            desc = m.joint.describe(str(i))
            link = f", link {m.link.length * 1e3:g} mm {m.link.mass * 1e3:g} g" if m.link else ", no link"
            click.echo(f"    module {i}: {desc}{link}, tendon offset {f.tendon.offsets[i] * 1e3:g} mm")


def achieved_text(target, achieved) -> str:
    """What a design target achieved (SI), in the unit of the target's description:
    ``[-43.53, 9.53, 52.7] mm`` beside ``fingertip at [-25.0, 12.0, 60.0] mm``."""
    if achieved is None:
        return "nothing (the solve failed)"
    scale, unit = target.display_unit
    value = np.asarray(achieved, dtype=float) * scale
    digits = 2 if unit == "mm" else 5
    shown = round(float(value), digits) if value.ndim == 0 else np.round(value, digits).tolist()
    return f"{shown} {unit}".rstrip()


def _catalogue(path: Optional[Path]):
    from ..design import SAMPLE_CATALOGUE
    from ..io.catalogue import load_catalogue

    return SAMPLE_CATALOGUE if path is None else load_catalogue(path)


def _scene(scene: str):
    from ..io.scene import load_scene

    try:
        return load_scene(scene)
    except DesignError as err:
        raise _Failure(f"{scene}: {err}", EXIT_BAD_INPUT) from None


def _contact_line(c) -> str:
    who = f"{c.finger} {c.body}" if c.finger else c.body
    return (f"    {who:>16} on {c.object:<10} N = {c.normal_force:8.4f} N, friction {c.friction_force:8.4f} N "
            f"({c.state}), gap {c.gap * 1e6:+.3f} um")


@main.command()
@click.argument("target")
@click.option("--catalogue", type=click.Path(dir_okay=False, exists=True, path_type=Path), default=None,
              help="Infill calibration table (TOML); default: the built-in SAMPLE table.")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Write design.json, the designed gripper (designed.toml) and print_settings.csv.")
@click.option("--vary", multiple=True, metavar="FIELD[=LOW:HIGH|=V1,V2,...]",
              help="Another design field the synthesis chooses (routing, rest curvature, geometry), by its "
                   "field path, with a range or a list of values (repeat for several; also [[variables]] in "
                   "the target file).")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def design(target: str, catalogue: Optional[Path], out: Optional[Path], vary: tuple, as_json: bool) -> None:
    """Joint moduli and printable infills of TARGET (a target file, or a built-in one:
    paper_power_target, paper_pinch_target). Ctrl-C keeps the best design found so far."""
    from ..design import designed_gripper, synthesize
    from ..design.synthesis import format_joint_values
    from ..io.targets import load_target_fields, load_targets, resolve_target_path

    path = resolve_target_path(target)
    problem = load_targets(path)
    cat = _catalogue(catalogue)
    fields = load_target_fields(path, vary, cat)
    result = synthesize(problem, cat, progress=lambda m: click.echo(m, err=True), fields=fields)
    problem = result.problem
    record = result.to_dict()
    record["design"] = str(path)
    designed, print_rows = designed_gripper(result)
    if out is not None:
        from ..io.design import dump_design

        _out_dir(out)
        (out / "design.json").write_text(json.dumps(record, indent=1))
        (out / "designed.toml").write_text(dump_design(designed, f"designed by softrigid from {path}"))
        rows = ["finger,joint,youngs_modulus_MPa," + cat.setting_name]
        rows += [f"{r['finger']},{r['joint']},{r['youngs_modulus_MPa']:.4g},{r[cat.setting_name]:.4g}" for r in print_rows]
        (out / "print_settings.csv").write_text("\n".join(rows) + "\n")
        click.echo(f"wrote {out / 'design.json'}, {out / 'designed.toml'}, {out / 'print_settings.csv'}", err=as_json)
    if as_json:
        click.echo(json.dumps(record))
        return
    click.echo(f"design of finger {problem.finger!r} of {problem.model.gripper.name or target} ({cat.name})")
    if cat.note:
        click.echo(f"  catalogue: {cat.note}")
    joints = problem.joints
    click.echo(f"  analytic first guess (lumped, refs [10], [11]): {format_joint_values(result.initial, joints)}")
    click.echo(f"  continuous optimum: {format_joint_values(result.continuous, joints)} (cost {result.continuous_cost:.4g})")
    click.echo(f"  printable ({result.method}): cost {result.discrete_cost:.4g}, {result.evaluated} designs evaluated"
               + (" (INTERRUPTED)" if result.interrupted else ""))
    click.echo(f"  joint   E (MPa)   {cat.setting_name}")
    for i, (j, e, s) in enumerate(zip(joints, result.discrete, result.infill())):
        if j.printed:
            click.echo(f"  {i:5d}  {e / 1e6:8.3f}   {s:8.2f}")
        else:
            click.echo(f"  {i:5d}  {j.kind} joint, not printed: {e:.4g} {j.nominal_unit}")
    for f in record.get("fields", []):
        click.echo(f"  field {f['field']} = {f['value']:.6g} (continuous optimum {f['continuous']:.6g}, "
                   f"base design {f['start']:.6g})")
    for target, t in zip(problem.targets, record["targets"]):
        click.echo(f"  target {t['type']}: {t['description']}; achieved {achieved_text(target, t['achieved'])}")


@main.command("calibrate")
@click.argument("design")
@click.argument("measurements", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--vary", multiple=True, required=True, metavar="FIELD[=LOW:HIGH[:log|linear]]",
              help="A design field to fit, by its field path (repeat for several); default range a factor 3 "
                   "either side of the design's value, an infill the catalogue's range.")
@click.option("--catalogue", type=click.Path(dir_okay=False, exists=True, path_type=Path), default=None,
              help="Infill calibration table (TOML) behind materials.<name>.infill fields; default the SAMPLE.")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Write calibration.json, calibration.png and the calibrated design calibrated.toml.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def calibrate_command(design: str, measurements: Path, vary: tuple, catalogue: Optional[Path], out: Optional[Path],
                      as_json: bool) -> None:
    """Fit design fields to MEASUREMENTS.csv (finger,tension,x,y,z; m and N; a coordinate column may
    be missing; optional fx,fy,fz tip forces) by least squares on the full model."""
    from ..io.variables import DesignDocument
    from .calibrate import calibration_report, run_calibration, write_calibration

    if out is not None:
        _out_dir(out)
    cat = _catalogue(catalogue)
    fitted, result = run_calibration(design, measurements, vary, cat,
                                     progress=None if as_json else (lambda m: click.echo(m, err=True)))
    if out is not None:
        paths = write_calibration(out, fitted, result, DesignDocument.load(design, cat))
        click.echo(f"wrote {', '.join(str(p) for p in paths)}", err=as_json)
    if as_json:
        click.echo(json.dumps(result.to_dict()))
    else:
        click.echo(calibration_report(result))


@main.group("catalogue")
def catalogue_group() -> None:
    """Infill catalogues (print setting -> Young's modulus)."""


@catalogue_group.command("fit")
@click.argument("tests", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--kind", type=click.Choice(["tensile", "bending"]), required=True,
              help="tensile: infill,strain,stress (Pa); bending (three-point): infill,span,width,thickness,force,"
                   "deflection (m, N).")
@click.option("--max-strain", type=float, default=0.05, show_default=True,
              help="tensile: the end of the initial, linear part fitted.")
@click.option("--name", default=None, help="The catalogue's name (default: the test file's name).")
@click.option("--setting-name", default="fill_density", show_default=True, help="The print setting calibrated.")
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Write the catalogue (TOML, for --catalogue).")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def catalogue_fit(tests: Path, kind: str, max_strain: float, name: Optional[str], setting_name: str,
                  out: Optional[Path], as_json: bool) -> None:
    """Fit an infill catalogue from tensile or bending TESTS.csv: the modulus per infill, with its 95 % interval."""
    from ..export import writing
    from .calibrate import catalogue_toml, fit_catalogue

    fit = fit_catalogue(tests, kind, max_strain)
    cat = fit.catalogue(name or tests.stem, setting_name)
    if out is not None:
        if out.parent and not out.parent.exists():
            _out_dir(out.parent)
        with writing(out):
            out.write_text(catalogue_toml(cat, fit))
        click.echo(f"wrote {out}", err=as_json)
    if as_json:
        click.echo(json.dumps(fit.to_dict()))
        return
    click.echo(f"{kind} tests {tests}: Young's modulus per {setting_name} (95 % interval)")
    for s, e, lo, hi, p in zip(fit.setting, fit.modulus, fit.low, fit.high, fit.points):
        click.echo(f"  {s:8.4g}  {e / 1e6:8.4g} MPa  [{lo / 1e6:.4g}, {hi / 1e6:.4g}]  ({p} points)")


@main.command()
@click.argument("design")
@click.option("--stl", "fmt", flag_value="stl", help="One STL per part (mm).")
@click.option("--3mf", "fmt", flag_value="3mf", help="One 3MF with every part and its infill for PrusaSlicer.")
@click.option("--mjcf", "fmt", flag_value="mjcf", help="A MuJoCo model (lumped hinges, tendons, one motor).")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), required=True)
@click.option("--catalogue", type=click.Path(dir_okay=False, exists=True, path_type=Path), default=None,
              help="Infill calibration used to print each joint's modulus (3MF); default the SAMPLE table.")
def export(design: str, fmt: Optional[str], out: Path, catalogue: Optional[Path]) -> None:
    """Printable parts or a simulator model of DESIGN."""
    from .. import export as ex

    if fmt is None:
        raise click.UsageError("choose one of --stl, --3mf or --mjcf")
    gripper = _load(design).gripper
    _out_dir(out)
    if fmt == "stl":
        paths = ex.export_stl(gripper, out)
    elif fmt == "3mf":
        cat = _catalogue(catalogue)
        paths = [ex.export_3mf(gripper, out, joint_infill=lambda e: float(cat.setting_for(e)))]
    else:
        import re

        stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", gripper.name).strip("._") or "gripper"  # a file name, not a path
        paths = [ex.export_mjcf(gripper, out / f"{stem}.xml")]
    for p in paths:
        click.echo(f"wrote {p}")


@main.command()
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=Path("softrigid-paper"),
              show_default=True, help="Folder for the figures and the report.")
@click.option("--table-1/--no-table-1", "table_one", default=True, show_default=True,
              help="Also predict Table I at the full motor torque, with its band (many closings: minutes).")
@click.option("--table-1-steps", "steps", type=click.IntRange(1, 10000), default=100, show_default=True,
              help="Closing steps of each Table I closing up to the full torque's tension.")
@click.option("--band/--no-band", default=True, show_default=True, help="Table I's band over the assumptions' ranges.")
@click.option("--workers", type=click.IntRange(1, 64), default=1, show_default=True, help="Processes for Table I.")
def paper(out: Path, table_one: bool, steps: int, band: bool, workers: int) -> None:
    """Regenerate the paper's Section III figures and Table I, and a report comparing them with the paper."""
    from .paper import run_paper

    run_paper(_out_dir(out), echo=click.echo, table_one=table_one,
              table_one_options={"steps": steps, "band_values": band, "workers": workers})


@main.command()
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=Path("softrigid-demo"),
              show_default=True, help="Folder for figures, data and the report.")
@click.option("--tension-max", type=float, default=30.0, show_default=True, help="Last tension of the sweeps (N).")
@click.option("--steps", type=click.IntRange(2, 10000), default=60, show_default=True)
def demo(out: Path, tension_max: float, steps: int) -> None:
    """The paper's gripper, power and pinch, closing under a rising tension."""
    from .demo import run_demo

    run_demo(_out_dir(out), tension_max, steps, echo=click.echo)


@main.command()
@click.argument("source", metavar="DESIGN|SCENE")
@click.option("--host", default="127.0.0.1", show_default=True, help="Address to listen on.")
@click.option("--port", type=click.IntRange(1, 65535), default=8080, show_default=True,
              help="Port (the next free one if taken; the URL printed says which).")
@click.option("--no-browser", is_flag=True, help="Do not open a browser.")
@click.option("--catalogue", type=click.Path(dir_okay=False, exists=True, path_type=Path), default=None,
              help="Infill calibration of the joints' infill controls and the 3MF; default the SAMPLE table.")
@click.option("--no-contact", is_flag=True,
              help="A design starts with contact off: each finger alone, passing through the palm and the other "
                   "fingers (the page's 'contact' switch turns it on).")
def view(source: str, host: str, port: int, no_browser: bool, catalogue: Optional[Path], no_contact: bool) -> None:
    """Interactive 3D view of DESIGN or SCENE in the browser; prints its URL, serves until Ctrl-C.

    A design closes with contact by default, as `close` does (the palm, the other fingers and
    the finger's own parts are bodies); --no-contact or the page's switch: each finger alone."""
    from .view_model import ViewModel, load_view_source
    from .viewer import serve

    try:
        model, name = load_view_source(source)
    except DesignError as err:
        raise _Failure(f"{source}: {err}", EXIT_BAD_INPUT) from None
    if no_contact and hasattr(model, "objects"):
        raise click.BadParameter("a scene's objects are touched through contact: a scene always has contact",
                                 param_hint="--no-contact")
    serve(ViewModel(model, _catalogue(catalogue), contact=not no_contact), host, port, name, not no_browser,
          lambda line: click.echo(line) or sys.stdout.flush())


@main.command()
@click.argument("space")
@click.option("--out", type=click.Path(path_type=Path), default=None,
              help="Results folder (a Parquet dataset, summary, figures); default SPACE-explore. A rerun resumes.")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="Run on an existing Dask distributed cluster (tcp://host:8786).")
@click.option("--workers", type=click.IntRange(min=1), default=1, show_default=True,
              help="Local processes (1: this process); ignored with --scheduler.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
@click.option("--no-contact", is_flag=True, help="Close contact-free (fingers may pass through the palm and each other).")
def explore(space: str, out: Optional[Path], scheduler: Optional[str], workers: int, as_json: bool,
            no_contact: bool) -> None:
    """Explore a design space (a space file or a built-in name): closing metrics of every design."""
    from ..io.space import load_space
    from .explore import run_exploration

    sp = load_space(space).without_contact() if no_contact else load_space(space)
    out = out or Path(f"{Path(space).stem}-explore")
    bar = []

    def progress(done: int, total: int) -> None:
        if not bar:
            bar.append(click.progressbar(length=total, label="exploring", file=sys.stderr, show_pos=True))
            bar[0].__enter__()
        bar[0].update(done - bar[0].pos)

    try:
        summary = run_exploration(sp, out, scheduler=scheduler, workers=workers, progress=progress)
    except KeyboardInterrupt:
        kept = sum(1 for _ in (Path(out) / "chunks").glob("designs-*.parquet"))
        click.echo(f"\ninterrupted: {kept} finished chunks kept in {out}; run the same command again to resume",
                   err=True)
        sys.exit(130)
    finally:
        if bar:
            bar[0].__exit__(None, None, None)
    if as_json:
        click.echo(json.dumps(summary))
        return
    run = summary["run"]
    click.echo(f"{summary['designs']} designs ({summary['converged']} converged, {summary['invalid']} refused) "
               f"in {out}; computed {run['designs_computed']} ({run['where']}, {run['workers']} worker(s)) in "
               f"{run['elapsed_s']:.1f} s, {run['chunks_kept']} chunks kept from before; {summary['contact']['note']}")
    for name, st in summary["metrics"].items():
        if st.get("finite"):
            click.echo(f"  {name:36s} {st['min']:12.5g} .. {st['max']:12.5g}  (median {st['median']:.5g})")


from . import cli_analyze, cli_gallery, cli_grasp  # noqa: E402,F401 - register analyze, gallery, grasp and resist on main

if __name__ == "__main__":  # pragma: no cover
    main()

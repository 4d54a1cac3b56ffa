"""The grasp commands of the command line: ``grasp`` (close on a scene's objects) and
``resist`` (pull a held object until the grasp fails). Registered on :data:`.cli.main` when
:mod:`.cli` is imported."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Optional

import click
import numpy as np

from ..errors import DesignError
from .cli import EXIT_NO_EQUILIBRIUM, _contact_line, _out_dir, _scene, main


def _event_line(e) -> str:
    """A limit point passed by a closing (:class:`softrigid.analysis.limits.LimitEvent`), in words."""
    return (f"  limit point at {e.tension:.4g} N (step {e.step + 1}): the gripper jumps to the equilibrium at "
            f"{e.target:.4g} N, the tendons pulled in {1e3 * (e.travel_after - e.travel_before):.3g} mm more, a "
            f"fingertip moving {1e3 * e.tip_jump:.3g} mm; {e.cause}")


@main.command()
@click.argument("scene")
@click.option("--tension-max", type=float, default=None, help="Last motor tension (N); default the scene's.")
@click.option("--travel-max", type=float, default=None, help="Position control: last total tendon travel (m).")
@click.option("--steps", type=click.IntRange(1, 10000), default=None, help="Motor steps; default the scene's.")
@click.option("--friction", type=float, default=None, help="Coulomb coefficient; default the scene's.")
@click.option("--release", is_flag=True,
              help="Let each free object go once every finger touches it and it finds an equilibrium free "
                   "(by default the objects are held in place while the fingers close).")
@click.option("--sensitivity", "sensitivity_fields", multiple=True, metavar="FIELD",
              help="Also the exact derivatives of the result with respect to this field: a design field by its "
                   "field path, or a scene field (scene.contact.friction, scene.objects[0].position[1]); repeat "
                   "for several.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Write grasp.json, the figures, report.md and report.html here.")
def grasp(scene: str, tension_max: Optional[float], travel_max: Optional[float], steps: Optional[int],
          friction: Optional[float], release: bool, sensitivity_fields: tuple, as_json: bool,
          out: Optional[Path]) -> None:
    """Close the gripper of SCENE on its objects, with contact, friction and the differential."""
    from ..analysis.grasping import close_on

    model = _scene(scene)
    sensitivities = []
    closing = dict(tension_max=tension_max, steps=steps, travel_max=travel_max, release=release)
    if sensitivity_fields:
        from ..design.grasp_sensitivity import grasp_sensitivities
        from .scene_fields import scene_fields

        _no_friction(friction)
        result, solver, sensitivities = grasp_sensitivities(scene_fields(scene, sensitivity_fields),
                                                            sensitivity_fields, closing=closing)
    else:
        solver, result = close_on(model, friction=friction, **closing)
    data = result.as_dict(solver.problem.chains)
    if sensitivity_fields:
        data["sensitivity"] = [s.to_dict() for s in sensitivities]
    if out is not None:
        folder = _out_dir(out)
        (folder / "grasp.json").write_text(json.dumps(data, indent=1))
        from .plotting import plot_grasp
        from .report import write_report

        written = plot_grasp(model, result, folder)
        reports = write_report(folder, _grasp_report(model, result, written))
        written = ["grasp.json", *written, *(p.name for p in reports)]
    if as_json:
        click.echo(json.dumps(data))
    else:
        last = result.steps[-1]
        click.echo(f"scene {model.name or scene}: {len(result.steps)} steps ({result.control} control), "
                   f"{'all converged' if result.converged else 'stopped: ' + last.message}")
        for name, k in result.released:
            click.echo(f"  {name} let go at step {k + 1} (tension {result.steps[k].tension:.4g} N)")
        for name in result.held:
            click.echo(f"  {name} held to the end: it found no equilibrium free when let go")
        for e in result.events:
            click.echo(_event_line(e))
        good = [s for s in result.steps if s.converged]
        if good:
            s = good[-1]
            click.echo(f"  last equilibrium at tension {s.tension:.4g} N, penetration {s.max_penetration * 1e6:.3g} um")
            for f, name in enumerate(result.finger_names):
                tip = 1e3 * s.tip_positions[f]
                click.echo(f"  finger {name}: tension {s.finger_tensions[f]:.4g} N, tendon travel "
                           f"{1e3 * s.tendon_travel[f]:.3f} mm, fingertip [{tip[0]:.2f}, {tip[1]:.2f}, {tip[2]:.2f}] mm")
            for c in s.contacts:
                click.echo(_contact_line(c))
        for line in _sensitivity_lines(sensitivities):
            click.echo(line)
        if out is not None:
            click.echo(f"wrote {', '.join(str(folder / w) for w in written)}")
    if not result.converged:
        failed = next(k for k, s in enumerate(result.steps) if not s.converged)
        click.echo(f"error: {scene}: the closing stopped at step {failed + 1} of {len(result.steps)}: "
                   f"{result.steps[failed].message}", err=True)
        sys.exit(EXIT_NO_EQUILIBRIUM)


def _no_friction(friction: Optional[float]) -> None:
    if friction is not None:
        raise DesignError("friction", "with --sensitivity give the friction in the scene file (the field "
                                      "scene.contact.friction), not by --friction")


def _sensitivity_lines(sensitivities) -> list[str]:
    """The sensitivities of ``grasp`` or ``resist`` for people."""
    if not sensitivities:
        return []
    lines = ["sensitivity (per unit of the field; implicit derivatives along the path, contact states held):"]
    for s in sensitivities:
        head = f"  {s.field} = {s.value:.6g}:"
        d = s.to_dict()
        if not d["differentiable"]:
            lines.append(f"{head} not differentiable: {s.reason}")
        elif "d_max_force" in d:
            lines.append(f"{head} d max_force {d['d_max_force']:.6g} N per unit ({s.at})")
        else:
            forces = ", ".join(f"{k} {v:.6g} N" for k, v in d["d_normal_force"].items())
            tips = ", ".join(f"{k} [{', '.join(f'{x:.4g}' for x in v)}] m" for k, v in d["d_tip_position"].items())
            lines.append(f"{head} d normal force {forces}; d fingertip {tips} per unit")
    return lines


def _grasp_report(model, result, figures=()) -> str:
    lines = [f"# Grasp: {model.name}", "", model.description or "", "",
             f"{len(result.steps)} steps, {result.control} control; "
             f"{'all converged' if result.converged else 'stopped: ' + result.steps[-1].message}.", ""]
    lines += [f"![{Path(f).stem}]({f})" for f in figures if str(f).endswith(".png")]
    lines += ["",
             "| tension (N) | " + " | ".join(f"{n} travel (mm)" for n in result.finger_names) +
             " | contacts | total normal force (N) | penetration (um) |",
             "|---|" + "---|" * len(result.finger_names) + "---|---|---|"]
    for s in result.steps:
        if not s.converged:
            continue
        lines.append(f"| {s.tension:.4g} | " + " | ".join(f"{1e3 * t:.3f}" for t in s.tendon_travel) +
                     f" | {len(s.contacts)} | {sum(c.normal_force for c in s.contacts):.4g} | "
                     f"{s.max_penetration * 1e6:.3g} |")
    lines += ["", "Forces on the objects, normals from the finger to the object, palm frame, SI units.", ""]
    return "\n".join(lines)


@main.command()
@click.argument("scene")
@click.option("--direction", nargs=3, type=float, required=True, metavar="DX DY DZ",
              help="Direction of the force on the object (palm frame).")
@click.option("--hold", type=click.Choice(["torque", "position"]), default="torque", show_default=True,
              help="After closing the motor keeps its torque, or holds its position (non-backdrivable).")
@click.option("--object", "object_name", default=None, help="The object to load (default: the first free one).")
@click.option("--friction", type=float, default=None, help="Coulomb coefficient; default the scene's.")
@click.option("--control", type=click.Choice(["displacement", "force"]), default="displacement", show_default=True,
              help="Pull the object by its displacement (the force solved for, through the largest force), or "
                   "raise the force itself.")
@click.option("--step", "force_step", type=float, default=1.0, show_default=True,
              help="Force increment (N), force control.")
@click.option("--displacement-step", type=float, default=2e-4, show_default=True,
              help="First displacement step (m), displacement control.")
@click.option("--max-displacement", type=float, default=0.03, show_default=True,
              help="The longest pull (m), displacement control.")
@click.option("--max-force", type=float, default=500.0, show_default=True, help="Stop the search here (N).")
@click.option("--sensitivity", "sensitivity_fields", multiple=True, metavar="FIELD",
              help="Also the exact derivatives of the result with respect to this field: a design field by its "
                   "field path, or a scene field (scene.contact.friction, scene.objects[0].position[1]); repeat "
                   "for several.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Write resist.json, a figure, report.md and report.html here.")
def resist(scene: str, direction, hold: str, object_name: Optional[str], friction: Optional[float], control: str,
           force_step: float, displacement_step: float, max_displacement: float, max_force: float,
           sensitivity_fields: tuple, as_json: bool, out: Optional[Path]) -> None:
    """Close on SCENE, then pull the object along a direction until the grasp fails."""
    from ..analysis.grasping import resist as run

    model = _scene(scene)
    if not force_step > 0 or not max_force > 0:
        raise DesignError("step", "the force step and the largest force must be positive")
    sensitivities = []
    if sensitivity_fields:
        from ..design.grasp_sensitivity import resist_sensitivities
        from .scene_fields import scene_fields

        _no_friction(friction)
        result, sensitivities = resist_sensitivities(
            scene_fields(scene, sensitivity_fields), sensitivity_fields, direction, hold=hold,
            object_name=object_name, control=control, max_force=max_force, displacement_step=displacement_step,
            max_displacement=max_displacement)
    else:
        result = run(model, direction, hold=hold, object_name=object_name, friction=friction, force_step=force_step,
                     max_force=max_force, control=control, displacement_step=displacement_step,
                     max_displacement=max_displacement)
    data = result.as_dict()
    if sensitivity_fields:
        data["sensitivity"] = [s.to_dict() for s in sensitivities]
    if out is not None:
        folder = _out_dir(out)
        (folder / "resist.json").write_text(json.dumps(data, indent=1))
        from .plotting import plot_resist
        from .report import write_report

        figures = plot_resist(model, result, folder / "resist.png")
        rows = "\n".join(f"| {h['force']:.4g} | " + ", ".join(f"{1e3 * v:.4f}" for v in h["object_displacement"]) + " |"
                         for h in result.history)
        write_report(folder,
                     f"# Resistance: {model.name}\n\nDirection {list(result.direction)}, motor held by {hold}, "
                     f"{control} control: largest force {result.max_force:.4g} N, failure: {result.failure} "
                     f"({'certified' if result.certified else 'not certified'}).\n\n{result.message}\n\n"
                     f"![resist]({figures[0].name})\n\n"
                     f"| force (N) | object displacement (mm) |\n|---|---|\n{rows}\n")
    if as_json:
        click.echo(json.dumps(data))
    else:
        click.echo(f"scene {model.name or scene}: largest force {result.max_force:.4g} N along "
                   f"{np.round(result.direction, 4).tolist()} (motor holding its {hold}); failure: {result.failure}")
        if result.message:
            click.echo(f"  {result.message}" if control == "displacement" else
                       f"  the first step it did not hold: {result.message}")
        for line in _sensitivity_lines(sensitivities):
            click.echo(line)

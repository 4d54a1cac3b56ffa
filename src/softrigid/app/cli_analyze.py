"""The analysis command of the command line: ``analyze`` (manipulability, force and stiffness
ellipsoids of a design at a tension, or of a grasp closed on a scene). Registered on
:data:`.cli.main` when :mod:`.cli` is imported."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Optional

import click
import numpy as np

from ..errors import ConvergenceError, DesignError
from .cli import _load, _out_dir, _scene, main


@main.command()
@click.argument("design")
@click.option("--tension", type=float, default=None,
              help="Tendon tension (N); default 10 (a DESIGN) or the scene's largest motor tension (--scene).")
@click.option("--contacts", default=None,
              help="fingertips (default), phalanges (middle of each phalanx and the fingertips), or "
                   "finger:link:fraction[:across],... (a DESIGN only).")
@click.option("--scene", "is_scene", is_flag=True,
              help="DESIGN is a SCENE: close the gripper on it (as softrigid grasp) and analyse the grasp at the "
                   "contacts, normals and forces found, with the fingers' tangent stiffness under those forces "
                   "and the contact forces' own (geometric) stiffness.")
@click.option("--step", "step_index", type=int, default=-1, show_default=True,
              help="Which converged step of the closing (--scene): -1 the last.")
@click.option("--object", "object_name", default=None, help="The object analysed (--scene); default the first touched.")
@click.option("--friction", type=float, default=None, help="Coulomb coefficient (--scene); default the scene's.")
@click.option("--no-rolling", is_flag=True,
              help="Geometric stiffness with the forces at material points only (--scene; default: the contacts "
                   "also roll on curved surfaces).")
@click.option("--contact-stiffness", type=float, default=1000.0, show_default=True, help="N/m per contact force.")
@click.option("--contact-model", type=click.Choice(["hard", "soft"]), default="hard", show_default=True)
@click.option("--object-position", nargs=3, type=float, default=None, metavar="X Y Z",
              help="Object reference point, palm frame (m); default the centroid of the contacts (the object's "
                   "centre with --scene).")
@click.option("--stiffness", type=click.Choice(["paper", "tension-held", "length-held"]), default=None,
              help="Joint stiffness model of the ellipsoids and the grasp; default paper (a DESIGN) or "
                   "tension-held (--scene: the tangent under the contact forces).")
@click.option("--joint-metric", type=click.Choice(["section", "angle", "energy", "paper"]), default="section",
              show_default=True,
              help="Unit of joint motion of the manipulability and force ellipsoids: section (bending angles, "
                   "shear and stretch over the section's radius of gyration: rad-equivalents), angle (bending "
                   "angles, shear and stretch in m: mixed), energy (dq^T K dq, per sqrt(J)), paper (raw q).")
@click.option("--no-gravity", is_flag=True, help="Leave gravity out (a DESIGN only).")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Write analysis.json, a figure, report.md and report.html into this folder.")
def analyze(design: str, tension: Optional[float], contacts: Optional[str], is_scene: bool, step_index: int,
            object_name: Optional[str], friction: Optional[float], no_rolling: bool, contact_stiffness: float,
            contact_model: str, object_position, stiffness: Optional[str], joint_metric: str, no_gravity: bool,
            as_json: bool, out: Optional[Path]) -> None:
    """Fingertip ellipsoids, grasp matrix, hand Jacobian and grasp stiffness of DESIGN (at assumed
    contacts), or of the grasp of a SCENE (--scene: at the contacts the closing finds)."""
    from ..analysis.ellipsoids import JOINT_METRIC_DEFINITIONS, fingertip_ellipsoids
    from ..analysis.grasp import analyze_grasp, parse_contacts

    if is_scene:
        if contacts is not None or no_gravity:
            raise click.UsageError("--contacts and --no-gravity apply to a DESIGN, not to a --scene")
        stiffness = stiffness or "tension-held"
        model, eqs, grasp, header, solids = _analyze_scene(design, tension, step_index, object_name, friction,
                                                           no_rolling, contact_stiffness, contact_model,
                                                           object_position, stiffness)
        ellipsoids = {name: fingertip_ellipsoids(eq, stiffness, joint_metric) for name, eq in eqs.items()}
    else:
        if step_index != -1 or object_name is not None or friction is not None or no_rolling:
            raise click.UsageError("--step, --object, --friction and --no-rolling apply to a --scene")
        from ..analysis.gripper import solve_gripper

        tension = 10.0 if tension is None else tension
        stiffness = stiffness or "paper"
        model = _load(design)
        eqs = solve_gripper(model, tension, gravity=not no_gravity)
        for name, eq in eqs.items():
            if not eq.converged:
                click.echo(f"error: finger {name}: {eq.message}", err=True)
                sys.exit(2)
        ellipsoids = {name: fingertip_ellipsoids(eq, stiffness, joint_metric) for name, eq in eqs.items()}
        grasp = analyze_grasp(model, eqs, parse_contacts(contacts or "fingertips", model), contact_stiffness,
                              contact_model, object_position or None, stiffness)
        header, solids = {}, ()
    record = {**header, "stiffness_model": stiffness, "joint_metric": joint_metric,
              "joint_metric_definition": JOINT_METRIC_DEFINITIONS[joint_metric],
              "fingers": [{"name": n, "tension": float(eq.tension), "converged": bool(eq.converged),
                           "stable": bool(eq.stable), "tip_position": eq.tip_position.tolist(),
                           **ellipsoids[n].to_dict()} for n, eq in eqs.items()],
              **grasp.to_dict()}
    if out is not None:
        from .plotting import plot_analysis
        from .report import write_report

        _out_dir(out)
        (out / "analysis.json").write_text(json.dumps(record, indent=1))
        paths = plot_analysis(model, eqs, ellipsoids, grasp, out / "analysis.png", solids)
        title = (f"scene {header['scene']}, step {header['step'] + 1} of the closing" if is_scene else design)
        paths += write_report(out, _analysis_report(title, float(tension if tension is not None else header["tension"]),
                                                    stiffness, joint_metric, eqs, ellipsoids, grasp, paths[0].name,
                                                    model))
        click.echo(f"wrote {out / 'analysis.json'}, {', '.join(map(str, paths))}", err=as_json)
    if as_json:
        click.echo(json.dumps(record))
        return
    if is_scene:
        click.echo(f"scene {header['scene']}: step {header['step'] + 1} of {header['steps']} of the closing, motor "
                   f"tension {header['tension']:.4g} N, object {header['object']} at "
                   f"{np.round(grasp.object_position * 1e3, 3).tolist()} mm; stiffness model: {stiffness}")
    else:
        click.echo(f"{design} at {tension:g} N, stiffness model: {stiffness}")
    click.echo(f"joint metric: {joint_metric} ({JOINT_METRIC_DEFINITIONS[joint_metric]})")
    for n, e in ellipsoids.items():
        click.echo(f"finger {n}: fingertip at {np.round(eqs[n].tip_position * 1e3, 2).tolist()} mm")
        for key, ell in e.all().items():
            axes = ", ".join("inf" if not np.isfinite(a) else f"{a:.4g}" for a in ell.semi_axes)
            click.echo(f"  {key:24s} semi-axes {axes}  [{ell.units}]")
    click.echo(f"grasp: {len(grasp.contacts)} {contact_model} contacts at {contact_stiffness:g} N/m; "
               f"sigma_min(G) {grasp.min_singular_value:.4g}, isotropy {grasp.isotropy:.4g}")
    if is_scene:
        for c, note in zip(grasp.contacts, grasp.rolling_contacts):
            click.echo(f"  {c.label():>16} at {np.round(c.point * 1e3, 3).tolist()} mm, normal "
                       f"{np.round(c.normal, 4).tolist()}, force {np.round(c.force, 4).tolist()} N ({c.state}); {note}")
    words, k = _grasp_stiffness_words(model, eqs, grasp.grasp_stiffness)
    _, ku = _grasp_stiffness_words(model, eqs, grasp.grasp_stiffness_underactuated)
    click.echo(f"  {words}: {', '.join(f'{v:.4g}' for v in k)} N/m")
    click.echo(f"  with the motor locked through the {model.gripper.actuation}: {', '.join(f'{v:.4g}' for v in ku)} N/m")
    if is_scene:
        w = grasp.contact_wrench
        click.echo(f"  net contact wrench on the object: moment {np.round(w[:3], 6).tolist()} N*m, force "
                   f"{np.round(w[3:], 6).tolist()} N")
        click.echo("  geometric stiffness of the contact forces (included above; [rotation; translation], "
                   "N*m/rad, N*m/m, N/m):")
        geo = grasp.geometric_stiffness
        geo = np.where(np.abs(geo) > 1e-9 * max(np.abs(geo).max(), 1e-300), geo, 0.0)  # round-off as 0
        for row in geo:
            click.echo("    " + " ".join(f"{v:11.4g}" for v in row))


_PLANES = {0: "palm y-z", 1: "palm x-z", 2: "palm x-y"}


def _grasp_stiffness_words(model, eqs, k6) -> tuple[str, list[float]]:
    """How ``analyze`` names the translational grasp stiffness of ``k6`` (6x6) and its
    principal values (N/m, largest first): in the fingers' plane for a planar grasp (every
    finger closing in one plane, :attr:`~softrigid.analysis.view.GripperView.planar`), else
    the three of the 3D block, said to be so."""
    from ..analysis.view import direction_label, gripper_view

    view = gripper_view(model.chains, [eqs[c.finger.name].tip_position[None] for c in model.chains])
    if view.planar:
        w = np.linalg.eigvalsh(view.shadow(k6[3:, 3:]))[::-1]
        axis = [i for i in range(3) if abs(abs(view.normal[i]) - 1.0) < 1e-9]
        plane = _PLANES[axis[0]] if axis else f"the plane normal to {direction_label(view.normal)}"
        return f"in-plane grasp stiffness ({plane})", [float(v) for v in w]
    w = np.linalg.eigvalsh(0.5 * (k6[3:, 3:] + k6[3:, 3:].T))[::-1]
    return ("grasp stiffness, principal translational (3D: the fingers do not close in one plane)",
            [float(v) for v in w])


def _analysis_report(title: str, tension: float, stiffness: str, joint_metric: str, eqs, ellipsoids, grasp,
                     figure: str, model) -> str:
    """The Markdown report of ``analyze --out``: the figure, the fingertip ellipsoids and the grasp."""
    from ..analysis.ellipsoids import JOINT_METRIC_DEFINITIONS

    lines = [f"# Analysis: {title} at {tension:.4g} N", "",
             f"Stiffness model `{stiffness}`; joint metric `{joint_metric}` ({JOINT_METRIC_DEFINITIONS[joint_metric]}). "
             "Palm frame, SI units unless stated.", "", f"![analysis]({figure})", "",
             "| finger | fingertip (mm) | ellipsoid | semi-axes | units |", "|---|---|---|---|---|"]
    for n, e in ellipsoids.items():
        tip = ", ".join(f"{v:.2f}" for v in eqs[n].tip_position * 1e3)
        for key, ell in e.all().items():
            axes = ", ".join("inf" if not np.isfinite(a) else f"{a:.4g}" for a in ell.semi_axes)
            lines.append(f"| {n} | {tip} | {key} | {axes} | {ell.units} |")
    words, k = _grasp_stiffness_words(model, eqs, grasp.grasp_stiffness)
    _, ku = _grasp_stiffness_words(model, eqs, grasp.grasp_stiffness_underactuated)
    lines += ["", "| grasp | value |", "|---|---|",
              f"| contacts | {len(grasp.contacts)} {grasp.contact_model} |",
              f"| sigma_min(G) | {grasp.min_singular_value:.4g} |",
              f"| isotropy | {grasp.isotropy:.4g} |",
              f"| {words} (N/m) | {', '.join(f'{v:.4g}' for v in k)} |",
              f"| with the motor locked (N/m) | {', '.join(f'{v:.4g}' for v in ku)} |", ""]
    return "\n".join(lines)


def _analyze_scene(scene_name: str, tension, step_index, object_name, friction, no_rolling, contact_stiffness,
                   contact_model, object_position, stiffness):
    """Close on the scene and analyse one converged step: (model, equilibria, analysis, header,
    the objects' (shape, pose) at that step)."""
    from ..analysis.grasp import analyze_step, step_equilibria
    from ..analysis.grasping import close_on

    scene = _scene(scene_name)
    solver, closing = close_on(scene, tension_max=tension, friction=friction)
    good = [s for s in closing.steps if s.converged]
    if not good:
        raise ConvergenceError(f"the closing found no equilibrium: {closing.steps[-1].message}")
    if not -len(good) <= step_index < len(good):
        raise DesignError("step", f"the closing has {len(good)} converged steps: use -{len(good)}..{len(good) - 1}, "
                                  f"got {step_index}")
    if not closing.converged:
        click.echo(f"warning: the closing stopped early ({closing.steps[-1].message}); "
                   f"analysing its converged steps", err=True)
    step = good[step_index]
    grasp = analyze_step(solver, step, object_name, contact_stiffness, contact_model, stiffness,
                         rolling=not no_rolling, object_position=object_position or None)
    eqs, _ = step_equilibria(solver, step)
    header = {"scene": scene.name or scene_name, "step": closing.steps.index(step), "steps": len(closing.steps),
              "tension": float(step.tension), "object": grasp.contacts[0].object}
    solids = tuple((obj.shape, pose) for obj, pose in zip(scene.objects, step.solid_poses))
    return solver.problem.gripper, eqs, grasp, header, solids

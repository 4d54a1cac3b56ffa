"""The paper's Section III, regenerated: Fig. 3 c-f and Fig. 4, with a report.

* Fig. 3 c, d: angular manipulability and stiffness ellipsoids (eqs. 27, 31, the joint
  stiffness ``K``) of the left finger along its closing motion, power and pinch.
* Fig. 3 e, f: the grasp stiffness ellipse in the gripper plane: power with 8 contacts
  (middle of each phalanx and the two fingertips), pinch with the 2 fingertips.
* Fig. 4: one power finger at a fixed tension under a twisting torque at the
  fingertip rising from 0 to 0.2 N*m: configurations and ellipsoids.

The hand configurations come from closing each gripper until its fingertips meet
(:func:`softrigid.analysis.gripper.fingertips_meet`); the model has no object, so this stands in
for the paper's grasp configurations (its Fig. 3 a, b), which it does not specify.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Callable

import numpy as np

from .demo import CONFIGURATIONS
from ..analysis.ellipsoids import fingertip_ellipsoids
from ..analysis.grasp import analyze_grasp, fingertip_contacts, phalanx_contacts, stiffness_ellipse
from ..analysis.gripper import CompiledGripper, close_gripper, fingertips_meet, tip_loads
from ..analysis.view import direction_label, pad_gap
from ..io.design import load_design
from ..mechanics.statics import solve

CONTACT_STIFFNESS = 1000.0  # N/m: an assumed pad stiffness (the paper gives none)
TWIST_TORQUES = np.linspace(0.0, 0.2, 5)  # N*m, Fig. 4
TWIST_TENSION = 8.0  # N, the fixed tension of Fig. 4 (the paper gives none)
JOINT_METRIC = "section"  # joint rates as bending angles (shear and stretch, which turn no tip, as rad-equivalents)


def _angle_to(axis: np.ndarray, reference: np.ndarray) -> float:
    """Angle (deg) between two lines (sign-free)."""
    c = abs(float(axis @ reference)) / (np.linalg.norm(axis) * np.linalg.norm(reference))
    return float(np.degrees(np.arccos(np.clip(c, 0.0, 1.0))))


def closing_to_contact(example: str, tension_max: float = 30.0, steps: int = 120):
    model = CompiledGripper.from_gripper(load_design(example))
    gap = pad_gap(model.chains[0])
    sweeps = close_gripper(model, np.linspace(0.0, tension_max, steps + 1), until=fingertips_meet(gap))
    return model, sweeps


def run_paper(out: Path, echo: Callable[[str], None] = print, table_one: bool = True, table_one_options=None) -> dict:
    """Compute the Section III results, write figures, ``section3.json`` and ``report.md``;
    with ``table_one`` also the Table I predictions at the full motor torque (``table1.json``,
    the tornado chart ``table1_tornado.png`` and a report section); ``table_one_options``:
    keyword arguments of :func:`.table1.predict_table_one` (``steps``, ``workers``, ``rows``,
    ``assumptions``, ``band_values``, ``sensitivity``)."""
    from .report import write_report
    from .plotting import (_pyplot, closing_view, draw_ellipse, draw_ellipsoid_3d, draw_ellipsoid_shadow, draw_finger,
                           draw_finger_3d, draw_palm, equal_3d, horizontal_span, label_axes, save, scale_for, scale_text,
                           view_coordinates)

    plt = _pyplot()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    summary: dict = {"contact_stiffness_N_per_m": CONTACT_STIFFNESS}
    colors = {"power": "tab:blue", "pinch": "tab:red"}

    # ------------------------------------------------------------ Fig. 3 c, d
    grasps, panels, grasps_sweeps = {}, [], {}
    for label, example in CONFIGURATIONS:
        model, sweeps = closing_to_contact(example)
        left = sweeps["left"]
        chain = left.chain
        rows, drawn = [], []
        snaps = np.unique(np.linspace(0, len(left.tensions) - 1, 5).round().astype(int))
        for s in snaps:
            eq = solve(chain, left.tensions[s], model.gripper.gravity, q0=left.q[s]).raise_if_failed()
            ell = fingertip_ellipsoids(eq, "paper", JOINT_METRIC)
            tip_z = eq.tip_pose[:3, 2]
            stiff, manip = ell.stiffness_angular, ell.manipulability_angular
            local = {name: eq.tip_pose[:3, i] for i, name in enumerate("xyz")}
            nearest = min(local, key=lambda n: _angle_to(stiff.axes[:, 0], local[n]))
            rows.append({"tension": float(left.tensions[s]),
                         "manipulability_angular": manip.semi_axes.tolist(),
                         "stiffness_angular": stiff.semi_axes.tolist(),
                         "stiffness_major_axis_to_local_z_deg": _angle_to(stiff.axes[:, 0], tip_z),
                         "stiffness_major_axis_nearest_local": nearest,
                         "stiffness_major_axis_to_nearest_deg": _angle_to(stiff.axes[:, 0], local[nearest])})
            drawn.append((eq, stiff, manip))
        summary[f"fig3_{label}_closing"] = rows
        panels.append((label, model, sweeps, drawn))
        grasps_sweeps[label] = sweeps
        grasps[label] = (model, {n: solve(s.chain, s.tensions[-1], model.gripper.gravity, q0=s.q[-1])
                                 for n, s in sweeps.items()})
    # one scale per kind over both panels, so that the ellipsoids compare
    k_stiff = scale_for([d[1] for *_, drawn in panels for d in drawn], 9.0)
    k_manip = scale_for([d[2] for *_, drawn in panels for d in drawn], 5.0)
    fig, axes = plt.subplots(1, 2, figsize=(11.5, 6.2), constrained_layout=True)
    for ax, (label, model, sweeps, drawn) in zip(axes, panels):
        view = closing_view(list(sweeps.values()))
        left = sweeps["left"]
        span = horizontal_span(view, [left.chain], [left.tip_positions], margin=20.0)  # the left finger's side
        draw_palm(ax, model.gripper.palm, view, span)
        for k, (eq, stiff, manip) in enumerate(drawn):
            shade = 0.3 + 0.7 * k / max(len(drawn) - 1, 1)
            draw_finger(ax, left.chain, eq.q, view, colors[label], shade,
                        label=f"{float(eq.tension):.3g} N", zorder=2 + k)
            first = k == 0
            draw_ellipsoid_shadow(ax, manip, view, k_manip, "tab:green", alpha=0.25,
                                  label=f"angular manipulability, {scale_text(k_manip, manip.units)}" if first else None)
            draw_ellipsoid_shadow(ax, stiff, view, k_stiff, "tab:red", alpha=0.35,
                                  label=f"angular stiffness, {scale_text(k_stiff, stiff.units)}" if first else None)
        label_axes(ax, view)
        ax.set_xlim(*span)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.11), ncol=2)
        ax.set_title(f"{label}: left finger closing to {left.tensions[-1]:.3g} N, {view.description}\n"
                     "ellipsoids at the fingertip, their shadows on the gripper plane", fontsize=9)
    figs = save(fig, out / "fig3cd_ellipsoids.png")

    # ------------------------------------------------------------ Fig. 3 e, f
    fig, ax = plt.subplots(1, 2, figsize=(10, 4.8), constrained_layout=True)
    limit = 0.0
    for i, (label, _) in enumerate(CONFIGURATIONS):
        model, eqs = grasps[label]
        contacts = phalanx_contacts(model) if label == "power" else fingertip_contacts(model)
        grasp = analyze_grasp(model, eqs, contacts, CONTACT_STIFFNESS)
        k, v = stiffness_ellipse(grasp.grasp_stiffness)
        block = closing_view(list(grasps_sweeps[label].values())).shadow(grasp.grasp_stiffness[3:, 3:]) / 1e3
        draw_ellipse(ax[i], block, colors[label], f"{label}, {len(contacts)} contacts")
        limit = max(limit, k.max() / 1e3)
        ax[i].set_title(f"{label}: grasp stiffness, gripper plane\nprincipal {k[0]:.0f}, {k[1]:.0f} N/m, "
                        f"ratio {k[1] / k[0]:.2f}")
        summary[f"fig3_{label}_grasp"] = {"contacts": len(contacts), "principal_N_per_m": k.tolist(),
                                          "isotropy_in_plane": float(k[1] / k[0]),
                                          "tension": float(eqs['left'].tension),
                                          "grasp_stiffness": grasp.grasp_stiffness.tolist(),
                                          "sigma_min_G": grasp.min_singular_value}
    for a in ax:
        a.set_xlim(-1.1 * limit, 1.1 * limit)
        a.set_ylim(-1.1 * limit, 1.1 * limit)
        a.set_aspect("equal")
        plane = closing_view(list(grasps_sweeps["power"].values()))
        a.set_xlabel(f"stiffness along {direction_label(plane.across)} (N/mm)")
        a.set_ylabel(f"stiffness along {direction_label(plane.up)} (N/mm)")
        a.grid(alpha=0.3)
        a.legend(fontsize=8, loc="upper right")
    figs += save(fig, out / "fig3ef_grasp_stiffness.png")

    # ------------------------------------------------------------ Fig. 4
    model = CompiledGripper.from_gripper(load_design("paper_power"))
    chain = model.chains[0]
    axis = chain.base[:3, 0]  # the finger's rest axis, palm frame
    rows, q, drawn = [], None, []
    for torque in TWIST_TORQUES:
        eq = solve(chain, TWIST_TENSION, model.gripper.gravity, tip_loads(chain, None, torque * axis), q0=q)
        eq.raise_if_failed()
        q = eq.q
        ell = fingertip_ellipsoids(eq, "paper", JOINT_METRIC)
        twist = float(np.degrees(np.arctan2(eq.tip_pose[:3, 2] @ np.cross(axis, chain.base[:3, 2]),
                                            eq.tip_pose[:3, 2] @ chain.base[:3, 2])))
        rows.append({"torque": float(torque), "tip_position_mm": (eq.tip_position * 1e3).tolist(),
                     "tip_twist_deg": twist, "stable": bool(eq.stable),
                     "manipulability_angular": ell.manipulability_angular.semi_axes.tolist(),
                     "stiffness_angular": ell.stiffness_angular.semi_axes.tolist()})
        drawn.append((eq, ell))
    view = closing_view(list(panels[0][2].values()))  # the gripper plane of the power closing
    k_stiff = scale_for([e.stiffness_angular for _, e in drawn], 9.0)
    k_manip = scale_for([e.manipulability_angular for _, e in drawn], 5.0)
    fig = plt.figure(figsize=(13.5, 6.5), constrained_layout=True)
    ax = fig.add_subplot(1, 2, 1, projection="3d", proj_type="ortho")
    for k in (0, len(drawn) - 1):  # the finger untwisted and at the largest torque, as solids
        eq, ell = drawn[k]
        draw_finger_3d(ax, chain, eq.q, view, "tab:blue", 0.35 if k == 0 else 1.0, alpha=0.3 if k == 0 else 0.6)
        draw_ellipsoid_3d(ax, ell.manipulability_angular, view, k_manip, "tab:green", 0.35)
        draw_ellipsoid_3d(ax, ell.stiffness_angular, view, k_stiff, "tab:red", 0.5)
    tips_m = np.stack([eq.tip_position for eq, _ in drawn])
    tips = view_coordinates(view, tips_m)
    ax.plot(tips[:, 0], tips[:, 1], tips[:, 2], "k.--", lw=1, label="fingertip, torque " +
            ", ".join(f"{t:g}" for t in TWIST_TORQUES) + " N*m")
    ax.legend(fontsize=7, loc="upper left")
    equal_3d(ax, view)
    ax.view_init(elev=20, azim=-55)
    ax.set_title(f"power finger at {TWIST_TENSION:g} N, twisting torque 0 to {TWIST_TORQUES[-1]:g} N*m about its rest "
                 "axis at the fingertip\n"
                 "(light: no torque, dark: the largest); ellipsoids at the fingertip:\ngreen angular manipulability "
                 f"({scale_text(k_manip, drawn[0][1].manipulability_angular.units)}),\nred angular stiffness "
                 f"({scale_text(k_stiff, drawn[0][1].stiffness_angular.units)})", fontsize=8)
    # the same seen down the finger: the twist turns the phalanges about the rest axis
    above = view.from_above()
    top = fig.add_subplot(1, 2, 2)
    fig.get_layout_engine().set(wspace=0.12)
    draw_palm(top, model.gripper.palm, above, horizontal_span(above, [chain], [tips_m]))
    for k, (eq, _) in enumerate(drawn):
        draw_finger(top, chain, eq.q, above, "tab:blue", 0.3 + 0.7 * k / (len(drawn) - 1),
                    label=f"{TWIST_TORQUES[k]:g} N*m", zorder=2 + k)
    t2 = above.project(tips_m) * 1e3
    top.plot(t2[:, 0], t2[:, 1], "k.--", lw=1, zorder=20, label="fingertip")
    top.set_aspect("equal")
    top.grid(alpha=0.3)
    top.set_xlabel(view.across_label)
    top.set_ylabel(f"along {direction_label(above.up)} (mm)")
    top.legend(fontsize=7, loc="lower right")
    top.set_title(f"seen from above ({direction_label(view.up)}): the fingertip turns by "
                  f"{rows[-1]['tip_twist_deg']:.1f} deg at {TWIST_TORQUES[-1]:g} N*m", fontsize=9)
    summary["fig4_twist"] = rows
    figs += save(fig, out / "fig4_twist.png")

    (out / "section3.json").write_text(json.dumps(summary, indent=1))
    report = _report(summary)
    if table_one:
        from .table1 import predict_table_one, table_one_markdown
        from .table1_band import plot_tornado

        table = predict_table_one(echo, **(table_one_options or {}))
        if any(row.get("band") for row in table["rows"]):
            written = plot_tornado(table, out / "table1_tornado.png")
            figs += written
            table["figures"] = [p.name for p in written]
        (out / "table1.json").write_text(json.dumps(table, indent=1))
        report = report.rstrip() + "\n\n" + table_one_markdown(table)
        summary["table1"] = table
    reports = write_report(out, report)
    echo(report)
    echo(f"wrote {', '.join(str(f) for f in figs)}, {out / 'section3.json'}, {', '.join(map(str, reports))}")
    return summary


def _report(s: dict) -> str:
    pw, pn = s["fig3_power_grasp"], s["fig3_pinch_grasp"]
    last_power, last_pinch = s["fig3_power_closing"][-1], s["fig3_pinch_closing"][-1]
    twist = s["fig4_twist"]
    smaller = pn["principal_N_per_m"][0] < pw["principal_N_per_m"][0] and pn["principal_N_per_m"][1] < pw["principal_N_per_m"][1]
    less_iso = pn["isotropy_in_plane"] < 0.95 * pw["isotropy_in_plane"]
    lines = [
        "# The paper's Section III, regenerated by softrigid", "",
        "Built-in designs `paper_power` and `paper_pinch` (moduli of eqs. 32-33; geometry, masses and routing are",
        "documented assumptions in the design files). The hand configurations are those where the closing",
        "fingertips meet; contact stiffness " f"{s['contact_stiffness_N_per_m']:g} N/m (assumed). Ellipsoids use the",
        "joint stiffness K, as the paper does (eqs. 27, 31); joint rates are measured as bending angles (the",
        f"`{JOINT_METRIC}` joint metric; the angular manipulability is the same in the `angle` one).", "",
        "## Fig. 3 c, d: angular manipulability and stiffness along the closing", "",
        "![ellipsoids](fig3cd_ellipsoids.png)", "",
        "| configuration | tension (N) | manipulability semi-axes (rad/rad) | stiffness semi-axes (N*m/rad) | stiffest axis |",
        "|---|---|---|---|---|",
    ]
    for label in ("power", "pinch"):
        for r in s[f"fig3_{label}_closing"]:
            lines.append(f"| {label} | {r['tension']:.3g} | {', '.join(f'{x:.3g}' for x in r['manipulability_angular'])} | "
                         f"{', '.join(f'{x:.3g}' for x in r['stiffness_angular'])} | "
                         f"local {r['stiffness_major_axis_nearest_local']} "
                         f"({r['stiffness_major_axis_to_nearest_deg']:.1f} deg off) |")
    lines += [
        "",
        "The paper: the principal axes are oriented differently in the two configurations, and in the pinch",
        "configuration the principal axis of the stiffness ellipsoid is approximately aligned with the local z axis.",
        f"Here: NOT reproduced. The stiffest rotation is about the fingertip's local {last_pinch['stiffness_major_axis_nearest_local']} "
        f"axis in the pinch configuration and about local {last_power['stiffness_major_axis_nearest_local']} in the power one",
        "(the lateral bending of the 15 mm wide joints, 3.5 times stiffer than the closing bending about z), and the",
        "angular manipulability is isotropic (about "
        f"{last_power['manipulability_angular'][0]:.3g} rad per rad, the square root of the number of constant-strain",
        "pieces): each piece frees all three rotations (kx, ky, kz), so the tip turns equally readily about any",
        "axis. The paper's ellipsoids depend on its",
        "joint sections and strain modes, which it does not give; with another section or `strain_modes` in the",
        "design files the same command shows their effect.",
        "",
        "## Fig. 3 e, f: grasp stiffness in the gripper plane", "",
        "![grasp stiffness](fig3ef_grasp_stiffness.png)", "",
        "| | power (8 contacts) | pinch (2 contacts) |", "|---|---|---|",
        f"| tension (N) | {pw['tension']:.3g} | {pn['tension']:.3g} |",
        f"| principal stiffnesses (N/m) | {pw['principal_N_per_m'][0]:.0f}, {pw['principal_N_per_m'][1]:.0f} | "
        f"{pn['principal_N_per_m'][0]:.0f}, {pn['principal_N_per_m'][1]:.0f} |",
        f"| min / max | {pw['isotropy_in_plane']:.2f} | {pn['isotropy_in_plane']:.2f} |", "",
        "The paper: the pinch ellipse is smaller and less isotropic.",
        f"Here: smaller, {'reproduced' if smaller else 'NOT reproduced'} "
        f"({pn['principal_N_per_m'][1] / pw['principal_N_per_m'][1]:.2f} and "
        f"{pn['principal_N_per_m'][0] / pw['principal_N_per_m'][0]:.2f} times the power grasp's principal stiffnesses); "
        + ("less isotropic, reproduced." if less_iso else
           f"less isotropic, NOT reproduced: the min/max ratios, {pn['isotropy_in_plane']:.3f} (pinch) and "
           f"{pw['isotropy_in_plane']:.3f} (power), differ by less than 5% in these configurations."),
        "",
        "## Fig. 4: a power finger under a twisting torque", "",
        "![twist](fig4_twist.png)", "",
        "| torque (N*m) | fingertip (mm) | fingertip twist (deg) | angular stiffness semi-axes (N*m/rad) | stable |",
        "|---|---|---|---|---|",
    ]
    for r in twist:
        lines.append(f"| {r['torque']:.2f} | {', '.join(f'{x:.1f}' for x in r['tip_position_mm'])} | {r['tip_twist_deg']:.1f} | "
                     f"{', '.join(f'{x:.3g}' for x in r['stiffness_angular'])} | {r['stable']} |")
    lines += ["", "The paper shows the finger twisting and bending out of its plane as the torque rises, its ellipsoids",
              "turning with it. Here the fingertip turns by "
              f"{twist[-1]['tip_twist_deg']:.1f} deg at 0.2 N*m and moves {abs(twist[-1]['tip_position_mm'][2]):.1f} mm out of the "
              "gripper plane.", ""]
    return "\n".join(lines)

"""The main job: the paper's gripper in its power and pinch configurations, closing.

Both built-in designs are swept from 0 to ``tension_max``; each sweep is cut where
the two fingertips meet (their axes closer than one phalanx height: the pads
touch), since past that the fingers would pass through each other. The printed
table and the figure show the paper's two behaviours: in the power configuration
the distal joints bend most and the fingertips curl down toward the palm; in the
pinch configuration the proximal joint bends most, the finger stays straight and
the fingertips meet high above the palm.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Callable

import numpy as np

from ..analysis.gripper import ClosingSweep, CompiledGripper, close_gripper, closing_sweep, fingertips_meet
from ..io.design import load_design

CONFIGURATIONS = (("power", "paper_power"), ("pinch", "paper_pinch"))


TRAVELS_MM = (30, 45, 60)


def _height_at_travel(sweep: ClosingSweep, travel: float, view) -> float | None:
    """Fingertip height above the palm (mm) when it has moved ``travel`` (m) toward the palm
    centre, both in ``view`` (a :class:`~softrigid.analysis.view.GripperView`)."""
    from ..analysis.view import fingertip_travel

    moved, height = fingertip_travel(view, sweep.chain.base[:3, 3], sweep.tip_positions)
    if moved.max() < travel:
        return None
    k = int(np.argmax(moved >= travel))
    if k == 0:
        return float(height[0] * 1e3)
    w = (travel - moved[k - 1]) / (moved[k] - moved[k - 1])
    return float(((1 - w) * height[k - 1] + w * height[k]) * 1e3)


def _tip_curl(sweep: ClosingSweep, step: int) -> float:
    """Angle (rad) between the fingertip's axis and the finger's rest axis."""
    from ..mechanics.kinematics import forward

    pose = forward(sweep.chain, sweep.q[step]).pose(sweep.chain.tip_frame)
    rest = forward(sweep.chain, sweep.chain.rest_q).pose(sweep.chain.tip_frame)
    return float(np.arccos(np.clip(pose[:3, 0] @ rest[:3, 0], -1.0, 1.0)))


def run_demo(out: Path, tension_max: float = 30.0, steps: int = 60, echo: Callable[[str], None] = print) -> dict:
    """Run the demo, write figures, data and a report into ``out``; return the summary."""
    from ..analysis.view import pad_gap
    from .plotting import Closing, closing_view, plot_closing_comparison
    from .report import write_report

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    tensions = np.linspace(0.0, tension_max, steps + 1)
    configurations, summary, unobstructed = [], {}, []
    for label, example in CONFIGURATIONS:
        model = CompiledGripper.from_gripper(load_design(example))
        gap = pad_gap(model.chains[0])
        sweeps = list(close_gripper(model, tensions, until=fingertips_meet(gap)).values())
        meet = bool(np.linalg.norm(sweeps[0].tip_positions[-1] - sweeps[1].tip_positions[-1]) <= gap)
        left = sweeps[0]
        view = closing_view(sweeps)
        free = closing_sweep(model.chains[0], tensions, np.asarray(model.gripper.gravity))
        unobstructed.append(free)
        height = view.height(left.tip_positions) * 1e3
        moduli = [m.joint.material.youngs_modulus / 1e6 for m in model.gripper.fingers[0].modules]
        summary[label] = {
            "design": example,
            "moduli_MPa": moduli,
            "fingertips_meet": meet,
            "tension_at_end": float(left.tensions[-1]),
            "tip_height_at_end_mm": float(height[-1]),
            "lowest_tip_height_mm": float(height.min()),
            "tip_curl_at_end_deg": float(np.degrees(_tip_curl(left, -1))),
            "all_converged": all(s.all_converged for s in sweeps),
            "height_at_travel_mm": {str(d): _height_at_travel(free, d * 1e-3, view) for d in TRAVELS_MM},
            "fingers": [{"name": s.chain.finger.name, "tension": s.tensions.tolist(),
                         "tip_position": s.tip_positions.tolist(), "q": s.q.tolist(),
                         "converged": s.converged.tolist()} for s in sweeps],
        }
        configurations.append(Closing(f"{label}: E = {', '.join(f'{e:g}' for e in moduli)} MPa", sweeps,
                                      model.gripper.palm))

    # ---------------------------------------------------------------- table
    echo("softrigid demo: the paper's two-finger gripper, one motor, rising tendon tension")
    echo("left finger fingertip (palm frame, mm); the sweep ends when the fingertips meet\n")
    for label, _ in CONFIGURATIONS:
        s = summary[label]
        f = s["fingers"][0]
        echo(f"{label} grasp (E = {', '.join(f'{e:g}' for e in s['moduli_MPa'])} MPa)")
        echo("  tension (N)    tip x     tip y (height)")
        rows = np.unique(np.linspace(0, len(f["tension"]) - 1, min(8, len(f["tension"]))).round().astype(int))
        for k in rows:
            x, y, _ = np.asarray(f["tip_position"][k]) * 1e3
            echo(f"  {f['tension'][k]:10.3f}  {x:8.2f}  {y:8.2f}")
    echo("")
    echo("                                 power      pinch")
    p, q = summary["power"], summary["pinch"]
    echo(f"  fingertips meet at (N)      {p['tension_at_end']:8.3f}   {q['tension_at_end']:8.3f}")
    echo(f"  fingertip height there (mm) {p['tip_height_at_end_mm']:8.2f}   {q['tip_height_at_end_mm']:8.2f}")
    echo(f"  fingertip curl there (deg)  {p['tip_curl_at_end_deg']:8.2f}   {q['tip_curl_at_end_deg']:8.2f}")
    for d in TRAVELS_MM:
        hp, hq = p["height_at_travel_mm"][str(d)], q["height_at_travel_mm"][str(d)]
        fmt = lambda h: f"{h:8.2f}" if h is not None else "     n/a"
        echo(f"  height after {d:3d} mm travel    {fmt(hp)}   {fmt(hq)}   (one finger closing alone)")
    pairs = [(p["height_at_travel_mm"][str(d)], q["height_at_travel_mm"][str(d)]) for d in TRAVELS_MM]
    lower = [hp < hq for hp, hq in pairs if hp is not None and hq is not None]
    verdict = (p["tip_height_at_end_mm"] < q["tip_height_at_end_mm"]) and (p["tip_curl_at_end_deg"] > q["tip_curl_at_end_deg"]) \
        and bool(lower) and all(lower)
    echo(f"\n  {'as in the paper' if verdict else 'NOT as in the paper'}: the power fingers curl, their fingertips "
         "pointing and moving toward the palm; the pinch fingers stay straight, their fingertips higher "
         "for the same closing travel")

    # ---------------------------------------------------------------- files
    figures = plot_closing_comparison(configurations, out / "closing.png", unobstructed)
    (out / "closing.json").write_text(json.dumps(summary, indent=1))
    report = [
        "# softrigid demo: power and pinch closing of the paper's gripper", "",
        "Built-in designs `paper_power` and `paper_pinch` (moduli of eqs. 32-33; geometry, masses and routing",
        "are documented assumptions in the design files). Tension swept from 0 to",
        f"{tension_max:g} N in {steps} steps, gravity along palm -y; each sweep stops when the fingertips meet.", "",
        "| | power | pinch |", "|---|---|---|",
        f"| moduli (MPa) | {p['moduli_MPa']} | {q['moduli_MPa']} |",
        f"| tension when the fingertips meet (N) | {p['tension_at_end']:.3f} | {q['tension_at_end']:.3f} |",
        f"| fingertip height there (mm) | {p['tip_height_at_end_mm']:.2f} | {q['tip_height_at_end_mm']:.2f} |",
        f"| fingertip curl there (deg) | {p['tip_curl_at_end_deg']:.2f} | {q['tip_curl_at_end_deg']:.2f} |", "",
        "![closing](closing.png)", "",
        "The paper (Sec. III, IV.B): in the power grasp the fingertips move toward the palm and the links envelop",
        "the object; in the pinch grasp the fingertips stay far from the palm.",
        f"Here: {'reproduced' if verdict else 'NOT reproduced'}.",
    ]
    reports = write_report(out, "\n".join(report) + "\n")
    echo(f"\nwrote {', '.join(str(f) for f in figures)}, {out / 'closing.json'}, {', '.join(map(str, reports))}")
    return summary

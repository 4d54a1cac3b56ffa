"""The paper's Table I, predicted: what the power and pinch grasps hold.

The paper measures (Table I) the largest payload of the power grasp on an 85 mm cylinder
(43.0 N) and the largest horizontal resistive forces of the power grasp (50 N) and of
the pinch grasp on a 25 mm cube (10.5 N), "with the maximum motor torque" (Section IV-C) of
its Dynamixel MX-28T. It does not give the pulley radius, the friction, the finger spacing,
the joint sections, the tendon's friction in its holes or the directions of the pulls; the
built-in scenes state what they assume (``paper_power_cylinder``, ``paper_pinch_cube``), and here:

* the drive: the full motor torque, 2.5 N*m (the MX-28T's stall torque at 12 V, its maker's
  figure), on a 10 mm pulley whose pull a two-output differential shares equally: 125 N per
  tendon (``[motor] control = "torque"``, applied here over the scenes' own 12 N / 10 N
  tension drive, which keeps the tests and tutorials fast), reached in the closing steps
  stated above (100 by default);
* the scenes (each file states why): power, the paper_power modules (E = 6.22, 3.02, 3.02 MPa)
  with the finger bases 111 mm apart (5 mm between the 85 mm cylinder and each phalanx at
  rest), the cylinder 100 mm long, 0.25 kg, on the palm, its axis along palm z; pinch, the
  paper_pinch modules (E = 1.75, 6.22, 6.22 MPa) with the bases 51 mm apart (5 mm to the
  25 mm cube), the cube 0.015 kg at the distal phalanges' mid-length; both: soft joints
  10 mm long of a 15 mm x 8 mm TPU section, phalanges 25 x 16 x 15 mm of 5 g, the tendon
  6 mm from the joints' axes with no friction in its holes, Coulomb friction 0.5 on the
  object, rigid contact;
* payload: a pull on the object away from the palm, along the fingers' rest direction
  (palm +y: the gripper holding the object under it);
* horizontal: a pull along the palm z axis, across the fingers' closing plane and along
  the cylinder's axis (where only friction holds); the in-plane horizontal pull (palm x,
  toward a finger) is reported beside it for the power grasp;
* the motor holds its torque (tension control) after closing; the object, held in place
  while the fingers close, is then released;
* the band: each assumption of :data:`softrigid.app.table1_band.RANGES` varied alone over
  its stated range, the others nominal.

Nothing is tuned to the measurements. The predictions at the scenes' own closing tension
(and at two and four times it, and at friction 0.3 and 0.8) are kept beside them.
"""

from __future__ import annotations

from typing import Callable, Optional, Sequence

from ..analysis.grasping import close_on, resist
from ..io.scene import load_scene
from . import table1_band as band

ROWS = tuple((r.key, r.scene, r.direction, r.measured, r.description) for r in band.ROWS)
EXTRA = tuple((r.key, r.scene, r.direction, r.measured, r.description) for r in band.EXTRA)
TENSION_FACTORS = (1.0, 2.0, 4.0)
FRICTIONS = (0.3, 0.8)
PULLEY_RADII = (0.005, 0.010, 0.020)
LIMIT_MARGIN = 0.98  # "what holds then": the prediction at this fraction of the first limit (or last) tension


def _predict(scene, direction, tension: float, friction: Optional[float] = None) -> dict:
    closing = close_on(scene, tension_max=tension, friction=friction)
    grasp = closing[1]
    if not grasp.converged:
        return {"tension": tension, "friction": friction if friction is not None else scene.contact.friction,
                "max_force": None, "failure": "closing failed", "message": grasp.steps[-1].message}
    held = resist(scene, direction, friction=friction, closing=closing)
    return {"tension": tension, "friction": friction if friction is not None else scene.contact.friction,
            **band.pull_record(held)}


def _first_limit(p: dict) -> Optional[float]:
    """The lowest tension (N) at which the nominal closing passed a limit point, a free
    finger's joints buckle, or the closing found no equilibrium beyond (its last one), below
    the full torque's tension; None if none."""
    c = p["closing"]
    found = [e["tension"] for e in c["events"]] + [t for t in c["free_finger_limit_tensions"] if t is not None]
    if not c["converged"] and c["reached"]["tension"] > 0:
        found.append(c["reached"]["tension"])
    found = [t for t in found if t < p["tension"]]
    return min(found) if found else None


def predict_table_one(echo: Callable[[str], None] = print, sensitivity: bool = True, band_values: bool = True,
                      steps: int = band.STEPS, workers: int = 1, rows: Optional[Sequence[str]] = None,
                      assumptions: Optional[Sequence[band.Assumption]] = None) -> dict:
    """Every row of Table I at the full motor torque (``steps`` closing steps), with
    (``band_values``) its band over the assumptions' ranges, and (``sensitivity``) the
    predictions at the scene's own tension, twice and four times it, and other frictions.

    ``rows`` (keys, default all, the in-plane pull included) and ``assumptions`` (default
    all) choose a subset; ``workers`` processes run the closings (1: in order). Where the
    nominal closing passes a limit point, a free finger's joints buckle or the closing stops
    (no equilibrium beyond its last) below the full torque's tension, the row is also
    predicted at :data:`LIMIT_MARGIN` of the lowest such tension (``at_limit``), in tension
    control. Returns a JSON-ready dict."""
    chosen = [band.ROW_BY_KEY[k] for k in (rows if rows is not None else band.ROW_BY_KEY)]
    measured = [r.key for r in chosen if r.measured is not None]
    kinds = tuple(band.Assumption) if assumptions is None else tuple(assumptions)
    jobs = band.nominal_variants([r.key for r in chosen])
    if band_values and measured:
        jobs += band.band_variants(measured, kinds)
    results = band.run_variants(jobs, steps, workers, echo)
    nominal = {r["row"]: r for r in results if r["assumption"] is None}
    variants = [r for r in results if r["assumption"] is not None]
    limits = {key: _first_limit(p) for key, p in nominal.items()}
    again = [band.Variant((key,), tension=LIMIT_MARGIN * t) for key, t in limits.items() if t is not None]
    at_limit = {r["row"]: r for r in band.run_variants(again, steps, workers, echo)} if again else {}
    out = {"assumptions": __doc__.split("\n\n", 1)[1].strip(), "rows": [], "steps": int(steps),
           "drive": {"control": "torque", "torque_max": band.TORQUE_MAX, "pulley_radius": band.PULLEY_RADIUS,
                     "outputs": nominal[chosen[0].key]["outputs"], "tension": nominal[chosen[0].key]["tension"]},
           "ranges": [{"assumption": r.assumption.value, "nominal": r.nominal, "values": list(r.values),
                       "unit_shown": r.unit, "scale_shown": r.shown, "why": r.why} for r in band.RANGES
                      if r.assumption in kinds]}
    for r in chosen:
        scene = load_scene(r.scene)
        row = {"key": r.key, "scene": r.scene, "description": r.description, "direction": list(r.direction),
               "measured": r.measured, "pulley_radius": band.PULLEY_RADIUS, "stall_torque": scene.motor.stall_torque,
               "predicted": nominal[r.key], "limit_tension": limits[r.key]}
        if r.key in at_limit:
            row["at_limit"] = at_limit[r.key]
        if band_values and r.measured is not None:
            row["band"] = band.summarize_band(r, nominal[r.key], variants)
            row["variants"] = [v for v in variants if v["row"] == r.key]
        if sensitivity and r.measured is not None:
            echo(f"Table I at the scene's tension: {r.description} ...")
            tension = float(scene.motor.tension_max)
            base = _predict(scene, r.direction, tension)
            row["at_scene_tension"] = base
            row["tension_sweep"] = [base] + [_predict(scene, r.direction, f * tension) for f in TENSION_FACTORS[1:]]
            row["friction_sweep"] = [_predict(scene, r.direction, tension, mu) for mu in FRICTIONS]
        out["rows"].append(row)
    return out


def _certified(p: dict) -> str:
    """Under displacement control: ``yes`` when the pull went past its largest force (or
    ended sliding at what friction holds), with where the largest force was; under force
    control: ``yes (bound B N)`` when the failure just above the prediction is certified by
    the friction-capacity bound, ``no`` when the solve merely stopped converging."""
    if p.get("control", "force") == "displacement":
        if p.get("peak_displacement") is None:
            return "-"
        where = f"at {1e3 * p['peak_displacement']:.3g} mm"
        if p.get("certified") and p.get("capacity") and p["max_force"] >= p["capacity"][0] * (1 - 1e-2):
            return f"yes, sliding ({where}; friction holds {p['capacity'][0]:.3g}-{p['capacity'][1]:.3g} N)"
        return f"yes ({where}, then the force falls)" if p.get("certified") else f"no ({where}; {p.get('message', '')})"
    if p.get("failed_at") is None:
        return "-"
    if p.get("certified"):
        return f"yes (friction holds at most {p['capacity'][1]:.3g} N)"
    return f"no (not held at {p['failed_at']:.3g} N)"


def _fmt(x) -> str:
    return "-" if x is None else f"{x:.3g}"


def _held(p: dict) -> str:
    """A prediction in words: the force, or that the closing or the pull failed and why."""
    if p["max_force"] is None:
        return f"failed ({p['failure']}: {p.get('message', '')})".replace("|", "/")
    return f"{p['max_force']:.3g}"


def _limits_text(row: dict) -> list[str]:
    """What the nominal closing met on its way to the full torque: limit points, the free
    fingers' limit tensions, and what holds just below the first."""
    p, c = row["predicted"], row["predicted"]["closing"]
    lines = []
    for e in c["events"]:
        lines.append(f"* {row['key']}: the closing passed a limit point at {e['tension']:.4g} N per tendon "
                     f"({e['torque']:.3g} N*m): the gripper jumped to the equilibrium at {e['target']:.4g} N, a "
                     f"fingertip moving {1e3 * e['tip_jump']:.3g} mm; {e['cause']}")
    free = [t for t in c["free_finger_limit_tensions"] if t is not None]
    if free:
        lines.append(f"* {row['key']}: a free finger's joints buckle (limit point of its closing without the object) "
                     f"at {min(free):.4g} N, below the full torque's {p['tension']:.4g} N")
    if not c["converged"]:
        lines.append(f"* {row['key']}: the closing found no equilibrium beyond {c['reached']['tension']:.4g} N "
                     f"({c['reached']['torque']:.3g} N*m): {c['message']}")
    if "at_limit" in row:
        q = row["at_limit"]
        held = f"the grasp holds {q['max_force']:.3g} N ({q['failure']})" if q["max_force"] is not None else \
            f"no prediction either: {_held(q)}"
        lines.append(f"* {row['key']}: what holds then: just below the first limit (or the last equilibrium), at "
                     f"{q['tension']:.4g} N per tendon ({q['torque']:.3g} N*m), {held}")
    return lines


def _full_torque_markdown(table: dict) -> list[str]:
    d = table["drive"]
    lines = ["## Table I: what the grasps hold at the full motor torque", "",
             f"Motor torque {d['torque_max']:g} N*m (the MX-28T's stall torque at 12 V) on a {1e3 * d['pulley_radius']:g} mm "
             f"pulley, its pull shared by the differential's {d['outputs']} outputs: {d['tension']:.4g} N per tendon, "
             f"reached in {table['steps']} closing steps (torque control). The band is the lowest and highest "
             "prediction over the nominal one and each assumption varied alone over its range (below).", "",
             "| test | measured (N) | predicted (N) | band (N) | ratio | band / measured | failure | certified | "
             "motor torque (N*m) | tension (N) |", "|---|---|---|---|---|---|---|---|---|---|"]
    for row in table["rows"]:
        p, b = row["predicted"], row.get("band")
        span = f"{_fmt(b['low'])} - {_fmt(b['high'])}" if b and b["low"] is not None else "-"
        ratios = f"{_fmt(b['ratio_low'])} - {_fmt(b['ratio_high'])}" if b and b["low"] is not None else "-"
        ratio = b["ratio"] if b else None
        lines.append(f"| {row['description']} | {_fmt(row['measured'])} | {_held(p)} | {span} | {_fmt(ratio)} | "
                     f"{ratios} | {p['failure']} | {_certified(p) if p['max_force'] is not None else '-'} | "
                     f"{p['torque']:.3g} | {p['tension']:.4g} |")
    limits = [t for row in table["rows"] for t in _limits_text(row)]
    lines += ["", "On the way to the full torque:", ""]
    lines += limits or ["* no limit point: every nominal closing reached the full torque's tension on one branch, "
                        "and no free finger's joints buckle below it (the free closing, without the object, has "
                        "no limit point up to it or to where the tendon holes across a joint meet)"]
    if any(row.get("band") for row in table["rows"]):
        lines += ["", "Which assumption moves each row most (each bar from the prediction at the nominal value to "
                      "that at one end of the range; a failed closing or pull is an x):", "",
                  "![Table I tornado](table1_tornado.png)", "",
                  "| test | assumption | value | tension (N) | motor torque (N*m) | predicted (N) | failure |",
                  "|---|---|---|---|---|---|---|"]
        for row in table["rows"]:
            for bar in (row.get("band") or {}).get("tornado", []):
                for v in bar["values"]:
                    lines.append(f"| {row['key']} | {bar['assumption']} | {v['text']} | {v['tension']:.4g} | "
                                 f"{v['torque']:.3g} | {_held_short(v)} | {v['failure']} |")
        failed = [(row["key"], v) for row in table["rows"] for v in row.get("variants", []) if v["max_force"] is None]
        if failed:
            lines += ["", "Variants without a prediction:", ""]
            lines += [f"* {key}, {v['label']}: {v['failure']}: {v.get('message', '')}" for key, v in failed]
    lines += ["", "The assumed ranges (what the paper does not give; each varied alone, the others nominal):", ""]
    lines += [f"* {r['assumption']}: nominal {r['nominal'] * r['scale_shown']:g}{' ' + r['unit_shown'] if r['unit_shown'] else ''}; "
              f"{r['why']}"
              for r in table["ranges"]]
    return lines


def _held_short(v: dict) -> str:
    return "failed" if v["max_force"] is None else f"{v['max_force']:.3g}"


def table_one_markdown(table: dict) -> str:
    """The report section: at the full motor torque, measured, predicted, band, ratio, the
    limit points met, the tornado chart and the assumptions; then the predictions at the
    scenes' own tension and their sensitivities (where computed)."""
    lines = _full_torque_markdown(table)
    scene_rows = [row for row in table["rows"] if "at_scene_tension" in row]
    if scene_rows:
        lines += _scene_tension_markdown(scene_rows)
    lines += ["", "Each prediction is a pull under displacement control, as on a testing machine: the object is "
                  "moved along the pull in steps and the force that holds it there is solved for, so that the path "
                  "goes through the largest force (where a rising force has no equilibrium beyond). A prediction is "
                  "*certified* when the pull went past that force (the force fell after it), or ended sliding with "
                  "every contact slipping at what friction holds at its normal forces (a linear program over the "
                  "Coulomb cones, where the contact normals do no work along the pull: across the closing plane). "
                  "softrigid's docs/resist.md tells how force control (raising the force itself, `resist --control "
                  "force`) stalled below these values on the payload and in-plane pulls.",
              "", "Assumptions (none tuned to the measurements):", "", table["assumptions"], ""]
    return "\n".join(lines)


def _scene_tension_markdown(rows: list) -> list[str]:
    """The predictions at the scenes' own closing tension (12 N power, 10 N pinch), twice and
    four times it, and at other frictions."""
    lines = ["", "### At the scenes' own closing tension", "",
             "The built-in scenes close at 12 N (power) and 10 N (pinch), a tenth of the full torque's tension; "
             "how the predictions move with the closing tension (the motor torque it needs is the tension times the "
             "differential's outputs times the pulley radius) and with friction:", "",
             "| test | measured (N) | predicted (N) | ratio | failure | certified | closing tension (N) | "
             "motor torque, 10 mm pulley (N*m) |", "|---|---|---|---|---|---|---|---|"]
    for row in rows:
        p = row["at_scene_tension"]
        ratio = (p["max_force"] / row["measured"]) if (row["measured"] and p["max_force"] is not None) else None
        torque = 2 * p["tension"] * band.PULLEY_RADIUS
        lines.append(f"| {row['description']} | {_fmt(row['measured'])} | {_fmt(p['max_force'])} | {_fmt(ratio)} | "
                     f"{p['failure']} | {_certified(p)} | {p['tension']:.3g} | {torque:.3g} |")
    lines += ["", "| test | tension (N) | motor torque at r = 5 / 10 / 20 mm, 2 outputs (N*m) | predicted (N) | failure "
                  "| certified |", "|---|---|---|---|---|---|"]
    for row in rows:
        for p in row.get("tension_sweep", []):
            torques = " / ".join(f"{2 * p['tension'] * r:.3g}" for r in PULLEY_RADII)
            lines.append(f"| {row['key']} | {p['tension']:.3g} | {torques} | {_fmt(p['max_force'])} | {p['failure']} | "
                         f"{_certified(p)} |")
    lines += ["", "| test | friction | predicted (N) | failure | certified |", "|---|---|---|---|---|"]
    for row in rows:
        for p in [row["at_scene_tension"]] + row.get("friction_sweep", []):
            lines.append(f"| {row['key']} | {p['friction']:.3g} | {_fmt(p['max_force'])} | {p['failure']} | "
                         f"{_certified(p)} |")
    rates = []
    for row in rows:
        caps = [(p["tension"], p["capacity"][1]) for p in row.get("tension_sweep", []) if p.get("capacity")]
        if row["measured"] and caps:
            per = [c / t for t, c in caps]
            need = sorted(row["measured"] / r for r in per)
            rates.append(f"{row['key']}: " + ", ".join(f"{c:.3g} N at {t:.3g} N" for t, c in caps) +
                         f" ({', '.join(f'{r:.3g}' for r in per)} N per N of tension; the measured "
                         f"{row['measured']:.3g} N at these rates needs {need[0]:.3g}-{need[-1]:.3g} N of tension)")
    if rates:
        lines += ["", "What friction can hold across the plane at the normal forces of the held state grows about "
                      "linearly with the closing tension:", ""] + [f"* {r}" for r in rates]
    return lines

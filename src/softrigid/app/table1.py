"""The paper's Table I, predicted: what the power and pinch grasps hold.

The paper measures (Table I) the largest payload of the power grasp on an 85 mm cylinder
(43.0 N) and the largest horizontal resistive forces of the power grasp (50 N) and of
the pinch grasp on a 25 mm cube (10.5 N). It does not give the tendon tension (the motor
torque) of the tests, the pulley radius, the friction, the finger spacing or the
directions of the pulls; the built-in scenes state what they assume
(``paper_power_cylinder``, ``paper_pinch_cube``), and here:

* payload: a pull on the object away from the palm, along the fingers' rest direction
  (palm +y: the gripper holding the object under it);
* horizontal: a pull along the palm z axis, across the fingers' closing plane and along
  the cylinder's axis (where only friction holds); the in-plane horizontal pull (palm x,
  toward a finger) is reported beside it for the power grasp;
* the motor holds its torque (tension control) after closing; the object, held in place
  while the fingers close, is then released.

Nothing is tuned to the measurements: each prediction is given at the scene's closing
tension and at two and four times it, with the motor torque that tension needs for
pulley radii of 5, 10 and 20 mm, and at friction 0.3 and 0.8 beside the scene's 0.5.
"""

from __future__ import annotations

from typing import Callable, Optional

from ..analysis.grasping import close_on, resist
from ..io.scene import load_scene

ROWS = (
    # key, scene, direction, measured (N), description
    ("power_payload", "paper_power_cylinder", (0.0, 1.0, 0.0), 43.0, "power grasp, payload (pull away from the palm)"),
    ("power_horizontal", "paper_power_cylinder", (0.0, 0.0, 1.0), 50.0,
     "power grasp, horizontal resistive force (along palm z)"),
    ("pinch_horizontal", "paper_pinch_cube", (0.0, 0.0, 1.0), 10.5,
     "pinch grasp, horizontal resistive force (along palm z)"),
)
EXTRA = (("power_in_plane", "paper_power_cylinder", (1.0, 0.0, 0.0), None,
          "power grasp, in-plane horizontal force (along palm x, toward a finger)"),)
TENSION_FACTORS = (1.0, 2.0, 4.0)
FRICTIONS = (0.3, 0.8)
PULLEY_RADII = (0.005, 0.010, 0.020)


def _predict(scene, direction, tension: float, friction: Optional[float] = None) -> dict:
    closing = close_on(scene, tension_max=tension, friction=friction)
    grasp = closing[1]
    if not grasp.converged:
        return {"tension": tension, "friction": friction if friction is not None else scene.contact.friction,
                "max_force": None, "failure": "closing failed", "message": grasp.steps[-1].message}
    held = resist(scene, direction, friction=friction, closing=closing)
    return {"tension": tension, "friction": friction if friction is not None else scene.contact.friction,
            "max_force": held.max_force, "failure": held.failure, "certified": held.certified,
            "control": held.control, "peak_displacement": held.peak_displacement, "failed_at": held.failed_at,
            "capacity": None if held.capacity is None else list(held.capacity), "message": held.message}


def predict_table_one(echo: Callable[[str], None] = print, sensitivity: bool = True) -> dict:
    """Every row of Table I: the prediction at the scene's tension, and (``sensitivity``)
    at other tensions and frictions. Returns a JSON-ready dict."""
    out = {"assumptions": __doc__.split("\n\n", 1)[1].strip(), "rows": []}
    for key, name, direction, measured, text in ROWS + EXTRA:
        scene = load_scene(name)
        tension = float(scene.motor.tension_max)
        echo(f"Table I: {text} ...")
        row = {"key": key, "scene": name, "description": text, "direction": list(direction), "measured": measured,
               "pulley_radius": scene.motor.pulley_radius, "stall_torque": scene.motor.stall_torque}
        nominal = _predict(scene, direction, tension)
        row["predicted"] = nominal
        if sensitivity and measured is not None:
            row["tension_sweep"] = [nominal] + [_predict(scene, direction, f * tension) for f in TENSION_FACTORS[1:]]
            row["friction_sweep"] = [_predict(scene, direction, tension, mu) for mu in FRICTIONS]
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


def table_one_markdown(table: dict) -> str:
    """The report section: measured, predicted, ratio, assumptions, sensitivities."""
    def fmt(x):
        return "-" if x is None else f"{x:.3g}"

    lines = ["## Table I: what the grasps hold", "",
             "| test | measured (N) | predicted (N) | ratio | failure | certified | closing tension (N) |",
             "|---|---|---|---|---|---|---|"]
    for row in table["rows"]:
        p = row["predicted"]
        ratio = (p["max_force"] / row["measured"]) if (row["measured"] and p["max_force"] is not None) else None
        lines.append(f"| {row['description']} | {fmt(row['measured'])} | {fmt(p['max_force'])} | {fmt(ratio)} | "
                     f"{p['failure']} | {_certified(p)} | {p['tension']:.3g} |")
    lines += ["", "How the predictions move with the closing tension (the motor torque it needs is the tension "
                  "times the pulley radius) and with friction:", "",
              "| test | tension (N) | torque at r = 5 / 10 / 20 mm (N*m) | predicted (N) | failure | certified |",
              "|---|---|---|---|---|---|"]
    for row in table["rows"]:
        for p in row.get("tension_sweep", []):
            torques = " / ".join(f"{p['tension'] * r:.3g}" for r in PULLEY_RADII)
            lines.append(f"| {row['key']} | {p['tension']:.3g} | {torques} | {fmt(p['max_force'])} | {p['failure']} | "
                         f"{_certified(p)} |")
    lines += ["", "| test | friction | predicted (N) | failure | certified |", "|---|---|---|---|---|"]
    for row in table["rows"]:
        for p in [row["predicted"]] + row.get("friction_sweep", []):
            lines.append(f"| {row['key']} | {p['friction']:.3g} | {fmt(p['max_force'])} | {p['failure']} | "
                         f"{_certified(p)} |")
    lines += ["", "Each prediction is a pull under displacement control, as on a testing machine: the object is "
                  "moved along the pull in steps and the force that holds it there is solved for, so that the path "
                  "goes through the largest force (where a rising force has no equilibrium beyond). A prediction is "
                  "*certified* when the pull went past that force (the force fell after it), or ended sliding with "
                  "every contact slipping at what friction holds at its normal forces (a linear program over the "
                  "Coulomb cones, where the contact normals do no work along the pull: across the closing plane). "
                  "softrigid's docs/resist.md tells how force control (raising the force itself, `resist --control "
                  "force`) stalled below these values on the payload and in-plane pulls."]
    rates = []
    for row in table["rows"]:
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
    lines += ["", "Assumptions (none tuned to the measurements):", "", table["assumptions"], "",
              "The stall torque of the paper's drive (Dynamixel MX-28T, about 2.5 N*m at 12 V) would allow "
              "125-500 N of tension for 20-5 mm pulleys; the tests' motor torque is not in the paper. The predicted "
              "forces grow with the closing tension, so the ratio to the measurement says which tension the "
              "experiment would have needed under these assumptions, not how good the model is. At the scenes' "
              "12 N (power) and 10 N (pinch) the tension mostly bends the soft joints: each finger presses on the "
              "object with about 1 N (power: 0.53 N at each end of a phalanx's line contact, the palm 4.1 N; pinch: "
              "0.32 N at each end), hence the small forces held.", ""]
    return "\n".join(lines)


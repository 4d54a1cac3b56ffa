"""Static equilibria of a softrigid MJCF in MuJoCo: the check that the export (its lumped
hinges, tendons and motor, :mod:`softrigid.export.mjcf`) closes as softrigid's lumped model.

Two independent routes: Newton on MuJoCo's force balance at rest
(:func:`mujoco_equilibrium`) and damped simulation to rest (:func:`mujoco_settle`).
Needs ``mujoco``. Used by ``tests/test_export.py``; see ``docs/export.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np
from numpy.typing import ArrayLike

from softrigid.errors import ConvergenceError, DesignError
from softrigid.export.mjcf import FINGERS_TEXT

__all__ = ["MujocoEquilibrium", "mujoco_equilibrium", "mujoco_settle"]


@dataclass(frozen=True, eq=False)
class MujocoEquilibrium:
    """A static equilibrium found in MuJoCo.

    Attributes:
        q: (nq,) hinge angles (rad), in MJCF order (fingers, then modules).
        finger_q: per finger name, its hinge angles (rad).
        tip_positions: per finger name, the ``<finger>_tip`` site position (m, world = palm).
        residual: ``max |qfrc_smooth|`` at ``q`` with zero velocity (N*m).
        iterations: Newton iterations, or ``mj_step`` steps for :func:`mujoco_settle`.
        converged: the stopping test was met.
    """

    q: np.ndarray
    finger_q: dict
    tip_positions: dict
    residual: float
    iterations: int
    converged: bool


def _finger_names(model) -> list[str]:
    import mujoco

    tid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TEXT, FINGERS_TEXT)
    if tid < 0:
        raise DesignError("model", f"has no custom text {FINGERS_TEXT!r}: it was not written by softrigid.export.mjcf")
    adr, size = model.text_adr[tid], model.text_size[tid]
    raw = bytes(model.text_data[adr: adr + size - 1]).decode()
    return raw.split("|")


def _set_controls(model, data, tension: ArrayLike, fingers: list[str]) -> None:
    import mujoco

    t = np.atleast_1d(np.asarray(tension, dtype=float))
    if np.any(t < 0) or not np.all(np.isfinite(t)):
        raise DesignError("tension", "a tendon can only pull: tensions must be finite and >= 0 N")
    diff = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, "differential")
    data.ctrl[:] = 0.0
    if diff >= 0:
        if t.size != 1:
            raise DesignError("tension", "a differential drives every tendon with one tension: give one value")
        data.ctrl[diff] = t.item()
        return
    if t.size == 1:
        t = np.full(len(fingers), t.item())
    if t.size != len(fingers):
        raise DesignError("tension", f"needs one value per finger ({len(fingers)}), got {t.size}")
    for name, value in zip(fingers, t):
        data.ctrl[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{name}_motor")] = value


def _result(model, data, q, iterations, converged, fingers) -> MujocoEquilibrium:
    import mujoco

    data.qpos[:] = q
    data.qvel[:] = 0.0
    mujoco.mj_forward(model, data)
    finger_q, tips = {}, {}
    for name in fingers:
        ids = []
        k = 0
        while (jid := mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{name}_hinge{k}")) >= 0:
            ids.append(model.jnt_qposadr[jid])
            k += 1
        finger_q[name] = np.array(q[ids])
        sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"{name}_tip")
        tips[name] = data.site_xpos[sid].copy()
    return MujocoEquilibrium(np.array(q), finger_q, tips, float(np.max(np.abs(data.qfrc_smooth))), int(iterations),
                             bool(converged))


def mujoco_equilibrium(model, tension: ArrayLike, q0: Optional[ArrayLike] = None, xtol: float = 1e-13,
                       max_iterations: int = 50, step: float = 1e-6, data=None) -> MujocoEquilibrium:
    """Static equilibrium of a softrigid MJCF in MuJoCo, by Newton on the force balance at rest.

    With zero velocity and no contacts, ``qfrc_smooth = qfrc_passive + qfrc_actuator -
    qfrc_bias`` (springs + motor - gravity) evaluated by ``mj_forward`` is the static
    residual; Newton solves ``qfrc_smooth(q) = 0`` with a central finite-difference
    Jacobian (``step`` rad), steps capped at 0.5 rad and a backtracking line search.

    Args:
        model: a ``mujoco.MjModel`` from :func:`export_mjcf` / :func:`mjcf_string`.
        tension: the motor tension (N): one value (differential), or one per finger.
        q0: start (rad), default the rest angles (``qpos_spring``).
        xtol: stop when the Newton step is below this (rad).
        max_iterations: Newton iterations before giving up (``converged=False``).
        step: finite-difference step (rad).
        data: a ``mujoco.MjData`` to work in (default a new one).
    """
    import mujoco

    fingers = _finger_names(model)
    d = mujoco.MjData(model) if data is None else data
    _set_controls(model, d, tension, fingers)
    q = np.array(model.qpos_spring if q0 is None else q0, dtype=float)

    def residual(x):
        d.qpos[:] = x
        d.qvel[:] = 0.0
        mujoco.mj_forward(model, d)
        return d.qfrc_smooth.copy()

    r = residual(q)
    n = model.nv
    converged = False
    it = 0
    for it in range(1, max_iterations + 1):
        jac = np.empty((n, n))
        for k in range(n):
            e = np.zeros(n)
            e[k] = step
            jac[:, k] = (residual(q + e) - residual(q - e)) / (2 * step)
        dq = -np.linalg.solve(jac, r)
        big = np.max(np.abs(dq))
        if big > 0.5:
            dq *= 0.5 / big
        alpha, norm = 1.0, np.linalg.norm(r)
        while True:
            r_new = residual(q + alpha * dq)
            if np.linalg.norm(r_new) <= (1 - 1e-4 * alpha) * norm or alpha * big < xtol or alpha < 1e-4:
                break
            alpha *= 0.5
        q, r = q + alpha * dq, r_new
        if alpha * big < xtol:
            converged = True
            break
    return _result(model, d, q, it, converged, fingers)


def mujoco_settle(model, tension: ArrayLike, q0: Optional[ArrayLike] = None, velocity_tolerance: float = 1e-10,
                  max_steps: int = 200_000, data=None, raise_if_failed: bool = False) -> MujocoEquilibrium:
    """Static equilibrium by simulation: ``mj_step`` from rest until ``max |qvel| < velocity_tolerance``.

    The joints' damping (``damping_time`` of :func:`mjcf_string`) takes the motion out;
    at rest the balance is the static one, so this agrees with :func:`mujoco_equilibrium`
    to about ``velocity_tolerance * damping_time`` rad.
    """
    import mujoco

    fingers = _finger_names(model)
    d = mujoco.MjData(model) if data is None else data
    mujoco.mj_resetData(model, d)
    _set_controls(model, d, tension, fingers)
    d.qpos[:] = model.qpos_spring if q0 is None else np.asarray(q0, dtype=float)
    d.qvel[:] = 0.0
    steps = 0
    settled = False
    while steps < max_steps:
        mujoco.mj_step(model, d)
        steps += 1
        if steps > 1 and np.max(np.abs(d.qvel)) < velocity_tolerance:
            settled = True
            break
    if raise_if_failed and not settled:
        raise ConvergenceError(f"MuJoCo did not settle in {max_steps} steps (max |qvel| "
                               f"{np.max(np.abs(d.qvel)):.3g} rad/s)")
    return _result(model, d, d.qpos.copy(), steps, settled, fingers)

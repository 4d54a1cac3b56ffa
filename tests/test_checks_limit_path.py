"""The continuation's path against position-controlled closings on both sides of limit points
(issue 22's checks), on a finger whose path has a closed form.

Two pins hanging along gravity (rates ``a`` and ``b``, links of mass ``m`` with their centre of
mass at ``c`` from their pin and length ``2c``), closed by one tendon at the constant arm ``r`` on
both (pulleys): the travel is ``s = r (theta1 + theta2)``. Writing ``w = m g c``, the potential is
``a theta1^2 / 2 + b theta2^2 / 2 - T s - w (3 cos theta1 + cos(theta1 + theta2))``. Under
position control ``theta1 + theta2 = s / r`` is fixed, the ``cos(theta1 + theta2)`` term is
constant along the constraint, and the equilibrium is the root of

    (a + b) theta1 + 3 w sin(theta1) = b s / r,        T = (b theta2 + w sin(s / r)) / r,

unique at every travel since ``a + b > 3 w`` (a stiff first pin): position control has no limit
point, and its path is the closed form's. Under tension control the path peaks at 7.3397 N
(the soft second pin swings its link over the top) and again at 19.1476 N (over the top once
more); a tension-controlled closing to 24 N in 1 N steps jumps past both. The checks: every
state of the tension-controlled closing (near and far branches of both limit points) is the
closed form's equilibrium at its travel; an independent position-controlled closing
(ContactSolver.step(travel=...), from the straight finger) through those travels finds the same
equilibria; the limit tensions are the closed form's peaks.
"""

import math

import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar

from softrigid.analysis.grasping import close_on, solver_for
from softrigid.model import Finger, Gripper, Module, RevoluteJoint, RigidLink, Tendon
from softrigid.model.scene import ContactSettings, Motor, Scene

A, B, R, M, C, G = 0.1, 0.01, 0.005, 0.05, 0.04, 9.81  # N*m/rad (two pins), m (pulley), kg, m, m/s^2
W = M * G * C
TOP, STEPS = 24.0, 24


def _scene(a: float = A, b: float = B, top: float = TOP, steps: int = STEPS) -> Scene:
    finger = Finger("pin", (Module(RevoluteJoint(a), RigidLink(2 * C, M)), Module(RevoluteJoint(b), RigidLink(2 * C, M))),
                    Tendon((R, R)), base_rpy=(0.0, 0.0, -math.pi / 2))  # hanging along palm -y, along gravity
    return Scene(Gripper((finger,), gravity=(0.0, -G, 0.0)), (), ContactSettings(0.5), Motor("tension", top, steps=steps))


def _theta1_roots(travel: float, a: float, b: float) -> list[float]:
    """Every root of ``(a + b) x + 3 w sin x = b s / r`` (one where ``a + b > 3 w``)."""
    f = lambda x: (a + b) * x + 3 * W * math.sin(x) - b * travel / R  # noqa: E731
    grid = np.linspace(-1.0, travel / R + 4.0, 4001)
    values = np.array([f(x) for x in grid])
    return [brentq(f, grid[i], grid[i + 1], xtol=1e-15, rtol=1e-15) for i in np.flatnonzero(values[:-1] * values[1:] < 0)]


def closed_form(travel: float, near: float, a: float = A, b: float = B) -> tuple[float, np.ndarray]:
    """``(T, (theta1, theta2))`` of the position-controlled equilibrium at ``travel`` (m) whose
    ``theta1`` is nearest ``near`` (rad)."""
    theta1 = min(_theta1_roots(travel, a, b), key=lambda x: abs(x - near))
    theta2 = travel / R - theta1
    return (b * theta2 + W * math.sin(travel / R)) / R, np.array([theta1, theta2])


def _peak(lo: float, hi: float, near: float, a: float = A, b: float = B) -> float:
    """The closed form's largest tension (N) for travels in ``[lo, hi]`` (m), on the branch of ``near``."""
    res = minimize_scalar(lambda s: -closed_form(s, near, a, b)[0], bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-13})
    return -res.fun


@pytest.fixture(scope="module")
def tension_closing():
    _, grasp = close_on(_scene())
    assert grasp.converged, grasp.steps[-1].message
    return grasp


@pytest.fixture(scope="module")
def position_closing(tension_closing):
    """An independent position-controlled closing from the straight finger through the tension
    closing's travels (each step's state) with steps of at most 0.5 mm between them."""
    travels = [float(np.sum(s.tendon_travel)) for s in tension_closing.steps]
    solver = solver_for(_scene())
    solver.hold(True)
    states, at = [], 0.0
    for s in travels:
        for t in np.linspace(at, s, int(np.ceil((s - at) / 5e-4)) + 1)[1:]:
            res = solver.step(travel=float(t))
            assert res.converged, (t, res.message)
        states.append(res)
        at = s
    return travels, states


def test_every_state_of_the_tension_closing_is_the_closed_forms_equilibrium(tension_closing):
    """Near and far branches alike: the tension is the closed form's at the state's travel to 1e-6
    of it, the joints to 1e-6 rad (the solver's tolerance on 0.01 N*m/rad springs)."""
    assert len(tension_closing.events) == 2
    for step in tension_closing.steps:
        travel = float(np.sum(step.tendon_travel))
        t, q = closed_form(travel, step.q[0][0])
        assert step.tension == pytest.approx(t, rel=1e-6)
        np.testing.assert_allclose(step.q[0], q, atol=1e-6)


def test_position_control_finds_the_same_equilibria_on_both_sides_of_each_limit_point(tension_closing,
                                                                                        position_closing):
    travels, states = position_closing
    events = tension_closing.events
    for index, (travel, a, b) in enumerate(zip(travels, tension_closing.steps, states)):
        assert b.tension == pytest.approx(a.tension, rel=1e-6), index
        np.testing.assert_allclose(b.q[0], a.q[0], atol=1e-6, err_msg=str(index))
    # the steps on either side of each jump: before (the last step on the near branch) and after
    for e in events:
        assert travels[e.step - 1] < e.travel_before < e.travel_after == pytest.approx(travels[e.step], abs=1e-12)
        assert states[e.step].tension == pytest.approx(e.target, rel=1e-6)


def test_the_limit_tensions_are_the_closed_forms_peaks(tension_closing):
    """Each event's limit tension is the closed form's largest tension between the travels of the
    steps around the jump, to 1e-7 (the vertex of a parabola through samples refined twice: its
    error is third order in the finest step); its travel is the peak's to 1 um."""
    steps = tension_closing.steps
    expected = []
    for e in tension_closing.events:
        lo, hi = (float(np.sum(steps[i].tendon_travel)) for i in (e.step - 1, e.step))
        near = steps[e.step - 1].q[0][0]
        res = minimize_scalar(lambda s, near=near: -closed_form(s, near)[0], bounds=(lo, hi), method="bounded",
                              options={"xatol": 1e-13})
        assert "joint 1" in e.cause  # the soft pin swings its link over the top
        assert e.tension == pytest.approx(-res.fun, rel=1e-7)
        assert e.travel_before == pytest.approx(res.x, abs=1e-6)
        expected.append(-res.fun)
    assert expected == pytest.approx([7.339744, 19.147631], abs=1e-6)  # the docstring's numbers


def test_a_fold_within_the_first_travel_step():
    """Pins of rates k and 2k (k = 0.01 N*m/rad), closed to 20 N in 1 N steps: the 10 N step lands
    0.5 mm short of the fold (10.0158 N, by the closed form); the next step has no equilibrium
    nearby, and the first travel step of the path (as long as the last step's travel, 3.4 mm)
    passes the fold at once: the steps around it are walked again (limits.REFINEMENTS) from
    the last equilibrium, as where the fold lies further along the path."""
    a, b = 0.01, 0.02
    _, grasp = close_on(_scene(a, b, 20.0, 20))
    assert grasp.converged, grasp.steps[-1].message
    e = grasp.events[0]
    lo = float(np.sum(grasp.steps[e.step - 1].tendon_travel))
    peak = _peak(lo, lo + 3e-3, grasp.steps[e.step - 1].q[0][0], a, b)
    assert peak == pytest.approx(10.015842, rel=1e-6)  # the closed form's
    assert e.tension == pytest.approx(peak, rel=1e-6)

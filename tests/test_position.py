"""The one position-control solve of free fingers (softrigid.mechanics.position): the motor
holds the sum of the tendon travels, the one tension is solved for.

Independent reference: the tension-held solve (statics.solve, Newton on q alone) at the
tension found must give the same shape, and its tendon travels must sum to the command.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from softrigid.analysis.gripper import CompiledGripper
from softrigid.errors import DesignError
from softrigid.io.design import load_design
from softrigid.mechanics import statics
from softrigid.mechanics.kinematics import forward
from softrigid.mechanics.position import rest_length, solve_at_tendon_length, solve_at_travel

STRICT = statics.SolverOptions(tolerance=1e-12)


def _travel(chain, q) -> float:
    return rest_length(chain) - float(statics.tendon_length(chain, forward(chain, q)))


@pytest.fixture(scope="module")
def power():
    return load_design("paper_power")


@pytest.mark.parametrize("friction", [0.0, 0.3])
def test_the_held_travel_is_the_tension_held_equilibrium_at_its_tension(power, friction):
    """Two fingers under one tension (a differential), one with a tip load so that they share
    the travel unequally; with the holes' friction (mu = 0.3) the tendon's forces are no longer
    -T dl/dq, and the column dr/dT is the backend's own."""
    g = replace(power, fingers=tuple(replace(f, tendon=replace(f.tendon, friction=friction)) for f in power.fingers))
    chains = CompiledGripper.from_gripper(g).chains
    loads = [[statics.Wrench(chains[0].tip_frame, force=np.array([0.2, -0.3, 0.1]))], []]
    held = solve_at_travel(chains, 0.012, g.gravity, loads)
    assert held.converged and not held.slack, held.message
    # the travel row's tolerance: 1e-9 of its scale, 1e-12 m per 0.1 m of tendon length
    assert held.travel == pytest.approx(0.012, abs=1e-11)
    shares = [_travel(c, e.q) for c, e in zip(chains, held.equilibria)]
    assert abs(shares[0] - shares[1]) > 1e-4  # the loaded finger's share differs
    assert sum(shares) == pytest.approx(0.012, abs=1e-11)
    for chain, eq, finger_loads in zip(chains, held.equilibria, loads):
        assert float(eq.tension) == held.tension and bool(eq.converged)
        alone = statics.solve(chain, held.tension, g.gravity, finger_loads, q0=eq.q, options=STRICT)
        assert bool(alone.converged)
        # both solved to a scaled residual of 1e-9 or better: the shapes agree to 1e-9 (m, rad)
        assert np.allclose(alone.q, eq.q, atol=1e-9)
        assert np.allclose(alone.tip_position, eq.tip_position, atol=1e-10)


def test_one_finger_at_a_tendon_length_and_the_slack_tendon(power):
    chain = CompiledGripper.from_gripper(power).chains[0]
    eq = solve_at_tendon_length(chain, rest_length(chain) - 0.005, power.gravity, tension0=5.0)
    assert bool(eq.converged)
    alone = statics.solve(chain, float(eq.tension), power.gravity, options=STRICT)
    assert np.allclose(alone.tip_position, eq.tip_position, atol=1e-10)
    assert _travel(chain, eq.q) == pytest.approx(0.005, abs=1e-11)
    # a tip load that closes the finger by itself further than 2 mm of travel: the tendon would
    # go slack (a negative tension), which is not an equilibrium of a tendon that only pulls
    load = [statics.Wrench(chain.tip_frame, force=np.array([0.3, -1.0, 0.4]))]
    held = solve_at_travel([chain], 0.002, power.gravity, [load])
    assert held.slack and not held.converged and held.tension < 0 and "slack" in held.message
    assert not bool(held.equilibria[0].converged)
    with pytest.raises(DesignError, match="travel"):
        solve_at_travel([chain], float("nan"))
    with pytest.raises(DesignError, match="one entry per finger"):
        solve_at_travel([chain], 0.001, loads=[[], []])

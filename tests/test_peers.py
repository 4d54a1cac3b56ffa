"""Side-by-side with peer codes installed from PyPI (skipped where they are not installed).

soromox (PCS in JAX) runs the same model: three constant-strain joints with torsion and
both bendings, rigid links, the tendon straight from hole to hole (computed from
soromox's own kinematics, see benchmarks/peers/NOTES.md), gravity on links and joints.
"""

import numpy as np
import pytest

from softrigid.mechanics import statics
from softrigid.mechanics.chain import Chain

from conftest import soft_finger


@pytest.mark.parametrize("tension", [0.5, 2.0, 4.0])
@pytest.mark.parametrize("gravity", [(0.0, 0.0, 0.0), (0.0, -9.81, 0.0)])
def test_same_finger_as_soromox(tension, gravity):
    pytest.importorskip("soromox")
    soromox_finger = pytest.importorskip("benchmarks.peers.soromox_finger")
    peer = soromox_finger.solve(tension, gravity=gravity, routing="holes")
    assert peer["converged"]
    ours = statics.solve(Chain.from_finger(soft_finger()), tension, gravity).raise_if_failed()
    # Both solve to ~1e-12 with the same 5-point Gauss rule for the joints' weight and the
    # same torsion series; what remains is round-off in two different formulations.
    assert np.allclose(ours.tip_position, peer["tip_position"], atol=1e-9)

"""The compiled kernel gives the numbers of the vectorised reference implementation."""

import numpy as np
import pytest

from softrigid.mechanics import statics
from softrigid.mechanics.chain import Chain
from softrigid.model import Finger, Material, Module, RevoluteJoint, RigidLink, Section, SoftJoint, Tendon

from conftest import ALL_MODES, random_q, soft_finger

pytest.importorskip("numba")


def mixed_chain():
    """A pin, a shearable joint of three pieces with no link, and a plain soft module."""
    tpu = Material.from_poisson("tpu", 3e6, 0.45, 1100.0)
    section = Section.rectangle(0.012, 0.005)
    modules = (
        Module(RevoluteJoint(0.04, 0.1), RigidLink(0.02, 0.004)),
        Module(SoftJoint(0.015, section, tpu, ("ky", "kz", "px", "py"), 3), None),
        Module(SoftJoint(0.01, section, tpu, ("kx", "kz"), 1), RigidLink(0.03, 0.006)),
    )
    return Chain.from_finger(Finger("mixed", modules, Tendon((0.005, 0.002, 0.006))))


CHAINS = {
    "all modes, 2 pieces": lambda: Chain.from_finger(soft_finger(modes=ALL_MODES, pieces=2, link_mass=0.05)),
    "paper": lambda: Chain.from_finger(soft_finger()),
    "mixed": mixed_chain,
}


@pytest.mark.parametrize("name", list(CHAINS))
def test_residual_and_tangent_match_the_reference(name):
    chain = CHAINS[name]()
    q = np.stack([random_q(chain, s, seed=i) for i, s in enumerate([0.0, 1e-7, 20.0, 40.0])])
    loads = [statics.Wrench(chain.tip_frame, force=[0.3, -0.2, 0.1], moment=[0.01, 0.02, -0.01]),
             statics.Wrench(chain.link_frames[1], force=[0.1, 0.4, 0.2], moment=[0.0, -0.01, 0.02],
                            point=[0.01, 0.003, 0.0], follower=True)]
    gravity = np.array([[0.0, -9.81, 0.0], [0.0, 0.0, 0.0], [3.0, -50.0, 1.0], [0.0, -9.81, 0.0]])
    tension = np.array([2.0, 0.5, 1.0, 0.0])
    values = np.array([chain.nominal_joint_values * s for s in (1.0, 0.5, 2.0, 1.3)])
    k = chain.stiffness_for(values)
    ref = statics.generalized_forces(chain, q, tension, gravity, loads, k, tangent=True)
    r, a = statics.residual_and_tangent(chain, q, tension, gravity, loads, values, backend="compiled")
    r_np, a_np = statics.residual_and_tangent(chain, q, tension, gravity, loads, values, backend="numpy")
    assert np.array_equal(r_np, ref.residual) and np.array_equal(a_np, ref.tangent)
    # the same formulas in another order of operations: agreement to rounding
    assert np.allclose(r, ref.residual, rtol=0, atol=1e-12 * np.abs(ref.residual).max())
    assert np.allclose(a, ref.tangent, rtol=0, atol=1e-12 * np.abs(ref.tangent).max())


def test_compiled_and_numpy_solves_agree_on_a_batch():
    chain = Chain.from_finger(soft_finger())
    moduli = np.random.default_rng(1).uniform(1.5e6, 7e6, size=(40, 3))
    tip_force = statics.Wrench(chain.tip_frame, force=np.random.default_rng(2).normal(scale=0.2, size=(40, 3)))
    args = dict(tension=1.5, gravity=(0.0, -9.81, 0.0), loads=[tip_force], joint_values=moduli)
    fast = statics.solve(chain, options=statics.SolverOptions(backend="compiled"), **args)
    ref = statics.solve(chain, options=statics.SolverOptions(backend="numpy"), **args)
    assert fast.converged.all() and ref.converged.all()
    assert np.allclose(fast.q, ref.q, rtol=0, atol=1e-9)
    assert np.array_equal(fast.stable, ref.stable)

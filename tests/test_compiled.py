"""The compiled kernel gives the numbers of the vectorised reference implementation."""

import numpy as np
import pytest

from softrigid.errors import DesignError
from softrigid.mechanics import statics, sweeps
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


def _polynomial_chain():
    from dataclasses import replace

    finger = soft_finger()
    modules = tuple(replace(m, joint=replace(m.joint, strain_model="polynomial", order=2, substeps=3))
                    for m in finger.modules)
    return Chain.from_finger(replace(finger, modules=modules))


@pytest.mark.parametrize("name", [*CHAINS, "polynomial"])
def test_compiled_forward_equals_the_reference(name):
    """compiled.forward (one q) gives kinematics.forward's state, to rounding."""
    from softrigid.mechanics import compiled, kinematics

    chain = _polynomial_chain() if name == "polynomial" else CHAINS[name]()
    for seed, scale in enumerate([0.0, 1e-7, 20.0, 40.0]):
        q = random_q(chain, scale, seed=seed)
        ref, fast = kinematics.forward(chain, q), compiled.forward(chain, q)
        assert np.array_equal(fast.q, ref.q) and np.array_equal(fast.q_elements, ref.q_elements)
        for field in ("twists", "element_bases", "element_tips", "columns"):
            want, got = getattr(ref, field), getattr(fast, field)
            assert got.shape == want.shape
            assert np.allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max()), field
    with pytest.raises(ValueError, match="finite"):
        compiled.forward(chain, np.full(chain.dof, np.nan))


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


# ------------------------------------------------------------------ design sweeps (the exploration's kernel)
def _design_chains():
    """Designs of one topology that differ in geometry, tendon offset, masses and moduli."""
    from dataclasses import replace

    rng = np.random.default_rng(3)
    chains = []
    for i in range(5):
        finger = soft_finger(moduli=tuple(rng.uniform(2e6, 7e6, size=3)), offset=rng.uniform(0.004, 0.008),
                             link_mass=rng.uniform(0.0, 0.01))
        modules = tuple(replace(m, link=replace(m.link, length=rng.uniform(0.02, 0.03))) for m in finger.modules)
        chains.append(Chain.from_finger(replace(finger, modules=modules)))
    return chains


def _one_by_one(chain, tensions, gravity, joint_values=None):
    """The reference: each step solved alone with the existing API (numpy backend), from
    the previous step's solution."""
    q, out = None, []
    rest = statics.forward(chain, chain.rest_q)
    for t in tensions:
        eq = statics.solve(chain, t, gravity, joint_values=joint_values, q0=q,
                           options=statics.SolverOptions(backend="numpy")).raise_if_failed()
        q = eq.q
        out.append((eq.q, eq.tip_pose, float(statics.tendon_length(chain, rest) - statics.tendon_length(chain, eq.state))))
    return out


def test_design_sweep_equals_solving_each_design_alone():
    chains = _design_chains()
    tensions = np.linspace(0.1, 2.0, 6)
    gravity = (0.0, -9.81, 0.0)
    sweep = sweeps.sweep_designs(sweeps.DesignStack.from_chains(chains), tensions, gravity)
    assert sweep.converged.all() and sweep.q.shape == (5, 6, chains[0].dof)
    for k, chain in enumerate(chains):
        for s, (q, pose, travel) in enumerate(_one_by_one(chain, tensions, gravity)):
            # both solve to the scaled tolerance 1e-10 (the bend the out-of-balance moment would
            # cause, rad), from different starts (the sweep predicts): a curvature error of about
            # 1e-10 / l_e = 1e-8 /m (l_e = 10 mm; seen: 3e-9), a tip error of 1e-10 rad x 0.1 m
            # lever x 3 joints = 3e-11 (seen: 4e-11, orientation entries in rad)
            assert np.allclose(sweep.q[k, s], q, rtol=0, atol=3e-8)
            assert np.allclose(sweep.tip_pose[k, s], pose, rtol=0, atol=3e-10)
            assert abs(sweep.tendon_travel[k, s] - travel) < 3e-12  # m: 1e-10 rad x 6 mm offset x 3 (seen 3e-13)
    assert np.all(sweep.tendon_travel[:, 1:] > sweep.tendon_travel[:, :-1])  # pulling more takes in more cable


def test_design_sweep_over_moduli_equals_the_stack_of_chains_and_does_not_depend_on_threads():
    chain = Chain.from_finger(soft_finger())
    values = np.random.default_rng(4).uniform(1.5e6, 7e6, size=(40, 3))
    tensions = np.linspace(0.0, 1.5, 4)
    fast = sweeps.sweep_designs(sweeps.DesignStack.from_joint_values(chain, values), tensions, threads=2)
    one = sweeps.sweep_designs(sweeps.DesignStack.from_joint_values(chain, values), tensions, threads=1)
    assert np.array_equal(fast.q, one.q) and np.array_equal(fast.iterations, one.iterations)
    for k in (0, 17, 39):  # a design with its moduli in the chain itself: the same numbers
        from dataclasses import replace

        finger = chain.finger
        modules = tuple(replace(m, joint=replace(m.joint, material=m.joint.material.with_youngs_modulus(v)))
                        for m, v in zip(finger.modules, values[k]))
        own = sweeps.sweep_designs(sweeps.DesignStack.from_chains([Chain.from_finger(replace(finger, modules=modules))]),
                                    tensions)
        # K from the modulus or K scaled by the modulus ratio: equal to rounding, the same starts and
        # both solved to the scaled tolerance 1e-10 (curvature ~1e-10 / 10 mm = 1e-8 /m)
        assert np.allclose(own.q[0], fast.q[k], rtol=0, atol=3e-8)
        ref = _one_by_one(chain, tensions, (0.0, 0.0, 0.0), values[k])
        assert np.allclose(fast.tip_position[k], [p[:3, 3] for _, p, _ in ref], rtol=0, atol=3e-10)  # as above


def test_design_sweep_bad_input_is_named():
    chain = Chain.from_finger(soft_finger())
    other = Chain.from_finger(soft_finger(modes=ALL_MODES))
    with pytest.raises(DesignError, match=r"chains\[1\]"):
        sweeps.DesignStack.from_chains([chain, other])
    stack = sweeps.DesignStack.from_joint_values(chain, np.full((3, 3), 3e6))
    with pytest.raises(DesignError, match="tensions"):
        sweeps.sweep_designs(stack, [1.0, -1.0])
    with pytest.raises(DesignError, match="tensions"):
        sweeps.sweep_designs(stack, np.ones((2, 4)))
    with pytest.raises(DesignError, match="joint_values"):
        sweeps.DesignStack.from_joint_values(chain, np.full(3, 3e6))


def test_a_failed_sweep_step_is_flagged_and_named():
    chain = Chain.from_finger(soft_finger())
    stack = sweeps.DesignStack.from_joint_values(chain, np.full((2, 3), 3e6))
    # one Newton iteration and one load step cannot take the finger from rest to 2 N within 1e-10
    options = statics.SolverOptions(max_iterations=1, max_load_steps=1)
    sweep = sweeps.sweep_designs(stack, [[0.0, 0.0], [0.0, 2.0]], options=options)
    assert sweep.converged.tolist() == [[True, True], [True, False]]
    assert "design 1, step 1" in sweep.message
    assert np.array_equal(sweep.q[0, 1], chain.rest_q)  # no tension, no gravity: the rest shape


def test_threaded_stability_eigenvalues_equal_the_reference():
    chain = Chain.from_finger(soft_finger())
    values = np.random.default_rng(5).uniform(1.5e6, 7e6, size=(300, 3))
    eq = statics.solve(chain, 2.0, (0.0, -9.81, 0.0), joint_values=values,
                       options=statics.SolverOptions(backend="compiled", threads=2))
    ref = statics._min_real_eigenvalue(eq.tangent_stiffness)
    # the same LAPACK routine on the same symmetric parts: equal to its rounding
    assert np.allclose(eq.min_stiffness_eigenvalue, ref, rtol=1e-12, atol=0)
    from softrigid.mechanics import compiled

    skew = eq.tangent_stiffness.copy()
    skew[0, 0, 1] += 1e-3 * np.abs(skew).max()
    assert compiled.min_symmetric_eigenvalues(skew) is None  # not symmetric: the general path


def test_design_sweep_of_polynomial_joints_equals_the_reference():
    """The strain reduction (Legendre coefficients -> element variables) in the sweep kernel."""
    from dataclasses import replace

    finger = soft_finger()
    modules = tuple(replace(m, joint=replace(m.joint, strain_model="polynomial", order=2, substeps=3))
                    for m in finger.modules)
    chain = Chain.from_finger(replace(finger, modules=modules))
    assert chain.reduction is not None
    tensions = np.linspace(0.2, 1.5, 4)
    sweep = sweeps.sweep_designs(sweeps.DesignStack.from_chains([chain]), tensions, (0.0, -9.81, 0.0))
    assert sweep.converged.all()
    for s, (q, pose, travel) in enumerate(_one_by_one(chain, tensions, (0.0, -9.81, 0.0))):
        assert np.allclose(sweep.tip_pose[0, s], pose, rtol=0, atol=3e-10)  # as in the sweep test above
        assert abs(sweep.tendon_travel[0, s] - travel) < 3e-12


@pytest.mark.parametrize("name", [*CHAINS, "polynomial"])
def test_compiled_tendon_length_equals_the_reference(name):
    from softrigid.mechanics import compiled, kinematics

    chain = _polynomial_chain() if name == "polynomial" else CHAINS[name]()
    for seed, scale in enumerate([0.0, 20.0, 40.0]):
        state = kinematics.forward(chain, random_q(chain, scale, seed=seed))
        assert abs(compiled.tendon_length(state) - float(statics.tendon_length(chain, state))) < 1e-15


@pytest.mark.parametrize("where", [0, 3, 5])
def test_the_scaled_norm_is_nan_wherever_the_residual_has_one(where):
    """The driver's convergence test, interpreted and compiled: a NaN in any entry of the
    residual (not only the last) makes the norm NaN, so no step is accepted on it (before,
    a NaN followed by finite entries was lost: max(NaN, 1.0) came out as 1.0)."""
    from softrigid.mechanics import compiled, driver

    r = np.array([0.5, -2.0, 1.0, 0.25, 3.0, -1.5])
    scale = np.full(6, 2.0)
    for norm in (driver.scaled_norm, compiled.scaled_norm):
        assert norm(r, scale) == 6.0  # max |r_i scale_i|
        bad = r.copy()
        bad[where] = np.nan
        assert np.isnan(norm(bad, scale))

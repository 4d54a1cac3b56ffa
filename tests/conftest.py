"""Shared builders of small test fingers."""

import numpy as np
import pytest

from softrigid.mechanics.chain import Chain
from softrigid.model import Finger, Material, Module, RigidLink, Section, SoftJoint, Tendon

TPU = Material.from_poisson("tpu", 6.22e6, 0.45, 1200.0)
SECTION = Section.rectangle(0.015, 0.004)
ALL_MODES = ("kx", "ky", "kz", "px", "py", "pz")


def soft_finger(moduli=(6.22e6, 3.02e6, 3.02e6), modes=("kx", "ky", "kz"), pieces=1, link_mass=0.005,
                offset=0.006, base_position=(0.0, 0.0, 0.0), base_rpy=(0.0, 0.0, 0.0), links=True):
    modules = tuple(
        Module(SoftJoint(0.010, SECTION, TPU.with_youngs_modulus(e), modes, pieces),
               RigidLink(0.025, link_mass) if links else None)
        for e in moduli
    )
    return Finger("test", modules, Tendon((offset,)), base_position, base_rpy)


def rod(length=0.1, pieces=1, modes=("kz",), density=0.0, youngs_modulus=6.22e6, section=SECTION):
    """A single soft joint with no link: a clamped rod along the palm x axis."""
    material = Material.from_poisson("m", youngs_modulus, 0.45, density)
    joint = SoftJoint(length, section, material, modes, pieces)
    return Chain.from_finger(Finger("rod", (Module(joint, None),), Tendon((0.0001,))))


@pytest.fixture
def paper_chain():
    return Chain.from_finger(soft_finger())


@pytest.fixture
def full_chain():
    """Every strain mode free, two pieces per joint: exercises all code paths."""
    return Chain.from_finger(soft_finger(modes=ALL_MODES, pieces=2))


def random_q(chain, scale, seed):
    rng = np.random.default_rng(seed)
    return chain.rest_q + scale * rng.normal(size=chain.dof)

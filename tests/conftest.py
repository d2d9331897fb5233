"""Shared fixtures: one Biped and one paper push sweep per test session, and a seeded random generator per test."""

from __future__ import annotations

import numpy as np
import pytest

from planar_biped.model import Biped


@pytest.fixture(scope="session")
def biped() -> Biped:
    """The project's robot, built once (the models are read-only for the tests that share it)."""
    return Biped()


@pytest.fixture
def rng() -> np.random.Generator:
    """A fresh generator with a fixed seed, so every test draws the same numbers every run."""
    return np.random.default_rng(20240611)


@pytest.fixture(scope="session")
def paper_sweep() -> dict:
    """``push_sweep()``'s result on the defaults (the README's table), computed once for the tests that check it."""
    from planar_biped.experiments import push_sweep

    return push_sweep(workers=2)

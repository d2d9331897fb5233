"""Shared fixtures: one Biped per test session, and a seeded random generator per test."""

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

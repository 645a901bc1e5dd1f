"""Shared fixtures: shipped and example-robot-data arms, seeded RNG, hypothesis profiles."""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import settings

from pathtrack.robot import load_robot

settings.register_profile("ci", max_examples=20, deadline=None, derandomize=True)
settings.register_profile("dev", max_examples=50, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture(scope="session")
def planar2():
    return load_robot("planar2")


@pytest.fixture(scope="session")
def planar3():
    return load_robot("planar3")


@pytest.fixture(scope="session")
def ur5():
    return load_robot("ur5")


@pytest.fixture(scope="session")
def panda():
    return load_robot("panda")


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def paper_coarse():
    """The paper's experiment planned on a 300-segment grid: ``(dynamics, plan)``."""
    from tests._experiments import planned

    return planned("paper", 300)[1:]

"""Shared pytest settings and fixtures. Under CI (CI=true) hypothesis runs derandomized, so that a property test
explores the same examples on every CI run and a landing is never decided by a new random draw; locally it keeps
exploring. Fixtures: ``irb``, the shipped IRB 6620; ``sine``, the default joint sinusoid on it (10 s); ``rng``, a
generator seeded from the test's name (zlib.crc32, stable across processes and test orders)."""

import os
import zlib

import numpy as np

import pytest
from hypothesis import settings

import soarobot as so
from soarobot.simulation.scenario import make_trajectory

settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")


@pytest.fixture(scope="module")
def irb():
    return so.load_irb6620()


@pytest.fixture(scope="module")
def sine(irb):
    return make_trajectory("joint-sine", irb, 10.0)


@pytest.fixture
def rng(request):
    return np.random.default_rng(zlib.crc32(request.node.name.encode()))

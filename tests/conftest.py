import numpy as np
import pytest

from ppps_bench.kinematics.mechanism import Mechanism


@pytest.fixture
def mech() -> Mechanism:
    return Mechanism.paper()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)

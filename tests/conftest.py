import numpy as np
import pytest

from ppps_bench.mechanism import Mechanism
from ppps_bench.structural_errors import N_ERRORS


def random_error_vector(rng: np.random.Generator, scale: float = 1.0) -> np.ndarray:
    """Realistic structural errors: ~0.1 mm lengths/positions, ~1e-4 direction errors."""
    e = rng.normal(0.0, 0.1 * scale, N_ERRORS)
    e[24:60] *= 1e-3
    return e


@pytest.fixture
def mech() -> Mechanism:
    return Mechanism.paper()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)

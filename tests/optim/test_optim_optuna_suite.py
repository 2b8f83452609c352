"""Optuna's own sampler contract (``optuna.testing.pytest_samplers``) for WOASampler and PSOSampler.

Each case runs at population 4 (generations close while trials are still running: the suite
asks many trials without telling them) and at the default population (the paper's 50).
"""

from __future__ import annotations

import warnings

import pytest
from optuna.testing.pytest_samplers import (
    BasicSamplerTestCase,
    RelativeSamplerTestCase,
    SingleOnlySamplerTestCase,
)

from ppps_bench.optim import DEFAULTS, PSOSampler, WOASampler


@pytest.fixture(autouse=True)
def _quiet_fallback_warnings():
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r"(WOA|PSO)Sampler: ")
        yield


@pytest.mark.parametrize("sampler_cls", [WOASampler, PSOSampler])
@pytest.mark.parametrize("population_size", [4, DEFAULTS["population_size"]])
class TestOptunaSamplerContract(
    BasicSamplerTestCase, RelativeSamplerTestCase, SingleOnlySamplerTestCase
):
    @pytest.fixture
    def sampler(self, sampler_cls, population_size):
        return lambda: sampler_cls(population_size=population_size, seed=0)

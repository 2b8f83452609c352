"""Population optimizers (WOA, PSO) with ask/tell and the Optuna samplers that wrap them."""

from ppps_bench.optim.base import DEFAULTS, OptimizeResult, OptimizerState, PopulationOptimizer
from ppps_bench.optim.pso import CONSTRICTION, PSO, PSO_PRESETS
from ppps_bench.optim.samplers import (
    CANCELLED_ATTR,
    FALLBACK_REASONS,
    PopulationSampler,
    PSOSampler,
    WOASampler,
)
from ppps_bench.optim.woa import WOA

__all__ = [
    "CANCELLED_ATTR",
    "CONSTRICTION",
    "DEFAULTS",
    "FALLBACK_REASONS",
    "PSO",
    "PSO_PRESETS",
    "WOA",
    "OptimizeResult",
    "OptimizerState",
    "PSOSampler",
    "PopulationOptimizer",
    "PopulationSampler",
    "WOASampler",
]

"""Population optimizers (WOA, PSO) with ask/tell and the Optuna samplers that wrap them."""

from ppps_bench.optim.base import OptimizeResult, OptimizerState, PopulationOptimizer
from ppps_bench.optim.pso import PSO, PSO_PRESETS
from ppps_bench.optim.samplers import PopulationSampler, PSOSampler, WOASampler
from ppps_bench.optim.woa import WOA

__all__ = [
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

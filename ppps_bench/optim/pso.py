"""Global-best particle swarm optimization (Kennedy & Eberhart 1995; Shi & Eberhart 1998).

Iteration ``t`` of ``T = max_iter``, with personal bests ``p_i`` and the global best ``g``:

    w(t) = w + (w_end - w) t / T            (constant when w_end is None)
    v <- w(t) v + c1 r1 (p - x) + c2 r2 (g - x),   r1, r2 ~ U(0, 1) per particle and dimension
    v <- clip(v, -v_max, v_max),  v_max = velocity_clamp (upper - lower)
    x <- x + v, then the bound handling.

The defaults are Clerc & Kennedy's (2002) constriction coefficients in inertia form:
``chi = 0.7298`` as ``w`` and ``c1 = c2 = chi * 2.05 = 1.49618``. ``PSO_PRESETS["linear"]`` is
the linearly decreasing inertia 0.9 -> 0.4 with ``c1 = c2 = 2``. Velocities start at zero.

Bound handling: ``"clip"`` clips x and keeps v; ``"clip_zero"`` clips x and zeroes the violating
velocity components; ``"reflect"`` mirrors x at the violated bound and reverses those components.
"""

from __future__ import annotations

from numbers import Real
from typing import Any, ClassVar

import numpy as np

from ppps_bench.checks import NON_NEGATIVE, Interval, check_params, one_of
from ppps_bench.optim.base import DEFAULTS, OptimizerState, PopulationOptimizer

BOUND_HANDLINGS = ("clip", "clip_zero", "reflect")
#: the coefficient sets; ``"constriction"`` is the one home of the defaults of :class:`PSO`,
#: :class:`~ppps_bench.optim.PSOSampler` and the benchmarks
PSO_PRESETS: dict[str, dict[str, Any]] = {
    "constriction": {"w": 0.7298, "w_end": None, "c1": 1.49618, "c2": 1.49618},
    "linear": {"w": 0.9, "w_end": 0.4, "c1": 2.0, "c2": 2.0},
}
CONSTRICTION = PSO_PRESETS["constriction"]
#: defaults of a step: the velocity limit (fraction of the box width) and the wall rule
PSO_STEP: dict[str, Any] = {"velocity_clamp": 0.2, "bound_handling": "clip_zero"}


def pso_velocity(
    x: np.ndarray,
    v: np.ndarray,
    pbest: np.ndarray,
    gbest: np.ndarray,
    w: float,
    c1: float,
    c2: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """Inertia-weight velocity update of all particles (unclamped)."""
    r1 = rng.random(x.shape)
    r2 = rng.random(x.shape)
    return w * v + c1 * r1 * (pbest - x) + c2 * r2 * (gbest - x)


def apply_bounds(
    x: np.ndarray, v: np.ndarray, lower: np.ndarray, upper: np.ndarray, mode: str
) -> tuple[np.ndarray, np.ndarray]:
    """Bring ``x`` back into the box; returns ``(x, v)`` per ``mode`` (see module doc)."""
    low, high = x < lower, x > upper
    out = low | high
    if mode == "reflect":
        x = np.where(low, 2.0 * lower - x, np.where(high, 2.0 * upper - x, x))
        v = np.where(out, -v, v)
    elif mode == "clip_zero":
        v = np.where(out, 0.0, v)
    return np.clip(x, lower, upper), v


class PSO(PopulationOptimizer):
    """Global-best PSO with ask/tell.

    Args:
        population_size, max_iter, tol, stall_iter, stall_tol, nan_policy, seed: see
            :class:`~ppps_bench.optim.base.PopulationOptimizer`.
        w: inertia weight (at t = 0 when ``w_end`` is set), >= 0.
        w_end: final inertia weight of the linear schedule, or None for constant ``w``.
        c1, c2: cognitive and social coefficients, >= 0.
        velocity_clamp: ``v_max`` as a fraction of the box width in (0, 1], or None.
        bound_handling: ``"clip"``, ``"clip_zero"`` (default) or ``"reflect"``.
    """

    algorithm = "pso"
    _parameter_constraints: ClassVar[dict[str, list[Any]]] = {
        **PopulationOptimizer._parameter_constraints,
        "w": [NON_NEGATIVE],
        "w_end": [NON_NEGATIVE, None],
        "c1": [NON_NEGATIVE],
        "c2": [NON_NEGATIVE],
        "velocity_clamp": [Interval(Real, 0, 1, closed="right"), None],
        "bound_handling": [one_of(*BOUND_HANDLINGS)],
    }

    def __init__(
        self,
        population_size: int = DEFAULTS["population_size"],
        max_iter: int = DEFAULTS["max_iter"],
        *,
        w: float = CONSTRICTION["w"],
        w_end: float | None = CONSTRICTION["w_end"],
        c1: float = CONSTRICTION["c1"],
        c2: float = CONSTRICTION["c2"],
        velocity_clamp: float | None = PSO_STEP["velocity_clamp"],
        bound_handling: str = PSO_STEP["bound_handling"],
        tol: float | None = None,
        stall_iter: int | None = None,
        stall_tol: float = 0.0,
        nan_policy: str = "raise",
        seed: int | np.random.Generator | None = None,
    ) -> None:
        self.w = w
        self.w_end = w_end
        self.c1 = c1
        self.c2 = c2
        self.velocity_clamp = velocity_clamp
        self.bound_handling = bound_handling
        super().__init__(
            population_size,
            max_iter,
            tol=tol,
            stall_iter=stall_iter,
            stall_tol=stall_tol,
            nan_policy=nan_policy,
            seed=seed,
        )

    @classmethod
    def from_preset(cls, preset: str, **kwargs: Any) -> PSO:
        """``PSO(**PSO_PRESETS[preset], **kwargs)``; keyword arguments override the preset."""
        allowed = {"preset": [one_of(*PSO_PRESETS)]}
        check_params(f"{cls.__name__}.from_preset", allowed, {"preset": preset})
        return cls(**{**PSO_PRESETS[preset], **kwargs})

    def _init_extra(self, state: OptimizerState) -> dict[str, np.ndarray]:
        return {
            "velocity": np.zeros_like(state.positions),
            "pbest_x": state.positions.copy(),
            "pbest_f": np.full(state.positions.shape[0], np.inf),
        }

    def _observe(self, state: OptimizerState, fitness: np.ndarray) -> None:
        e = state.extra
        better = fitness < e["pbest_f"]
        e["pbest_f"] = np.where(better, fitness, e["pbest_f"])
        e["pbest_x"] = np.where(better[:, None], state.positions, e["pbest_x"])

    def _observe_late(self, state: OptimizerState, index: int, x: np.ndarray, f: float) -> None:
        e = state.extra
        if f < e["pbest_f"][index]:
            e["pbest_f"][index] = f
            e["pbest_x"][index] = x

    def _move(self, state: OptimizerState, t: float, rng: np.random.Generator) -> np.ndarray:
        assert state.best_x is not None
        e = state.extra
        frac = min(t / self.max_iter, 1.0)
        w = self.w if self.w_end is None else self.w + (self.w_end - self.w) * frac
        v = pso_velocity(
            state.positions, e["velocity"], e["pbest_x"], state.best_x, w, self.c1, self.c2, rng
        )
        if self.velocity_clamp is not None:
            v_max = self.velocity_clamp * (state.upper - state.lower)
            v = np.clip(v, -v_max, v_max)
        x, e["velocity"] = apply_bounds(
            state.positions + v, v, state.lower, state.upper, self.bound_handling
        )
        return x

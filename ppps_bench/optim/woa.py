"""Whale Optimization Algorithm (Mirjalili & Lewis 2016, Adv. Eng. Softw. 95:51-67).

The rule follows the authors' reference MATLAB code. Iteration ``t`` of ``T = max_iter``:

- ``a = 2 - 2 t / T`` (2 -> 0) and ``a2 = -1 - t / T`` (-1 -> -2);
- per whale: ``A = 2 a r1 - a`` (Eq. 2.3), ``C = 2 r2`` (Eq. 2.4), ``l = (a2 - 1) r + 1``,
  ``p ~ U(0, 1)``, all scalars;
- ``p < 0.5`` and ``|A| < 1``: encircle, ``X <- X* - A |C X* - X|`` (Eqs. 2.1-2.2);
- ``p < 0.5`` and ``|A| >= 1``: explore, ``X <- X_rand - A |C X_rand - X|`` (Eqs. 2.7-2.8);
- ``p >= 0.5``: spiral, ``X <- |X* - X| e^{b l} cos(2 pi l) + X*`` (Eq. 2.5, b = 1);
- clip to the box; the leader ``X*`` is the best point evaluated so far.

``variant="reference"`` draws the random whale per dimension, as the MATLAB code does (it draws
``rand_leader_index`` inside the dimension loop); ``"whole_vector"`` uses one random whale per
whale, as the paper's Eq. 2.8 reads. Vectorization uses the population at the start of the
iteration for ``X_rand``; the MATLAB loop updates whales in place, so a whale drawn after its own
update would already have moved there.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from ppps_bench.checks import POSITIVE, one_of
from ppps_bench.optim.base import DEFAULTS, OptimizerState, PopulationOptimizer

WOA_VARIANTS = ("reference", "whole_vector")
#: defaults of the move: the spiral's shape constant ``b`` and the exploration variant
WOA_MOVE: dict[str, Any] = {"b": 1.0, "variant": "reference"}


def woa_move(
    positions: np.ndarray,
    leader: np.ndarray,
    frac: float,
    rng: np.random.Generator,
    *,
    b: float = WOA_MOVE["b"],
    variant: str = WOA_MOVE["variant"],
) -> np.ndarray:
    """One WOA move of all whales; ``frac = t / max_iter`` in [0, 1] sets ``a`` and ``a2``.

    Returns unclipped positions, shape ``positions.shape``.
    """
    n, d = positions.shape
    a = 2.0 - 2.0 * frac
    a2 = -1.0 - frac
    A = 2.0 * a * rng.random(n) - a
    C = 2.0 * rng.random(n)
    l = (a2 - 1.0) * rng.random(n) + 1.0
    p = rng.random(n)
    if variant == "reference":
        x_rand = positions[rng.integers(n, size=(n, d)), np.arange(d)]
    else:
        x_rand = positions[rng.integers(n, size=n)]
    A_, C_ = A[:, None], C[:, None]
    explore = x_rand - A_ * np.abs(C_ * x_rand - positions)
    encircle = leader - A_ * np.abs(C_ * leader - positions)
    spiral = (
        np.abs(leader - positions) * (np.exp(b * l) * np.cos(2.0 * np.pi * l))[:, None] + leader
    )
    shrink = np.where((np.abs(A) >= 1.0)[:, None], explore, encircle)
    return np.where((p < 0.5)[:, None], shrink, spiral)


class WOA(PopulationOptimizer):
    """Whale Optimization Algorithm with ask/tell.

    Args:
        population_size, max_iter, tol, stall_iter, stall_tol, nan_policy, seed: see
            :class:`~ppps_bench.optim.base.PopulationOptimizer`.
        variant: ``"reference"`` (default, faithful) or ``"whole_vector"``.
        b: logarithmic spiral constant (Eq. 2.5), > 0.

    Example (the paper's settings, :data:`~ppps_bench.optim.DEFAULTS`: 50 whales, 500
    iterations, stop at f <= 1e-5):
        >>> res = WOA(**DEFAULTS, seed=0).minimize(f, lo, hi)
    """

    algorithm = "woa"
    _parameter_constraints: ClassVar[dict[str, list[Any]]] = {
        **PopulationOptimizer._parameter_constraints,
        "variant": [one_of(*WOA_VARIANTS)],
        "b": [POSITIVE],
    }

    def __init__(
        self,
        population_size: int = DEFAULTS["population_size"],
        max_iter: int = DEFAULTS["max_iter"],
        *,
        variant: str = WOA_MOVE["variant"],
        b: float = WOA_MOVE["b"],
        tol: float | None = None,
        stall_iter: int | None = None,
        stall_tol: float = 0.0,
        nan_policy: str = "raise",
        seed: int | np.random.Generator | None = None,
    ) -> None:
        self.variant = variant
        self.b = b
        super().__init__(
            population_size,
            max_iter,
            tol=tol,
            stall_iter=stall_iter,
            stall_tol=stall_tol,
            nan_policy=nan_policy,
            seed=seed,
        )

    def _move(self, state: OptimizerState, t: float, rng: np.random.Generator) -> np.ndarray:
        assert state.best_x is not None
        frac = min(t / self.max_iter, 1.0)
        new = woa_move(state.positions, state.best_x, frac, rng, b=self.b, variant=self.variant)
        return np.clip(new, state.lower, state.upper)

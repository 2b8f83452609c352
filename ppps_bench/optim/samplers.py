"""Optuna samplers that run :class:`~ppps_bench.optim.WOA` / :class:`~ppps_bench.optim.PSO`.

One trial evaluates one individual. The sampler keeps no optimizer state in memory; storage holds
it, so any worker (thread, process, resumed run with a new sampler instance) continues the run:

- study system attr ``"<Sampler>:state"``: ``OptimizerState.to_dict()`` of the latest generation
  (its ``positions`` are the individuals to hand out) and the search-space signature;
- trial system attrs ``"<Sampler>:generation"``, ``"<Sampler>:index"`` and ``"<Sampler>:x"`` (the
  internal coordinates the trial evaluates).

The lowest-numbered trial holding ``(generation, index)`` owns that individual. Once every
individual of generation ``g`` has a finished owner, the next ``sample_relative`` rebuilds the
optimizer from the stored state, calls its ``tell`` with the owners' values and stores generation
``g + 1``. FAIL and PRUNED owners count as fitness +inf (the generation does not wait for a retry).
While a generation is fully handed out but unfinished (``n_jobs > 1``, batched ``study.ask``),
new trials are sampled by the independent sampler and belong to no generation. A RUNNING owner
that never finishes blocks the generation: enable the storage heartbeat so stale trials fail.

Search space: ``search_space`` given to the constructor (fixed; then the very first trial is part
of generation 0), otherwise ``optuna.search_space.IntersectionSearchSpace`` of the completed
trials (the first trial is then sampled independently). Float and int distributions are optimized
in the box of :mod:`ppps_bench.optim._space` (log scale in log space, ints rounded); categorical
parameters fall back to the independent sampler (``RandomSampler(seed)`` by default) with a
warning. The tol/stall criteria do not apply (``n_trials`` ends a study); beyond ``max_iter``
generations the schedules stay at their final value. A stored state's seed wins over the seed of a
new sampler instance.
"""

from __future__ import annotations

import threading
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
import optuna
from optuna.distributions import BaseDistribution
from optuna.samplers import BaseSampler, RandomSampler
from optuna.search_space import IntersectionSearchSpace
from optuna.study import StudyDirection
from optuna.trial import FrozenTrial, TrialState

from ppps_bench.optim._space import BoxSpace, is_supported
from ppps_bench.optim.base import OptimizerState, PopulationOptimizer
from ppps_bench.optim.pso import PSO
from ppps_bench.optim.woa import WOA


class PopulationSampler(BaseSampler):
    """Base of :class:`WOASampler` and :class:`PSOSampler` (see the module doc).

    Subclasses name the optimizer class and the constructor arguments forwarded to it.
    """

    _optimizer_cls: type[PopulationOptimizer]
    _optimizer_params: tuple[str, ...]

    def __init__(
        self,
        *,
        seed: int | None,
        search_space: dict[str, BaseDistribution] | None,
        independent_sampler: BaseSampler | None,
        warn_independent_sampling: bool,
    ) -> None:
        self.seed = seed
        self.search_space = search_space
        self.independent_sampler = independent_sampler
        self.warn_independent_sampling = warn_independent_sampling
        self._make_optimizer().validate_params()
        self._independent = independent_sampler or RandomSampler(seed=seed)
        self._intersection = IntersectionSearchSpace()
        self._warned: set[str] = set()
        self._lock = threading.Lock()

    def _make_optimizer(self) -> PopulationOptimizer:
        """Fresh optimizer built from the constructor arguments (failed trials count as +inf)."""
        kwargs = {name: getattr(self, name) for name in self._optimizer_params}
        return self._optimizer_cls(**kwargs, nan_policy="inf", seed=self.seed)

    # ----- keys ------------------------------------------------------------------------------
    @property
    def _key(self) -> str:
        return type(self).__name__

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        del state["_lock"]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._lock = threading.Lock()

    # ----- BaseSampler -----------------------------------------------------------------------
    def reseed_rng(self) -> None:
        self._independent.reseed_rng()

    def infer_relative_search_space(
        self, study: optuna.Study, trial: FrozenTrial
    ) -> dict[str, BaseDistribution]:
        space = self.search_space
        if space is None:
            space = self._intersection.calculate(study)
        return {n: d for n, d in space.items() if is_supported(d)}

    def sample_relative(
        self, study: optuna.Study, trial: FrozenTrial, search_space: dict[str, BaseDistribution]
    ) -> dict[str, Any]:
        self._raise_error_if_multi_objective(study)
        if not search_space or "fixed_params" in trial.system_attrs:
            return {}
        space = BoxSpace(search_space)
        with self._lock:
            x = self._assign(study, trial, space)
        return {} if x is None else space.to_params(x)

    def sample_independent(
        self,
        study: optuna.Study,
        trial: FrozenTrial,
        param_name: str,
        param_distribution: BaseDistribution,
    ) -> Any:
        if (
            self.warn_independent_sampling
            and not param_distribution.single()
            and not is_supported(param_distribution)
            and param_name not in self._warned
        ):
            self._warned.add(param_name)
            warnings.warn(
                f"{self._key} supports float and int parameters only; "
                f"{param_name!r} ({type(param_distribution).__name__}) is sampled by "
                f"{type(self._independent).__name__}",
                UserWarning,
                stacklevel=2,
            )
        return self._independent.sample_independent(study, trial, param_name, param_distribution)

    def before_trial(self, study: optuna.Study, trial: FrozenTrial) -> None:
        self._independent.before_trial(study, trial)

    def after_trial(
        self,
        study: optuna.Study,
        trial: FrozenTrial,
        state: TrialState,
        values: Sequence[float] | None,
    ) -> None:
        self._independent.after_trial(study, trial, state, values)

    # ----- generation bookkeeping ------------------------------------------------------------
    def _assign(
        self, study: optuna.Study, trial: FrozenTrial, space: BoxSpace
    ) -> np.ndarray | None:
        """Pick this trial's individual; build the next generation when the current is done."""
        optimizer = self._make_optimizer()
        stored = self._load(study)
        if stored is None:
            state = optimizer.start(space.lower, space.upper).get_state()
            self._save(study, state, space)
        elif stored["space"] != space.signature():
            self._warn_once(
                "__space__",
                f"{self._key}: the search space differs from the one stored in the study; "
                "this trial is sampled independently",
            )
            return None
        else:
            state = OptimizerState.from_dict(stored["state"])
            n_stored = state.positions.shape[0]
            if n_stored != optimizer.population_size:
                raise ValueError(
                    f"population_size must match the study's stored run ({n_stored}), "
                    f"got {optimizer.population_size}"
                )
            optimizer.set_state(state)
        owners = self._owners(study, state.generation)
        if len(owners) == optimizer.population_size and all(
            t.state.is_finished() for t in owners.values()
        ):
            order = [owners[k] for k in range(optimizer.population_size)]
            state.positions = np.array([t.system_attrs[f"{self._key}:x"] for t in order])
            optimizer.set_state(state)
            optimizer.tell(np.array([_fitness(study, t) for t in order]))
            state = optimizer.get_state()
            self._save(study, state, space)
            owners = {}
        free = [k for k in range(optimizer.population_size) if k not in owners]
        if not free:
            return None
        k = free[0]
        x = state.positions[k]
        storage, tid = study._storage, trial._trial_id
        storage.set_trial_system_attr(tid, f"{self._key}:generation", state.generation)
        storage.set_trial_system_attr(tid, f"{self._key}:index", k)
        storage.set_trial_system_attr(tid, f"{self._key}:x", x.tolist())
        return x

    def _owners(self, study: optuna.Study, generation: int) -> dict[int, FrozenTrial]:
        owners: dict[int, FrozenTrial] = {}
        for t in study.get_trials(deepcopy=False):
            if t.system_attrs.get(f"{self._key}:generation") == generation:
                owners.setdefault(t.system_attrs[f"{self._key}:index"], t)
        return owners

    def _load(self, study: optuna.Study) -> dict[str, Any] | None:
        return study._storage.get_study_system_attrs(study._study_id).get(f"{self._key}:state")

    def _save(self, study: optuna.Study, state: OptimizerState, space: BoxSpace) -> None:
        current = self._load(study)
        if current is not None and current["state"]["generation"] >= state.generation:
            return
        value = {"state": state.to_dict(), "space": space.signature()}
        study._storage.set_study_system_attr(study._study_id, f"{self._key}:state", value)

    def _warn_once(self, key: str, message: str) -> None:
        if self.warn_independent_sampling and key not in self._warned:
            self._warned.add(key)
            warnings.warn(message, UserWarning, stacklevel=3)


def _fitness(study: optuna.Study, trial: FrozenTrial) -> float:
    if trial.state != TrialState.COMPLETE or trial.value is None:
        return float("inf")
    return trial.value if study.direction == StudyDirection.MINIMIZE else -trial.value


class WOASampler(PopulationSampler):
    """Optuna sampler running :class:`~ppps_bench.optim.WOA` (one trial = one whale).

    Args:
        population_size, max_iter, variant, b: as for :class:`~ppps_bench.optim.WOA`;
            ``max_iter`` is the schedule length in generations (about ``n_trials / pop``).
        seed: seed of the optimizer and of the default independent sampler.
        search_space: fixed search space, or None to infer the intersection search space.
        independent_sampler: sampler for unsupported parameters (default ``RandomSampler``).
        warn_independent_sampling: warn when a parameter falls back to it.
    """

    _optimizer_cls = WOA
    _optimizer_params = ("population_size", "max_iter", "variant", "b")

    def __init__(
        self,
        population_size: int = 50,
        max_iter: int = 500,
        *,
        variant: str = "reference",
        b: float = 1.0,
        seed: int | None = None,
        search_space: dict[str, BaseDistribution] | None = None,
        independent_sampler: BaseSampler | None = None,
        warn_independent_sampling: bool = True,
    ) -> None:
        self.population_size = population_size
        self.max_iter = max_iter
        self.variant = variant
        self.b = b
        super().__init__(
            seed=seed,
            search_space=search_space,
            independent_sampler=independent_sampler,
            warn_independent_sampling=warn_independent_sampling,
        )


class PSOSampler(PopulationSampler):
    """Optuna sampler running :class:`~ppps_bench.optim.PSO` (one trial = one particle).

    Args:
        population_size, max_iter, w, w_end, c1, c2, velocity_clamp, bound_handling: as for
            :class:`~ppps_bench.optim.PSO`.
        seed, search_space, independent_sampler, warn_independent_sampling: as for
            :class:`WOASampler`.
    """

    _optimizer_cls = PSO
    _optimizer_params = (
        "population_size",
        "max_iter",
        "w",
        "w_end",
        "c1",
        "c2",
        "velocity_clamp",
        "bound_handling",
    )

    def __init__(
        self,
        population_size: int = 50,
        max_iter: int = 500,
        *,
        w: float = 0.7298,
        w_end: float | None = None,
        c1: float = 1.49618,
        c2: float = 1.49618,
        velocity_clamp: float | None = 0.2,
        bound_handling: str = "clip_zero",
        seed: int | None = None,
        search_space: dict[str, BaseDistribution] | None = None,
        independent_sampler: BaseSampler | None = None,
        warn_independent_sampling: bool = True,
    ) -> None:
        self.population_size = population_size
        self.max_iter = max_iter
        self.w = w
        self.w_end = w_end
        self.c1 = c1
        self.c2 = c2
        self.velocity_clamp = velocity_clamp
        self.bound_handling = bound_handling
        super().__init__(
            seed=seed,
            search_space=search_space,
            independent_sampler=independent_sampler,
            warn_independent_sampling=warn_independent_sampling,
        )

"""Optuna samplers that run :class:`~ppps_bench.optim.WOA` / :class:`~ppps_bench.optim.PSO`.

One trial evaluates one individual. The sampler keeps no optimizer state in memory; storage holds
it, so any worker (thread, process, resumed run with a new sampler instance) continues the run.
``<key>`` is the class name (``WOASampler``):

- study system attr ``"<key>:state"``: the current run: ``run`` (its number), ``space``,
  ``state`` (``OptimizerState.to_dict()``; its ``positions`` are handed out), ``carried``,
  ``pending`` and ``cached`` (below), ``n_cached`` (slots of the run told an earlier trial's
  value so far) and the seed ``entropy0``;
- trial system attrs ``"<key>:slot"`` (``run``, ``generation``, ``index`` and the internal point
  ``x``: the trial's claim), then ``"<key>:generation"`` and ``"<key>:index"``, on every trial the
  population proposed; ``"<key>:cached"``: ``[run, generation, index, source]`` of each slot
  this trial's sampler call found filled (below); ``"<key>:fallback"`` (``params``,
  ``confirmed``) on a trial that fell back because the population repeats itself.

**Owners.** A slot ``(generation, index)`` is owned by its lowest-numbered live claimant: not
cancelled (trial system attr :data:`CANCELLED_ATTR`, set by a runner on a trial it asked but
will not run) and running, or finished holding the proposed values (a trial that failed before
suggesting them evaluated nothing). A slot without an owner goes to the next trial. A finished
owner's fitness is its value (negated when maximizing) if COMPLETE, else +inf (FAIL, PRUNED,
failed by Optuna's heartbeat after its process died). Across processes a claim counts once its
trial has written ``<key>:generation``: claim, read the other claimants, and yield to a lower
number or to a confirmed one (``_claim``), so one slot gets one trial without a lock.

**In-flight policy: asynchronous generations, no waiting, no random fallback.** A trial takes the
lowest free slot of the current generation ``g``. When every slot is owned, the next trial closes
``g`` whatever still runs and takes a slot of ``g + 1``:

- some owners finished: the optimizer is told their fitness; the running owners are *carried*:
  they hold their position (and PSO velocity) through the move, own the same slot in ``g + 1``
  and are told there (``PopulationOptimizer.tell(..., hold=...)``; asynchronous PSO/WOA: an
  individual moves only once its own result is known);
- all owners still run (more trials in flight than the population): a blind move, their values
  *pending* and folded in before a later move (``tell_late``: leader; PSO personal best), or,
  while no finite value is known at all, fresh uniform draws (``redraw``).

Schedules run on evaluations, so carried individuals do not age the run. With each generation
told before the next trial asks (one worker) nothing is carried or pending, and the trials are
exactly the direct optimizer's (less the repeats, below).

**Repeats: no point is evaluated twice.** WOA and PSO propose points again (the WOA leader's
spiral stays on ``X*``, a PSO particle at its personal and the global best has zero velocity,
clipping and the rounding of int and stepped parameters map distinct internal points onto the
same values). A slot whose parameter values (``BoxSpace.to_params`` of its point) equal those of
a COMPLETE trial of the study, the lowest-numbered one, is *filled* by that trial instead of
being handed out: it is told that trial's value. The objective is taken to be deterministic in
the parameters, so this is the value a re-evaluation would give and the optimizer's trajectory
stays bit for bit the direct optimizer's, evaluating every point (the filled slots count as
evaluations for the schedules, as there). Only trials whose parameters are exactly the space's
are sources (one with an extra categorical or conditional parameter is not); FAIL and PRUNED
trials fill nothing (their point is handed out again). A slot whose values a *running* trial
holds (its claim's point, or its fallback point) is filled by that trial too, and while that
trial runs, the slot is in flight like a running owner: held and carried into ``g + 1``
(``record["cached"]`` keeps the fill) or, in a blind move, pending (``{"index", "trial", "x"}``
entries of ``pending``). Hence no waiting and no duplicate: a trial that ends without those
values (failed, cancelled, resampled) fills nothing, and the slot is free again.

The fills of the current generation are stored (``record["cached"]``, ``[index, source]``,
merged by every writer of the same generation) so that every worker and a resumed study agree;
a stored fill holds while its source is COMPLETE with, or still runs, the slot's values, and
wins over a slot's claimants; every trial also looks for new fills among the free slots, so a
fill lost in a write race is found again. When every slot is owned or filled, the generation is
told at once and the next one built, repeatedly: after more than a few generations in a row
(``max(3, ceil(24 / population_size))``) that had every slot filled, the trial falls back
(reason ``"repeats"``) to a point no trial holds, if ``_FALLBACK_DRAWS`` independent draws find
one. Across processes a claim also yields to a running trial with the same values (lower
number, or confirmed), and a fallback point is claimed the same way, so two processes never
evaluate one point.

**Search space.** ``search_space`` given to the constructor (fixed), or inferred: the intersection
of the completed trials' distributions, as ``optuna.search_space.IntersectionSearchSpace``, except
that after a range change (the latest completed trial has the run's parameters with other
distributions) the latest trial's distributions are used. Float and int distributions are
optimized in the box of :mod:`ppps_bench.optim._space`. When the space differs from the stored
run's, the sampler warns once and starts a new run there (fresh population, schedules from
``t = 0``, seed derived from the first run's).

**Fallbacks** to the independent sampler (by default a ``RandomSampler`` that draws each trial's
values from ``seed`` and the trial number: workers seeded alike draw apart) are counted per
reason in :attr:`PopulationSampler.fallback_counts` and warned once per reason
(:data:`FALLBACK_REASONS`): ``"startup"`` (inferred space, nothing completed yet),
``"categorical"``, ``"not in search space"``, ``"search-space change"`` (the proposal lies outside
this trial's distribution), ``"enqueued"`` (a trial with fixed parameters takes no slot) and
``"repeats"`` (above: the population only repeats evaluated points, it has converged).

The tol/stall criteria do not apply (``n_trials`` ends a study); beyond ``max_iter`` generations'
worth of evaluations (filled slots included: a study with repeats gets there before
``max_iter * population_size`` trials) the schedules stay at their final value. A stored run's
seed wins over a new instance's. The study attr is last-writer-wins with a re-read; the
optimizer is always told the points its owners evaluated.
"""

from __future__ import annotations

import bisect
import threading
import time
import warnings
import zlib
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import optuna
from optuna.distributions import BaseDistribution, CategoricalDistribution
from optuna.samplers import BaseSampler, RandomSampler
from optuna.storages import InMemoryStorage
from optuna.study import StudyDirection
from optuna.trial import FrozenTrial, TrialState

from ppps_bench.checks import SEED, validate
from ppps_bench.optim._space import BoxSpace, is_supported
from ppps_bench.optim.base import DEFAULTS, OptimizerState, PopulationOptimizer, resolve_entropy
from ppps_bench.optim.pso import CONSTRICTION, PSO, PSO_STEP
from ppps_bench.optim.woa import WOA, WOA_MOVE

#: trial system attr that a runner sets to True on a trial it asked but will not run (then it
#: tells FAIL): the trial gives its slot to the next trial instead of counting as +inf
CANCELLED_ATTR = "ppps_bench:cancelled"
#: why a parameter was sampled by the independent sampler (keys of ``fallback_counts``)
FALLBACK_REASONS = {
    "startup": "no trial has completed yet, so the search space is unknown "
    "(pass search_space= to start the population with the first trial)",
    "categorical": "the population optimizes float and int parameters only",
    "not in search space": "it is not in the population's search space (a conditional "
    "parameter, one added later, or one missing from search_space=)",
    "search-space change": "the population's value lies outside this trial's distribution "
    "of the parameter (its range changed)",
    "enqueued": "the trial was enqueued with fixed parameters and takes no slot",
    "repeats": "the population proposes only points that were already evaluated "
    "(every slot was filled from earlier trials for several generations in a row: it converged)",
}
_RETRIES = 8  # re-reads after losing a cross-process write race, per trial
_CLAIM_TIMEOUT_S = 2.0  # longest wait for another process's trial to decide on a slot
_CLAIM_POLL_S = 0.002
_MISSING = object()
#: generations closed in one ``_assign`` call beyond the first (each one had every slot filled by
#: an earlier trial's value) before the trial falls back to the independent sampler: at least
#: ``_FILLED_GENERATIONS``, more for a small population (``_FILLED_SLOTS`` filled slots)
_FILLED_GENERATIONS = 3
_FILLED_SLOTS = 24
_FALLBACK_DRAWS = 16  # independent draws tried for a fallback that repeats no earlier trial

#: a parameter vector: ``(name, value)`` pairs sorted by name
Key = tuple[tuple[str, Any], ...]


@dataclass
class _Cursor:
    """Where an incremental pass over one study's trials stands."""

    seen: int = 0  # trials[:seen] were looked at
    open: list[int] = field(default_factory=list)  # those of them unfinished then

    @classmethod
    def of(cls, cache: dict[Any, Any], key: Any, trials: list[FrozenTrial]) -> Any:
        """The cached cursor of ``key`` (a new one if none, or if the study shrank)."""
        cursor = cache.get(key)
        if cursor is None or cursor.seen > len(trials):
            cursor = cache[key] = cls()
        return cursor

    def finished_since(self, trials: list[FrozenTrial]) -> list[tuple[int, FrozenTrial]]:
        """The trials (number, trial) that finished since the last pass; moves the cursor."""
        still_open, done = [], []
        for n in [*self.open, *range(self.seen, len(trials))]:
            (done if trials[n].state.is_finished() else still_open).append(n)
        self.open, self.seen = still_open, len(trials)
        return [(n, trials[n]) for n in done]


@dataclass
class _Scan(_Cursor):
    """Incremental intersection of the completed trials' distributions of one study."""

    intersection: dict[str, BaseDistribution] | None = None
    latest_number: int = -1
    latest: dict[str, BaseDistribution] | None = None  # of the latest completed trial


@dataclass
class _ClaimIndex:
    """Slot claims of finished trials (immutable once finished) by (run, generation)."""

    seen: int = 0  # trials[:seen] were looked at
    open: list[int] = field(default_factory=list)  # those of them unfinished then
    finished: dict[tuple[int, int], list[int]] = field(default_factory=dict)


@dataclass
class _DoneIndex(_Cursor):
    """Lowest-numbered COMPLETE trial of every parameter vector (incremental)."""

    first: dict[Key, int] = field(default_factory=dict)


def _params_key(params: dict[str, Any]) -> Key:
    return tuple(sorted(params.items()))


def _trial_key(t: FrozenTrial) -> Key:
    """The trial's parameter vector (parameters with a single value left out)."""
    return _params_key({n: v for n, v in t.params.items() if not t.distributions[n].single()})


class _TrialSeededRandomSampler(RandomSampler):
    """The default independent sampler: a ``RandomSampler`` whose draws for a trial depend only
    on ``(seed, trial number, parameter name, k)`` (the ``k``-th draw of that parameter for the
    trial). Workers in other processes, seeded alike, then draw different values for different
    trials (a seeded ``RandomSampler`` repeats its sequence in every process: their first
    trials' fallbacks would be one point), and the draws do not depend on which worker or
    thread ran which trial. Unseeded, it is ``RandomSampler``."""

    def __init__(self, seed: int | None) -> None:
        super().__init__(seed)
        self._seed = seed
        self._draws: dict[int, Counter[str]] = {}
        self._lock = threading.Lock()

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        del state["_lock"]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._lock = threading.Lock()

    def reseed_rng(self) -> None:
        if self._seed is None:
            super().reseed_rng()

    def sample_independent(
        self,
        study: optuna.Study,
        trial: FrozenTrial,
        param_name: str,
        param_distribution: BaseDistribution,
    ) -> Any:
        if self._seed is None:
            return super().sample_independent(study, trial, param_name, param_distribution)
        with self._lock:
            draws = self._draws.setdefault(trial._trial_id, Counter())
            k = draws[param_name]
            draws[param_name] += 1
        words = [self._seed, trial.number, zlib.crc32(param_name.encode()), k]
        seed = int(np.random.SeedSequence(words).generate_state(1, np.uint32)[0])
        return RandomSampler(seed=seed).sample_independent(
            study, trial, param_name, param_distribution
        )

    def after_trial(
        self,
        study: optuna.Study,
        trial: FrozenTrial,
        state: TrialState,
        values: Sequence[float] | None,
    ) -> None:
        with self._lock:
            self._draws.pop(trial._trial_id, None)


def _name(sampler: BaseSampler) -> str:
    return (
        "RandomSampler"
        if isinstance(sampler, _TrialSeededRandomSampler)
        else type(sampler).__name__
    )


def _numeric(space: dict[str, BaseDistribution]) -> dict[str, BaseDistribution]:
    return {n: d for n, d in sorted(space.items()) if is_supported(d)}


def _single_value(d: BaseDistribution) -> Any:
    return d.choices[0] if isinstance(d, CategoricalDistribution) else d.low


def _derived_entropy(entropy0: int, run: int) -> int:
    """Entropy of run ``run`` > 0 (2-word spawn keys never meet the generation keys ``(g,)``)."""
    words = np.random.SeedSequence(entropy0, spawn_key=(run, 0)).generate_state(4, np.uint32)
    return int.from_bytes(words.tobytes(), "little")


class PopulationSampler(BaseSampler):
    """Base of :class:`WOASampler` and :class:`PSOSampler` (see the module doc).

    Subclasses name the optimizer class and the constructor arguments forwarded to it.
    ``fallback_counts[reason]`` counts the parameters this instance sampled independently,
    ``restarts`` the new runs it started after a search-space change, ``repeats_avoided`` the
    slots it filled with an earlier trial's value instead of handing out their point again
    (the study's total is the stored run's ``n_cached``, see the module doc).
    """

    _optimizer_cls: ClassVar[type[PopulationOptimizer]]
    _optimizer_params: ClassVar[tuple[str, ...]]
    _parameter_constraints: ClassVar[dict[str, list[Any]]]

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
        validate(self)
        self._independent = independent_sampler or _TrialSeededRandomSampler(seed)
        self.fallback_counts: Counter[str] = Counter()
        self.restarts = 0
        self.repeats_avoided = 0
        self._warned: set[str] = set()
        self._scans: dict[tuple[int, int], _Scan] = {}
        self._claim_index: dict[tuple[int, int], _ClaimIndex] = {}
        self._done_index: dict[tuple[int, int], _DoneIndex] = {}
        self._proposed: dict[int, frozenset[str]] = {}
        self._lock = threading.RLock()

    @staticmethod
    def _constraints(
        optimizer_cls: type[PopulationOptimizer], params: tuple[str, ...]
    ) -> dict[str, list[Any]]:
        """The optimizer's constraints of ``params`` and those of the sampler's own arguments."""
        return {
            **{p: optimizer_cls._parameter_constraints[p] for p in params},
            "seed": [SEED, None],
            "search_space": [dict, None],
            "independent_sampler": [BaseSampler, None],
            "warn_independent_sampling": ["boolean"],
        }

    def _make_optimizer(self, seed: int | None = None) -> PopulationOptimizer:
        """Optimizer built from the constructor arguments (failed trials count as +inf)."""
        kwargs = {name: getattr(self, name) for name in self._optimizer_params}
        return self._optimizer_cls(
            **kwargs, nan_policy="inf", seed=self.seed if seed is None else seed
        )

    @property
    def _key(self) -> str:
        return type(self).__name__

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        del state["_lock"]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._lock = threading.RLock()
        # caches of another process's storages
        self._scans, self._claim_index, self._done_index = {}, {}, {}

    # ----- BaseSampler -----------------------------------------------------------------------
    def reseed_rng(self) -> None:
        self._independent.reseed_rng()

    def infer_relative_search_space(
        self, study: optuna.Study, trial: FrozenTrial
    ) -> dict[str, BaseDistribution]:
        if self.search_space is not None:
            return {n: d for n, d in self.search_space.items() if is_supported(d)}
        with self._lock:
            scan = self._scan(study)
        inter, latest = _numeric(scan.intersection or {}), _numeric(scan.latest or {})
        record = self._load(study)
        if record is not None and latest:
            names = sorted(n for n, _ in record["space"])
            if BoxSpace(inter).signature() != record["space"] and sorted(latest) == names:
                return latest  # the run's parameters with changed ranges
        return inter

    def sample_relative(
        self, study: optuna.Study, trial: FrozenTrial, search_space: dict[str, BaseDistribution]
    ) -> dict[str, Any]:
        self._raise_error_if_multi_objective(study)
        if not search_space or "fixed_params" in trial.system_attrs:
            return {}
        params: dict[str, Any] = {}
        for name, d in search_space.items():  # Optuna's own calls hold float/int only
            if d.single():
                params[name] = _single_value(d)
            elif not is_supported(d):
                params[name] = self._fallback(study, trial, name, d, "categorical")
        numeric = {n: d for n, d in search_space.items() if is_supported(d)}
        if numeric:
            space = BoxSpace(numeric)
            with self._lock:
                x = self._assign(study, trial, space)
            if x is None:  # the population proposes nothing new
                params.update(self._fallback_point(study, trial, numeric, space))
            else:
                proposal = space.to_params(x)
                self._proposed[trial._trial_id] = frozenset(proposal)
                params.update(proposal)
        return {n: params[n] for n in search_space}

    def sample_independent(
        self,
        study: optuna.Study,
        trial: FrozenTrial,
        param_name: str,
        param_distribution: BaseDistribution,
    ) -> Any:
        self._raise_error_if_multi_objective(study)
        if param_distribution.single():
            return _single_value(param_distribution)
        if not is_supported(param_distribution):
            reason = "categorical"
        elif "fixed_params" in trial.system_attrs:
            reason = "enqueued"
        elif param_name in self._proposed.get(trial._trial_id, ()):
            reason = "search-space change"
        elif self.search_space is None and self._nothing_completed(study):
            reason = "startup"
        else:
            reason = "not in search space"
        return self._fallback(study, trial, param_name, param_distribution, reason)

    def before_trial(self, study: optuna.Study, trial: FrozenTrial) -> None:
        self._independent.before_trial(study, trial)

    def after_trial(
        self,
        study: optuna.Study,
        trial: FrozenTrial,
        state: TrialState,
        values: Sequence[float] | None,
    ) -> None:
        self._proposed.pop(trial._trial_id, None)
        self._independent.after_trial(study, trial, state, values)

    # ----- fallbacks and search space --------------------------------------------------------
    def _fallback(
        self,
        study: optuna.Study,
        trial: FrozenTrial,
        name: str,
        distribution: BaseDistribution,
        reason: str,
    ) -> Any:
        with self._lock:
            self.fallback_counts[reason] += 1
            first = reason not in self._warned
            self._warned.add(reason)
        if first and self.warn_independent_sampling:
            warnings.warn(
                f"{self._key}: {name!r} ({type(distribution).__name__}) is sampled by "
                f"{_name(self._independent)} because {FALLBACK_REASONS[reason]} "
                f"[reason {reason!r}, {self.fallback_counts[reason]} so far; warned once per "
                f"reason, {self._key}.fallback_counts keeps counting]",
                UserWarning,
                stacklevel=3,
            )
        return self._independent.sample_independent(study, trial, name, distribution)

    def _fallback_point(
        self,
        study: optuna.Study,
        trial: FrozenTrial,
        numeric: dict[str, BaseDistribution],
        space: BoxSpace,
    ) -> dict[str, Any]:
        """Independent draw (reason ``"repeats"``) of a point that no trial evaluated or runs.

        Up to ``_FALLBACK_DRAWS`` draws (a small discrete space may be used up: then the last
        draw). The point is held as trial system attr ``<key>:fallback`` and settled against
        other processes' draws like a slot claim (``_claim``)."""
        shared = not isinstance(study._storage, InMemoryStorage)
        tid, name = trial._trial_id, self._attr("fallback")
        with self._lock:
            params = {n: self._fallback(study, trial, n, d, "repeats") for n, d in numeric.items()}
            for attempt in range(_FALLBACK_DRAWS):
                if attempt:
                    params = {
                        n: self._independent.sample_independent(study, trial, n, d)
                        for n, d in numeric.items()
                    }
                key = _params_key(params)
                trials = study._get_trials(deepcopy=False, use_cache=False)
                record = self._load(study)
                assert record is not None
                done, running = self._known(study, trials, record, space, exclude=trial.number)
                if key in done or key in running:
                    continue
                claim = {"params": [list(item) for item in key], "confirmed": False}
                if not shared or self._claim(study, trial, record, space, name, claim, key):
                    break
            study._storage.set_trial_system_attr(
                tid, name, {"params": [list(item) for item in key], "confirmed": True}
            )
        return params

    def _scan(self, study: optuna.Study) -> _Scan:
        trials = study._get_trials(deepcopy=False, use_cache=False)
        scan = _Scan.of(self._scans, (id(study._storage), study._study_id), trials)
        for n, t in scan.finished_since(trials):
            if t.state == TrialState.COMPLETE:
                d = t.distributions
                if scan.intersection is None:
                    scan.intersection = dict(d)
                else:
                    scan.intersection = {
                        k: v for k, v in scan.intersection.items() if d.get(k) == v
                    }
                if n > scan.latest_number:
                    scan.latest_number, scan.latest = n, dict(d)
        return scan

    def _nothing_completed(self, study: optuna.Study) -> bool:
        with self._lock:
            return self._scan(study).latest is None

    def _note_restart(self, old: list[list[str]], new: list[list[str]]) -> None:
        a, b = dict(map(tuple, old)), dict(map(tuple, new))
        changed = sorted(n for n in a.keys() | b.keys() if a.get(n) != b.get(n))
        self.restarts += 1
        if self.warn_independent_sampling and "restart" not in self._warned:
            self._warned.add("restart")
            warnings.warn(
                f"{self._key}: the search space changed (parameters {changed}); a new population "
                f"starts in the new space [restart {self.restarts} of this sampler; warned once, "
                f"{self._key}.restarts keeps counting]",
                UserWarning,
                stacklevel=5,
            )

    # ----- generation bookkeeping ------------------------------------------------------------
    def _attr(self, name: str) -> str:
        return f"{self._key}:{name}"

    def _assign(
        self, study: optuna.Study, trial: FrozenTrial, space: BoxSpace
    ) -> np.ndarray | None:
        """Give ``trial`` a slot: fill repeats from earlier trials, close generations that are
        fully owned or filled, restart on a new space; None: nothing new to hand out."""
        signature = space.signature()
        shared = not isinstance(study._storage, InMemoryStorage)  # other processes may write
        storage, tid = study._storage, trial._trial_id
        record = self._load(study)
        lost = closes = 0  # lost cross-process races; generations closed by this call
        found: list[list[int]] = []  # [run, generation, index, source] filled by this call
        claimed, x = False, None
        trials: list[FrozenTrial] | None = None  # None: read them (again)
        while True:
            trust = lost >= _RETRIES  # after repeated lost races: go on with our own view
            if record is None or record["space"] != signature:
                if record is not None:
                    self._note_restart(record["space"], signature)
                new = self._new_run(record, space)
                record = new if trust else self._store(study, new)
                continue
            self._check_population(record)
            if trials is None:
                trials = study._get_trials(deepcopy=False, use_cache=False)
            owners = self._owners(study, trials, record, space, exclude=trial.number)
            done, running = self._known(study, trials, record, space, exclude=trial.number)
            fills = self._fills(trials, record, space, owners, done, running, trial.number)
            free = [k for k in range(self.population_size) if k not in owners and k not in fills]
            stored = record.get("cached", [])
            added = [[k, n] for k, n in sorted(fills.items()) if [k, n] not in stored]
            if added and free and not trust:  # the generation goes on: store its new fills
                mine = {**record, "cached": stored + added}
                record = self._store(study, mine)
                if record["state"] != mine["state"] or any(
                    e not in record.get("cached", []) for e in added
                ):
                    lost += 1  # another process moved on or overwrote: look again
                    trials = None
                    continue
            if added:  # slots whose point an earlier trial evaluated (or runs): filled by it
                generation = record["state"]["generation"]
                found += [[record["run"], generation, k, n] for k, n in added]
                self.repeats_avoided += len(added)
            if not free:  # (its fills are told now: the stored record need not list them)
                closes += 1
                if closes > 1 + self._filled_generations:
                    break  # every slot repeats an earlier trial, generation after generation
                new = self._close(study, record, owners, fills, trials, space)
                record = new if trust else self._store(study, new)
                if record != new:
                    trials = None  # another process closed it first: look again
                continue
            generation, k = record["state"]["generation"], free[0]
            point = np.asarray(record["state"]["positions"][k], dtype=float)
            claim = {"run": record["run"], "generation": generation, "index": k}
            claim["x"] = point.tolist()
            if not shared or trust:
                storage.set_trial_system_attr(tid, self._attr("slot"), claim)
            else:
                claimed = True
                key = _params_key(space.to_params(point))
                if not self._claim(study, trial, record, space, self._attr("slot"), claim, key):
                    lost += 1
                    record = self._load(study)  # another process's trial owns slot k: retry
                    trials = None
                    continue
            x = point
            break
        if found:
            storage.set_trial_system_attr(tid, self._attr("cached"), found)
        if x is None:
            if claimed:  # withdraw a claim lost on the way
                storage.set_trial_system_attr(tid, self._attr("slot"), None)
            return None
        # the generation attr confirms the claim (see _claim)
        storage.set_trial_system_attr(tid, self._attr("generation"), generation)
        storage.set_trial_system_attr(tid, self._attr("index"), k)
        return x

    @property
    def _filled_generations(self) -> int:
        return max(_FILLED_GENERATIONS, -(-_FILLED_SLOTS // self.population_size))

    def _claim(
        self,
        study: optuna.Study,
        trial: FrozenTrial,
        record: dict[str, Any],
        space: BoxSpace,
        name: str,
        claim: dict[str, Any],
        key: Key,
    ) -> bool:
        """Claim a slot (or a fallback point) against other processes; True if ``trial`` may
        confirm it.

        Write the claim (trial system attr ``name``: ``<key>:slot``, ``<key>:fallback``), then
        read its rivals: the slot's other claimants and the running trials that hold the same
        parameter vector ``key`` (another slot, or a fallback, with the same values). A
        lower-numbered rival wins, and so does a higher-numbered one that already confirmed
        (wrote its ``<key>:generation`` or confirmed its fallback: it confirmed without seeing
        us); a COMPLETE trial with the same values wins too (the slot is then filled by it). A
        higher unconfirmed rival is still deciding: wait until it confirms or leaves (up to
        ``_CLAIM_TIMEOUT_S``, for a process that died meanwhile). Writing before reading makes
        at least one of two rivals see the other, so one slot (one point) gets one trial
        without a lock.
        """
        study._storage.set_trial_system_attr(trial._trial_id, name, claim)
        deadline = time.monotonic() + _CLAIM_TIMEOUT_S
        while True:
            trials = study._get_trials(deepcopy=False, use_cache=False)
            done, running = self._known(study, trials, record, space, exclude=trial.number)
            if key in done:
                return False
            rivals = {}
            if "index" in claim:
                rivals = {
                    t.number: t
                    for t in self._claimants(study, trials, record)
                    if t.number != trial.number and self._claims(t, record, claim["index"], space)
                }
            rivals.update((n, trials[n]) for n in running.get(key, ()))
            if any(n < trial.number or self._settled(t) for n, t in rivals.items()):
                return False
            if not rivals or time.monotonic() > deadline:
                return True
            time.sleep(_CLAIM_POLL_S)

    def _claims(self, t: FrozenTrial, record: dict[str, Any], k: int, space: BoxSpace) -> bool:
        """Whether trial ``t`` holds a live claim of slot ``k`` of the current generation."""
        claim = t.system_attrs.get(self._attr("slot"))
        return (
            claim is not None
            and claim["index"] == k
            and claim["generation"] == record["state"]["generation"]
            and claim["run"] == record["run"]
            and self._live(t, space)
        )

    def _live(self, t: FrozenTrial, space: BoxSpace) -> bool:
        """Not cancelled, and running or finished holding its confirmed, proposed values."""
        if t.system_attrs.get(CANCELLED_ATTR):
            return False
        if not t.state.is_finished():
            return True
        return self._confirmed(t) and self._evaluated(t, space)

    def _confirmed(self, t: FrozenTrial) -> bool:
        return self._attr("generation") in t.system_attrs

    def _settled(self, t: FrozenTrial) -> bool:
        """Confirmed its slot or its fallback point."""
        fallback = t.system_attrs.get(self._attr("fallback"))
        return self._confirmed(t) or bool(fallback and fallback["confirmed"])

    def _new_run(self, previous: dict[str, Any] | None, space: BoxSpace) -> dict[str, Any]:
        if previous is None:
            run, entropy0 = 0, resolve_entropy(self.seed)
            entropy = entropy0
        else:
            run, entropy0 = previous["run"] + 1, int(previous["entropy0"])
            entropy = _derived_entropy(entropy0, run)
        state = self._make_optimizer(seed=entropy).start(space.lower, space.upper).get_state()
        return {
            "run": run,
            "entropy0": str(entropy0),
            "space": space.signature(),
            "state": state.to_dict(),
            "pending": [],
            "carried": [],
        }

    def _check_population(self, record: dict[str, Any]) -> None:
        n_stored = len(record["state"]["positions"])
        if n_stored != self.population_size:
            raise ValueError(
                f"{self._key}.population_size must match the study's stored run ({n_stored}), "
                f"got {self.population_size}"
            )

    def _claimants(
        self, study: optuna.Study, trials: list[FrozenTrial], record: dict[str, Any]
    ) -> list[FrozenTrial]:
        """Trials claiming a slot of the current generation, by number (incremental index)."""
        key = (id(study._storage), study._study_id)
        index = self._claim_index.get(key)
        if index is None or index.seen > len(trials):
            index = self._claim_index[key] = _ClaimIndex()
        attr, still_open = self._attr("slot"), []
        for n in [*index.open, *range(index.seen, len(trials))]:
            t = trials[n]
            if not t.state.is_finished():
                still_open.append(n)
            elif (claim := t.system_attrs.get(attr)) is not None:
                bisect.insort(index.finished.setdefault((claim["run"], claim["generation"]), []), n)
        index.open, index.seen = still_open, len(trials)
        current = (record["run"], record["state"]["generation"])
        numbers = list(index.finished.get(current, []))
        for n in still_open:
            claim = trials[n].system_attrs.get(attr)
            if claim is not None and (claim["run"], claim["generation"]) == current:
                bisect.insort(numbers, n)
        return [trials[n] for n in numbers]

    def _owners(
        self,
        study: optuna.Study,
        trials: list[FrozenTrial],
        record: dict[str, Any],
        space: BoxSpace,
        exclude: int | None = None,
    ) -> dict[int, FrozenTrial]:
        """Slot -> owner in the current generation: its lowest-numbered confirmed claimant (or,
        while none is, its lowest claimant still deciding); ``exclude``: a trial number."""
        key, population = self._attr("slot"), range(self.population_size)
        owners: dict[int, FrozenTrial] = {}
        for k, number in record["carried"]:  # running owners of an earlier generation
            t = trials[number]
            same = (t.system_attrs[key]["run"], t.system_attrs[key]["index"]) == (record["run"], k)
            if number != exclude and same and self._live(t, space):
                owners[k] = t
        for t in self._claimants(study, trials, record):
            if t.number == exclude:
                continue
            k = t.system_attrs[key]["index"]
            if k in population and self._claims(t, record, k, space):
                held = owners.get(k)
                if held is None or (not self._confirmed(held) and self._confirmed(t)):
                    owners[k] = t
        return owners

    def _known(
        self,
        study: optuna.Study,
        trials: list[FrozenTrial],
        record: dict[str, Any],
        space: BoxSpace,
        exclude: int | None = None,
    ) -> tuple[dict[Key, int], dict[Key, list[int]]]:
        """Parameter vectors evaluated (-> lowest COMPLETE trial number) and being evaluated
        (-> running trials, by number; ``exclude``: a trial number)."""
        index = _DoneIndex.of(self._done_index, (id(study._storage), study._study_id), trials)
        for n, t in index.finished_since(trials):
            if t.state == TrialState.COMPLETE and not t.system_attrs.get(CANCELLED_ATTR):
                params = _trial_key(t)
                if n < index.first.get(params, n + 1):
                    index.first[params] = n
        running: dict[Key, list[int]] = {}
        for n in index.open:
            params = self._proposal_key(trials[n], record, space)
            if n != exclude and params is not None:
                running.setdefault(params, []).append(n)
        return index.first, running

    def _proposal_key(self, t: FrozenTrial, record: dict[str, Any], space: BoxSpace) -> Key | None:
        """Values a running trial evaluates: its claim's (this run), else those it suggested."""
        if t.system_attrs.get(CANCELLED_ATTR):
            return None
        claim = t.system_attrs.get(self._attr("slot"))
        if claim is not None and claim["run"] == record["run"]:
            return _params_key(space.to_params(np.asarray(claim["x"], dtype=float)))
        if (fallback := t.system_attrs.get(self._attr("fallback"))) is not None:
            return tuple(tuple(item) for item in fallback["params"])
        return _trial_key(t) if t.params else None

    def _source_valid(
        self, t: FrozenTrial, params: Key, record: dict[str, Any], space: BoxSpace
    ) -> bool:
        """Whether ``t`` evaluated (COMPLETE) or is evaluating the parameter vector ``params``."""
        if t.system_attrs.get(CANCELLED_ATTR):
            return False
        if t.state == TrialState.COMPLETE:
            return _trial_key(t) == params
        return not t.state.is_finished() and self._proposal_key(t, record, space) == params

    def _fills(
        self,
        trials: list[FrozenTrial],
        record: dict[str, Any],
        space: BoxSpace,
        owners: dict[int, FrozenTrial],
        done: dict[Key, int],
        running: dict[Key, list[int]],
        exclude: int,
    ) -> dict[int, int]:
        """Slot -> number of the trial whose value fills it (module doc, "Repeats").

        A stored fill (``record["cached"]``) holds while its trial is COMPLETE with the slot's
        values or still runs them, and wins over the slot's claimants; a slot without an owner
        is filled by the lowest COMPLETE trial with its values, else by the lowest running one.
        A COMPLETE source is preferred to a running one.
        """
        stored: dict[int, list[int]] = {}
        for k, n in record.get("cached", []):
            stored.setdefault(k, []).append(n)
        fills: dict[int, int] = {}
        for k, x in enumerate(record["state"]["positions"]):
            params = _params_key(space.to_params(np.asarray(x, dtype=float)))
            valid = [
                n
                for n in stored.get(k, ())
                if n != exclude
                and n < len(trials)
                and self._source_valid(trials[n], params, record, space)
            ]
            known = [n for n in valid if trials[n].state == TrialState.COMPLETE]
            free = k not in owners
            if known:
                fills[k] = known[0]
            elif free and params in done:
                fills[k] = done[params]
            elif valid:
                fills[k] = valid[0]
            elif free and params in running:
                fills[k] = running[params][0]
        return fills

    def _evaluated(self, trial: FrozenTrial, space: BoxSpace) -> bool:
        """Whether the trial holds the values proposed to it (it evaluated its point)."""
        proposal = space.to_params(self._point(trial))
        return all(trial.params.get(n, _MISSING) == v for n, v in proposal.items())

    def _point(self, trial: FrozenTrial) -> np.ndarray:
        return np.asarray(trial.system_attrs[self._attr("slot")]["x"], dtype=float)

    def _close(
        self,
        study: optuna.Study,
        record: dict[str, Any],
        owners: dict[int, FrozenTrial],
        fills: dict[int, int],
        trials: list[FrozenTrial],
        space: BoxSpace,
    ) -> dict[str, Any]:
        """Fold in completed pending values, tell the generation and move (module doc).

        A filled slot is told its source's value, or, while the source runs, held like a
        running owner (the fill moves on to ``g + 1``) or made pending like one.
        """
        state = OptimizerState.from_dict(record["state"])
        for k, t in owners.items():
            if k not in fills:
                state.positions[k] = self._point(t)
        optimizer = self._make_optimizer().set_state(state)
        still_pending: list[Any] = []
        for entry in record["pending"]:
            if isinstance(entry, dict):  # a filled slot: its source's value, at the slot's x
                t, x = trials[entry["trial"]], np.asarray(entry["x"], dtype=float)
                values = _params_key(space.to_params(x))
                if not t.state.is_finished():
                    still_pending.append(entry)
                elif self._source_valid(t, values, record, space):
                    optimizer.tell_late(entry["index"], x, _fitness(study, t))
                continue
            t = trials[entry]
            if not t.state.is_finished():
                still_pending.append(entry)
            elif (
                t.state == TrialState.COMPLETE
                and not t.system_attrs.get(CANCELLED_ATTR)
                and self._evaluated(t, space)
            ):
                index = t.system_attrs[self._attr("slot")]["index"]
                optimizer.tell_late(index, self._point(t), _fitness(study, t))
        sources = [
            trials[fills[k]] if k in fills else owners[k] for k in range(self.population_size)
        ]
        running = [k for k, t in enumerate(sources) if not t.state.is_finished()]
        f = np.array(
            [np.inf if k in running else _fitness(study, t) for k, t in enumerate(sources)]
        )
        if len(running) < len(sources):  # the running ones stay where they are, in g + 1 too
            optimizer.tell(f, hold=running)
            pending = still_pending
            carried = [[k, sources[k].number] for k in running if k not in fills]
            cached = [[k, sources[k].number] for k in running if k in fills]
        else:  # all still run: move blind (or redraw) and fold their values in later
            optimizer.tell(f)
            if not np.isfinite(optimizer.get_state().best_f):
                optimizer.redraw()  # nothing known yet: more initial points, not a junk move
            pending = still_pending + [
                {"index": k, "trial": sources[k].number, "x": state.positions[k].tolist()}
                if k in fills
                else sources[k].number
                for k in running
            ]
            carried, cached = [], []
        return {
            **record,
            "state": optimizer.get_state().to_dict(),
            "pending": pending,
            "carried": carried,
            "cached": cached,
            "n_cached": record.get("n_cached", 0) + len(fills) - len(cached),
        }

    def _load(self, study: optuna.Study) -> dict[str, Any] | None:
        return study._storage.get_study_system_attrs(study._study_id).get(self._attr("state"))

    def _store(self, study: optuna.Study, record: dict[str, Any]) -> dict[str, Any]:
        """Write ``record`` unless a newer one is stored; return the stored one (re-read).

        Fills of the stored generation are merged: the stored record gains ``record``'s."""
        current = self._load(study)
        version = (record["run"], record["state"]["generation"])
        if current is None or version > (current["run"], current["state"]["generation"]):
            study._storage.set_study_system_attr(study._study_id, self._attr("state"), record)
            current = self._load(study)
        elif version == (current["run"], current["state"]["generation"]):
            have = current.get("cached", [])
            more = [e for e in record.get("cached", []) if e not in have]
            if more and current["state"] == record["state"]:
                merged = {**current, "cached": have + more}
                study._storage.set_study_system_attr(study._study_id, self._attr("state"), merged)
                current = self._load(study)
        assert current is not None
        return current


def _fitness(study: optuna.Study, trial: FrozenTrial) -> float:
    if trial.state != TrialState.COMPLETE or trial.value is None:
        return float("inf")
    return trial.value if study.direction == StudyDirection.MINIMIZE else -trial.value


class WOASampler(PopulationSampler):
    """Optuna sampler running :class:`~ppps_bench.optim.WOA` (one trial = one whale).

    Args:
        population_size, max_iter, variant, b: as for :class:`~ppps_bench.optim.WOA`;
            the schedules end after ``max_iter * population_size`` evaluations (trials and
            slots filled from earlier trials; set ``max_iter`` to about
            ``n_trials / population_size``).
        seed: seed of the optimizer and of the default independent sampler (int >= 0 or None).
        search_space: fixed search space, or None to infer it from the completed trials.
        independent_sampler: sampler of the fallbacks (default: a ``RandomSampler`` seeded per
            trial from ``seed``, see the module doc).
        warn_independent_sampling: warn once per fallback reason and on a restart.
    """

    _optimizer_cls = WOA
    _optimizer_params = ("population_size", "max_iter", "variant", "b")
    _parameter_constraints = PopulationSampler._constraints(WOA, _optimizer_params)

    def __init__(
        self,
        population_size: int = DEFAULTS["population_size"],
        max_iter: int = DEFAULTS["max_iter"],
        *,
        variant: str = WOA_MOVE["variant"],
        b: float = WOA_MOVE["b"],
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
    _parameter_constraints = PopulationSampler._constraints(PSO, _optimizer_params)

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

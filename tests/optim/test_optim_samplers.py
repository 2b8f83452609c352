"""WOASampler / PSOSampler driven through Optuna's APIs, checked against the direct optimizers."""

from __future__ import annotations

import inspect
import math
import time
import warnings
from collections import Counter

import numpy as np
import optuna
import pytest
from hydra.utils import instantiate
from optim_reference import (
    assert_no_repeats,
    cached_entries,
    record_of,
    reference,
    same_state,
    slot_of,
)
from optim_reference import best_per_generation as best_of
from optuna.distributions import CategoricalDistribution, FloatDistribution, IntDistribution
from optuna.trial import TrialState

from ppps_bench.optim import PSO, WOA, PSOSampler, WOASampler

optuna.logging.set_verbosity(optuna.logging.WARNING)

PAIRS = [(WOASampler, WOA), (PSOSampler, PSO)]
POP, GENS = 6, 5
LO, HI = np.array([-5.0, -3.0]), np.array([5.0, 4.0])
SPACE = {
    "x0": FloatDistribution(LO[0], HI[0]),
    "x1": FloatDistribution(LO[1], HI[1]),
}


def sphere(X):
    return np.sum((X - 1.0) ** 2, axis=1)


def params_of(trial):
    return np.array(
        [[trial.suggest_float("x0", LO[0], HI[0]), trial.suggest_float("x1", LO[1], HI[1])]]
    )


def objective(trial):
    return float(sphere(params_of(trial))[0])


def members(study, sampler_cls):
    key = sampler_cls.__name__
    return [t for t in study.trials if f"{key}:generation" in t.system_attrs]


def best_per_generation(study, sampler_cls):
    return best_of(study, sampler_cls, POP)


def direct_history(opt_cls, f=sphere, gens=GENS, seed=0):
    return opt_cls(POP, gens, seed=seed, nan_policy="inf").minimize(f, LO, HI).history


def sphere_of(params):
    return float(sphere(np.array([[params["x0"], params["x1"]]]))[0])


def ref_of(opt_cls, gens=GENS, max_iter=GENS, seed=0, f=sphere_of, **kwargs):
    """The slots handed out in ``gens`` generations (repeats are filled, not handed out)."""
    return reference(opt_cls, f, SPACE, gens, max_iter=max_iter, pop=POP, seed=seed, **kwargs)


@pytest.mark.parametrize(("sampler_cls", "opt_cls"), PAIRS)
def test_study_optimize_matches_direct_optimizer(sampler_cls, opt_cls):
    ref = ref_of(opt_cls)
    n = len(ref.handed)
    assert ref.cached  # the optimizer repeats points (WOA leader's spiral, PSO zero velocity)
    study = optuna.create_study(sampler=sampler_cls(POP, GENS, seed=0, search_space=SPACE))
    study.optimize(objective, n_trials=n)
    np.testing.assert_array_equal(best_per_generation(study, sampler_cls), direct_history(opt_cls))
    assert study.best_value == direct_history(opt_cls)[-1]
    # trial k evaluates the k-th slot that does not repeat an earlier trial's point
    assert [slot_of(t, sampler_cls) for t in study.trials] == ref.slots()
    assert set(cached_entries(study, sampler_cls)) == set(ref.cached)
    assert_no_repeats(study.trials)


@pytest.mark.parametrize(("sampler_cls", "opt_cls"), PAIRS)
def test_batched_ask_tell_matches_direct_optimizer(sampler_cls, opt_cls):
    study = optuna.create_study(sampler=sampler_cls(POP, GENS, seed=0, search_space=SPACE))
    opt = opt_cls(POP, GENS, seed=0).start(LO, HI)
    ref = ref_of(opt_cls)
    for g in range(GENS):
        trials = [study.ask(SPACE) for _ in range(ref.per_generation(g))]  # its new points
        X = np.array([[t.params["x0"], t.params["x1"]] for t in trials])
        np.testing.assert_array_equal(X, [x for h, _, x, _ in ref.handed if h == g])
        for t, x in zip(trials, X, strict=True):
            study.tell(t, float(sphere(x[None])[0]))
        opt.tell(sphere(opt.ask()))
    study.ask(SPACE)  # closes the last generation
    assert same_state(record_of(study, sampler_cls)["state"], opt.get_state())
    assert_no_repeats(study.trials)


def X_of(trials):
    return np.array([[t.params["x0"], t.params["x1"]] for t in trials])


def rows(X, ks=None):
    return {tuple(x) for k, x in enumerate(X) if ks is None or k in ks}


@pytest.mark.parametrize(("sampler_cls", "opt_cls"), PAIRS)
def test_trial_beyond_the_population_closes_the_generation_and_carries_running_owners(
    sampler_cls, opt_cls
):
    key, late = sampler_cls.__name__, 2
    study = optuna.create_study(sampler=sampler_cls(POP, GENS, seed=0, search_space=SPACE))
    opt = opt_cls(POP, GENS, seed=0, nan_policy="inf").start(LO, HI)
    gen0 = [study.ask(SPACE) for _ in range(POP)]
    X0 = opt.ask()
    y0 = sphere(X0)
    for k, t in enumerate(gen0):
        if k != late:
            study.tell(t, float(y0[k]))
    # slot `late` still runs: the next trial closes generation 0; that individual stays put
    opt.tell(np.where(np.arange(POP) == late, np.inf, y0), hold=[late])
    X1 = opt.ask()
    source = {tuple(x): gen0[k].number for k, x in enumerate(X0) if k != late}
    cached = [k for k in range(POP) if k != late and tuple(X1[k]) in source]
    new = [k for k in range(POP) if k != late and k not in cached]
    gen1 = [study.ask(SPACE) for _ in new]
    assert X1[late].tolist() == X0[late].tolist()
    np.testing.assert_array_equal(X_of(gen1), X1[new])
    attrs = [study.trials[t.number].system_attrs for t in gen1]
    assert [(a[f"{key}:generation"], a[f"{key}:index"]) for a in attrs] == [(1, k) for k in new]
    assert record_of(study, sampler_cls)["carried"] == [[late, gen0[late].number]]
    # repeats of generation 0's completed points are filled with their values
    assert record_of(study, sampler_cls)["cached"] == [[k, source[tuple(X1[k])]] for k in cached]
    # its value arrives during generation 1 and is told there
    study.tell(gen0[late], -1.0)
    y1 = sphere(X1)
    for t, k in zip(gen1, new, strict=True):
        study.tell(t, float(y1[k]))
    nxt = study.ask(SPACE)
    y1[late] = -1.0
    opt.tell(y1)
    X2 = opt.ask()
    first = next(k for k, x in enumerate(X2) if tuple(x) not in rows(X0) | rows(X1))
    assert [nxt.params["x0"], nxt.params["x1"]] == X2[first].tolist()
    assert opt.get_state().best_f == -1.0 == record_of(study, sampler_cls)["state"]["best_f"]
    assert record_of(study, sampler_cls)["carried"] == []
    assert not study.sampler.fallback_counts


@pytest.mark.parametrize(("sampler_cls", "opt_cls"), PAIRS)
def test_all_owners_running_moves_blind_and_folds_their_values_in_later(sampler_cls, opt_cls):
    # the first generation g >= 1 without repeats: a batch of POP trials takes all of it
    ref = ref_of(opt_cls)
    g = next(g for g in range(1, GENS) if ref.per_generation(g) == POP)
    study = optuna.create_study(sampler=sampler_cls(POP, GENS, seed=0, search_space=SPACE))
    study.optimize(objective, n_trials=sum(ref.per_generation(h) for h in range(g)))
    opt = opt_cls(POP, GENS, seed=0, nan_policy="inf").start(LO, HI)
    seen = set()
    for _ in range(g):
        seen |= rows(opt.ask())
        opt.tell(sphere(opt.ask()))
    X1 = opt.ask()
    gen1 = [study.ask(SPACE) for _ in range(POP)]  # a batch: all of generation g runs ...
    first2 = study.ask(SPACE)  # ... when this trial asks: a move without their values
    opt.tell(np.full(POP, np.inf))
    X2 = opt.ask()
    seen |= rows(X1)
    new2 = [k for k, x in enumerate(X2) if tuple(x) not in seen]
    np.testing.assert_array_equal(X_of(gen1), X1)
    assert [first2.params["x0"], first2.params["x1"]] == X2[new2[0]].tolist()
    assert record_of(study, sampler_cls)["pending"] == [t.number for t in gen1]
    y1 = sphere(X1)
    y1[3] = -1.0
    for t, v in zip(gen1, y1, strict=True):
        study.tell(t, float(v))
    rest2 = [study.ask(SPACE) for _ in new2[1:]]
    y2 = sphere(X2)
    for t, k in zip([first2, *rest2], new2, strict=True):
        study.tell(t, float(y2[k]))
    nxt = study.ask(SPACE)  # closes generation g + 1 after folding generation g in
    for k in range(POP):
        opt.tell_late(k, X1[k], y1[k])
    opt.tell(y2)
    seen |= rows(X2)
    X3 = opt.ask()
    new3 = [k for k, x in enumerate(X3) if tuple(x) not in seen]
    assert [nxt.params["x0"], nxt.params["x1"]] == X3[new3[0]].tolist()
    assert record_of(study, sampler_cls)["state"]["best_f"] == -1.0
    assert record_of(study, sampler_cls)["pending"] == []


@pytest.mark.parametrize("sampler_cls", [WOASampler, PSOSampler])
def test_batched_ask_before_any_result_redraws_instead_of_falling_back(sampler_cls):
    key = sampler_cls.__name__
    study = optuna.create_study(sampler=sampler_cls(POP, GENS, seed=0, search_space=SPACE))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no fallback warning
        trials = [study.ask(SPACE) for _ in range(2 * POP + 1)]
    attrs = [study.trials[t.number].system_attrs for t in trials]
    assert [a[f"{key}:generation"] for a in attrs] == [0] * POP + [1] * POP + [2]
    X = np.array([[t.params["x0"], t.params["x1"]] for t in trials])
    assert len(np.unique(X, axis=0)) == len(X)  # fresh draws, no move toward an unknown leader
    assert np.all((X >= LO) & (X <= HI))
    for t in trials:
        study.tell(t, objective(t))
    study.optimize(objective, n_trials=POP * 3)
    assert not study.sampler.fallback_counts
    # every value told late was folded in: the leader is the study's best
    assert record_of(study, sampler_cls)["state"]["best_f"] <= min(
        t.value for t in study.trials[: 2 * POP + 1]
    )


@pytest.mark.parametrize("sampler_cls", [WOASampler, PSOSampler])
def test_n_jobs_4_every_trial_comes_from_a_generation(sampler_cls):
    key, gens = sampler_cls.__name__, 30

    def slow_objective(trial):
        value = objective(trial)
        time.sleep(0.001 * (1 + trial.number % 3))  # 4 trials really are in flight
        return value

    # schedules over twice the trials: repeats filled from the cache also advance them, and a
    # population that has converged for good would fall back to independent sampling
    sampler = sampler_cls(POP, 2 * gens, seed=0, search_space=SPACE)
    study = optuna.create_study(sampler=sampler)
    study.optimize(slow_objective, n_trials=POP * gens, n_jobs=4)
    trials = study.trials
    assert_no_repeats(trials)
    slots = [(t.system_attrs[f"{key}:generation"], t.system_attrs[f"{key}:index"]) for t in trials]
    assert len(set(slots)) == len(trials)  # one trial per slot, none independent
    counts = Counter(g for g, _ in slots)
    assert all(counts[g] <= POP for g in counts)
    assert min(counts[g] for g in range(max(counts))) < POP  # running owners were carried
    assert not study.sampler.fallback_counts
    # generations overlapped: some trial finished after a trial of the next generation began
    gen = {t.number: g for t, (g, _) in zip(trials, slots, strict=True)}
    start = {g: min(t.datetime_start for t in trials if gen[t.number] == g) for g in counts}
    assert any(
        t.datetime_complete > start.get(gen[t.number] + 1, t.datetime_complete) for t in trials
    )
    assert study.best_value < 1.0  # sanity only: bench_optimizers.py --concurrency measures it


@pytest.mark.parametrize(("sampler_cls", "opt_cls"), PAIRS)
def test_failed_and_pruned_trials_count_as_inf(sampler_cls, opt_cls):
    def f_inf(X):
        y = sphere(X)
        return np.where((X[:, 0] > 2.0) | (X[:, 1] > 1.0), np.inf, y)

    def obj(trial):
        x = params_of(trial)
        if x[0, 0] > 2.0:
            raise optuna.TrialPruned
        if x[0, 1] > 1.0:
            return float("nan")  # Optuna marks it FAIL
        return float(sphere(x)[0])

    def f_params(p):
        return float(f_inf(np.array([[p["x0"], p["x1"]]]))[0])

    ref = ref_of(opt_cls, seed=1, f=f_params)  # failed points fill nothing: evaluated again
    study = optuna.create_study(sampler=sampler_cls(POP, GENS, seed=1, search_space=SPACE))
    study.optimize(obj, n_trials=len(ref.handed))
    assert [slot_of(t, sampler_cls) for t in study.trials] == ref.slots()
    states = {t.state for t in study.trials}
    assert {TrialState.PRUNED, TrialState.FAIL, TrialState.COMPLETE} <= states
    np.testing.assert_array_equal(
        best_per_generation(study, sampler_cls), direct_history(opt_cls, f_inf, seed=1)
    )


# resuming from SQLite with a new sampler instance: test_optim_sampler_repeats.py


def test_log_and_int_parameters():
    space = {
        "lr": FloatDistribution(1e-4, 1.0, log=True),
        "n": IntDistribution(1, 64, log=True),
        "k": IntDistribution(0, 10, step=2),
        "q": FloatDistribution(0.0, 1.0, step=0.25),
    }
    study = optuna.create_study(sampler=WOASampler(8, 3, seed=2, search_space=space))

    def obj(trial):
        lr = trial.suggest_float("lr", 1e-4, 1.0, log=True)
        n = trial.suggest_int("n", 1, 64, log=True)
        k = trial.suggest_int("k", 0, 10, step=2)
        q = trial.suggest_float("q", 0.0, 1.0, step=0.25)
        return (math.log10(lr) + 2) ** 2 + (n - 8) ** 2 + k + q

    study.optimize(obj, n_trials=8)
    lo = np.array([math.log(1e-4), math.log(0.5), -1.0, -0.125])
    hi = np.array([math.log(1.0), math.log(64.5), 11.0, 1.125])
    X = WOA(8, 3, seed=2).start(lo, hi).ask()  # generation 0 in the internal box
    for t, x in zip(study.trials, X, strict=True):
        assert t.params["lr"] == pytest.approx(math.exp(x[0]), rel=1e-12)
        assert t.params["n"] == min(max(round(math.exp(x[1])), 1), 64)
        assert t.params["k"] == 2 * min(max(round(x[2] / 2), 0), 5)
        assert t.params["q"] == 0.25 * min(max(round(x[3] / 0.25), 0), 4)
        assert isinstance(t.params["n"], int) and isinstance(t.params["k"], int)


def test_log_scale_search_converges_in_log_space():
    space = {"lr": FloatDistribution(1e-6, 1.0, log=True)}
    study = optuna.create_study(sampler=WOASampler(10, 30, seed=0, search_space=space))
    study.optimize(
        lambda t: (math.log10(t.suggest_float("lr", 1e-6, 1.0, log=True)) + 3.0) ** 2,
        n_trials=300,
    )
    assert study.best_params["lr"] == pytest.approx(1e-3, rel=1e-3)


def test_categorical_falls_back_with_warning():
    sampler = WOASampler(POP, GENS, seed=0, search_space=SPACE)
    study = optuna.create_study(sampler=sampler)

    def obj(trial):
        c = trial.suggest_categorical("c", ["a", "b"])
        return objective(trial) + (c == "b")

    with pytest.warns(UserWarning, match="'c'.*RandomSampler"):
        study.optimize(obj, n_trials=POP)
    assert {t.params["c"] for t in study.trials} <= {"a", "b"}
    X = WOA(POP, GENS, seed=0).start(LO, HI).ask()
    np.testing.assert_array_equal([[t.params["x0"], t.params["x1"]] for t in study.trials], X)


def test_inferred_search_space_starts_after_first_trial():
    study = optuna.create_study(sampler=PSOSampler(POP, GENS, seed=0))
    study.optimize(objective, n_trials=1 + POP * 2)
    key = "PSOSampler:generation"
    assert key not in study.trials[0].system_attrs
    gens = [t.system_attrs[key] for t in study.trials[1:]]
    assert gens[:POP] == [0] * POP and gens == sorted(gens) and gens[-1] <= 2
    assert len({slot_of(t, PSOSampler) for t in study.trials[1:]}) == 2 * POP


@pytest.mark.parametrize("sampler_cls", [WOASampler, PSOSampler])
def test_inferred_space_with_categorical_warns(sampler_cls):
    study = optuna.create_study(sampler=sampler_cls(POP, GENS, seed=0))

    def obj(trial):
        trial.suggest_categorical("c", [1, 2])
        return objective(trial)

    with pytest.warns(UserWarning, match="float and int parameters only"):
        study.optimize(obj, n_trials=3)
    assert isinstance(study.trials[2].distributions["c"], CategoricalDistribution)


@pytest.mark.parametrize("sampler_cls", [WOASampler, PSOSampler])
def test_seed_reproducible(sampler_cls):
    def run(seed):
        study = optuna.create_study(sampler=sampler_cls(POP, GENS, seed=seed))
        study.optimize(objective, n_trials=20)
        return [t.params for t in study.trials]

    assert run(3) == run(3)
    assert run(3) != run(4)


def test_maximize_is_negated_minimize():
    study = optuna.create_study(
        direction="maximize", sampler=WOASampler(POP, GENS, seed=0, search_space=SPACE)
    )
    study.optimize(lambda t: -objective(t), n_trials=len(ref_of(WOA).handed))
    np.testing.assert_array_equal(best_of(study, WOASampler, POP, sign=-1.0), direct_history(WOA))


@pytest.mark.parametrize("search_space", [SPACE, None])
def test_multi_objective_rejected(search_space):
    sampler = WOASampler(POP, seed=0, search_space=search_space)
    study = optuna.create_study(directions=["minimize", "minimize"], sampler=sampler)
    with pytest.raises(ValueError, match="multi-objective"):
        study.optimize(lambda t: (objective(t), 0.0), n_trials=1, catch=())
    trial = study._storage.get_trial(study._storage.create_new_trial(study._study_id))
    with pytest.raises(ValueError, match="multi-objective"):
        sampler.sample_independent(study, trial, "x0", SPACE["x0"])


def test_population_mismatch_on_resume_raises(tmp_path):
    url = f"sqlite:///{tmp_path / 'm.db'}"
    study = optuna.create_study(
        study_name="m", storage=url, sampler=WOASampler(POP, seed=0, search_space=SPACE)
    )
    study.optimize(objective, n_trials=2)
    study = optuna.load_study(
        study_name="m", storage=url, sampler=WOASampler(POP + 1, seed=0, search_space=SPACE)
    )
    with pytest.raises(ValueError, match="population_size"):
        study.optimize(objective, n_trials=1)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"population_size": 0}, "population_size"),
        ({"population_size": True}, "population_size"),  # a bool is not a count
        ({"max_iter": -1}, "max_iter"),
        ({"seed": -2}, "seed"),
    ],
)
@pytest.mark.parametrize("sampler_cls", [WOASampler, PSOSampler])
def test_bad_sampler_args_raise_at_construction(sampler_cls, kwargs, name):
    with pytest.raises(ValueError, match=name):
        sampler_cls(**kwargs)


def test_hydra_instantiate_from_plain_kwargs():
    def make(target, **kwargs):
        cfg = {"_target_": f"ppps_bench.optim.{target}", **kwargs}
        return instantiate(cfg, _execution_whitelist_="ppps_bench.optim.*")

    woa = make("WOASampler", population_size=6, max_iter=10, variant="whole_vector", seed=1)
    pso = make("PSOSampler", population_size=6, w=0.9, w_end=0.4, c1=2.0, c2=2.0, seed=1)
    opt = make("WOA", population_size=6, max_iter=10, tol=1e-5, seed=0)
    assert isinstance(woa, WOASampler) and woa.variant == "whole_vector"
    assert isinstance(pso, PSOSampler) and pso.w_end == 0.4
    assert isinstance(opt, WOA) and opt.tol == 1e-5
    study = optuna.create_study(sampler=woa)
    study.optimize(objective, n_trials=8)
    assert len(study.trials) == 8


def test_lowest_numbered_trial_owns_a_duplicated_individual():
    # Simulates a worker of another process that lost a write race and claimed individual 0 too.
    key = "WOASampler"
    study = optuna.create_study(sampler=WOASampler(POP, GENS, seed=0, search_space=SPACE))
    trials = [study.ask(SPACE) for _ in range(POP)]
    owner = study.trials[trials[0].number]
    dup_id = study._storage.create_new_trial(study._study_id)
    for name in ("slot", "generation", "index"):
        attr = f"{key}:{name}"
        study._storage.set_trial_system_attr(dup_id, attr, owner.system_attrs[attr])
    for name, value in owner.params.items():
        study._storage.set_trial_param(
            dup_id,
            name,
            owner.distributions[name].to_internal_repr(value),
            owner.distributions[name],
        )
    study._storage.set_trial_state_values(dup_id, TrialState.COMPLETE, [-1000.0])
    for t in trials:
        study.tell(t, objective(t))
    study.optimize(objective, n_trials=len(ref_of(WOA).handed) - POP)
    # the owner's value, never the duplicate's: as owner and as the source of later repeats
    np.testing.assert_array_equal(best_per_generation(study, WOASampler), direct_history(WOA))
    assert dup_id not in cached_entries(study, WOASampler).values()


@pytest.mark.parametrize(("sampler_cls", "opt_cls"), PAIRS)
def test_sampler_exposes_every_algorithm_parameter(sampler_cls, opt_cls):
    run_control = {"tol", "stall_iter", "stall_tol", "nan_policy", "self"}
    opt_params = set(inspect.signature(opt_cls).parameters) - run_control
    sampler_params = set(inspect.signature(sampler_cls).parameters)
    assert opt_params <= sampler_params
    assert set(sampler_cls._optimizer_params) | {"seed"} == opt_params
    defaults = {k: v.default for k, v in inspect.signature(sampler_cls).parameters.items()}
    made = sampler_cls()._make_optimizer()
    assert all(getattr(made, k) == defaults[k] for k in sampler_cls._optimizer_params)

"""WOASampler / PSOSampler never hand out a point a COMPLETE trial already evaluated.

A repeated slot takes the earlier trial's value (the objective is deterministic in its
parameters), so the optimizer runs exactly as the direct optimizer that evaluates every point.
"""

from __future__ import annotations

import math
import re
import time
import warnings

import numpy as np
import optuna
import pytest
from optim_reference import (
    assert_no_repeats,
    attr,
    cached_entries,
    key_of,
    record_of,
    reference,
    same_state,
    slot_of,
    trial_key,
)
from optuna.distributions import FloatDistribution, IntDistribution
from optuna.trial import TrialState

from ppps_bench.optim import PSO, WOA, PSOSampler, WOASampler
from ppps_bench.optim._space import BoxSpace

optuna.logging.set_verbosity(optuna.logging.WARNING)

PAIRS = [(WOASampler, WOA), (PSOSampler, PSO)]
POP, GENS = 6, 6
SPACES = {
    "float": {"x0": FloatDistribution(-5.0, 5.0), "x1": FloatDistribution(-3.0, 4.0)},
    # an int and a log parameter: the int rounds and the float clips to a bound
    "mixed": {
        "x": FloatDistribution(-5.0, 5.0),
        "n": IntDistribution(-3, 3),
        "lr": FloatDistribution(1e-3, 1.0, log=True),
    },
    # every parameter on a grid: distinct internal points round onto the same values
    "discrete": {
        "n": IntDistribution(-5, 5),
        "k": IntDistribution(0, 10, step=2),
        "q": FloatDistribution(0.0, 1.0, step=0.25),
    },
}


def f_of(space):
    """Deterministic objective of the parameters (1 is the optimum of every linear one)."""

    def f(params):
        return sum(
            (math.log10(v) + 1.0) ** 2 if space[n].log else (v - 1.0) ** 2
            for n, v in params.items()
        )

    return f


def objective_of(space, sleep=0.0):
    f = f_of(space)

    def objective(trial):
        value = f({n: trial._suggest(n, d) for n, d in space.items()})
        if sleep:
            time.sleep(sleep * (1 + trial.number % 3))
        return value

    return objective


def ref_of(opt_cls, space, gens=GENS + 6, seed=0, **kwargs):
    return reference(opt_cls, f_of(space), space, gens, max_iter=GENS, pop=POP, seed=seed, **kwargs)


# ----- one worker: the direct optimizer's run, repeats filled from earlier trials ----------------
@pytest.mark.parametrize("space_name", list(SPACES))
@pytest.mark.parametrize(("sampler_cls", "opt_cls"), PAIRS)
def test_repeats_are_filled_and_the_run_is_bit_identical_to_the_direct_optimizer(
    sampler_cls, opt_cls, space_name
):
    space = SPACES[space_name]
    ref = ref_of(opt_cls, space)
    n = ref.handed_before(GENS)
    assert ref.cached_before(GENS)  # the optimizer does repeat itself here
    sampler = sampler_cls(POP, GENS, seed=0, search_space=space)
    study = optuna.create_study(sampler=sampler)
    study.optimize(objective_of(space), n_trials=n)
    trials = study.trials
    assert_no_repeats(trials)
    assert all(t.state == TrialState.COMPLETE for t in trials)
    # trial i evaluates the i-th slot that no earlier trial evaluated, at its exact point
    assert [slot_of(t, sampler_cls) for t in trials] == ref.slots(n)
    for t, (_, _, x, params) in zip(trials, ref.handed, strict=False):
        assert attr(t, sampler_cls, "x") == x.tolist() and t.params == params
    assert not sampler.fallback_counts
    # the next trial closes the last generation (and those that repeat only earlier points,
    # up to a few: a converged population then falls back): the state is the direct
    # optimizer's, bit for bit, after as many generations (the told fitness was the direct one)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r".*reason 'repeats'")
        study.ask(space)
    assert set(sampler.fallback_counts) <= {"repeats"}
    record = record_of(study, sampler_cls)
    told = record["state"]["generation"]
    assert told >= GENS
    assert same_state(record["state"], ref.states[told - 1])
    # every other slot was filled with the value of the trial that evaluated its values
    cached = cached_entries(study, sampler_cls)
    assert set(ref.cached_before(told)) <= set(cached) <= set(ref.cached_before(told + 1))
    for slot, source in cached.items():
        assert source == ref.source[slot]
    assert record["n_cached"] == len(ref.cached_before(told))  # filled slots told so far
    assert sampler.repeats_avoided == len(cached)


def test_maximized_study_fills_repeats_with_the_same_values():
    space = SPACES["discrete"]
    ref = ref_of(WOA, space)
    sampler = WOASampler(POP, GENS, seed=0, search_space=space)
    study = optuna.create_study(direction="maximize", sampler=sampler)
    objective = objective_of(space)
    study.optimize(lambda t: -objective(t), n_trials=ref.handed_before(GENS))
    study.ask(space)
    record = record_of(study, WOASampler)
    assert same_state(record["state"], ref.states[record["state"]["generation"] - 1])
    assert_no_repeats(study.trials)


# ----- a repeat of a trial that still runs --------------------------------------------------------
def test_repeat_of_a_running_trial_waits_for_its_value_like_a_running_owner():
    space = {"a": IntDistribution(0, 3), "b": IntDistribution(0, 3)}
    f = f_of(space)
    box = BoxSpace(space)

    def grid_points(seed):
        X = WOA(POP, 5, seed=seed).start(box.lower, box.upper).ask()
        return {key_of(box.to_params(x)) for x in X}

    seed = next(s for s in range(100) if len(grid_points(s)) < POP)  # two whales, one point
    opt = WOA(POP, 5, seed=seed, nan_policy="inf").start(box.lower, box.upper)
    X0 = opt.ask()
    keys = [key_of(box.to_params(x)) for x in X0]
    k = next(k for k in range(POP) if keys[k] in keys[:k])  # repeats slot j
    j = keys.index(keys[k])
    study = optuna.create_study(sampler=WOASampler(POP, 5, seed=seed, search_space=space))
    asked = [study.ask(space) for _ in range(len(set(keys)))]  # a batch: all still run
    batch = [study.trials[t.number] for t in asked]
    assert len({trial_key(t) for t in batch}) == len(batch)  # no point twice
    assert [slot_of(t, WOASampler)[1] for t in batch] == sorted(
        keys.index(key) for key in set(keys)
    )
    source = next(t for t in batch if slot_of(t, WOASampler) == (0, j))
    assert [k, source.number] in record_of(study, WOASampler)["cached"]
    for t in batch:
        if t.number != source.number:
            study.tell(t.number, f(t.params))
    # the next trial closes generation 0: slot j runs, so slot k (its values) is held with it
    nxt = study.ask(space)
    y = np.array([f(box.to_params(x)) for x in X0])
    held = [i for i in range(POP) if keys[i] == keys[j]]
    y[held] = np.inf
    opt.tell(y, hold=held)
    record = record_of(study, WOASampler)
    assert same_state(record["state"], opt.get_state())
    assert record["carried"] == [[j, source.number]]
    # (then the fills of generation 1 that nxt found: repeats of generation 0)
    assert record["cached"][: len(held) - 1] == [[i, source.number] for i in held if i != j]
    X1 = opt.ask()
    assert X1[k].tolist() == X0[k].tolist()
    # its value arrives and fills both slots when generation 1 is told
    study.tell(source.number, f(source.params))
    study.tell(nxt, f(nxt.params))
    done = {trial_key(t) for t in study.trials if t.state == TrialState.COMPLETE}
    rest = len({key_of(box.to_params(x)) for x in X1} - done)
    study.optimize(lambda t: f({n: t._suggest(n, d) for n, d in space.items()}), n_trials=rest)
    study.ask(space)
    opt.tell(np.array([f(box.to_params(x)) for x in X1]))
    record = record_of(study, WOASampler)
    assert record["state"]["generation"] == 2
    assert same_state(record["state"], opt.get_state())
    assert_no_repeats(study.trials)


# ----- concurrent workers -----------------------------------------------------------------------
@pytest.mark.parametrize("space_name", ["float", "discrete"])
@pytest.mark.parametrize("sampler_cls", [WOASampler, PSOSampler])
def test_n_jobs_3_never_repeats_a_complete_point(sampler_cls, space_name):
    space, n = SPACES[space_name], POP * GENS
    sampler = sampler_cls(POP, GENS, seed=0, search_space=space)
    study = optuna.create_study(sampler=sampler)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r".*reason 'repeats'")  # converged: fine
        study.optimize(objective_of(space, sleep=0.001), n_trials=n, n_jobs=3)
    trials = study.trials
    assert len(trials) == n and all(t.state == TrialState.COMPLETE for t in trials)
    assert_no_repeats(trials)
    slots = [slot_of(t, sampler_cls) for t in trials if slot_of(t, sampler_cls) is not None]
    assert len(set(slots)) == len(slots)
    assert set(sampler.fallback_counts) <= {"repeats"}
    assert len(trials) - len(slots) == sampler.fallback_counts["repeats"] // len(space)


# ----- resume ------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("sampler_cls", "opt_cls", "space_name"),
    [(WOASampler, WOA, "discrete"), (PSOSampler, PSO, "float")],
)
def test_sqlite_resume_with_new_sampler_continues_identically(
    tmp_path, sampler_cls, opt_cls, space_name
):
    space = SPACES[space_name]
    ref = ref_of(opt_cls, space)
    # stop after a trial that saw a filled slot of its generation, before the generation ends
    stop = next(
        i + 1
        for i, (g, _, _, _) in enumerate(ref.handed)
        if ref.handed[i + 1][0] == g and any(ref.source[c] < i for c in ref.cached if c[0] == g)
    )
    gens = ref.handed[stop][0] + 2  # the rest of that generation, and one more
    url = f"sqlite:///{tmp_path / 'resume.db'}"
    first = optuna.create_study(
        study_name="r", storage=url, sampler=sampler_cls(POP, GENS, seed=0, search_space=space)
    )
    first.optimize(objective_of(space), n_trials=stop)
    assert record_of(first, sampler_cls)["cached"]  # the stored run holds filled slots
    del first
    sampler = sampler_cls(POP, GENS, seed=99, search_space=space)  # a new process
    resumed = optuna.load_study(study_name="r", storage=url, sampler=sampler)
    resumed.optimize(objective_of(space), n_trials=ref.handed_before(gens) - stop)
    trials = resumed.trials
    assert [slot_of(t, sampler_cls) for t in trials] == ref.slots(ref.handed_before(gens))
    assert_no_repeats(trials)
    resumed.ask(space)
    record = record_of(resumed, sampler_cls)
    assert same_state(record["state"], ref.states[record["state"]["generation"] - 1])


# ----- a population that proposes nothing new ---------------------------------------------------
@pytest.mark.parametrize("sampler_cls", [WOASampler, PSOSampler])
def test_population_that_only_repeats_falls_back_once_it_stalls(sampler_cls):
    space = {"n": IntDistribution(0, 4)}  # five points for six individuals
    sampler = sampler_cls(POP, 3, seed=0, search_space=space)
    study = optuna.create_study(sampler=sampler)
    objective = objective_of(space)
    with warnings.catch_warnings(record=True) as records:
        warnings.simplefilter("always")
        study.optimize(objective, n_trials=5)
        assert_no_repeats(study.trials)  # the five points: from the population or the fallback
        assert {t.params["n"] for t in study.trials} == set(range(5))
        before = record_of(study, sampler_cls)["state"]["generation"]
        study.optimize(objective, n_trials=3)  # nothing new is left to propose
    after = record_of(study, sampler_cls)["state"]["generation"]
    # a few all-filled generations per trial (max(3, ceil(24 / 6)) = 4), then the fallback
    assert sampler._filled_generations == 4
    assert after - before <= 3 * (1 + 4)
    assert sampler.fallback_counts["repeats"] >= 3
    assert set(sampler.fallback_counts) == {"repeats"}
    messages = [str(w.message) for w in records if "reason 'repeats'" in str(w.message)]
    assert len(messages) == 1 and re.search("already evaluated", messages[0])
    assert all(slot_of(t, sampler_cls) is None for t in study.trials[5:])


# ----- fallback draws of workers seeded alike ---------------------------------------------------
@pytest.mark.parametrize("sampler_cls", [WOASampler, PSOSampler])
def test_workers_seeded_alike_draw_different_fallback_points(sampler_cls):
    # two processes' samplers, one study: each first trial falls back ("startup", no space yet)
    storage = optuna.storages.InMemoryStorage()
    studies = [
        optuna.create_study(study_name="s", storage=storage, sampler=sampler_cls(POP, seed=0)),
        optuna.load_study(study_name="s", storage=storage, sampler=sampler_cls(POP, seed=0)),
    ]
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r".*reason 'startup'")
        trials = [s.ask() for s in studies]
        points = [(t.suggest_float("x", 0, 1), t.suggest_int("n", 0, 10**6)) for t in trials]
        assert points[0] != points[1]  # a seeded RandomSampler would draw one point twice
        # ... and the draws depend on the seed and the trial number only: reproducible
        again = optuna.create_study(sampler=sampler_cls(POP, seed=0)).ask()
        assert (again.suggest_float("x", 0, 1), again.suggest_int("n", 0, 10**6)) == points[0]

"""WOASampler / PSOSampler under crashes, cancellations, range changes, fallbacks, processes."""

from __future__ import annotations

import re
import subprocess
import sys
import textwrap
import time
import warnings
from collections import Counter
from pathlib import Path

import numpy as np
import optuna
import pytest
from optim_reference import assert_no_repeats, attr, reference, slot_of
from optuna.distributions import CategoricalDistribution, FloatDistribution, IntDistribution
from optuna.trial import TrialState

from ppps_bench.optim import CANCELLED_ATTR, PSO, WOA, PSOSampler, WOASampler

optuna.logging.set_verbosity(optuna.logging.WARNING)

PAIRS = [(WOASampler, WOA), (PSOSampler, PSO)]
POP, GENS = 6, 5
LO, HI = np.array([-5.0, -3.0]), np.array([5.0, 4.0])
SPACE = {"x0": FloatDistribution(LO[0], HI[0]), "x1": FloatDistribution(LO[1], HI[1])}


def sphere(X):
    return np.sum((X - 1.0) ** 2, axis=1)


def objective(trial):
    x = [trial.suggest_float("x0", LO[0], HI[0]), trial.suggest_float("x1", LO[1], HI[1])]
    return float(sphere(np.array([x]))[0])


def point(trial):
    return [trial.params["x0"], trial.params["x1"]]


def sphere_of(params):
    return float(sphere(np.array([[params["x0"], params["x1"]]]))[0])


def handed(opt_cls, gens=GENS, **kwargs):
    """The direct optimizer's slots a sampler hands out (repeats are filled from earlier
    trials); ``inf_at``: slots told +inf, ``hold(g, k)``: slots held running."""
    return reference(opt_cls, sphere_of, SPACE, gens, max_iter=GENS, pop=POP, **kwargs)


# ----- a worker process dies; Optuna's heartbeat fails its trial ---------------------------------
@pytest.mark.slow  # a subprocess or several
@pytest.mark.filterwarnings("ignore:Heartbeat of storage is supposed to be used with Study")
def test_dead_worker_is_failed_by_the_heartbeat_and_its_slot_counts_as_inf(tmp_path):
    url = f"sqlite:///{tmp_path / 'crash.db'}"

    def storage():
        return optuna.storages.RDBStorage(url, heartbeat_interval=1, grace_period=1)

    dead = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        for sampler_cls, _ in PAIRS:
            name = sampler_cls.__name__
            sampler = sampler_cls(POP, GENS, seed=0, search_space=SPACE)
            study = optuna.create_study(study_name=name, storage=storage(), sampler=sampler)
            study.optimize(objective, n_trials=2)  # slots 0 and 1
            trial = study.ask(SPACE)  # slot 2, then its process dies: the heartbeat stops
            study._storage.record_heartbeat(trial._trial_id)
            dead[name] = trial.number
        time.sleep(2.1)  # > grace_period (SQLite's clock has one-second resolution)
        for sampler_cls, opt_cls in PAIRS:
            name = sampler_cls.__name__
            sampler = sampler_cls(POP, GENS, seed=123, search_space=SPACE)  # a new process
            study = optuna.load_study(study_name=name, storage=storage(), sampler=sampler)
            ref = handed(opt_cls, inf_at=[(0, 2)])
            study.optimize(objective, n_trials=len(ref.handed) - 3)  # fails stale trials first
            trials = study.trials
            assert trials[dead[name]].state == TrialState.FAIL
            assert [slot_of(t, sampler_cls) for t in trials] == ref.slots()
            complete = [t for t in trials if t.state == TrialState.COMPLETE]
            assert len({slot_of(t, sampler_cls) for t in complete}) == len(trials) - 1
            # exactly the direct optimizer's points with +inf at the dead slot, which is not
            # evaluated again, and no point evaluated twice (repeats take earlier values)
            np.testing.assert_array_equal(
                [point(t) for t in complete], np.delete(ref.points(), 2, axis=0)
            )
            assert_no_repeats(trials)
            assert not sampler.fallback_counts


@pytest.mark.parametrize(("sampler_cls", "opt_cls"), PAIRS)
def test_running_trial_that_never_finishes_blocks_nothing(sampler_cls, opt_cls):
    study = optuna.create_study(sampler=sampler_cls(POP, GENS, seed=0, search_space=SPACE))
    study.optimize(objective, n_trials=2)
    study.ask(SPACE)  # slot 2 runs forever (no heartbeat): that individual stays put
    ref = handed(opt_cls, hold=lambda g, k: k == 2)
    study.optimize(objective, n_trials=len(ref.handed) - 2)
    complete = [t for t in study.trials if t.state == TrialState.COMPLETE]
    assert [slot_of(t, sampler_cls) for t in complete] == ref.slots()
    np.testing.assert_array_equal([point(t) for t in complete], ref.points())
    assert_no_repeats(study.trials)
    assert not study.sampler.fallback_counts


# ----- a runner cancels a trial it asked but cannot run ------------------------------------------
@pytest.mark.parametrize(("sampler_cls", "opt_cls"), PAIRS)
def test_cancelled_trial_gives_its_slot_to_the_next_trial(sampler_cls, opt_cls):
    study = optuna.create_study(sampler=sampler_cls(POP, GENS, seed=0, search_space=SPACE))
    study.optimize(objective, n_trials=2)
    cancelled = study.ask(SPACE)  # slot 2; the budget is used up: the runner cancels it
    study._storage.set_trial_system_attr(cancelled._trial_id, CANCELLED_ATTR, True)
    study.tell(cancelled, state=TrialState.FAIL)
    ref = handed(opt_cls)
    study.optimize(objective, n_trials=len(ref.handed) - 2)  # a later session
    members = [t for t in study.trials if t.number != cancelled.number]
    assert attr(members[2], sampler_cls, "index") == 2
    assert point(members[2]) == point(cancelled)  # the same individual, no +inf wasted
    assert [slot_of(t, sampler_cls) for t in members] == ref.slots()
    np.testing.assert_array_equal([point(t) for t in members], ref.points())
    assert_no_repeats(study.trials)


@pytest.mark.parametrize(("sampler_cls", "opt_cls"), PAIRS)
def test_cancelled_carried_trial_gives_its_slot_to_the_next_trial(sampler_cls, opt_cls):
    study = optuna.create_study(sampler=sampler_cls(POP, GENS, seed=0, search_space=SPACE))
    gen0 = [study.ask(SPACE) for _ in range(POP)]
    for t in gen0[:-1]:
        study.tell(t, objective(t))
    nxt = study.ask(SPACE)  # closes generation 0 while slot 5 runs: it is carried
    study._storage.set_trial_system_attr(gen0[-1]._trial_id, CANCELLED_ATTR, True)
    study.tell(gen0[-1], state=TrialState.FAIL)
    study.tell(nxt, objective(nxt))
    ref = handed(opt_cls, hold=lambda g, k: (g, k) == (0, POP - 1))
    study.optimize(objective, n_trials=len(ref.handed) - POP)
    members = [t for t in study.trials if t.number != gen0[-1].number]
    slot5 = members[ref.slots().index((1, POP - 1))]
    assert point(slot5) == point(gen0[-1])  # slot 5 of generation 1: its point
    assert [slot_of(t, sampler_cls) for t in members] == ref.slots()
    np.testing.assert_array_equal([point(t) for t in members], ref.points())


@pytest.mark.parametrize(("sampler_cls", "opt_cls"), PAIRS)
def test_trial_that_fails_before_suggesting_its_values_gives_its_slot_back(sampler_cls, opt_cls):
    def obj(trial):
        x0 = trial.suggest_float("x0", LO[0], HI[0])  # takes slot 2 at trial 2 ...
        if trial.number == 2:
            raise RuntimeError("worker lost before suggesting x1")  # ... but evaluates nothing
        return float(sphere(np.array([[x0, trial.suggest_float("x1", LO[1], HI[1])]]))[0])

    study = optuna.create_study(sampler=sampler_cls(POP, GENS, seed=0, search_space=SPACE))
    ref = handed(opt_cls)
    study.optimize(obj, n_trials=len(ref.handed) + 1, catch=(RuntimeError,))
    assert study.trials[2].state == TrialState.FAIL
    members = [t for t in study.trials if t.number != 2]
    assert attr(members[2], sampler_cls, "index") == 2
    np.testing.assert_array_equal([point(t) for t in members], ref.points())


# ----- search space changes and fallbacks --------------------------------------------------------
def ranged(low, high):
    def obj(trial):
        return (trial.suggest_float("x", low, high) - 1) ** 2 + (
            trial.suggest_int("y", low, high) - 1
        ) ** 2

    return obj


@pytest.mark.parametrize(("sampler_cls", "opt_cls"), PAIRS)
def test_range_change_restarts_the_population_in_the_new_space(sampler_cls, opt_cls):
    sampler = sampler_cls(POP, 10, seed=0)
    study = optuna.create_study(sampler=sampler)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        study.optimize(ranged(0, 10), n_trials=30)
    with pytest.warns(UserWarning, match=r"search space changed \(parameters \['x', 'y'\]\)"):
        study.optimize(ranged(2, 5), n_trials=30)
    later = study.trials[30:]
    assert [attr(t, sampler_cls, "run") for t in later] == [0] + [1] * 29
    assert all(2 <= t.params["x"] <= 5 and 2 <= t.params["y"] <= 5 for t in later)
    assert sampler.restarts == 1
    # run 1 is a fresh population in the new box (-0.5 and +0.5 around the int range of y)
    gen0 = np.array([attr(t, sampler_cls, "x") for t in later[1 : 1 + POP]])
    assert np.all((gen0 >= [2.0, 1.5]) & (gen0 <= [5.0, 5.5]))
    record = study._storage.get_study_system_attrs(study._study_id)[
        f"{sampler.__class__.__name__}:state"
    ]
    assert record["run"] == 1 and record["state"]["generation"] >= 4
    assert (
        sum(sampler.fallback_counts.values())
        == sampler.fallback_counts["startup"] + (sampler.fallback_counts["search-space change"])
    )


def reasons_warned(records):
    return Counter(
        re.search(r"reason '([^']+)'", str(w.message)).group(1)
        for w in records
        if "reason '" in str(w.message)
    )


def test_every_fallback_reason_is_warned_once_and_counted():
    sampler = WOASampler(POP, GENS, seed=0)

    def obj(trial):
        x = trial.suggest_float("x", -1, 1)
        trial.suggest_categorical("c", ["a", "b"])
        if trial.number % 2:
            trial.suggest_float("z", 0, 1)  # conditional: never in the intersection
        return x**2

    study = optuna.create_study(sampler=sampler)
    with warnings.catch_warnings(record=True) as records:
        warnings.simplefilter("always")
        study.optimize(obj, n_trials=12)
        study.enqueue_trial({"x": 0.5})
        study.optimize(lambda t: obj(t) + t.suggest_float("w", 0, 1), n_trials=1)
    assert reasons_warned(records) == {
        "startup": 1,
        "categorical": 1,
        "not in search space": 1,
        "enqueued": 1,
    }
    assert sampler.fallback_counts == {
        "startup": 1,  # x of trial 0
        "categorical": 13,  # c of every trial
        "not in search space": 6,  # z of the odd trials 1..11
        "enqueued": 1,  # w of the enqueued trial 12 (x fixed, c categorical)
    }
    message = next(str(w.message) for w in records if "'categorical'" in str(w.message))
    assert "'c' (CategoricalDistribution) is sampled by RandomSampler" in message
    assert attr(study.trials[12], WOASampler, "generation") is None  # enqueued: no slot
    assert all(attr(t, WOASampler, "generation") is not None for t in study.trials[1:12])


def test_no_warning_when_disabled():
    study = optuna.create_study(sampler=WOASampler(POP, seed=0, warn_independent_sampling=False))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        study.optimize(
            lambda t: t.suggest_float("x", 0, 1) + len(t.suggest_categorical("c", ["a"])),
            n_trials=3,
        )
    assert study.sampler.fallback_counts["startup"] == 1


@pytest.mark.parametrize("sampler_cls", [WOASampler, PSOSampler])
def test_sample_relative_leaves_categoricals_to_the_independent_sampler(sampler_cls):
    space = {
        "x": FloatDistribution(-1, 1),
        "c": CategoricalDistribution(["a", "b"]),
        "one": IntDistribution(3, 3),
    }
    sampler = sampler_cls(POP, seed=0)
    study = optuna.create_study(sampler=sampler)
    trial = study._storage.get_trial(study._storage.create_new_trial(study._study_id))
    with pytest.warns(UserWarning, match="reason 'categorical'"):
        params = sampler.sample_relative(study, trial, space)
    assert list(params) == ["x", "c", "one"]
    assert params["c"] in ("a", "b") and params["one"] == 3 and -1 <= params["x"] <= 1
    assert attr(study.trials[0], sampler_cls, "generation") == 0
    assert sampler.fallback_counts == {"categorical": 1}


# ----- several processes on one SQLite study -----------------------------------------------------
WORKER = textwrap.dedent(
    """
    import sys, time, warnings
    import optuna
    from optuna.distributions import FloatDistribution, IntDistribution
    from ppps_bench.optim import {cls}
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    space = {space}
    study = optuna.load_study(
        study_name="p", storage=sys.argv[1], sampler={cls}(6, 20, seed=0, search_space=space)
    )
    def objective(trial):
        x = [trial._suggest(name, d) for name, d in space.items()]
        time.sleep(0.01)
        return sum((v - 1.0) ** 2 for v in x)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)  # no fallback in any worker, but ...
        warnings.filterwarnings("ignore", message=".*reason 'repeats'")  # ... once converged
        study.optimize(objective, n_trials=int(sys.argv[2]))
    """
)
WORKER_SPACES = {
    "float": '{"x0": FloatDistribution(-5.0, 5.0), "x1": FloatDistribution(-3.0, 4.0)}',
    # on a grid: distinct points of the population round onto the same values
    "discrete": '{"n": IntDistribution(-5, 5), "k": IntDistribution(0, 10, step=2)}',
}


@pytest.mark.parametrize(
    ("sampler_cls", "space"),
    [
        pytest.param(WOASampler, "discrete", marks=pytest.mark.slow),
        pytest.param(PSOSampler, "float", marks=pytest.mark.slow),
    ],
)
def test_processes_share_one_sqlite_study(tmp_path, sampler_cls, space):
    url, n, workers = f"sqlite:///{tmp_path / 'shared.db'}", 10, 3
    optuna.create_study(study_name="p", storage=url)
    code = WORKER.format(cls=sampler_cls.__name__, space=WORKER_SPACES[space])
    root = Path(__file__).resolve().parents[2]
    procs = [
        subprocess.Popen([sys.executable, "-c", code, url, str(n)], cwd=root)
        for _ in range(workers)
    ]
    assert [p.wait(timeout=120) for p in procs] == [0] * workers
    study = optuna.load_study(study_name="p", storage=url)
    trials = study.trials
    assert len(trials) == workers * n and all(t.state == TrialState.COMPLETE for t in trials)
    slots = [slot_of(t, sampler_cls) for t in trials]
    fallbacks = [t for t, slot in zip(trials, slots, strict=True) if slot is None]
    assert all(attr(t, sampler_cls, "fallback") for t in fallbacks)  # converged: fell back
    assert space == "discrete" or not fallbacks  # else every trial came from a generation
    slots = [slot for slot in slots if slot is not None]
    counts = Counter(g for g, _ in slots)
    assert max(counts) >= len(slots) // POP - 1  # generations advanced with the trials
    assert len(set(slots)) == len(slots)  # the claim protocol gives each slot one trial
    assert_no_repeats(trials)  # ... and each point one trial

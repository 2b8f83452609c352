"""The Optuna sweeper of ppps-bench: one study shared by any number of workers, safe to kill.

``hydra/sweeper=ppps_optuna`` (what ``+hparams_search=...`` selects). Compared with the
hydra-optuna-sweeper plugin, whose search-space syntax it keeps:

* **The budget is the study's.** ``n_trials`` is the total number of COMPLETE trials of the
  study, across reruns and workers (like Optuna's ``MaxTrialsCallback``): a rerun of an
  interrupted sweep runs only the missing trials, and N workers started on one study run
  ``n_trials`` between them. A worker asks a trial only while
  ``COMPLETE + RUNNING < n_trials``; if two workers ask the last slot at the same moment, the
  trial with the higher number is cancelled before it runs (system attr
  ``ppps_bench:cancelled``, told FAIL; the population samplers give its slot to the next
  trial).
* **Dead workers are detected.** The storage records a heartbeat of every running trial
  (``heartbeat_interval`` seconds); a trial whose heartbeat is older than ``grace_period`` is
  failed (``optuna.storages.fail_stale_trials``) by any worker, at start and while it waits,
  and its budget slot is run again.
* **Workers start at the same instant.** Creating the storage tables and the study is retried
  with jitter, so concurrent first starts on a new SQLite or PostgreSQL study all succeed.
* Each trial's MLflow run id becomes the trial's user attr ``mlflow_run_id``, and the job learns
  its trial number and study name (run names ``...-t<trial>``, tags ``optuna.*``).
"""

from __future__ import annotations

import contextlib
import datetime
import inspect
import os
import random
import sys
import threading
import time
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Literal, cast

import optuna
from hydra.core.plugins import Plugins
from hydra.plugins.sweeper import Sweeper
from hydra.types import HydraContext, TaskFunction
from hydra.utils import execution_whitelist, instantiate
from omegaconf import DictConfig, OmegaConf
from optuna.trial import TrialState

from ppps_bench.optim import CANCELLED_ATTR
from ppps_bench.pipeline.secrets import redact
from ppps_bench.pipeline.tracking import sqlite_lock

#: the sampler targets a sweep config may build
SAMPLER_TARGETS = ("optuna.samplers.*", "hydra_plugins.hydra_optuna_sweeper.*", "ppps_bench.*")
#: environment variables through which a job learns its trial (read by the CLI's task)
TRIAL_ENV = "PPPS_BENCH_TRIAL_NUMBER"
STUDY_ENV = "PPPS_BENCH_STUDY_NAME"
#: trial system attr set with a trial's first heartbeat
BEATING = "ppps_bench:heartbeat"
#: file a job writes in its output folder with its MLflow run id
RUN_ID_FILE = ".mlflow_run_id"
DIRECTIONS = ("minimize", "maximize")


def make_storage(
    url: str, heartbeat_interval: int | None, grace_period: int | None, attempts: int = 8
) -> optuna.storages.RDBStorage:
    """An RDB storage with heartbeats; its tables are created once even by racing workers."""
    kwargs: dict[str, Any] = {"pool_pre_ping": True}
    if url.startswith("sqlite"):
        kwargs["connect_args"] = {"timeout": 60}
    for attempt in range(attempts):
        try:
            with sqlite_lock(url), warnings.catch_warnings():
                warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
                return optuna.storages.RDBStorage(
                    url,
                    engine_kwargs=kwargs,
                    heartbeat_interval=heartbeat_interval,
                    grace_period=grace_period,
                )
        except Exception:  # another host is creating the same tables right now
            if attempt == attempts - 1:
                raise
            time.sleep(random.uniform(0.05, 0.3) * (attempt + 1))
    raise AssertionError("unreachable")


def open_study(
    name: str, storage: optuna.storages.BaseStorage, sampler: Any, directions: list[str]
) -> optuna.Study:
    """Create the study or load it when another worker created it first."""
    for attempt in range(8):
        try:
            return optuna.create_study(
                study_name=name,
                storage=storage,
                sampler=sampler,
                directions=cast(list[Literal["minimize", "maximize"]], directions),
                load_if_exists=True,
            )
        except Exception:
            if attempt == 7:
                raise
            time.sleep(random.uniform(0.05, 0.3) * (attempt + 1))
    raise AssertionError("unreachable")


@contextmanager
def heartbeats(storage: Any, trial_ids: Sequence[int], interval: int | None) -> Iterator[None]:
    """Record the heartbeat of ``trial_ids`` every ``interval`` s while the block runs."""
    if not interval or not hasattr(storage, "record_heartbeat"):
        yield
        return
    stop = threading.Event()

    def beat() -> None:
        first = True
        while True:
            for trial_id in trial_ids:
                storage.record_heartbeat(trial_id)
                if first:
                    storage.set_trial_system_attr(trial_id, BEATING, True)
            first = False
            if stop.wait(interval):
                return

    thread = threading.Thread(target=beat, name="ppps-heartbeat", daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()


def budget(study: optuna.Study, n_trials: int) -> tuple[int, list[optuna.trial.FrozenTrial]]:
    """``(COMPLETE trials, RUNNING trials)`` that count against ``n_trials``."""
    trials = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.RUNNING))
    running = [t for t in trials if t.state == TrialState.RUNNING]
    return len(trials) - len(running), running


def allowed(study: optuna.Study, trial_number: int, n_trials: int) -> bool:
    """Whether a freshly asked trial fits in the budget: it must be among the first
    ``n_trials`` of the COMPLETE and RUNNING trials ordered by number (ties are impossible,
    so racing workers agree on who runs)."""
    done, running = budget(study, n_trials)
    ahead = sum(1 for t in running if t.number < trial_number)
    return done + ahead < n_trials


class StudySweeper(Sweeper):
    """Optuna sweeper with a study-wide trial budget, heartbeats and race-free start."""

    def __init__(
        self,
        sampler: Any,
        direction: Any = "minimize",
        storage: str | None = None,
        study_name: str | None = None,
        n_trials: int = 20,
        n_jobs: int = 1,
        max_failure_rate: float = 0.0,
        params: DictConfig | None = None,
        heartbeat_interval: int = 10,
        grace_period: int = 30,
        custom_search_space: str | None = None,
    ) -> None:
        self.sampler_config = sampler
        self.direction = direction
        self.storage = storage
        self.study_name = study_name
        self.n_trials = n_trials
        self.n_jobs = n_jobs
        self.max_failure_rate = max_failure_rate
        self.params = params
        self.heartbeat_interval = heartbeat_interval
        self.grace_period = grace_period
        self.custom_search_space = custom_search_space
        self.config: DictConfig | None = None
        self.launcher: Any = None
        self.job_idx = 0

    def setup(
        self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig
    ) -> None:
        self.config = config
        self.hydra_context = hydra_context
        self.launcher = Plugins.instance().instantiate_launcher(
            config=config, hydra_context=hydra_context, task_function=task_function
        )

    def directions(self) -> list[str]:
        if isinstance(self.direction, str):
            return [self.direction]
        return [str(d) for d in self.direction]

    def make_sampler(self, search_space: dict[str, Any] | None = None) -> Any:
        """The configured sampler; a population sampler also gets the fixed search space, so
        that its very first trial already belongs to generation 0."""
        with execution_whitelist(list(SAMPLER_TARGETS)):
            sampler = instantiate(self.sampler_config, _partial_=True)
            takes_space = "search_space" in inspect.signature(sampler.func).parameters
            return sampler(search_space=search_space) if takes_space and search_space else sampler()

    def search_space(
        self, arguments: list[str]
    ) -> tuple[dict[str, Any], dict[str, Any], list[str]]:
        """Distributions, fixed params and fixed overrides (the optuna plugin's syntax)."""
        from hydra_plugins.hydra_optuna_sweeper._impl import create_params_from_overrides

        params = [f"{k!s}={v}" for k, v in (self.params or {}).items()]
        distributions, fixed, fixed_overrides = create_params_from_overrides([*params, *arguments])
        for name in fixed:
            distributions.pop(name, None)
        return distributions, fixed, fixed_overrides

    def sweep(self, arguments: list[str]) -> None:
        assert self.config is not None and self.launcher is not None
        distributions, fixed, fixed_overrides = self.search_space(arguments)
        storage = (
            make_storage(self.storage, self.heartbeat_interval, self.grace_period)
            if self.storage
            else None
        )
        name = self.study_name or "ppps-bench"
        study = open_study(name, storage, self.make_sampler(distributions), self.directions())
        stale = self._fail_stale(study)
        done, running = budget(study, self.n_trials)
        print(
            f"study {name!r} in {redact(str(self.storage or 'memory'))}: {done} of "
            f"{self.n_trials} trials complete, {len(running)} running elsewhere"
            + (f", {stale} stale trial(s) of a dead worker failed" if stale else ""),
            flush=True,
        )
        failures = attempts = 0
        while True:
            if stale := self._fail_stale(study):
                print(f"{stale} stale trial(s) of a dead worker failed; their budget runs again")
            done, running = budget(study, self.n_trials)
            free = self.n_trials - done - len(running)
            if free <= 0:
                if not running or done >= self.n_trials:
                    break
                time.sleep(max(1, min(self.heartbeat_interval or 5, 5)))
                continue  # another worker's trial may still fail: wait for it
            with warnings.catch_warnings():  # heartbeats are recorded by this sweeper itself
                warnings.filterwarnings("ignore", message="Heartbeat of storage")
                trials = [study.ask() for _ in range(min(self.n_jobs, free))]
            runnable = []
            for trial in trials:
                if allowed(study, trial.number, self.n_trials):
                    runnable.append(trial)
                else:
                    study._storage.set_trial_system_attr(trial._trial_id, CANCELLED_ATTR, True)
                    study.tell(trial, state=TrialState.FAIL)
            if not runnable:
                continue
            overrides = [
                self._overrides(t, distributions, fixed, fixed_overrides) for t in runnable
            ]
            with heartbeats(
                study._storage, [t._trial_id for t in runnable], self.heartbeat_interval
            ):
                returns = self.launcher.launch(overrides, initial_job_idx=self.job_idx)
            self.job_idx += len(returns)
            for trial, ret in zip(runnable, returns, strict=True):
                attempts += 1
                run_id = self._run_id(ret)
                if run_id:
                    trial.set_user_attr("mlflow_run_id", run_id)
                try:
                    value = ret.return_value
                    values = (
                        [float(value)] if len(self.directions()) == 1 else [float(v) for v in value]
                    )
                    study.tell(trial, values)
                except Exception as exc:
                    failures += 1
                    study.tell(trial, state=TrialState.FAIL)
                    print(f"trial {trial.number} failed: {redact(str(exc))}", file=sys.stderr)
            if attempts and failures / attempts > self.max_failure_rate:
                for ret in returns:
                    _ = ret.return_value  # re-raises the job's own error with its traceback
        self._save_results(study)

    # ----- helpers ------------------------------------------------------------------------
    def _fail_stale(self, study: optuna.Study) -> int:
        """Fail the trials of dead workers: a heartbeat older than ``grace_period`` (Optuna's
        rule), or none at all from a trial older than that (its worker died right after
        asking it, before its first heartbeat)."""
        if not self.storage or not self.heartbeat_interval:
            return 0
        before = len(study.get_trials(deepcopy=False, states=(TrialState.FAIL,)))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            optuna.storages.fail_stale_trials(study)
        now = datetime.datetime.now()
        for trial in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
            started = trial.datetime_start
            silent = BEATING not in trial.system_attrs
            if silent and started and (now - started).total_seconds() > self.grace_period:
                with contextlib.suppress(Exception):  # another worker failed it first
                    study._storage.set_trial_state_values(trial._trial_id, TrialState.FAIL)
        return len(study.get_trials(deepcopy=False, states=(TrialState.FAIL,))) - before

    def _overrides(
        self,
        trial: optuna.Trial,
        distributions: dict[str, Any],
        fixed: dict[str, Any],
        fixed_overrides: list[str],
    ) -> tuple[str, ...]:
        for param, distribution in distributions.items():
            trial._suggest(param, distribution)
        params = {**trial.params, **fixed}
        env = (
            f"+hydra.job.env_set.{TRIAL_ENV}={trial.number}",
            f"+hydra.job.env_set.{STUDY_ENV}={trial.study.study_name}",
        )
        return (*(f"{k}={v}" for k, v in params.items()), *fixed_overrides, *env)

    @staticmethod
    def _run_id(ret: Any) -> str | None:
        try:
            path = Path(str(ret.hydra_cfg.hydra.runtime.output_dir)) / RUN_ID_FILE
        except Exception:
            return None
        return path.read_text().strip() if path.is_file() else None

    def _save_results(self, study: optuna.Study) -> None:
        assert self.config is not None
        complete = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
        if not complete or len(self.directions()) != 1:
            return
        best = study.best_trial
        results = {"name": "optuna", "best_params": best.params, "best_value": best.value}
        out = Path(str(self.config.hydra.sweep.dir))
        out.mkdir(parents=True, exist_ok=True)
        OmegaConf.save(OmegaConf.create(results), out / "optimization_results.yaml")
        os.chmod(out / "optimization_results.yaml", 0o600)

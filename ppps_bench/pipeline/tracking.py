"""MLflow tracking: one run per job, nested under one parent run per worker's multirun.

Uses :class:`mlflow.tracking.MlflowClient` directly (no global "active run"), so runs from
separate processes (the joblib launcher, several workers or hosts sharing a store) never mix.

Run states are true: a run that raises ends ``FAILED`` with ``traceback.txt``; Ctrl-C or
SIGTERM ends it ``KILLED``; a run whose process died (SIGKILL, power loss) is closed ``KILLED``
with an end time by the next run started on the same host (tags ``host``, ``pid``,
``pid_start``). A sweep's parent ends ``FAILED`` when the sweep crashed or any job failed, with
``sweep/n_failed`` and an ``error`` tag. Parameters, tags and artifacts are redacted
(:mod:`.secrets`). MLflow's telemetry is off unless ``tracking.telemetry=true``.
"""

from __future__ import annotations

import contextlib
import fcntl
import getpass
import json
import logging
import os
import random
import socket
import subprocess
import sys
import time
import traceback
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

from ppps_bench.pipeline.secrets import redact, redact_file

#: the sweep's state for its jobs, in the sweep folder: parent run id, job count, kind
SWEEP_FILE = ".ppps_sweep.json"
MAX_PARAMS_PER_BATCH = 100
MAX_METRICS_PER_BATCH = 1000
MAX_PARAM_CHARS = 6000
MAX_TAG_CHARS = 5000
#: experiment tags MLflow 3.18 reads: ``mlflow.experimentKind`` (model-training mode, not the
#: GenAI one) and the primary metric its default charts start from (utils/mlflow_tags.py)
EXPERIMENT_TAGS = {
    "mlflow.experimentKind": "custom_model_development",
    "mlflow.experiment.primaryMetric.name": "after/mean_position_error_mm",
    "mlflow.experiment.primaryMetric.greaterIsBetter": "false",
}


def configure_environment(telemetry: bool = False) -> None:
    """MLflow's telemetry off unless ``tracking.telemetry=true``, and a short HTTP retry
    budget: a dead tracking server fails a run in seconds, not minutes. Call before the first
    MLflow client is made."""
    os.environ["MLFLOW_DISABLE_TELEMETRY"] = "false" if telemetry else "true"
    if not telemetry:
        os.environ.setdefault("DO_NOT_TRACK", "true")
    for name in ("mlflow", "alembic"):  # store creation and migrations talk at INFO
        logging.getLogger(name).setLevel(logging.WARNING)
    os.environ["MLFLOW_SUPPRESS_PRINTING_URL_TO_STDOUT"] = "true"  # it prints the password
    os.environ.setdefault("MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR", "false")
    os.environ.setdefault("MLFLOW_HTTP_REQUEST_MAX_RETRIES", "2")
    os.environ.setdefault("MLFLOW_HTTP_REQUEST_BACKOFF_FACTOR", "1")
    os.environ.setdefault("MLFLOW_HTTP_REQUEST_TIMEOUT", "15")


def flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, str]:
    """``{"a": {"b": 1}}`` -> ``{"a.b": "1"}``; values redacted and cut to 6000 characters."""
    out: dict[str, str] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping) and value:
            out.update(flatten(value, f"{name}."))
        else:
            text = json.dumps(value) if isinstance(value, list | dict) else str(value)
            out[name] = redact(text)[:MAX_PARAM_CHARS]
    return out


def git_info(root: str | Path | None = None) -> dict[str, str]:
    """Commit hash and dirty flag of the code's checkout (``unknown`` outside git)."""
    root = root if root is not None else Path(__file__).resolve().parent

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", "-C", str(root), *args], capture_output=True, text=True, check=True, timeout=10
        ).stdout.strip()

    try:
        commit = git("rev-parse", "HEAD")
        dirty = bool(git("status", "--porcelain", "--untracked-files=no"))
    except (OSError, subprocess.SubprocessError):
        return {"git_dirty": "unknown"}
    return {"mlflow.source.git.commit": commit, "git_dirty": str(dirty).lower()}


def _process_start(pid: int) -> str:
    """Start time of process ``pid`` in clock ticks since boot ('' where /proc is missing)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return ""
    return stat.rsplit(")", 1)[1].split()[19]


def process_tags() -> dict[str, str]:
    """Who runs this: host, pid and the pid's start time (so a reused pid is not mistaken)."""
    pid = os.getpid()
    return {
        "host": socket.gethostname(),
        "pid": str(pid),
        "pid_start": _process_start(pid),
        "mlflow.user": getpass.getuser(),
        "mlflow.source.name": "ppps_bench",
        "mlflow.source.type": "LOCAL",
    }


def _alive(pid: int, start: str) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return not start or _process_start(pid) == start


def _retry(fn: Any, attempts: int = 8) -> Any:
    """``fn()`` retried with jitter: racing workers create the same SQLite tables."""
    for attempt in range(attempts):
        try:
            return fn()
        except Exception:
            if attempt == attempts - 1:
                raise
            time.sleep(random.uniform(0.05, 0.3) * (attempt + 1))
    raise AssertionError("unreachable")


@contextmanager
def sqlite_lock(url: str) -> Iterator[None]:
    """An exclusive lock on ``<db>.lock`` beside a SQLite database (no-op for other URLs):
    processes that would create or migrate the same new database do it one at a time."""
    if not url.startswith("sqlite:///"):
        yield
        return
    db = Path(url.removeprefix("sqlite:///"))
    db.parent.mkdir(parents=True, exist_ok=True)
    with open(db.with_name(db.name + ".lock"), "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def open_client(uri: str) -> Any:
    """An ``MlflowClient`` on ``uri`` whose store exists (created once, even by racing jobs)."""
    from mlflow.tracking import MlflowClient

    for name in ("mlflow", "alembic"):  # mlflow sets its own level on import
        logging.getLogger(name).setLevel(logging.WARNING)

    def make() -> Any:
        client = MlflowClient(tracking_uri=uri)
        client.search_experiments(max_results=1)  # creates or migrates the store's schema
        return client

    with sqlite_lock(uri):
        return _retry(make)


def _artifact_uri(location: str | None) -> str | None:
    if not location:
        return None
    if "://" in location:
        return location
    path = Path(location).expanduser().resolve()
    path.mkdir(parents=True, exist_ok=True)
    return path.as_uri()


def ensure_experiment(client: Any, name: str, artifact_location: str | None) -> str:
    """Experiment id of ``name`` (created in model-training mode if missing, race-safe);
    MLflow's automatic, empty ``Default`` experiment is deleted so it does not show."""

    def get_or_create() -> str:
        experiment = client.get_experiment_by_name(name)
        if experiment is not None:
            return experiment.experiment_id
        return client.create_experiment(
            name, artifact_location=_artifact_uri(artifact_location), tags=EXPERIMENT_TAGS
        )

    experiment_id = _retry(get_or_create)
    default = client.get_experiment_by_name("Default")
    if (
        default is not None
        and name != "Default"
        and default.lifecycle_stage == "active"
        and not client.search_runs([default.experiment_id], max_results=1)
    ):
        with contextlib.suppress(Exception):  # another process deleted it first
            client.delete_experiment(default.experiment_id)
    return experiment_id


def close_dead_runs(client: Any, experiment_id: str) -> list[str]:
    """Close ``KILLED`` the runs left RUNNING by a dead process on this host; their names."""
    host = socket.gethostname()
    runs = client.search_runs(
        [experiment_id],
        filter_string=f"attributes.status = 'RUNNING' AND tags.host = '{host}'",
        max_results=1000,
    )
    closed = []
    for run in runs:
        tags = run.data.tags
        if not tags.get("pid", "").isdigit() or _alive(int(tags["pid"]), tags.get("pid_start", "")):
            continue
        client.set_tag(run.info.run_id, "error", "process died while the run was RUNNING")
        client.set_terminated(run.info.run_id, "KILLED")
        closed.append(run.info.run_name or run.info.run_id)
    if closed:
        print(
            f"closed {len(closed)} run(s) KILLED that a dead process had left RUNNING: "
            f"{', '.join(closed)}",
            file=sys.stderr,
        )
    return closed


class RunTracker:
    """One MLflow run (or nothing, when tracking is disabled), used as a context manager."""

    def __init__(
        self,
        tracking: Mapping[str, Any],
        run_name: str,
        tags: Mapping[str, str],
        parent_run_id: str | None = None,
    ) -> None:
        self.enabled = bool(tracking.get("enabled", False))
        self.tracking = dict(tracking)
        self.run_name = run_name
        self.tags = dict(tags)
        self.parent_run_id = parent_run_id
        self.run_id: str | None = None
        self.experiment_id: str | None = None
        self.client: Any = None

    def __enter__(self) -> RunTracker:
        if not self.enabled:
            return self
        self.client = open_client(str(self.tracking["uri"]))
        self.experiment_id = ensure_experiment(
            self.client,
            str(self.tracking["experiment_name"]),
            self.tracking.get("artifact_location"),
        )
        close_dead_runs(self.client, self.experiment_id)
        tags = {k: redact(str(v))[:MAX_TAG_CHARS] for k, v in self.tags.items()}
        tags |= process_tags()
        if self.parent_run_id:
            tags["mlflow.parentRunId"] = self.parent_run_id
        run = self.client.create_run(self.experiment_id, run_name=self.run_name, tags=tags)
        self.run_id = run.info.run_id
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> bool:
        if not self.enabled or self.run_id is None:
            return False
        if exc_type is None:
            self.client.set_terminated(self.run_id, "FINISHED")
        elif issubclass(exc_type, KeyboardInterrupt):
            self.client.set_terminated(self.run_id, "KILLED")
        else:
            text = redact("".join(traceback.format_exception(exc_type, exc, tb)))
            try:
                self.client.log_text(self.run_id, text, "traceback.txt")
                self.client.set_tag(
                    self.run_id, "error", redact(f"{exc_type.__name__}: {exc}")[:500]
                )
            finally:
                self.client.set_terminated(self.run_id, "FAILED")
        return False

    def log_params(self, params: Mapping[str, str]) -> None:
        if not self.enabled:
            return
        from mlflow.entities import Param

        items = [Param(k, redact(str(v))[:MAX_PARAM_CHARS]) for k, v in params.items()]
        for i in range(0, len(items), MAX_PARAMS_PER_BATCH):
            self.client.log_batch(self.run_id, params=items[i : i + MAX_PARAMS_PER_BATCH])

    def log_metrics(self, metrics: Mapping[str, float], step: int = 0) -> None:
        self.log_series({k: [v] for k, v in metrics.items()}, first_step=step)

    def log_series(self, series: Mapping[str, Iterable[float]], first_step: int = 0) -> None:
        """Log whole curves (e.g. best fitness per iteration) with ``log_batch``, not per step."""
        if not self.enabled:
            return
        from mlflow.entities import Metric

        now = int(time.time() * 1000)
        items = [
            Metric(key, float(value), now, first_step + step)
            for key, values in series.items()
            for step, value in enumerate(values)
        ]
        for i in range(0, len(items), MAX_METRICS_PER_BATCH):
            self.client.log_batch(self.run_id, metrics=items[i : i + MAX_METRICS_PER_BATCH])

    def log_artifacts(self, directory: str | Path) -> None:
        if self.enabled:
            for path in Path(directory).rglob("*.yaml"):
                redact_file(path)
            self.client.log_artifacts(self.run_id, str(directory))

    def set_tags(self, tags: Mapping[str, str]) -> None:
        if self.enabled:
            for key, value in tags.items():
                self.client.set_tag(self.run_id, key, redact(str(value))[:MAX_TAG_CHARS])


def sweep_state(sweep_dir: str | Path) -> dict[str, Any]:
    """What :class:`MlflowSweepCallback` wrote for the jobs (``{}`` outside a sweep)."""
    path = Path(sweep_dir) / SWEEP_FILE
    return json.loads(path.read_text()) if path.exists() else {}


def sweep_kind(config: DictConfig) -> str:
    """``optuna`` for a study sweep, ``seeds`` when only the seed varies, else ``grid``."""
    from ppps_bench.pipeline.preflight import STUDY_SWEEPER, job_overrides

    if str(config.hydra.sweeper.get("_target_")) == STUDY_SWEEPER:
        return "optuna"
    values: dict[str, set[str]] = {}
    for job in job_overrides(config):
        for override in job:
            key, _, value = override.partition("=")
            values.setdefault(key, set()).add(value)
    varying = {k for k, v in values.items() if len(v) > 1}
    return "seeds" if varying <= {"seed"} else "grid"


def job_rows(sweep_dir: str | Path) -> list[dict[str, Any]]:
    """The ``job.json`` every finished job of the sweep wrote in its folder."""
    rows = []
    for path in sorted(Path(sweep_dir).glob("*/job.json")):
        row = json.loads(path.read_text())
        rows.append(row | {"ok": True})
    return rows


class PipelineCallback(Callback):
    """Hydra callback: checks a run, or every job of a multirun, in the main process before any
    work (:mod:`.preflight`); for a multirun it then keeps the parent MLflow run(s) whose ids
    the jobs find in the sweep folder, and closes them with their true state and a summary of
    their jobs.

    One parent per multirun, or one per value of ``tracking.parent_per`` (e.g. ``cell.name``:
    the benchmark has one parent per cell preset). Each worker process of a shared Optuna study
    has its own sweep folder and its own parent. Parents carry ``sweep_id`` (the sweep folder's
    name, shared with their children), ``sweep_kind`` and ``experiment``.
    """

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        from ppps_bench.pipeline.preflight import check_run

        tracking = OmegaConf.to_container(config.tracking, resolve=True)
        assert isinstance(tracking, dict)
        configure_environment(bool(tracking.get("telemetry", False)))
        _checked(check_run, config)

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        from ppps_bench.pipeline.preflight import check_multirun

        self._trackers: dict[str, RunTracker] = {}
        tracking = OmegaConf.to_container(config.tracking, resolve=True)
        assert isinstance(tracking, dict)
        configure_environment(bool(tracking.get("telemetry", False)))
        jobs = _checked(check_multirun, config)
        sweep_dir = Path(config.hydra.sweep.dir)
        sweep_dir.mkdir(parents=True, exist_ok=True)
        self._kind = sweep_kind(config)
        self._expected = int(config.hydra.sweeper.n_trials) if self._kind == "optuna" else jobs.n
        print(
            f"multirun {config.name}: {self._expected} job(s) ({self._kind}) in {sweep_dir}",
            flush=True,
        )
        per = tracking.get("parent_per")
        groups = sorted({str(OmegaConf.select(j, per)) for j in jobs.configs}) if per else [""]
        state: dict[str, Any] = {
            "n_jobs": self._expected,
            "kind": self._kind,
            "sweep_id": sweep_dir.name,
            "parent_per": per,
            "parents": {},
        }
        if tracking.get("enabled"):
            stamp = time.strftime("%Y-%m-%dT%H:%M:%S")
            for group in groups:
                tags = {
                    "sweep": "true",
                    "sweep_kind": self._kind,
                    "sweep_id": sweep_dir.name,
                    "experiment": str(config.name),
                }
                if per:
                    tags[per.split(".")[0]] = group
                tags |= git_info()
                name = "-".join(x for x in (str(config.name), group, self._kind, stamp) if x)
                tracker = RunTracker(tracking, name, tags)
                tracker.__enter__()
                tracker.log_params({"sweep/n_jobs_planned": str(self._expected)})
                self._trackers[group] = tracker
                state["parents"][group] = tracker.run_id
        (sweep_dir / SWEEP_FILE).write_text(json.dumps(state))

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        exc_type, exc, _ = sys.exc_info()
        if not hasattr(self, "_kind"):
            return  # refused before the sweep began
        rows = job_rows(config.hydra.sweep.dir)
        searched = searched_keys(config)
        for row in rows:
            row["searched"] = searched
        self._print_summary(config, rows)
        for group, tracker in self._trackers.items():
            mine = [r for r in rows if not group or r.get("group") == group]
            self._close(config, tracker, mine, exc_type, exc)

    def _close(
        self, config: DictConfig, tracker: RunTracker, rows: list[dict[str, Any]], exc_type: Any,
        exc: Any,
    ) -> None:  # fmt: skip
        client = tracker.client
        children = client.search_runs(
            [tracker.experiment_id],
            filter_string=f"tags.mlflow.parentRunId = '{tracker.run_id}'",
            max_results=10000,
        )
        finished = [r for r in children if r.info.status == "FINISHED"]
        n_failed = len(children) - len(finished)
        metrics = {"sweep/n_jobs": float(len(children)), "sweep/n_failed": float(n_failed)}
        metrics |= summary_metrics(rows)
        metric = config.get("optimized_metric")
        if self._kind == "optuna" and metric and rows:
            best = best_row(rows, metric, str(config.hydra.sweeper.get("direction", "minimize")))
            metrics[f"best/{metric}"] = float(best["metrics"][metric])
            tracker.log_params({f"best.{k}": v for k, v in _params(best).items()})
            tracker.set_tags({"best_trial": str(best.get("trial"))})
            self._log_trials(config, tracker)
        tracker.log_metrics({k: v for k, v in metrics.items() if np.isfinite(v)})
        if exc_type is not None and issubclass(exc_type, KeyboardInterrupt):
            status, error = "KILLED", "interrupted"
        elif exc_type is not None and not (issubclass(exc_type, SystemExit) and not exc.code):
            status, error = "FAILED", f"{exc_type.__name__}: {exc}"
        elif n_failed:
            status, error = "FAILED", f"{n_failed} of {len(children)} job(s) did not finish"
        else:
            status, error = "FINISHED", ""
        if error:
            tracker.set_tags({"error": error[:500]})
        client.set_terminated(tracker.run_id, status)

    @staticmethod
    def _log_trials(config: DictConfig, tracker: RunTracker) -> None:
        """``trials.csv``: every trial of the study (number, state, value, params, run id)."""
        import optuna
        import pandas as pd

        storage = config.hydra.sweeper.get("storage")
        if not storage:
            return
        study = optuna.load_study(study_name=str(config.hydra.sweeper.study_name), storage=storage)
        frame = pd.DataFrame(
            [
                {
                    "number": t.number,
                    "state": t.state.name,
                    "value": t.value,
                    **{f"params.{k}": v for k, v in t.params.items()},
                    "mlflow_run_id": t.user_attrs.get("mlflow_run_id", ""),
                }
                for t in study.trials
            ]
        )
        tracker.client.log_text(tracker.run_id, frame.to_csv(index=False), "trials.csv")

    def _print_summary(self, config: DictConfig, rows: list[dict[str, Any]]) -> None:
        from ppps_bench.pipeline.terminal import console, summary_table

        direction = str(config.hydra.sweeper.get("direction", "minimize"))
        for row in rows:
            row["direction"] = direction
            row["shown"] = " ".join(f"{k}={v}" for k, v in _params(row).items())
        table = summary_table(rows, self._kind, config.get("optimized_metric"))
        if self._kind != "optuna" and len(rows) < self._expected:
            table.caption = f"{self._expected - len(rows)} job(s) did not finish"
        console().print(table)


def _checked(check: Any, config: DictConfig) -> Any:
    """``check(config)``, ending the command on a bad value (exit 2) or a failed check (1):
    Hydra would only warn about an exception raised in a callback and go on."""
    import warnings

    from ppps_bench.pipeline.experiment import ConfigError
    from ppps_bench.pipeline.preflight import refuse
    from ppps_bench.pipeline.terminal import one_line_warnings

    one_line_warnings()
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            result = check(config)
        for w in {(w.category, str(w.message)): w for w in caught}.values():  # once each
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)
        return result
    except ConfigError as exc:  # the one line says it all; the warnings of the check would not
        refuse(exc)
    except Exception:
        traceback.print_exc()
        print(
            "ppps-bench: the configuration could not be checked; nothing was run", file=sys.stderr
        )
        sys.exit(1)


def searched_keys(config: DictConfig) -> list[str]:
    """The keys a sweep varies: its ``params`` and the sweep overrides of its command line."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    task = [str(o) for o in config.hydra.overrides.task]
    parsed = OverridesParser.create().parse_overrides(task)
    swept = [o.get_key_element() for o in parsed if o.is_sweep_override()]
    return [*(str(k) for k in (config.hydra.sweeper.get("params") or {})), *swept]


def _params(row: Mapping[str, Any]) -> dict[str, str]:
    """The searched parameters of an Optuna trial's job (``key=value`` of its overrides)."""
    searched = row.get("searched") or []
    pairs = (o.partition("=") for o in str(row.get("params", "")).split())
    return {k: v for k, _, v in pairs if k in searched}


def best_row(rows: list[dict[str, Any]], metric: str, direction: str) -> dict[str, Any]:
    """The job whose ``metric`` is best in ``direction``."""
    sign = -1.0 if direction == "maximize" else 1.0
    return min(rows, key=lambda r: sign * r["metrics"].get(metric, np.inf * sign))


def summary_metrics(rows: list[dict[str, Any]]) -> dict[str, float]:
    """``median/<model config>/<metric>`` over a parent's finished jobs, for the headline
    metrics: what a collapsed sweep shows in the MLflow UI."""
    from ppps_bench.pipeline.terminal import headline

    out: dict[str, float] = {}
    labels = sorted({r["label"] for r in rows})
    columns = headline([r["metrics"] for r in rows])
    for label in labels:
        mine = [r["metrics"] for r in rows if r["label"] == label]
        for key, _, _ in columns:
            values = [m[key] for m in mine if key in m and np.isfinite(m[key])]
            if values:
                out[f"median/{label}/{key}"] = float(np.median(values))
                if len(labels) == 1:  # the children's own keys: a summary row in the runs table
                    out[key] = out[f"median/{label}/{key}"]
    return out

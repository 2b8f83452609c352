"""MLflow tracking: one run per job, nested under one parent run per multirun.

Uses :class:`mlflow.tracking.MlflowClient` directly (no global "active run"), so runs from
separate processes (the joblib launcher, several hosts sharing a store) never mix. A run that
raises ends ``FAILED`` with ``traceback.txt`` as an artifact; Ctrl-C ends it ``KILLED``.
"""

from __future__ import annotations

import json
import subprocess
import time
import traceback
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

PARENT_FILE = ".mlflow_parent_run_id"
MAX_PARAMS_PER_BATCH = 100
MAX_METRICS_PER_BATCH = 1000
MAX_PARAM_CHARS = 6000


def flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, str]:
    """``{"a": {"b": 1}}`` -> ``{"a.b": "1"}``; values cut to MLflow's 6000 characters."""
    out: dict[str, str] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping) and value:
            out.update(flatten(value, f"{name}."))
        else:
            text = json.dumps(value) if isinstance(value, list | dict) else str(value)
            out[name] = text[:MAX_PARAM_CHARS]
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
        return {"git_commit": "unknown", "git_dirty": "unknown"}
    return {"git_commit": commit, "git_dirty": str(dirty).lower()}


def _client(uri: str) -> Any:
    from mlflow.tracking import MlflowClient

    return MlflowClient(tracking_uri=uri)


def _artifact_uri(location: str | None) -> str | None:
    if not location:
        return None
    if "://" in location:
        return location
    path = Path(location).expanduser().resolve()
    path.mkdir(parents=True, exist_ok=True)
    return path.as_uri()


def ensure_experiment(client: Any, name: str, artifact_location: str | None) -> str:
    """Experiment id of ``name``, created with ``artifact_location`` if missing (race-safe)."""
    experiment = client.get_experiment_by_name(name)
    if experiment is not None:
        return experiment.experiment_id
    try:
        return client.create_experiment(name, artifact_location=_artifact_uri(artifact_location))
    except Exception:  # another process created it first
        experiment = client.get_experiment_by_name(name)
        if experiment is None:
            raise
        return experiment.experiment_id


def _prepare_store(uri: str) -> None:
    if uri.startswith("sqlite:///"):
        Path(uri.removeprefix("sqlite:///")).parent.mkdir(parents=True, exist_ok=True)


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
        self.client: Any = None

    def __enter__(self) -> RunTracker:
        if not self.enabled:
            return self
        uri = str(self.tracking["uri"])
        _prepare_store(uri)
        self.client = _client(uri)
        exp_id = ensure_experiment(
            self.client,
            str(self.tracking["experiment_name"]),
            self.tracking.get("artifact_location"),
        )
        tags = dict(self.tags)
        if self.parent_run_id:
            tags["mlflow.parentRunId"] = self.parent_run_id
        run = self.client.create_run(exp_id, run_name=self.run_name, tags=tags)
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
            text = "".join(traceback.format_exception(exc_type, exc, tb))
            try:
                self.client.log_text(self.run_id, text, "traceback.txt")
            finally:
                self.client.set_terminated(self.run_id, "FAILED")
        return False

    def log_params(self, params: Mapping[str, str]) -> None:
        if not self.enabled:
            return
        from mlflow.entities import Param

        items = [Param(k, v) for k, v in params.items()]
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
            self.client.log_artifacts(self.run_id, str(directory))

    def set_tags(self, tags: Mapping[str, str]) -> None:
        if self.enabled:
            for key, value in tags.items():
                self.client.set_tag(self.run_id, key, value)


class MlflowSweepCallback(Callback):
    """Hydra callback: a parent MLflow run per multirun; jobs find its id in the sweep dir.

    It also creates the folder of an Optuna SQLite storage before the sweeper opens it.
    """

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        storage = OmegaConf.select(config, "hydra.sweeper.storage", default=None)
        if isinstance(storage, str):  # an Optuna SQLite study needs its folder
            _prepare_store(storage)
        tracking = OmegaConf.to_container(config.tracking, resolve=True)
        if not tracking.get("enabled"):  # type: ignore[union-attr]
            return
        sweep_dir = Path(config.hydra.sweep.dir)
        sweep_dir.mkdir(parents=True, exist_ok=True)
        tags = {"sweep": "true", "experiment": str(config.name)} | git_info()
        self._tracker = RunTracker(tracking, f"{config.name}-sweep", tags)  # type: ignore[arg-type]
        self._tracker.__enter__()
        (sweep_dir / PARENT_FILE).write_text(str(self._tracker.run_id))

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        tracker = getattr(self, "_tracker", None)
        if tracker is None or not tracker.enabled:
            return
        children = tracker.client.search_runs(
            [tracker.client.get_run(tracker.run_id).info.experiment_id],
            filter_string=f"tags.mlflow.parentRunId = '{tracker.run_id}'",
        )
        failed = [r for r in children if r.info.status != "FINISHED"]
        tracker.set_tags({"n_jobs": str(len(children)), "n_failed": str(len(failed))})
        tracker.client.set_terminated(tracker.run_id, "FAILED" if failed else "FINISHED")


def parent_run_id(sweep_dir: str | Path) -> str | None:
    """The parent run id written by :class:`MlflowSweepCallback`, if any."""
    path = Path(sweep_dir) / PARENT_FILE
    return path.read_text().strip() if path.exists() else None

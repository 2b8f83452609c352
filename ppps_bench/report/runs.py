"""Read the runs a report is made from: FINISHED multirun children of one experiment and preset.

Runs are selected by MLflow experiment name and by the tags that :mod:`ppps_bench.cli` sets
(``experiment`` = ``cfg.name``, ``cell`` = the cell preset). Only children of a multirun (runs with
``mlflow.parentRunId``) that ended ``FINISHED`` count. Nothing is recomputed: metrics come from
the run, per-pose arrays from its CSV artifacts, curves from the metric history.
"""

from __future__ import annotations

import tempfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlparse

import numpy as np
import pandas as pd

#: readable model names (``model`` tag = class name); unknown classes keep their class name
MODEL_LABELS = {
    "RBFNetwork": "RBF",
    "PSORBF": "PSO-RBF",
    "WOARBF": "WOA-RBF",
    "MLPCompensator": "MLP",
    "GPCompensator": "GP",
    "PolynomialRidge": "polynomial ridge",
    "KinematicCalibration": "kinematic calibration",
    "Oracle": "oracle",
    "NoCompensation": "no compensation",
}
#: display order: the paper's three models first, the brackets (none, oracle) last
MODEL_ORDER = tuple(MODEL_LABELS)
#: the paper's proposed model, the reference of every paired test
REFERENCE_MODEL = "WOARBF"
#: the paper's claimed ranking, best first
PAPER_RANKING = ("WOARBF", "PSORBF", "RBFNetwork")
#: models whose fit is a metaheuristic search with a ``fit/best_fitness`` curve
METAHEURISTIC_MODELS = ("PSORBF", "WOARBF")


class ReportError(RuntimeError):
    """The tracking store lacks what the report needs; the message says how to produce it."""


@dataclass(frozen=True)
class RunRecord:
    """One FINISHED child run: identity tags, flattened params and logged metrics."""

    run_id: str
    model: str
    model_config: str
    seed: int
    start_time: int
    artifact_uri: str
    tags: dict[str, str] = field(repr=False)
    params: dict[str, str] = field(repr=False)
    metrics: dict[str, float] = field(repr=False)

    @property
    def label(self) -> str:
        """Readable model name, e.g. ``WOA-RBF``."""
        return MODEL_LABELS.get(self.model, self.model)


def producing_command(run_experiment: str, cell: str) -> str:
    """The experiment command that logs the runs a report section needs."""
    return f"python -m ppps_bench +experiment={run_experiment} cell={cell}"


def open_store(uri: str) -> Any:
    """An :class:`mlflow.tracking.MlflowClient` on ``uri``; a missing SQLite file is an error.

    (MLflow would silently create an empty database, hiding a wrong path.)
    """
    if uri.startswith("sqlite:///") and not Path(uri.removeprefix("sqlite:///")).exists():
        raise ReportError(
            f"no MLflow tracking store at {uri}: run python -m ppps_bench +experiment=... first "
            "or pass --tracking-uri"
        )
    from mlflow.tracking import MlflowClient

    return MlflowClient(tracking_uri=uri)


def _search_all(client: Any, experiment_id: str, filter_string: str) -> list[Any]:
    runs: list[Any] = []
    token = None
    while True:
        page = client.search_runs(
            [experiment_id], filter_string=filter_string, max_results=1000, page_token=token
        )
        runs.extend(page)
        token = page.token
        if not token:
            return runs


def _record(run: Any) -> RunRecord:
    tags = dict(run.data.tags)
    return RunRecord(
        run_id=run.info.run_id,
        model=tags.get("model", "unknown"),
        model_config=tags.get("model_config", "") or tags.get("model", "unknown"),
        seed=int(tags.get("seed", "-1")),
        start_time=int(run.info.start_time or 0),
        artifact_uri=str(run.info.artifact_uri or ""),
        tags=tags,
        params=dict(run.data.params),
        metrics=dict(run.data.metrics),
    )


def load_runs(
    client: Any, experiment_name: str, run_experiment: str, cell: str, uri: str
) -> list[RunRecord]:
    """FINISHED multirun children with tags ``experiment=run_experiment`` and ``cell``.

    Raises :class:`ReportError` naming the command that produces them when there are none.
    """
    experiment = client.get_experiment_by_name(experiment_name)
    if experiment is None:
        raise ReportError(
            f"no MLflow experiment {experiment_name!r} in {uri}: run "
            f"{producing_command(run_experiment, cell)}"
        )
    query = (
        f"tags.experiment = '{run_experiment}' AND tags.cell = '{cell}' "
        "AND attributes.status = 'FINISHED'"
    )
    found = [
        _record(r)
        for r in _search_all(client, experiment.experiment_id, query)
        if "mlflow.parentRunId" in r.data.tags
    ]
    if not found:
        raise ReportError(
            f"no FINISHED runs with experiment={run_experiment}, cell={cell} in {uri}: "
            f"run {producing_command(run_experiment, cell)}"
        )
    return found


def latest_per_seed(runs: Iterable[RunRecord]) -> tuple[list[RunRecord], int]:
    """Keep the newest run per (model config, seed); also return how many were dropped."""
    newest: dict[tuple[str, int], RunRecord] = {}
    total = 0
    for run in runs:
        total += 1
        key = (run.model_config, run.seed)
        if key not in newest or run.start_time > newest[key].start_time:
            newest[key] = run
    kept = sorted(newest.values(), key=lambda r: (r.model_config, r.seed))
    return kept, total - len(kept)


def _order_key(run: RunRecord) -> tuple[float, str]:
    # unknown model classes go after the known learners, before the oracle / none brackets
    rank = MODEL_ORDER.index(run.model) if run.model in MODEL_ORDER else len(MODEL_ORDER) - 2.5
    return rank, run.model_config


def group_by_model(runs: Sequence[RunRecord]) -> dict[str, list[RunRecord]]:
    """Runs per model, keyed by label (``label [model_config]`` when a class appears twice).

    Groups are in :data:`MODEL_ORDER`; runs within a group are sorted by seed.
    """
    configs: dict[str, list[RunRecord]] = {}
    for run in sorted(runs, key=_order_key):
        configs.setdefault(run.model_config, []).append(run)
    classes = [group[0].model for group in configs.values()]
    groups: dict[str, list[RunRecord]] = {}
    for config, group in configs.items():
        label = group[0].label
        if classes.count(group[0].model) > 1:
            label = f"{label} [{config}]"
        groups[label] = sorted(group, key=lambda r: r.seed)
    return groups


def find_group(groups: dict[str, list[RunRecord]], model: str) -> str | None:
    """Label of the first group whose runs are of class ``model`` (``None`` if absent)."""
    return next((label for label, runs in groups.items() if runs[0].model == model), None)


class Artifacts:
    """Reads CSV artifacts and metric histories of runs, caching downloads in a temp folder."""

    def __init__(self, client: Any) -> None:
        self.client = client
        self._tmp = tempfile.TemporaryDirectory(prefix="ppps-report-")
        self._frames: dict[tuple[str, str], pd.DataFrame] = {}

    def close(self) -> None:
        """Delete the downloaded files."""
        self._tmp.cleanup()

    def __enter__(self) -> Artifacts:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def csv(self, run: RunRecord, path: str) -> pd.DataFrame:
        """The CSV artifact ``path`` of ``run``; :class:`ReportError` if the run lacks it."""
        key = (run.run_id, path)
        if key not in self._frames:
            try:
                self._frames[key] = pd.read_csv(self._local(run, path))
            except Exception as exc:
                raise ReportError(
                    f"run {run.run_id} ({run.label}, seed {run.seed}) has no readable artifact "
                    f"{path!r}: {exc}"
                ) from exc
        return self._frames[key]

    def _local(self, run: RunRecord, path: str) -> Path:
        """A local file for the artifact: read in place from a file store, else downloaded."""
        if run.artifact_uri.startswith("file://"):
            local = Path(unquote(urlparse(run.artifact_uri).path)) / path
            if local.is_file():
                return local
        dst = Path(self._tmp.name) / run.run_id
        dst.mkdir(exist_ok=True)
        return Path(self.client.download_artifacts(run.run_id, path, str(dst)))

    def curve(self, run: RunRecord, key: str) -> np.ndarray:
        """The metric history ``key`` of ``run`` ordered by step (empty if never logged)."""
        history = sorted(self.client.get_metric_history(run.run_id, key), key=lambda m: m.step)
        return np.array([m.value for m in history], dtype=float)

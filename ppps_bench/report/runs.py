"""Read the runs a report is made from, and pick the one sweep per cell preset they come from.

A *sweep* is one multirun invocation (tag ``sweep_id``, the sweep folder's name, shared by its
parent runs and its children; docs/design.md §8, ``ppps_bench.pipeline.tracking``). A report uses
the FINISHED children of the sweeps it is given (``--sweep`` / ``--parent-run-id``); without them,
each cell preset must have exactly one candidate sweep, else :class:`SweepAmbiguity` lists the
candidates. Runs are never deduplicated silently: two runs of the same model, cell and seed
(e.g. Optuna trials, or two sweeps named together) are an error. Nothing is recomputed: metrics
come from the run, per-pose arrays from its CSV artifacts, curves from the metric history.
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable, Hashable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlparse

import numpy as np
import pandas as pd

# re-exported (``as``) for the scripts in experiments/ that import them from here
from ppps_bench.metrics import BEFORE_METRIC as BEFORE_METRIC
from ppps_bench.metrics import FLOOR_METRIC as FLOOR_METRIC
from ppps_bench.metrics import RANK_METRIC as RANK_METRIC

#: the paper's proposed model (``model_config``), the reference of the paired tests
REFERENCE_CONFIG = "woa_rbf"
#: the paper's claimed ranking (``model_config``), best first
PAPER_RANKING = ("woa_rbf", "pso_rbf", "rbf")
#: model classes whose fit is a metaheuristic search with a best-fitness curve
#: (:data:`~ppps_bench.metrics.FIT_BEST_FITNESS`)
METAHEURISTIC_MODELS = ("PSORBF", "WOARBF")
#: model classes that bracket every result: no compensation (after = before) and the oracle
#: (the simulator's exact drive error); shown for scale, never recommended or tested
BRACKET_MODELS = ("NoCompensation", "Oracle")
#: the guard tag of a run whose model is not guarded
NO_GUARD = "off"
#: model configs of older stores that wrapped a model in a guard: (model config, guard mode)
LEGACY_GUARDED_CONFIGS = {"woa_rbf_clip": ("woa_rbf", "clip")}


class ReportError(RuntimeError):
    """The tracking store lacks what the report needs; the message says how to produce it."""


class SweepAmbiguity(ReportError):
    """Several sweeps match and none was chosen; the message lists the candidates."""


@dataclass(frozen=True)
class RunRecord:
    """One child run: identity tags, flattened params and logged metrics.

    ``model_config`` and ``guard`` name the variant a report groups by (``label`` is the
    model's own, without the guard); ``params`` are the logged ones (``model.*``, ``guard.*``,
    ``dataset.*`` ...)."""

    run_id: str
    model: str
    model_config: str
    label: str
    cell: str
    seed: int
    sweep_id: str = ""
    parent_run_id: str = ""
    status: str = "FINISHED"
    start_time: int = 0
    artifact_uri: str = ""
    tags: dict[str, str] = field(default_factory=dict, repr=False)
    end_time: int = 0
    params: dict[str, str] = field(default_factory=dict, repr=False)
    metrics: dict[str, float] = field(default_factory=dict, repr=False)
    guard: str = NO_GUARD

    @property
    def variant(self) -> tuple[str, str]:
        """What a report groups by: the model config and the guard mode."""
        return (self.model_config, self.guard)

    @property
    def variant_label(self) -> str:
        """``label``, with `` + guard=<mode>`` when a guard wraps the model."""
        return self.label if self.guard == NO_GUARD else f"{self.label} + guard={self.guard}"

    @property
    def sweep_key(self) -> str:
        """The sweep this run belongs to (its parent's id for runs logged before ``sweep_id``)."""
        return self.sweep_id or f"parent:{self.parent_run_id}"

    @property
    def n_train(self) -> int:
        """The logged ``dataset.n_train`` (-1 if not logged)."""
        try:
            return int(self.params.get("dataset.n_train", "-1"))
        except ValueError:
            return -1

    @property
    def is_bracket(self) -> bool:
        """No compensation or the oracle: a bracket, not a compensation method."""
        return self.model in BRACKET_MODELS


@dataclass(frozen=True)
class Parent:
    """A sweep's parent run (tag ``sweep=true``)."""

    run_id: str
    name: str
    sweep_id: str
    kind: str
    cell: str
    status: str
    start_time: int


@dataclass(frozen=True)
class Sweep:
    """The runs of one sweep that a report uses, with the parents they hang from."""

    key: str
    parents: tuple[Parent, ...]
    kind: str
    n_children: int
    n_finished: int
    cells: tuple[str, ...]
    #: per parent run id: (finished children, all children, cells of its finished children)
    per_parent: dict[str, tuple[int, int, tuple[str, ...]]] = field(default_factory=dict)

    @property
    def sweep_id(self) -> str:
        return self.key.removeprefix("parent:")

    @property
    def option(self) -> list[str]:
        """The command-line option that picks this sweep."""
        if self.key.startswith("parent:"):
            return ["--parent-run-id", self.sweep_id]
        return ["--sweep", self.sweep_id]


@dataclass(frozen=True)
class Selection:
    """FINISHED children of the chosen sweeps, the cells they cover, and the sweeps."""

    experiment: str
    runs: tuple[RunRecord, ...]
    cells: tuple[str, ...]
    sweeps: tuple[Sweep, ...]
    explicit: bool

    def of_cell(self, cell: str) -> list[RunRecord]:
        return [r for r in self.runs if r.cell == cell]

    def sweeps_of(self, cell: str) -> list[Sweep]:
        return [s for s in self.sweeps if cell in s.cells]

    def options(self) -> list[str]:
        """``--sweep ...`` (or ``--parent-run-id ...``) options that pick these sweeps again."""
        return [arg for sweep in self.sweeps for arg in sweep.option]

    @property
    def sweep_ids(self) -> list[str]:
        return [s.sweep_id for s in self.sweeps]


def producing_command(run_experiment: str, cell: str | None = None) -> str:
    """The experiment command that logs the runs a report section needs."""
    cell_part = f" cell={cell}" if cell else ""
    return f"python -m ppps_bench +experiment={run_experiment}{cell_part}"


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


def _search_all(client: Any, experiment_id: str, filter_string: str = "") -> list[Any]:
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


def _legacy_params(params: dict[str, str]) -> dict[str, str]:
    """The params of a :data:`LEGACY_GUARDED_CONFIGS` run as a ``guard=`` run logs them: the
    guard's ``model.mode`` / ``model.margin`` as ``guard.*``, ``model.model.*`` as ``model.*``."""
    out = {}
    for k, v in params.items():
        if k.startswith("model.model."):
            k = k.removeprefix("model.")
        elif k in ("model.mode", "model.margin"):
            k = "guard." + k.removeprefix("model.")
        out[k] = v
    return out


def _record(run: Any) -> RunRecord:
    tags = dict(run.data.tags)
    params = dict(run.data.params)
    model = tags.get("model", "unknown")
    config = tags.get("model_config", "") or model
    guard = tags.get("guard", "") or NO_GUARD
    if config in LEGACY_GUARDED_CONFIGS:
        config, guard = LEGACY_GUARDED_CONFIGS[config]
        params = _legacy_params(params)
    label = (tags.get("model_label", "") or model).split(" + guard", 1)[0]
    return RunRecord(
        run_id=run.info.run_id,
        model=model,
        model_config=config,
        label=label,
        cell=tags.get("cell", "") or tags.get("errors", ""),  # the tag's name in older stores
        seed=int(tags.get("seed", "-1")),
        sweep_id=tags.get("sweep_id", ""),
        parent_run_id=tags.get("mlflow.parentRunId", ""),
        status=str(run.info.status),
        start_time=int(run.info.start_time or 0),
        end_time=int(getattr(run.info, "end_time", None) or 0),
        artifact_uri=str(run.info.artifact_uri or ""),
        tags=tags,
        params=params,
        metrics=dict(run.data.metrics),
        guard=guard,
    )


def _parent(run: Any) -> Parent:
    tags = run.data.tags
    return Parent(
        run_id=run.info.run_id,
        name=str(run.info.run_name or run.info.run_id),
        sweep_id=tags.get("sweep_id", ""),
        kind=tags.get("sweep_kind", "?"),
        cell=tags.get("cell", ""),
        status=str(run.info.status),
        start_time=int(run.info.start_time or 0),
    )


def load_experiment(
    client: Any, experiment: str, uri: str
) -> tuple[list[RunRecord], dict[str, Parent]]:
    """Every child run (any status) of MLflow experiment ``experiment``, and its sweep parents.

    Raises :class:`ReportError` naming the producing command when the experiment is missing.
    """
    found = client.get_experiment_by_name(experiment)
    if found is None:
        raise ReportError(
            f"no MLflow experiment {experiment!r} in {uri}: run {producing_command(experiment)}"
        )
    runs = _search_all(client, found.experiment_id)
    children = [_record(r) for r in runs if "mlflow.parentRunId" in r.data.tags]
    parents = {r.info.run_id: _parent(r) for r in runs if r.data.tags.get("sweep") == "true"}
    return children, parents


def _when(ms: int) -> str:
    return time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(ms / 1000)) if ms else "?"


def describe_sweeps(sweeps: Iterable[Sweep]) -> str:
    """One line per parent run: sweep id, run name and id, start, children, kind, cells."""
    header = ("sweep_id", "parent run (id)", "started", "children", "kind", "cells")
    rows = []
    for s in sweeps:
        for p in s.parents:
            finished, total, cells = s.per_parent.get(
                p.run_id, (s.n_finished, s.n_children, s.cells)
            )
            rows.append(
                (
                    s.sweep_id,
                    f"{p.name} ({p.run_id})",
                    _when(p.start_time),
                    f"{finished} finished of {total}",
                    s.kind,
                    ",".join(cells),
                )
            )
    widths = [max(len(str(x)) for x in col) for col in zip(header, *rows, strict=True)]
    return "\n".join(
        "  " + "  ".join(str(x).ljust(w) for x, w in zip(row, widths, strict=True)).rstrip()
        for row in (header, *rows)
    )


def _sweeps(
    children: Sequence[RunRecord], parents: dict[str, Parent], keys: Iterable[str]
) -> list[Sweep]:
    """The :class:`Sweep` of each key, newest first."""
    out = []
    for key in keys:
        mine = [c for c in children if c.sweep_key == key]
        ids = sorted({c.parent_run_id for c in mine})
        mine_parents = tuple(
            parents.get(pid)
            or Parent(pid, pid, key.removeprefix("parent:"), "?", "", "?", 0)  # untagged parent
            for pid in ids
        )
        kinds = sorted(
            {p.kind for p in mine_parents} | {c.tags.get("sweep_kind", "?") for c in mine}
        )
        kinds = [k for k in kinds if k != "?"] or ["?"]
        out.append(
            Sweep(
                key=key,
                parents=tuple(sorted(mine_parents, key=lambda p: (p.start_time, p.run_id))),
                kind="+".join(kinds),
                n_children=len(mine),
                n_finished=sum(c.status == "FINISHED" for c in mine),
                cells=tuple(sorted({c.cell for c in mine if c.status == "FINISHED"})),
                per_parent={
                    pid: _counts([c for c in mine if c.parent_run_id == pid]) for pid in ids
                },
            )
        )
    start = {s.key: min((p.start_time for p in s.parents), default=0) for s in out}
    return sorted(out, key=lambda s: (-start[s.key], s.key))


def _counts(runs: Sequence[RunRecord]) -> tuple[int, int, tuple[str, ...]]:
    finished = [r for r in runs if r.status == "FINISHED"]
    return len(finished), len(runs), tuple(sorted({r.cell for r in finished}))


def unit_key(run: RunRecord) -> tuple[Hashable, ...]:
    """What must be unique among a report's runs: cell, model config, guard, seed."""
    return (run.cell, *run.variant, run.seed)


def select_runs(
    children: Sequence[RunRecord],
    parents: dict[str, Parent],
    *,
    experiment: str,
    cells: Sequence[str] | None = None,
    sweeps: Sequence[str] = (),
    parent_ids: Sequence[str] = (),
    unit: Callable[[RunRecord], tuple[Hashable, ...]] = unit_key,
    what: str = "report",
) -> Selection:
    """The FINISHED children a report uses (see the module docstring).

    ``sweeps`` / ``parent_ids`` pick sweeps explicitly (their union is used); without them each
    cell preset in ``cells`` (default: every cell the runs have) must come from one sweep, else
    :class:`SweepAmbiguity`. Two runs with the same ``unit`` are a :class:`ReportError`.
    """
    explicit = bool(sweeps or parent_ids)
    every = _sweeps(children, parents, dict.fromkeys(c.sweep_key for c in children))
    if not every:
        raise ReportError(
            f"no multirun children in experiment {experiment!r}: run "
            f"{producing_command(experiment)}"
        )
    pool = list(children)
    if parent_ids:
        known = {c.parent_run_id for c in children}
        unknown = [p for p in parent_ids if p not in known]
        if unknown:
            raise ReportError(
                f"no child runs of parent run(s) {', '.join(unknown)} in experiment "
                f"{experiment!r}; its sweeps:\n{describe_sweeps(every)}"
            )
        pool = [c for c in pool if c.parent_run_id in set(parent_ids)]
    if sweeps:
        known = {c.sweep_id for c in children} | {c.sweep_key for c in children}
        unknown = [s for s in sweeps if s not in known]
        if unknown:
            raise ReportError(
                f"no sweep {', '.join(unknown)} in experiment {experiment!r}; its sweeps:\n"
                f"{describe_sweeps(every)}"
            )
        pool = [c for c in pool if c.sweep_id in set(sweeps) or c.sweep_key in set(sweeps)]
    finished = [c for c in pool if c.status == "FINISHED"]
    present = sorted({c.cell for c in finished})
    wanted = list(cells) if cells else present
    missing = [c for c in wanted if c not in present]
    if missing:
        scope = " in the chosen sweep(s)" if explicit else ""
        raise ReportError(
            "\n".join(
                f"no FINISHED runs with cell={c} in experiment {experiment!r}{scope}: run "
                f"{producing_command(experiment, c)}"
                for c in missing
            )
        )
    finished = [c for c in finished if c.cell in wanted]
    if not explicit:
        ambiguous = [c for c in wanted if len({r.sweep_key for r in finished if r.cell == c}) > 1]
        if ambiguous:
            keys = dict.fromkeys(r.sweep_key for r in finished if r.cell in ambiguous)
            raise SweepAmbiguity(
                f"several sweeps of experiment {experiment!r} have runs for cell(s) "
                f"{', '.join(ambiguous)}; a {what} uses one sweep per cell and never mixes them. "
                "Pick with --sweep SWEEP_ID (repeatable) or --parent-run-id ID (repeatable):\n"
                + describe_sweeps(_sweeps(children, parents, keys))
            )
    _check_unique(finished, unit)
    used = _sweeps(pool, parents, dict.fromkeys(r.sweep_key for r in finished))
    used = [replace(s, cells=tuple(c for c in s.cells if c in wanted)) for s in used]

    return Selection(
        experiment=experiment,
        runs=tuple(sorted(finished, key=lambda r: (r.cell, *r.variant, r.n_train, r.seed))),
        cells=tuple(wanted),
        sweeps=tuple(sorted(used, key=lambda s: s.sweep_id)),
        explicit=explicit,
    )


def _check_unique(
    runs: Sequence[RunRecord], unit: Callable[[RunRecord], tuple[Hashable, ...]]
) -> None:
    """:class:`ReportError` if two runs share a unit (e.g. Optuna trials of one seed)."""
    seen: dict[tuple[Hashable, ...], list[RunRecord]] = {}
    for run in runs:
        seen.setdefault(unit(run), []).append(run)
    dupes = {k: v for k, v in seen.items() if len(v) > 1}
    if not dupes:
        return
    key, group = next(iter(dupes.items()))
    sweeps = sorted(
        {f"{r.sweep_id or r.parent_run_id} ({r.tags.get('sweep_kind', '?')})" for r in group}
    )
    raise ReportError(
        f"{len(dupes)} model/seed cell(s) have more than one run, e.g. {len(group)} runs of "
        f"{key} in sweep(s) {', '.join(sweeps)}; a report needs one run per model and seed "
        "(an Optuna sweep has one run per trial: report a seed or grid sweep instead)"
    )


def median_of(runs: Sequence[RunRecord], key: str) -> float:
    """Median of the logged ``key`` over ``runs`` (NaN when none logged it)."""
    values = np.array([r.metrics.get(key, np.nan) for r in runs], dtype=float)
    values = values[np.isfinite(values)]
    return float(np.median(values)) if values.size else float("nan")


def group_by_model(
    runs: Sequence[RunRecord], order_by: str = RANK_METRIC
) -> dict[str, list[RunRecord]]:
    """Runs per variant (model config and guard), keyed by its :attr:`RunRecord.variant_label`
    (``label [config]`` when two configs share a label), ordered by the median of ``order_by``
    (lowest first, missing last, then by label); runs within a group sorted by seed."""
    variants: dict[tuple[str, str], list[RunRecord]] = {}
    for run in runs:
        variants.setdefault(run.variant, []).append(run)
    labels = [g[0].variant_label for g in variants.values()]
    named = {
        (
            g[0].variant_label
            if labels.count(g[0].variant_label) == 1
            else f"{g[0].variant_label} [{config}]"
        ): g
        for (config, _), g in variants.items()
    }

    def order(item: tuple[str, list[RunRecord]]) -> tuple[bool, float, str]:
        med = median_of(item[1], order_by)
        return (not np.isfinite(med), med if np.isfinite(med) else 0.0, item[0])

    return {
        label: sorted(group, key=lambda r: (r.seed, r.n_train))
        for label, group in sorted(named.items(), key=order)
    }


def find_group(
    groups: Mapping[str, Sequence[RunRecord]], model_config: str, guard: str = NO_GUARD
) -> str | None:
    """Label of the group of ``model_config`` behind ``guard`` (``None`` if absent)."""
    wanted = (model_config, guard)
    return next((k for k, runs in groups.items() if runs[0].variant == wanted), None)


def find_class(groups: dict[str, list[RunRecord]], model: str) -> str | None:
    """Label of the first group whose runs are of model class ``model`` (``None`` if absent)."""
    return next((k for k, runs in groups.items() if runs[0].model == model), None)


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

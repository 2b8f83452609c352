"""Reference runs for the sampler tests: the direct optimizer (ask/tell, every point evaluated)
and the slots a population sampler hands out when it fills repeats from earlier trials."""

from __future__ import annotations

import math
from collections.abc import Callable, Collection
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from optuna.trial import TrialState

from ppps_bench.optim import OptimizerState
from ppps_bench.optim._space import BoxSpace


def key_of(params: dict[str, Any]) -> tuple:
    return tuple(sorted(params.items()))


def trial_key(t) -> tuple:
    return key_of({n: v for n, v in t.params.items() if not t.distributions[n].single()})


@dataclass
class Reference:
    """``handed``: ``(generation, index, x, params)`` in hand-out order (one trial each);
    ``cached``: the ``(generation, index)`` filled with an earlier slot's value instead, and
    ``source[(generation, index)]``: the position in ``handed`` of that earlier slot;
    ``states[g]``: the optimizer state after generation ``g`` was told."""

    handed: list[tuple[int, int, np.ndarray, dict[str, Any]]] = field(default_factory=list)
    cached: list[tuple[int, int]] = field(default_factory=list)
    source: dict[tuple[int, int], int] = field(default_factory=dict)
    states: list[OptimizerState] = field(default_factory=list)

    def cached_before(self, gens: int) -> list[tuple[int, int]]:
        return [(g, k) for g, k in self.cached if g < gens]

    def handed_before(self, gens: int) -> int:
        return sum(h[0] < gens for h in self.handed)

    def slots(self, n: int | None = None) -> list[tuple[int, int]]:
        return [(g, k) for g, k, _, _ in self.handed[:n]]

    def points(self, n: int | None = None) -> np.ndarray:
        return np.array([list(p.values()) for _, _, _, p in self.handed[:n]])

    def per_generation(self, g: int) -> int:
        return sum(h[0] == g for h in self.handed)


def reference(
    opt_cls,
    f: Callable[[dict[str, Any]], float],
    space: dict,
    gens: int,
    *,
    max_iter: int,
    pop: int,
    seed: int = 0,
    inf_at: Collection[tuple[int, int]] = (),
    hold: Callable[[int, int], bool] = lambda g, k: False,
) -> Reference:
    """Run ``gens`` generations of the direct optimizer on ``f`` of the parameters.

    Every point is evaluated (a repeat normally, again). The handed-out slots are those whose
    parameters no earlier handed slot evaluated with a finite value; slots ``inf_at`` are told
    +inf (and fill nothing); ``hold(g, k)``: slot ``k`` still runs in generation ``g`` (held,
    not handed out).
    """
    box = BoxSpace(space)
    opt = opt_cls(pop, max_iter, seed=seed, nan_policy="inf").start(box.lower, box.upper)
    ref, done = Reference(), {}
    for g in range(gens):
        X = opt.ask()
        y, held = np.empty(pop), []
        for k, x in enumerate(X):
            params = box.to_params(x)
            key, value = key_of(params), f(params)  # evaluated normally
            if hold(g, k):
                held.append(k)
                y[k] = math.inf
            elif key in done:
                ref.cached.append((g, k))
                ref.source[g, k] = done[key]
                y[k] = value
            else:
                ref.handed.append((g, k, x, params))
                y[k] = math.inf if (g, k) in inf_at else value
                if math.isfinite(y[k]):
                    done[key] = len(ref.handed) - 1
        opt.tell(y, hold=held)
        ref.states.append(opt.get_state())
    return ref


def attr(trial, sampler_cls, name):
    """A trial system attr of the sampler; ``run`` and ``x`` are read from its slot claim."""
    if name in ("run", "x"):
        return (trial.system_attrs.get(f"{sampler_cls.__name__}:slot") or {}).get(name)
    return trial.system_attrs.get(f"{sampler_cls.__name__}:{name}")


def slot_of(trial, sampler_cls) -> tuple[int, int] | None:
    g = attr(trial, sampler_cls, "generation")
    return None if g is None else (g, attr(trial, sampler_cls, "index"))


def record_of(study, sampler_cls) -> dict[str, Any]:
    return study._storage.get_study_system_attrs(study._study_id)[f"{sampler_cls.__name__}:state"]


def cached_entries(study, sampler_cls) -> dict[tuple[int, int], int]:
    """``(generation, index)`` -> source trial number of every slot filled from the cache."""
    out: dict[tuple[int, int], int] = {}
    for t in study.trials:
        for _run, g, k, source in attr(t, sampler_cls, "cached") or ():
            out.setdefault((g, k), source)
    return out


def slot_values(study, sampler_cls) -> dict[int, dict[int, float]]:
    """generation -> slot -> value: the lowest-numbered owner's (inf unless COMPLETE), or the
    value of the trial that filled the slot."""
    trials = study.trials
    out: dict[int, dict[int, float]] = {}
    for t in trials:
        if (slot := slot_of(t, sampler_cls)) is not None:
            v = t.value if t.state == TrialState.COMPLETE else math.inf
            out.setdefault(slot[0], {}).setdefault(slot[1], v)
    for (g, k), source in cached_entries(study, sampler_cls).items():
        out.setdefault(g, {})[k] = trials[source].value
    return out


def best_per_generation(study, sampler_cls, pop: int, sign: float = 1.0) -> np.ndarray:
    """Running best of the full generations (``sign=-1``: a maximized study, negated)."""
    gens = slot_values(study, sampler_cls)
    full = []
    for g in range(len(gens)):
        if len(gens.get(g, {})) != pop:
            break
        full.append(min(sign * v for v in gens[g].values()))
    return np.minimum.accumulate(full)


def assert_no_repeats(trials) -> None:
    """No two COMPLETE trials hold the same parameter vector."""
    keys = [trial_key(t) for t in trials if t.state == TrialState.COMPLETE]
    assert len(keys) == len(set(keys)), f"{len(keys) - len(set(keys))} repeated vectors"


def same_state(a: dict[str, Any], b: OptimizerState) -> bool:
    """Bit-identical: the stored dict equals the reference's (floats round-trip exactly)."""
    return a == b.to_dict()

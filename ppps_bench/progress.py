"""A progress hook that long loops report to, without threading callbacks through estimators.

Optimizers call :func:`report` once per iteration; whoever wants a progress bar installs a
callback with :func:`reporting`. Without one, :func:`report` costs a context-variable lookup.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar

Callback = Callable[[int, int, float], None]
_CALLBACK: ContextVar[Callback | None] = ContextVar("ppps_bench_progress", default=None)


def report(iteration: int, total: int, best: float) -> None:
    """Tell the active callback that ``iteration`` of ``total`` is done with best value ``best``."""
    callback = _CALLBACK.get()
    if callback is not None:
        callback(iteration, total, best)


@contextmanager
def reporting(callback: Callback) -> Iterator[None]:
    """Install ``callback(iteration, total, best)`` for the duration of the block."""
    token = _CALLBACK.set(callback)
    try:
        yield
    finally:
        _CALLBACK.reset(token)

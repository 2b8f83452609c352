"""Building components from Hydra configs with an explicit execution whitelist."""

from __future__ import annotations

from typing import Any

from hydra.utils import instantiate

#: config-selected ``_target_`` prefixes that ppps-bench will execute
EXECUTION_WHITELIST = ("ppps_bench.*", "optuna.samplers.*", "optuna.pruners.*")


def build(config: Any, **kwargs: Any) -> Any:
    """``hydra.utils.instantiate`` restricted to :data:`EXECUTION_WHITELIST`."""
    return instantiate(config, _execution_whitelist_=list(EXECUTION_WHITELIST), **kwargs)

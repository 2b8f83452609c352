"""Building components from Hydra configs with an explicit execution whitelist."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hydra.utils import instantiate
from omegaconf import OmegaConf

#: config-selected ``_target_`` prefixes that ppps-bench will execute
EXECUTION_WHITELIST = ("ppps_bench.*", "optuna.samplers.*", "optuna.pruners.*")


def build(config: Any, **kwargs: Any) -> Any:
    """``hydra.utils.instantiate`` restricted to :data:`EXECUTION_WHITELIST`."""
    return instantiate(config, _execution_whitelist_=list(EXECUTION_WHITELIST), **kwargs)


def project_root() -> str:
    """The checkout holding ``pyproject.toml`` next to the package, else the working directory.

    Registered as the ``${ppps_root:}`` resolver that ``conf/paths/default.yaml`` uses.
    """
    here = Path(__file__).resolve().parents[1]
    return str(here if (here / "pyproject.toml").exists() else Path.cwd())


if not OmegaConf.has_resolver("ppps_root"):
    OmegaConf.register_resolver("ppps_root", project_root)

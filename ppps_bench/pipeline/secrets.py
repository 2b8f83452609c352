"""Passwords in URIs never reach the screen, MLflow, or a file: ``scheme://user:***@host``.

Any ``scheme://user:password@`` in a string (``tracking.uri``, ``hydra.sweeper.storage``, a
PostgreSQL URL in an error message) is redacted by :func:`redact`; :func:`redact_tree` does it
for every string of a config tree, and :func:`redact_file` rewrites a file in place (Hydra's
``.hydra/*.yaml``, ``multirun.yaml``) readable by its owner only. Pass secrets through the
environment instead (``tracking.uri=${oc.env:MLFLOW_TRACKING_URI}`` keeps them out of configs;
MLflow also reads ``MLFLOW_TRACKING_USERNAME`` / ``MLFLOW_TRACKING_PASSWORD``).
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

#: ``scheme://user:password@`` with the password as group 2 (no ``@`` or ``/`` inside it)
_CREDENTIALS = re.compile(r"([A-Za-z][A-Za-z0-9+.\-]*://[^/\s:@]*:)([^@\s/]+)(@)")
MASK = "***"


def redact(text: str) -> str:
    """``text`` with the password of every URI replaced by ``***``."""
    return _CREDENTIALS.sub(rf"\g<1>{MASK}\g<3>", text)


def has_secret(text: str) -> bool:
    """Whether ``text`` contains a URI with a password."""
    return _CREDENTIALS.search(text) is not None


def redact_tree(tree: Any) -> Any:
    """A copy of a nested dict/list tree with every string redacted."""
    if isinstance(tree, str):
        return redact(tree)
    if isinstance(tree, Mapping):
        return {k: redact_tree(v) for k, v in tree.items()}
    if isinstance(tree, list | tuple):
        return [redact_tree(v) for v in tree]
    return tree


def redact_file(path: str | Path) -> None:
    """Redact ``path`` in place if it holds a secret, and make it readable by its owner only."""
    path = Path(path)
    if not path.is_file():
        return
    text = path.read_text(encoding="utf-8")
    if has_secret(text):
        tmp = path.with_name(f".{path.name}.redacted")
        tmp.write_text(redact(text), encoding="utf-8")
        os.chmod(tmp, 0o600)
        os.replace(tmp, path)
    else:
        os.chmod(path, 0o600)


def redact_hydra_folder(folder: str | Path) -> None:
    """Redact the config files Hydra saves for a run or a sweep (``.hydra/``, ``multirun.yaml``)."""
    folder = Path(folder)
    for path in [*folder.glob(".hydra/*.yaml"), folder / "multirun.yaml"]:
        redact_file(path)

"""Save and load fitted models: one joblib file with the class, the params and the fitted state.

File layout (a dict): ``format`` (``FORMAT``), ``class`` (``module.QualName``), ``params``
(``get_params(deep=False)``) and ``state`` (the attributes ending in ``_``). Torch parts are
never pickled as modules: an estimator with torch state implements ``_get_state`` /
``_set_state`` and stores ``torch.save(module.state_dict())`` bytes (see
:func:`torch_state_bytes`), loaded back with ``weights_only=True``. Like any pickle, load files
you trust only.
"""

from __future__ import annotations

import importlib
import io
from pathlib import Path
from typing import Any

import joblib
import torch

FORMAT = "ppps_bench.models/1"


def _class_path(cls: type) -> str:
    return f"{cls.__module__}.{cls.__qualname__}"


def fitted_state(model: Any) -> dict[str, Any]:
    """The fitted attributes of ``model`` (its ``_get_state`` hook if it has one)."""
    if hasattr(model, "_get_state"):
        return model._get_state()
    return {k: v for k, v in vars(model).items() if k.endswith("_") and not k.startswith("_")}


def save_model(model: Any, path: str | Path) -> Path:
    """Write ``model`` (a fitted or unfitted estimator) to ``path``; returns the path."""
    path = Path(path)
    payload = {
        "format": FORMAT,
        "class": _class_path(type(model)),
        "params": model.get_params(deep=False),
        "state": fitted_state(model),
    }
    joblib.dump(payload, path)
    return path


def _read(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"model file not found: {path}")
    payload = joblib.load(path)
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise ValueError(f"{path} is not a ppps_bench model file (expected format {FORMAT!r})")
    return payload


def _resolve(class_path: str) -> type:
    module, _, name = class_path.rpartition(".")
    if not module.startswith("ppps_bench."):
        raise ValueError(f"refusing to load model class {class_path!r} from outside ppps_bench")
    return getattr(importlib.import_module(module), name)


def load_model(path: str | Path, expected: type | None = None) -> Any:
    """Rebuild the model saved at ``path``; with ``expected``, the file must hold that class."""
    payload = _read(path)
    if expected is not None and payload["class"] != _class_path(expected):
        raise ValueError(
            f"{path} holds a {payload['class']} model, not {_class_path(expected)}; "
            "load it with that class or with ppps_bench.models.load_model"
        )
    model = _resolve(payload["class"])(**payload["params"])
    state = payload["state"]
    if hasattr(model, "_set_state"):
        model._set_state(state)
    else:
        for key, value in state.items():
            setattr(model, key, value)
    return model


def torch_state_bytes(module: torch.nn.Module) -> bytes:
    """``torch.save`` of the module's state dict, as bytes."""
    buffer = io.BytesIO()
    torch.save(module.state_dict(), buffer)
    return buffer.getvalue()


def load_torch_state(module: torch.nn.Module, data: bytes) -> None:
    """Inverse of :func:`torch_state_bytes` (tensors only: ``weights_only=True``)."""
    module.load_state_dict(torch.load(io.BytesIO(data), weights_only=True))

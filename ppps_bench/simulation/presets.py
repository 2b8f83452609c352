"""The named cell presets, read from the packaged configs ``conf/cell/<name>.yaml``.

The YAML files are the one definition of each preset (tolerances, scale, tracker, compliance);
:func:`preset` composes and builds the same config the CLI's ``cell=<name>`` selects.
"""

from __future__ import annotations

from functools import cache

from ppps_bench.config import build, compose_group, conf_options
from ppps_bench.simulation.cell import CellSpec


def preset_names() -> tuple[str, ...]:
    """The presets shipped with the package: the files of ``conf/cell/``."""
    return tuple(conf_options("cell"))


@cache
def preset(name: str) -> CellSpec:
    """The :class:`CellSpec` of preset ``name``: ``paper``, ``none``, ``tracker``, ``compliant``."""
    names = preset_names()
    if name not in names:
        raise ValueError(f"cell must be one of {list(names)}, got {name!r}")
    spec = build(compose_group("cell", name), _convert_="all")
    assert isinstance(spec, CellSpec)
    return spec

"""Numeric CSV files with named columns, refused before any work when malformed.

Every error names the file, the line (1-based, the header is line 1) and the column, so a user
can open the file at the right place.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np


class FileFormatError(ValueError):
    """A data file is missing or malformed; the message names the file, line and column."""


def read_columns(
    path: str | Path,
    required: Sequence[str],
    optional: Sequence[str] = (),
    *,
    text: Sequence[str] = (),
    exact: bool = False,
) -> dict[str, np.ndarray]:
    """The columns of a CSV file as arrays: floats, except the ``text`` columns (strings).

    ``required`` columns must all be present; ``optional`` and ``text`` ones may be; any other
    column is an error (a typo would otherwise be ignored). ``exact`` also fixes the order to
    ``required``. Every float must be finite.
    """
    path = Path(path)
    if not path.is_file():
        raise FileFormatError(f"{path}: no such file")
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise FileFormatError(f"{path}: the file is empty; expected a header {','.join(required)}")
    header = [h.strip() for h in rows[0]]
    known = [*required, *optional, *text]
    if exact and tuple(header) != tuple(required):
        raise FileFormatError(
            f"{path}, line 1: header must be {','.join(required)}, got {','.join(header)}"
        )
    missing = [c for c in required if c not in header]
    unknown = [c for c in header if c not in known]
    duplicated = sorted({c for c in header if header.count(c) > 1})
    if missing or unknown or duplicated:
        problems = [
            f"missing column(s) {', '.join(missing)}" if missing else "",
            f"unknown column(s) {', '.join(unknown)}" if unknown else "",
            f"repeated column(s) {', '.join(duplicated)}" if duplicated else "",
        ]
        raise FileFormatError(
            f"{path}, line 1: {'; '.join(p for p in problems if p)} (allowed: {', '.join(known)})"
        )
    body = [(i, r) for i, r in enumerate(rows[1:], start=2) if any(v.strip() for v in r)]
    if not body:
        raise FileFormatError(f"{path}: no data rows after the header")
    out: dict[str, list] = {c: [] for c in header}
    for line, row in body:
        if len(row) != len(header):
            raise FileFormatError(
                f"{path}, line {line}: {len(row)} field(s), the header has {len(header)}"
            )
        for name, raw in zip(header, row, strict=True):
            if name in text:
                out[name].append(raw.strip())
                continue
            try:
                value = float(raw)
            except ValueError:
                raise FileFormatError(
                    f"{path}, line {line}, column {name}: {raw.strip()!r} is not a number"
                ) from None
            if not math.isfinite(value):
                raise FileFormatError(
                    f"{path}, line {line}, column {name}: {raw.strip()} is not a finite number"
                )
            out[name].append(value)
    return {c: np.asarray(v, dtype=object if c in text else float) for c, v in out.items()}

"""Markdown snippets for ``index.md``: pipe tables, figures with captions, key-value lists."""

from __future__ import annotations

from collections.abc import Mapping, Sequence


def _cell(text: object) -> str:
    return str(text).replace("|", r"\|").replace("\n", " ")


def table(header: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    """A GitHub pipe table; first column left-aligned, the others right-aligned."""
    lines = [
        "| " + " | ".join(_cell(h) for h in header) + " |",
        "|" + "|".join([":---", *["---:"] * (len(header) - 1)]) + "|",
    ]
    lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def figure(filename: str, title: str, caption: str) -> str:
    """An embedded PNG followed by its caption (``**title.** caption``)."""
    return f"![{title}]({filename})\n\n*{title}.* {caption}"


def bullets(items: Mapping[str, object]) -> str:
    """``- **key**: value`` lines."""
    return "\n".join(f"- **{key}**: {value}" for key, value in items.items())

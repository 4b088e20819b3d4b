"""Markdown table lines for the benchmarks' output: a header with its separator, and rows."""

from __future__ import annotations


def row(*cells: object) -> str:
    """`| a | b | c |` from the cells as given (already formatted)."""
    return "| " + " | ".join(str(c) for c in cells) + " |"


def header(*columns: str) -> str:
    """The header row and the separator under it (two lines)."""
    return row(*columns) + "\n|" + "---|" * len(columns)

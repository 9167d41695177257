"""Markdown for ``report.md``: tables and pole lists, formatted the same way in every section."""

from __future__ import annotations

import re

import numpy as np
import pandas as pd

__all__ = ["fmt", "md_table", "pole", "poles", "anchor", "link"]


def fmt(x, digits: int = 4) -> str:
    """A number with ``digits`` significant digits (``-`` for NaN, exponent form from 1e5)."""
    if isinstance(x, (float, np.floating)):
        if np.isnan(x):
            return "-"
        return f"{x:.{digits}g}" if abs(x) < 1e5 else f"{x:.4e}"
    return str(x)


def _cell(text: str) -> str:
    """A Markdown table cell: ``|`` escaped (``Rth||Cth`` would split the row), no newlines."""
    return text.replace("|", "\\|").replace("\n", " ")


def md_table(df: pd.DataFrame, digits: int = 4) -> str:
    cols = list(df.columns)
    lines = ["| " + " | ".join(_cell(c) for c in cols) + " |", "|" + "---|" * len(cols)]
    for _, r in df.iterrows():
        lines.append("| " + " | ".join(_cell(fmt(r[c], digits)) for c in cols) + " |")
    return "\n".join(lines)


def pole(real: float, imag: float) -> str:
    return f"{real:.4f}" + (f" {'+' if imag >= 0 else '-'} {abs(imag):.4f}j" if imag else "")


def poles(df: pd.DataFrame) -> str:
    """``real`` and ``imag`` columns as a comma-separated list of poles."""
    return ", ".join(pole(a, b) for a, b in zip(df["real"], df["imag"]))


def anchor(heading: str) -> str:
    """The anchor GitHub (and most Markdown viewers: VS Code, pandoc's gfm) give a heading: lower case,
    every character but letters, digits, spaces, ``-`` and ``_`` dropped, spaces to ``-``
    (``"8. Claims audit"`` -> ``8-claims-audit``)."""
    text = heading.lstrip("#").strip().lower()
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def link(heading: str, text: str | None = None) -> str:
    """A Markdown link to the heading's anchor (:func:`anchor`), labelled ``text`` (default the heading)."""
    label = heading.lstrip("#").strip() if text is None else text
    return f"[{label}](#{anchor(heading)})"

"""Plain-text tables for examples, benchmarks and the command line."""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["format_table"]


def _cell(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def format_table(headers: Sequence[str], rows: Sequence[Sequence]) -> str:
    """Align ``rows`` under ``headers``; floats get 4 significant digits.

    Examples
    --------
    >>> print(format_table(["method", "ms"], [["pcc", 12.345], ["rwr", 3.0]]))
    method  ms
    ------  -----
    pcc     12.35
    rwr     3
    """
    cells = [[_cell(v) for v in row] for row in rows]
    widths = [max(len(h), *(len(r[i]) for r in cells)) if cells else len(h)
              for i, h in enumerate(headers)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(headers, widths, strict=True)).rstrip(),
             "  ".join("-" * w for w in widths)]
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()
              for r in cells]
    return "\n".join(lines)

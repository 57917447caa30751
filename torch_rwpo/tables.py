"""Plain-text tables for examples, benchmarks and the command line."""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["format_table"]


def _cell(value) -> str:
    if isinstance(value, float):
        return "-" if value != value else f"{value:.4g}"  # NaN: no value
    return str(value)


def format_table(headers: Sequence[str], rows: Sequence[Sequence]) -> str:
    """Align ``rows`` under ``headers``; floats get 4 significant digits, NaN is "-".

    ``headers`` is a sequence of strings (not one string) and every row has one cell per
    header; otherwise a TypeError/ValueError names the row.

    Examples
    --------
    >>> rows = [["pcc", 12.345], ["rwr", 3.0], ["n/a", float("nan")]]
    >>> print(format_table(["method", "ms"], rows))
    method  ms
    ------  -----
    pcc     12.35
    rwr     3
    n/a     -
    """
    if isinstance(headers, (str, bytes)) or not isinstance(headers, Sequence):
        raise TypeError(f"headers must be a sequence of strings, got {type(headers).__name__}")
    if isinstance(rows, (str, bytes)) or not hasattr(rows, "__iter__"):
        raise TypeError(f"rows must be a sequence of rows, got {type(rows).__name__}")
    rows = list(rows)
    for i, row in enumerate(rows):
        if isinstance(row, (str, bytes)) or not hasattr(row, "__len__"):
            raise TypeError(f"rows[{i}] must be a sequence of cells, got {type(row).__name__}")
        if len(row) != len(headers):
            raise ValueError(f"rows[{i}] has {len(row)} cells, but there are {len(headers)} "
                             f"headers")
    cells = [[_cell(v) for v in row] for row in rows]
    widths = [max(len(h), *(len(r[i]) for r in cells)) if cells else len(h)
              for i, h in enumerate(headers)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(headers, widths, strict=True)).rstrip(),
             "  ".join("-" * w for w in widths)]
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()
              for r in cells]
    return "\n".join(lines)

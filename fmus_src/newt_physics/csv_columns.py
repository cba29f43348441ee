"""Numeric CSV tables read by column name (the road table, the torque table): one reader with
one set of messages, as the native twins share ``lib/newt_table``."""

from __future__ import annotations

import csv
import math
import os
from typing import Callable, Sequence

from .errors import ParameterError

__all__ = ["read_columns"]


def read_columns(path: str | os.PathLike, columns: Sequence[str],
                 check_row: Callable[[int, list[float], dict], None] | None = None
                 ) -> dict[str, list[float]]:
    """``{column: values}`` of the named header columns of a CSV file (others ignored).

    ``check_row(row_no, values, columns_so_far)`` is called after each row is read (before it
    is added), so a caller's own rule (x increasing) fails at the first row that breaks it.

    Raises
    ------
    ParameterError
        (``table_file``) naming the file, and the row and column where there is one: unreadable
        file, a missing column, a non-number, NaN/inf, no data rows, or ``check_row``'s own.
    """
    path = os.fspath(path)
    try:
        fh = open(path, newline="")
    except OSError as e:
        raise ParameterError("table_file", path, f"cannot be read: {e.strerror}") from None
    cols: dict[str, list[float]] = {c: [] for c in columns}
    with fh:
        reader = csv.DictReader(fh)
        header = [h.strip() for h in (reader.fieldnames or [])]
        reader.fieldnames = header
        for c in columns:
            if c not in header:
                raise ParameterError("table_file", path, f"has no column '{c}' "
                                     f"(header: {', '.join(header) or 'none'})")
        for row_no, row in enumerate(reader, start=2):  # row 1 is the header
            vals = []
            for c in columns:
                txt = (row.get(c) or "").strip()
                try:
                    v = float(txt)
                except ValueError:
                    raise ParameterError("table_file", path, f"row {row_no}, column '{c}': "
                                         f"{txt!r} is not a number") from None
                if not math.isfinite(v):
                    raise ParameterError("table_file", path, f"row {row_no}, column '{c}': "
                                         f"{txt!r} is not finite")
                vals.append(v)
            if check_row is not None:
                check_row(row_no, vals, cols)
            for c, v in zip(columns, vals, strict=True):
                cols[c].append(v)
    if not cols[columns[0]]:
        raise ParameterError("table_file", path, "has no data rows")
    return cols

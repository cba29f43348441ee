"""MAT-file level 5 writer for a run's results: double column vectors and cell columns of strings.

Written here (numpy only) so that a run does not import ``scipy.io``, which pulls in
``scipy.sparse`` and costs more than the rest of a short run. The bytes are those of
``scipy.io.savemat(..., oned_as="column")`` without compression (tested against it, header
timestamp aside), so any MAT reader reads them as it reads scipy's.

Layout (MATLAB "MAT-File Format", level 5): a 128-byte header, then one ``miMATRIX`` element
per variable holding its array flags, dimensions, name and data, each sub-element padded to 8
bytes; data of at most 4 bytes goes in the "small data element" form.
"""

import os
import struct
import time as _time

import numpy as np

MI_INT8, MI_INT32, MI_UINT32, MI_DOUBLE, MI_MATRIX, MI_UTF8 = 1, 5, 6, 9, 14, 16
MX_CELL, MX_CHAR, MX_DOUBLE = 1, 4, 6


def _element(mtype, payload, small_ok=True):
    """One data element: tag + payload padded to 8 bytes (small form if it fits in 4)."""
    n = len(payload)
    if small_ok and 0 < n <= 4:
        return struct.pack("<I", (n << 16) | mtype) + payload + b"\0" * (4 - n)
    return struct.pack("<II", mtype, n) + payload + b"\0" * (-n % 8)


def _matrix(mx_class, dims, name, data_elements):
    body = (_element(MI_UINT32, struct.pack("<II", mx_class, 0))
            + _element(MI_INT32, struct.pack(f"<{len(dims)}i", *dims))
            + _element(MI_INT8, name.encode("ascii"))
            + data_elements)
    return struct.pack("<II", MI_MATRIX, len(body)) + body


def _column(name, values):
    a = np.ascontiguousarray(values, dtype="<f8").reshape(-1)
    dims = (a.size, 1) if a.size else (0, 0)        # empty: 0 x 0, as scipy writes it
    return _matrix(MX_DOUBLE, dims, name, _element(MI_DOUBLE, a.tobytes()))


def _char(name, text):
    return _matrix(MX_CHAR, (1, len(text)), name, _element(MI_UTF8, text.encode("utf-8")))


def _cell_column(name, texts):
    return _matrix(MX_CELL, (len(texts), 1), name, b"".join(_char("", t) for t in texts))


def header():
    """The 128-byte header: descriptive text, no subsystem data, version 0x0100, 'IM'
    (little-endian)."""
    text = (f"MATLAB 5.0 MAT-file Platform: {os.name}, "
            f"Created on: {_time.asctime()}").encode("ascii")
    return text[:116].ljust(116, b"\0") + b"\0" * 8 + struct.pack("<H", 0x0100) + b"IM"


def write(path, columns, cells):
    """Write ``columns`` (name -> 1-D float array, stored n x 1) and ``cells`` (name -> list
    of str, stored as an n x 1 cell of char rows) to ``path``, in that order. Names must be
    valid Matlab names (ASCII)."""
    with open(path, "wb") as f:
        f.write(header())
        for name, values in columns.items():
            f.write(_column(name, values))
        for name, texts in cells.items():
            f.write(_cell_column(name, list(texts)))
    return path

"""Wide CSV captures: ``time_s`` then ``<marker>_x``, ``<marker>_y``, ``<marker>_z`` per marker.

A unit suffix on the coordinate columns (``LASI_x_mm``, ``LASI_x_m``) gives the units; empty
cells are missing samples. The rate comes from the time column, which must be uniform.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from skeletons.errors import CaptureError

from ._raw import RawCapture
from .separators import separator_hint

_COORD = re.compile(r"^(?P<marker>.+)_(?P<axis>[xyz])(?:_(?P<unit>mm|cm|m))?$", re.IGNORECASE)
_FIX = "Write a header 'time_s,<marker>_x,<marker>_y,<marker>_z,...' (optionally <marker>_x_mm)."


def has_marker_columns(path: Path) -> bool:
    """Whether the first line of ``path`` names a marker coordinate (``<marker>_x``, ``_y`` or ``_z``):
    a folder's walk in ``posture inspect`` leaves other tables, a manifest or a results file, out,
    but lists a capture with an incomplete triplet, which then gets its error."""
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            header = fh.readline()
    except OSError:
        return True  # let the reader give its error
    if not header.strip():
        return True  # an empty file: the reader says so
    cells = re.split(r"[,;\t]", header.strip())  # a spreadsheet's separator: the reader names it
    return any(_COORD.match(cell.strip().strip('"').strip()) for cell in cells)


def read_wide_csv(path: Path) -> RawCapture:
    import pandas as pd  # here: a folder's walk asks has_marker_columns without pandas

    where = path.name
    try:
        table = pd.read_csv(path)
    except (pd.errors.ParserError, UnicodeDecodeError, pd.errors.EmptyDataError) as exc:
        raise CaptureError(f"{where}: not a readable CSV ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__}). {_FIX}") from None
    columns = [str(c).strip() for c in table.columns]
    time_col = next((c for c in columns if c.lower() in ("time_s", "time")), None)
    if time_col is None:
        raise CaptureError(f"{where}: no time_s column (columns: {', '.join(columns[:6])}).{separator_hint(columns) or ' ' + _FIX}")
    markers: dict[str, dict[str, str]] = {}
    units: set[str] = set()
    for c in columns:
        m = _COORD.match(c)
        if m and c != time_col:
            markers.setdefault(m["marker"], {})[m["axis"].lower()] = c
            if m["unit"]:
                units.add(m["unit"].lower())
    if not markers:
        raise CaptureError(f"{where}: no marker columns (columns: {', '.join(columns[:6])}); a capture needs "
                           f"<marker>_x, <marker>_y, <marker>_z columns. {_FIX}")
    incomplete = [k for k, v in markers.items() if len(v) != 3]
    if incomplete:
        raise CaptureError(f"{where}: marker {incomplete[0]!r} lacks some of its _x/_y/_z columns. {_FIX}")
    if len(units) > 1:
        raise CaptureError(f"{where}: coordinate columns mix units ({', '.join(sorted(units))}). Use one unit for all.")
    table.columns = columns
    try:
        time = table[time_col].to_numpy(dtype=float)
        positions = np.stack([table[[v[a] for a in "xyz"]].to_numpy(dtype=float) for v in markers.values()], axis=1)
    except ValueError:
        raise CaptureError(f"{where}: a cell is not a number. Leave missing samples empty; use '.' as decimal point.") from None
    dt = np.diff(time)
    if len(time) < 2 or not np.all(np.isfinite(dt)) or np.any(dt <= 0):
        raise CaptureError(f"{where}: {time_col} must increase from row to row (at least 2 rows). Fix the time column.")
    if np.ptp(dt) > 1e-3 * np.median(dt):
        raise CaptureError(f"{where}: {time_col} steps vary from {dt.min():.6g} to {dt.max():.6g} s; the rate must be "
                           "constant. Resample the data to a constant rate.")
    return RawCapture(format="csv", labels=list(markers), positions=positions, rate_hz=float(1.0 / np.median(dt)),
                      units=units.pop() if units else None, vendor="wide CSV", reader="posture CSV reader",
                      time_origin_s=float(time[0]))  # no frame numbers: the time column is the clock

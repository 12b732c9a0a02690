"""TRC files (Motion Analysis / EVaRT / Cortex, OpenSim, AddBiomechanics): read tolerantly, write plainly.

Layout: ``PathFileType 4 (X/Y/Z) <name>``; a line of header keys (``DataRate CameraRate NumFrames
NumMarkers Units OrigDataRate OrigDataStartFrame OrigNumFrames``) and one of their values; the
labels row (``Frame# Time L1 _ _ L2 ...``); the ``X1 Y1 Z1 ...`` row; data rows ``frame time x y z ...``.
Motion Analysis files use CRLF, leave gaps as empty cells, may append unnamed triplets and may
state a ``NumMarkers`` that disagrees with the labels; all of that is tolerated and noted.
"""
from __future__ import annotations

import math
from decimal import Decimal, InvalidOperation
from pathlib import Path

import numpy as np

from skeletons.errors import CaptureError

from ._raw import RawCapture

HEADER_KEYS = ("DataRate", "CameraRate", "NumFrames", "NumMarkers", "Units", "OrigDataRate",
               "OrigDataStartFrame", "OrigNumFrames")
#: labels of the OpenSim-family marker sets: their TRC files are Y-up
_OPENSIM_FAMILY = ("opensim_gait", "opencap")


def _splitter(line: str):
    """How the file separates its cells: tabs (the format), commas (a TRC saved by a spreadsheet),
    else runs of spaces."""
    if "\t" in line:
        return lambda text: [c.strip() for c in text.split("\t")]
    if "," in line:
        return lambda text: [c.strip() for c in text.split(",")]
    return str.split


def _number(text: str | None, key: str, where: str) -> float | None:
    if text is None or text == "":
        return None
    try:
        return float(text)
    except ValueError:
        raise CaptureError(f"{where}: header {key}={text!r} is not a number. Fix the TRC header "
                           "(line 3) or export the file again.") from None


def is_trc_text(head: bytes) -> bool:
    """True when the first bytes look like a TRC file."""
    return head.lstrip(b"\xef\xbb\xbf").startswith(b"PathFileType")


def read_trc(path: Path) -> RawCapture:
    """Read a TRC file into a RawCapture (file units and axes)."""
    where = path.name
    raw_bytes = path.read_bytes()
    text = raw_bytes.decode("utf-8", errors="replace").lstrip("\ufeff")
    crlf = b"\r\n" in raw_bytes[:4096]
    lines = text.splitlines()
    if not lines or not lines[0].startswith("PathFileType"):
        raise CaptureError(f"{where}: not a TRC file (first line does not start with 'PathFileType'). "
                           "Export it again as TRC, or give a .c3d/.csv file its own extension.")
    if len(lines) < 5:
        raise CaptureError(f"{where}: TRC header is incomplete ({len(lines)} lines; 5 needed). "
                           "The file is truncated; export it again.")
    cells = _splitter(lines[1])
    keys, values = cells(lines[1]), cells(lines[2])
    header = dict(zip(keys, values))
    if "DataRate" not in header:
        raise CaptureError(f"{where}: TRC header has no DataRate (keys: {' '.join(k for k in keys[:8] if k)}). "
                           "Fix line 2-3 of the header or export the file again.")
    notes: list[str] = []
    labels = [c.strip() for c in cells(lines[3])[2::3]]
    while labels and not labels[-1]:
        labels.pop()
    for i, lab in enumerate(labels):
        if not lab:
            labels[i] = f"unnamed_{i + 1}"
            notes.append(f"marker {i + 1} has no label; named {labels[i]}")
    n_markers = len(labels)
    declared = _number(header.get("NumMarkers"), "NumMarkers", where)
    widest = 0 if labels else _widest_row(lines[5:], cells)
    unlabelled = widest >= 5  # no label at all, but points in the rows
    if unlabelled:  # as BTK reads such a file: every triplet an unlabelled point, empty cells missing
        n_markers = (widest - 2) // 3
        labels = [f"Unlabel#{k + 1}" for k in range(n_markers)]
        notes.append(f"no marker labels (header NumMarkers={int(declared) if declared is not None else '?'}); the rows' "
                     f"{n_markers} point triplets read as unlabelled points {labels[0]}..{labels[-1]}: label them to fit")
    elif declared is not None and int(declared) != n_markers:
        notes.append(f"header says NumMarkers={int(declared)} but there are {n_markers} labels; read the {n_markers} labelled markers")
    need = 2 + 3 * n_markers
    rows: list[list[str]] = []
    frame_numbers: list[str] = []
    times: list[str] = []
    widths: list[int] = []
    line_of_row: list[int] = []
    for lineno, line in enumerate(lines[5:], start=6):
        if not line.strip():
            continue
        row = cells(line)
        if unlabelled and len(row) < need:  # a point not seen on this frame: missing
            row = row + [""] * (need - len(row))
        if len(row) < need:
            raise CaptureError(
                f"{where}: data row at line {lineno} has {len(row)} cells but Frame#, Time and {n_markers} labelled "
                f"markers need {need}. The file is truncated or its labels row is wrong; export it again.")
        while len(row) > need and not row[-1]:
            row = row[:-1]
        widths.append(len(row))
        line_of_row.append(lineno)
        frame_numbers.append(row[0].strip())
        times.append(row[1].strip())
        rows.append(row[2:need])
    _check_labels_cover_the_columns(where, n_markers, declared, cells(lines[4]), widths)
    longest = max(widths, default=0)
    if longest > need and (longest - need) // 3 > 0:
        notes.append(f"rows carry up to {(longest - need) // 3} unnamed trailing triplets; ignored")
    n_frames = len(rows)
    declared_frames = _number(header.get("NumFrames"), "NumFrames", where)
    if declared_frames is not None and n_frames < int(declared_frames):
        raise CaptureError(f"{where}: header declares {int(declared_frames)} frames but only {n_frames} data rows "
                           "were found. The file is truncated; export it again.")
    if declared_frames is not None and n_frames > int(declared_frames):
        notes.append(f"header says NumFrames={int(declared_frames)} but {n_frames} rows were read; kept all rows")
    flat = [c.strip() or "nan" for row in rows for c in row]
    try:
        values_arr = np.array(flat, dtype=float) if flat else np.empty(0)
    except ValueError:
        i, j, cell = _first_bad_cell(rows)
        raise CaptureError(f"{where}: line {line_of_row[i]}, marker {labels[j // 3]} {'XYZ'[j % 3]}: {cell!r} is not a "
                           "number. Check the file is a TRC export.") from None
    positions = values_arr.reshape(n_frames, n_markers, 3)
    rate = _number(header.get("DataRate"), "DataRate", where)
    if rate is None or not math.isfinite(rate) or rate <= 0:
        rate = _rate_from_times(times, where)
        notes.append(f"DataRate missing or not positive; rate {rate:.6g} Hz taken from the Time column")
    else:
        _check_rate_against_times(where, rate, times)
    first_frame = 0  # 0-based index of the first row; TRC frame numbers usually start at 1
    if frame_numbers:
        try:
            first_frame = max(int(float(frame_numbers[0])) - 1, 0)
        except ValueError:
            first_frame = 0
    time_origin_s = _time_origin(times, first_frame, float(rate))
    if time_origin_s:
        notes.append(f"the Time column starts at {times[0]} s at Frame# {frame_numbers[0]}, not at "
                     f"{first_frame / rate:.6g} s: time_s follows the Time column")
    if crlf:
        vendor = "Motion Analysis"
    elif header.get("OrigDataStartFrame", "").strip() == "0" and header.get("Units", "").strip() == "m":
        vendor = "AddBiomechanics"
    else:
        vendor = "OpenSim"
    return RawCapture(
        format="trc", labels=labels, positions=positions, rate_hz=float(rate),
        units=header.get("Units") or None, vendor=vendor, reader="posture TRC reader", first_frame=first_frame,
        time_origin_s=time_origin_s, notes=notes,
        extras={"trc_header": header, "line_endings": "CRLF" if crlf else "LF"},
    )


def _widest_row(data_lines: list[str], cells) -> int:
    """The most cells of a data row, trailing empty cells not counted."""
    widest = 0
    for line in data_lines:
        row = cells(line) if line.strip() else []
        while row and not row[-1]:
            row = row[:-1]
        widest = max(widest, len(row))
    return widest


def _check_labels_cover_the_columns(where: str, n_labels: int, declared: float | None, coordinates: list[str],
                                    widths: list[int]) -> None:
    """A label removed from the middle of the labels row shifts every later marker onto its
    neighbour's columns: refused when every data row is wider by whole markers and NumMarkers or
    the X1 Y1 Z1 ... row says so too (Motion Analysis files with trailing unnamed triplets have rows
    of varying width and pass)."""
    if not widths or min(widths) != max(widths) or (widths[0] - 2) % 3:
        return
    in_rows = (widths[0] - 2) // 3
    in_coordinates = sum(1 for c in coordinates if c[:1].upper() == "X" and c[1:].isdigit())
    if in_rows > n_labels and in_rows in ((int(declared) if declared is not None else -1), in_coordinates):
        raise CaptureError(f"{where}: the labels row (line 4) names {n_labels} markers but every data row carries "
                           f"{in_rows} (so do " + ("NumMarkers" if declared is not None and int(declared) == in_rows
                                                   else "the X1 Y1 Z1 row") +
                           f"); with a label missing, the columns after it would be read as the wrong markers. "
                           f"Name all {in_rows} markers in line 4 (each label followed by two empty cells).")


def _check_rate_against_times(where: str, rate: float, times: list[str]) -> None:
    """DataRate must agree (1 %) with the Time column's mean step, where the column is uniform up to its
    printed precision."""
    try:
        t = np.array([float(x) for x in times])
    except ValueError:
        return
    if t.size < 3 or not np.all(np.isfinite(t)) or not t[-1] > t[0]:
        return
    step = float((t[-1] - t[0]) / (t.size - 1))
    if np.abs(t - (t[0] + step * np.arange(t.size))).max() > 0.5 * step:
        return  # not uniform even allowing for the printed precision (0.017, 0.033 at 60 Hz): nothing to say
    if abs(rate * step - 1.0) > 0.01:
        raise CaptureError(f"{where}: DataRate is {rate:.6g} Hz but the Time column steps {step:.6g} s "
                           f"({1.0 / step:.6g} Hz). Fix DataRate in the header (line 3).")


def _printed_step(text: str) -> float:
    """The last printed digit's value of a number as written ('5.0000' -> 1e-4, '0' -> 1)."""
    try:
        exponent = Decimal(text).as_tuple().exponent
    except InvalidOperation:
        return 1.0
    return 10.0 ** exponent if isinstance(exponent, int) else 1.0


def _time_origin(times: list[str], first_frame: int, rate_hz: float) -> float:
    """The file's clock at frame 0, s: the Time column's first value less ``first_frame / rate``, and 0 when
    they agree to the column's printed precision (the frame numbers are then the clock; at most a quarter
    frame is rounded away). A missing or unreadable Time column gives 0."""
    try:
        t0 = float(times[0])
    except (IndexError, ValueError):
        return 0.0
    if not math.isfinite(t0):
        return 0.0
    origin = t0 - first_frame / rate_hz
    step = min(_printed_step(t) for t in times[:10])  # "0" then "0.01": the first rows print their precision
    tolerance = min(0.5 * step, 0.25 / rate_hz) + 1e-12 * max(1.0, abs(t0))
    return 0.0 if abs(origin) <= tolerance else origin


def _first_bad_cell(rows: list[list[str]]) -> tuple[int, int, str]:
    """(row, column, text) of the first data cell that is not a number (an empty cell is missing, not bad)."""
    for i, row in enumerate(rows):
        for j, c in enumerate(row):
            try:
                float(c.strip() or "nan")
            except ValueError:
                return i, j, c.strip()
    return 0, 0, ""


def _rate_from_times(times: list[str], where: str) -> float:
    try:
        t = np.array([float(x) for x in times])
    except ValueError:
        t = np.empty(0)
    dt = np.diff(t)
    if dt.size == 0 or not np.all(np.isfinite(dt)) or np.median(dt) <= 0:
        raise CaptureError(f"{where}: no DataRate in the header and no usable Time column. "
                           "Put the sampling rate in the header (DataRate).")
    return float(1.0 / np.median(dt))


def opensim_family(markerset: str) -> bool:
    """True for marker sets whose TRC files follow OpenSim's Y-up convention."""
    return markerset in _OPENSIM_FAMILY


def format_trc(name: str, labels: list[str] | tuple[str, ...], positions_mm: np.ndarray, rate_hz: float,
               first_frame: int = 1, time_s: np.ndarray | None = None) -> str:
    """The text of a TRC file (mm, tab-separated, ``NaN`` where missing).

    ``first_frame`` is the first row's ``Frame#`` (1-based); ``time_s`` (T,) its ``Time`` column
    (default ``(Frame# - 1) / rate``, the clock of the frame numbers).
    ``NaN`` rather than empty cells: OpenSim 4.6's TRC reader drops empty cells at the end of a row
    and then rejects the row.
    """
    n_frames, n_markers = positions_mm.shape[:2]
    lines = [
        f"PathFileType\t4\t(X/Y/Z)\t{name}",
        "\t".join(HEADER_KEYS),
        "\t".join(str(v) for v in (f"{rate_hz:.10g}", f"{rate_hz:.10g}", n_frames, n_markers, "mm",
                                   f"{rate_hz:.10g}", first_frame, n_frames)),
        "\t".join(["Frame#", "Time"] + [c for lab in labels for c in (lab, "", "")]),
        "\t".join(["", ""] + [f"{a}{i + 1}" for i in range(n_markers) for a in "XYZ"]),
        "",
    ]
    values = positions_mm.reshape(n_frames, 3 * n_markers).tolist()
    times = (first_frame - 1 + np.arange(n_frames)) / rate_hz if time_s is None else np.asarray(time_s, float)
    times = times.tolist()
    for f, row in enumerate(values):  # plain % formatting: faster here than numpy or pandas writers
        lines.append("\t".join([str(first_frame + f), f"{times[f]:.8g}",
                                *["NaN" if v != v else "%.6f" % v for v in row]]))
    return "\n".join(lines) + "\n"

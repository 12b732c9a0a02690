"""Capture files (C3D, TRC, wide CSV) -> ``Capture``; ``Capture`` -> TRC / C3D.

Units and axes are made the project's here and only here: metres, x forward, y left, z up.
Everything the reader decides (units found or guessed, up axis, forward direction, labels cut,
duplicates renamed, model outputs dropped, gaps filled) is recorded in ``Capture.notes`` and
``Capture.metadata``; guesses and renamed duplicates are also warned about (``CaptureWarning``).
"""
from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from skeletons.errors import CaptureError, PostureError
from skeletons.markers import match_markerset, model_output_labels, registry, strip_prefix

from ._c3d import read_c3d, write_c3d_file
from ._c3d_guard import DEFAULT_TIMEOUT_S
from ._duplicates import duplicates_warning, rename_duplicates
from ._frames import OPENSIM_TO_PROJECT, describe_rotation, file_to_project
from ._plausible import check_rate, mask_outside_volume
from ._raw import RawCapture
from ._trc import format_trc, is_trc_text, opensim_family, read_trc
from ._units import resolve_units
from ..atomic import atomic_path, write_text
from .fill import fill_gaps
from ..types import Capture

__all__ = ["CaptureWarning", "FORMATS", "read_capture", "write_trc", "write_c3d", "inspect_file", "INSPECT_COLUMNS"]

#: extension -> format
FORMATS = {".c3d": "c3d", ".trc": "trc", ".csv": "csv"}
#: where each format's frame rate comes from (named when it is not a motion-capture rate)
_RATE_SOURCE = {"c3d": "the header / POINT:RATE", "trc": "the header's DataRate", "csv": "the time_s column"}
#: keys of one ``inspect_file`` row (``posture inspect --json`` prints these)
INSPECT_COLUMNS = ("file", "format", "reader", "vendor", "rate_hz", "frames", "markers", "units", "up_axis",
                   "missing_fraction", "markerset", "unmatched", "error")


class CaptureWarning(UserWarning):
    """A reader guessed something or renamed labels; the message says how to silence it."""


def _content_kind(head: bytes) -> str:
    if is_trc_text(head):
        return "trc"
    if len(head) >= 2 and 1 <= head[0] < 32 and head[1] == 0x50:
        return "c3d"
    return "text" if head and all(b in b"\t\r\n" or 32 <= b < 127 or b >= 128 for b in head[:512]) else "binary"


def _format_of(path: Path) -> str:
    """The file's format, checked against its content; a clear error for empty or renamed files."""
    if not path.exists():
        raise CaptureError(f"{path}: no such file. Check the path.")
    if path.is_dir():
        raise CaptureError(f"{path}: is a folder, not a capture file. Give a .c3d, .trc or .csv file "
                           "('posture inspect' walks folders).")
    if path.stat().st_size == 0:
        raise CaptureError(f"{path.name}: the file is empty (0 bytes). Export it again from the capture software.")
    with open(path, "rb") as f:
        head = f.read(512)
    kind = _content_kind(head)
    fmt = FORMATS.get(path.suffix.lower())
    if fmt is None:
        hint = f" Its content is {kind.upper()}: rename it to {path.stem}.{kind}." if kind in ("trc", "c3d") else ""
        raise CaptureError(f"{path.name}: extension {path.suffix or '(none)'!r} is not a capture format "
                           f"(posture reads .c3d, .trc, .csv).{hint}")
    expected = {"c3d": ("c3d",), "trc": ("trc",), "csv": ("text",)}[fmt]
    if kind not in expected:
        what = {"trc": "TRC text", "c3d": "C3D binary", "text": "text", "binary": "binary data"}[kind]
        fix = f"Rename it to {path.stem}.{kind}." if kind in ("trc", "c3d") else "Check it is really a capture export."
        raise CaptureError(f"{path.name}: the content is {what}, not {fmt.upper()}. {fix}")
    return fmt


def _read_raw(path: Path, timeout_s: float) -> RawCapture:
    fmt = _format_of(path)
    if fmt == "c3d":
        return read_c3d(path, timeout_s)
    if fmt == "trc":
        return read_trc(path)
    from ._wide_csv import read_wide_csv  # pandas, only for CSV files

    return read_wide_csv(path)


def _canonical(labels: list[str], markerset: str | None, where: str) -> tuple[list[str], str, list[str], list[str]]:
    """Rename known labels to canonical names; the set matched, the unmatched labels and notes."""
    try:
        name, matched, unmatched = match_markerset(labels, markerset)
    except PostureError as exc:
        raise CaptureError(f"{where}: {exc}") from None
    out, taken, notes = [], set(labels) - set(matched), []
    for label in labels:
        canon = matched.get(label)
        if canon is not None and canon != label and (canon in taken or canon in out):
            notes.append(f"{label} also means {canon}, which another label already is; kept as {label}")
            canon = None
        out.append(canon or label)
        taken.add(out[-1])
    renamed = sum(1 for a, b in zip(labels, out) if a != b)
    if renamed:
        notes.insert(0, f"{renamed} labels renamed to canonical names ({name} set)")
    return out, name, unmatched, notes


def read_capture(path: str | os.PathLike, *, units: str | None = None, up_axis: str | None = None,
                 fill_gap_frames: int = 0, marker_set: str | None = None,
                 timeout_s: float = DEFAULT_TIMEOUT_S, forward_axis: str | None = None) -> Capture:
    """Read a C3D, TRC or wide-CSV capture into metres and the project frame.

    Parameters
    ----------
    path : the file (.c3d, .trc, .csv).
    units : override the file's length unit ('mm', 'cm', 'm').
    up_axis : override the up axis ('x', 'y', 'z', '-y', ...); the horizontal axes are then kept.
    fill_gap_frames : fill interior gaps of at most this many frames with a cubic spline
        (``Capture.filled`` flags them); longer gaps stay NaN.
    marker_set : 'pig', 'helen_hayes', 'opensim_gait', 'opencap' or 'isb' to force the label set.
    timeout_s : longest time a C3D may take to read (it is read in a guarded child process).
    forward_axis : the file's axis the subject faces ('x', '-z', ...), when the reader cannot find it (no ASIS/PSIS
        markers and no walking: it then keeps the file's +x, or +y for an x-up file); must be horizontal.

    Returns
    -------
    Capture on the file's clock (``Capture.time_s``: a C3D's first frame / rate, a TRC's ``Time`` column,
    a wide CSV's ``time_s``), with ``metadata`` keys ``format``, ``vendor``, ``units_found``, ``units_used``,
    ``units_overruled`` (the warning when the file's stated unit was replaced by the one its
    markers fit, None otherwise or when ``units`` was given), ``up_axis``,
    ``axis_conversion`` (text) and ``rotation`` (3x3, project = R @ file), ``original_labels``,
    ``markerset``, ``unmatched``, ``dropped`` (model outputs) and format extras.

    Raises
    ------
    CaptureError
        The file is missing, empty, truncated, corrupt, of an unsupported kind, or crashed the C3D library.

    Examples
    --------
    >>> from posture.io import read_capture
    >>> from skeletons.datafiles import data_path
    >>> capture = read_capture(data_path("mocap/BTKData/Input/C3DSamples/PiG/PiG_Motion-FlatFoot-Full.c3d"))
    >>> capture.positions_m.shape, capture.rate_hz, capture.metadata["markerset"]
    ((315, 35, 3), 100.0, 'pig')
    """
    path = Path(path)
    where = path.name
    if not isinstance(fill_gap_frames, (int, np.integer)) or fill_gap_frames < 0:
        raise CaptureError(f"{where}: fill_gap_frames={fill_gap_frames!r} must be a whole number of frames >= 0.")
    raw = _read_raw(path, timeout_s)
    notes = list(raw.notes)
    for text in raw.warnings:
        warnings.warn(f"{where}: {text}.", CaptureWarning, stacklevel=2)
    positions = np.array(raw.positions, dtype=float)
    if positions.shape[0] == 0:
        raise CaptureError(f"{where}: the file holds no frames (its header is all there is). "
                           "Export the trial again with its data.")
    check_rate(raw.rate_hz, where, source=_RATE_SOURCE[raw.format])
    zeros = (positions == 0).all(axis=2)
    if zeros.any():
        positions[zeros] = np.nan
        notes.append(f"{int(zeros.sum())} samples at exactly (0, 0, 0) treated as missing")
    if positions.shape[1] and np.isnan(positions).any(axis=2).all():
        raise CaptureError(f"{where}: none of its {positions.shape[1]} markers has a valid sample in any of its "
                           f"{positions.shape[0]} frames (every one is missing, flagged invalid or at exactly (0, 0, 0)). "
                           "Export the trial again with its marker data.")
    drop_names = set(raw.extras.get("model_outputs", ())) | set(model_output_labels(raw.labels))
    keep = [j for j, l in enumerate(raw.labels) if strip_prefix(l) not in drop_names and l not in drop_names]
    dropped = [raw.labels[j] for j in range(len(raw.labels)) if j not in set(keep)]
    if dropped:
        notes.append(f"dropped {len(dropped)} model outputs stored as points (Plug-in Gait angles, forces, "
                     "moments, powers, segment axes); listed in metadata['dropped']")
    positions = positions[:, keep]
    original = [raw.labels[j] for j in keep]
    suffixed, renamed, duplicates = rename_duplicates(original)
    if renamed:
        notes.append(f"duplicate labels renamed: {', '.join(renamed)}")
    labels, markerset, unmatched, name_notes = _canonical(suffixed, marker_set, where)
    notes += name_notes
    scale, units_used, unit_notes, unit_warning = resolve_units(raw.units, positions, where, units)
    # the file's stated unit contradicted by its data and replaced by the reader (not by the caller)
    overruled = unit_warning if units is None and raw.units and units_used != raw.units else None
    if unit_warning:
        warnings.warn(unit_warning, CaptureWarning, stacklevel=2)
    notes += unit_notes
    positions, volume_notes = mask_outside_volume(positions * scale, where)
    if volume_notes:
        warnings.warn(f"{where}: {volume_notes[0]}.", CaptureWarning, stacklevel=2)
    notes += volume_notes
    segments = {m.name: m.segment for m in registry()}
    up_hint, hint_source = raw.up_hint, raw.up_hint_source
    if raw.format == "trc" and up_hint is None and opensim_family(markerset):
        up_hint, hint_source = "+y", "the OpenSim TRC convention"
    R, up_found, axis_notes, up_guessed = file_to_project(
        positions, labels, [segments.get(l) for l in labels], where=where, up_axis=up_axis,
        up_hint=up_hint, hint_source=hint_source, forward_axis=forward_axis)
    if up_guessed:
        warnings.warn(f"{where}: {axis_notes[0]}.", CaptureWarning, stacklevel=2)
    notes += axis_notes
    positions = positions @ R.T
    if renamed:  # after every masking: the samples it counts are those the fit gets
        warnings.warn(duplicates_warning(where, renamed, duplicates, suffixed, labels, positions, set(segments)),
                      CaptureWarning, stacklevel=2)
    empty = [l for l, e in zip(labels, np.isnan(positions).any(axis=2).all(axis=0)) if e]
    if empty:
        notes.append(f"{len(empty)} of {len(labels)} markers have no samples ({', '.join(empty[:8])}"
                     f"{', ...' if len(empty) > 8 else ''})")
    positions, filled = fill_gaps(positions, int(fill_gap_frames))
    if fill_gap_frames:
        notes.append(f"filled {int(filled.sum())} samples in gaps of at most {fill_gap_frames} frames (cubic spline)")
    metadata: dict[str, Any] = {
        "format": raw.format, "reader": raw.reader, "vendor": raw.vendor, "units_found": raw.units, "units_used": units_used,
        "units_overruled": overruled, "units_given": units is not None,
        "up_axis": up_found, "axis_conversion": describe_rotation(R), "rotation": R.tolist(),
        "original_labels": original, "markerset": markerset, "unmatched": unmatched, "dropped": dropped,
        **{k: v for k, v in raw.extras.items() if k != "model_outputs"},
    }
    return Capture(labels=tuple(labels), positions_m=positions, rate_hz=raw.rate_hz, source=path, notes=tuple(notes),
                   filled=filled, metadata=metadata, first_frame=max(int(raw.first_frame), 0),
                   time_origin_s=raw.time_origin_s)


#: project frame -> OpenSim's (x forward, y up, z right): file = project @ OPENSIM_AXES
OPENSIM_AXES = OPENSIM_TO_PROJECT


def write_trc(path: str | os.PathLike, capture: Capture, *, opensim_axes: bool = False,
              file_labels: bool = False) -> Path:
    """Write ``capture`` as a TRC file (mm, ``NaN`` where missing), atomically.

    Axes are the project's (z up) unless ``opensim_axes``: then x forward, y up, z right, as
    OpenSim models expect (``posture export trc``). Labels are the project's (canonical) unless
    ``file_labels``: then each marker keeps the label of the file it was read from
    (``Capture.file_labels``), as a model exported with the capture's names expects. Read a z-up
    file back with ``read_capture(path, up_axis="z")`` to keep the axes exactly whatever the
    markers are (a body is recognised without it). ``Frame#`` counts from ``capture.first_frame + 1`` and
    ``Time`` is ``capture.time_s``, so a slice (``capture.frames(500, 900)``) keeps its frames and clock.
    """
    path = Path(path)
    positions = capture.positions_m @ OPENSIM_AXES if opensim_axes else capture.positions_m
    names = capture.file_labels if file_labels else {l: l for l in capture.labels}
    text = format_trc(path.name, [names[l] for l in capture.labels], positions * 1000.0, capture.rate_hz,
                      first_frame=capture.first_frame + 1, time_s=capture.time_s)
    return write_text(path, text)


#: the C3D header's first frame is a 16-bit count from 1
_C3D_LAST_FIRST_FRAME = 65535


def write_c3d(path: str | os.PathLike, capture: Capture) -> Path:
    """Write ``capture`` as a float C3D (mm, z up, residual -1 where missing), atomically.

    A C3D's clock is its header's first frame / rate: a capture whose ``time_origin_s`` is a whole
    number of frames has it added to the first frame (the file then starts at ``capture.time_s[0]``);
    any other origin cannot be stored and is warned about (``CaptureWarning``).
    """
    path = Path(path)
    first = capture.first_frame
    if capture.time_origin_s:
        shift = round(capture.time_origin_s * capture.rate_hz)
        if abs(shift - capture.time_origin_s * capture.rate_hz) < 1e-6 and 0 <= first + shift < _C3D_LAST_FIRST_FRAME:
            first += shift
        else:
            warnings.warn(f"{path.name}: a C3D keeps time only as its first frame / rate; the capture's clock starts "
                          f"at {capture.time_s[0]:.6g} s, not a whole frame from 1 to {_C3D_LAST_FIRST_FRAME} at "
                          f"{capture.rate_hz:g} Hz, so the file starts at {first / capture.rate_hz:.6g} s. Write a TRC "
                          "(write_trc) to keep the clock.", CaptureWarning, stacklevel=2)
    with atomic_path(path) as tmp:
        write_c3d_file(tmp, list(capture.labels), capture.positions_m * 1000.0, capture.rate_hz, first)
    return path


def inspect_error_row(path: str | os.PathLike, error: str, warnings_seen: list[str] | None = None) -> dict[str, Any]:
    """The ``inspect_file`` row of a file that could not be read: every key, ``error`` set."""
    row: dict[str, Any] = dict.fromkeys(INSPECT_COLUMNS)
    row.update(file=str(path), format=FORMATS.get(Path(path).suffix.lower()), error=error, dropped=None, notes=[],
               warnings=list(warnings_seen or ()), recorded_body=None)
    return row


def inspect_file(path: str | os.PathLike, **read_options: Any) -> dict[str, Any]:
    """One summary row for ``posture inspect``: keys ``INSPECT_COLUMNS`` plus ``notes``, ``warnings`` and
    ``recorded_body`` (the subject's ``stature_m`` and ``mass_kg`` as a C3D's PROCESSING group records
    them, or None).

    A file that cannot be read gives a row with ``error`` set (the one-line message) and the
    other values None; nothing is raised for bad files.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", CaptureWarning)
        try:
            c = read_capture(path, **read_options)
        except PostureError as exc:
            return inspect_error_row(path, str(exc),
                                     [str(w.message) for w in caught if issubclass(w.category, CaptureWarning)])
    row: dict[str, Any] = dict.fromkeys(INSPECT_COLUMNS)
    row["file"] = str(path)
    md = c.metadata
    row.update(
        format=md["format"], reader=md["reader"], vendor=md["vendor"], rate_hz=c.rate_hz, frames=c.n_frames, markers=c.n_markers,
        units=md["units_found"] or f"{md['units_used']}?", up_axis=md["up_axis"],
        missing_fraction=c.missing_fraction if c.n_markers else None, markerset=md["markerset"],
        unmatched=list(md["unmatched"]), dropped=len(md["dropped"]), notes=list(c.notes),
        warnings=[str(w.message) for w in caught if issubclass(w.category, CaptureWarning)],
        recorded_body=md.get("recorded_body") or None,
    )
    return row

"""Capture and Motion: the plain data passed between pipeline stages."""
from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np

from skeletons.errors import CaptureError


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)  # eq=False: ndarray has no single-bool ==
class Capture:
    """Marker trajectories of one trial, SI units, lab frame (x forward, y left, z up).

    Attributes
    ----------
    labels : tuple of str, length M
        Marker names as used by the project (canonical when the marker set was recognised,
        otherwise the file's label with any ``Subject:`` prefix stripped).
    positions_m : ndarray of shape (T, M, 3)
        Marker positions in metres, NaN where missing.
    rate_hz : float
        Sampling rate.
    source : Path or None
        The file read, if any.
    notes : tuple of str
        What the reader did ("mm->m", "y-up->z-up", "filled 12 samples", ...).
    filled : ndarray of bool, shape (T, M), or None
        True where a sample was gap-filled (it stays flagged).
    metadata : mapping
        ``format``, ``vendor``, ``units_found``, ``up_axis``, ``axis_conversion``,
        ``original_labels``, ``markerset``, ``unmatched`` and any reader-specific extras.
    first_frame : int
        Index (0-based) of the first frame in the recording it comes from: a C3D's header first
        frame - 1, a TRC's first ``Frame#`` - 1, ``start`` more for ``frames(start, stop)``.
    time_origin_s : float
        The recording's clock at its frame 0, s: 0 when the frame numbers are the clock (C3D, and a
        TRC whose ``Time`` column agrees with its ``Frame#``); otherwise what the file's time column
        says (a TRC whose ``Time`` does not follow ``Frame#``, a wide CSV whose ``time_s`` does not
        start at 0).
    """

    labels: tuple[str, ...]
    positions_m: np.ndarray
    rate_hz: float
    source: Path | None = None
    notes: tuple[str, ...] = ()
    filled: np.ndarray | None = None
    metadata: Mapping[str, Any] = field(default_factory=dict)
    first_frame: int = 0
    time_origin_s: float = 0.0

    def __post_init__(self) -> None:
        where = str(self.source) if self.source else "capture"
        pos = np.asarray(self.positions_m, dtype=float)
        if pos.ndim != 3 or pos.shape[2] != 3:
            raise CaptureError(f"{where}: positions have shape {pos.shape}; expected (frames, markers, 3).")
        if pos.shape[1] != len(self.labels):
            raise CaptureError(f"{where}: {len(self.labels)} labels for {pos.shape[1]} markers.")
        if len(set(self.labels)) != len(self.labels):
            raise CaptureError(f"{where}: duplicate marker labels; the reader must make them unique.")
        if not (np.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise CaptureError(f"{where}: rate_hz={self.rate_hz} is not a positive number.")
        object.__setattr__(self, "labels", tuple(self.labels))
        object.__setattr__(self, "positions_m", _readonly(pos))
        filled = np.zeros(pos.shape[:2], bool) if self.filled is None else np.asarray(self.filled, bool)
        if filled.shape != pos.shape[:2]:
            raise CaptureError(f"{where}: filled mask has shape {filled.shape}; expected {pos.shape[:2]}.")
        object.__setattr__(self, "filled", _readonly(filled))
        object.__setattr__(self, "rate_hz", float(self.rate_hz))
        object.__setattr__(self, "notes", tuple(self.notes))
        object.__setattr__(self, "metadata", MappingProxyType(dict(self.metadata)))
        if self.source is not None:
            object.__setattr__(self, "source", Path(self.source))
        try:
            origin = float(self.time_origin_s)
        except (TypeError, ValueError):
            origin = math.nan
        if not math.isfinite(origin):
            raise CaptureError(f"{where}: time_origin_s={self.time_origin_s!r} is not a number of seconds. Give the "
                               "recording's clock at its frame 0 (0 for most files).")
        object.__setattr__(self, "first_frame", int(self.first_frame))
        object.__setattr__(self, "time_origin_s", origin)

    def __reduce__(self):
        """Pickled and deep-copied through the constructor: a mapping proxy does not pickle."""
        values = (getattr(self, f.name) for f in fields(self))
        return type(self), tuple(dict(v) if isinstance(v, MappingProxyType) else v for v in values)

    @property
    def n_frames(self) -> int:
        return self.positions_m.shape[0]

    @property
    def n_markers(self) -> int:
        return self.positions_m.shape[1]

    @property
    def time_s(self) -> np.ndarray:
        """(T,) time of each frame on the recording's clock, s: ``time_origin_s + (first_frame + i) / rate_hz``
        (a trial exported whole starts at 0; ``frames(500, 900)`` of it, a TRC cut at ``Time`` 5.00 s and a
        C3D whose first frame is 501 at 100 Hz start at 5.0 s), so measured forces on that clock line up."""
        return self.time_origin_s + (self.first_frame + np.arange(self.n_frames)) / self.rate_hz

    @property
    def missing(self) -> np.ndarray:
        """(T, M) True where a marker has no sample."""
        return np.isnan(self.positions_m).any(axis=2)

    @property
    def missing_fraction(self) -> float:
        m = self.missing
        return float(m.mean()) if m.size else 1.0

    def index(self, label: str) -> int:
        try:
            return self.labels.index(label)
        except ValueError:
            where = str(self.source) if self.source else "capture"
            raise CaptureError(
                f"{where}: no marker {label!r}. It has {', '.join(self.labels[:12])}"
                f"{', ...' if len(self.labels) > 12 else ''}. Check the labels with 'posture inspect'."
            ) from None

    def marker(self, label: str) -> np.ndarray:
        """(T, 3) trajectory of one marker, m."""
        return self.positions_m[:, self.index(label), :]

    @property
    def file_labels(self) -> dict[str, str]:
        """label -> the marker's label in the file it was read from (``LASI`` -> ``L.ASIS``), for
        writing files other tools read with the user's own names; a label the file has twice, or a
        capture not read from a file, keeps the project's label."""
        original = list(self.metadata.get("original_labels") or ())
        if len(original) != self.n_markers:
            return {l: l for l in self.labels}
        counts = Counter(original)
        return {l: o if counts[o] == 1 else l for l, o in zip(self.labels, original)}

    def select(self, labels: "list[str] | tuple[str, ...]") -> "Capture":
        """A capture with only these markers, in this order."""
        idx = [self.index(l) for l in labels]
        metadata = dict(self.metadata)
        original = list(metadata.get("original_labels") or ())
        if len(original) == self.n_markers:  # keep the file's labels parallel to the markers kept
            metadata["original_labels"] = [original[i] for i in idx]
        return replace(self, labels=tuple(labels), positions_m=self.positions_m[:, idx, :], filled=self.filled[:, idx],
                       metadata=metadata)

    def frames(self, start: int, stop: int) -> "Capture":
        """A capture with frames ``start:stop`` (Python's slice rules), on the same clock: its ``time_s`` is
        ``self.time_s[start:stop]``."""
        start, stop, _ = slice(start, stop).indices(self.n_frames)
        stop = max(start, stop)
        return replace(self, positions_m=self.positions_m[start:stop], filled=self.filled[start:stop],
                       metadata=dict(self.metadata), first_frame=self.first_frame + start)


@dataclass(frozen=True, eq=False)
class Motion:
    """Fitted joint coordinates of one trial.

    Attributes
    ----------
    time_s : (T,) s
    q : (T, nq) Pinocchio configuration (free-flyer pelvis first: xyz m, quaternion xyzw)
    marker_labels : tuple of str, length M — markers that took part in the fit
    residuals_m : (T, M) distance model marker - measured marker, m; NaN where missing
    held_joints : joint names held by the neutral-posture prior (too few markers)
    converged : (T,) bool
    notes : what the fit did
    marker_offsets : marker -> (segment, (3,) position in the segment frame, m): where each marker
        sat on the skeleton in the fit (``build_skeleton(..., marker_offsets=...)`` rebuilds that model)
    warnings : one line per group of frames whose largest marker error is large, naming the
        markers and the likely cause
    """

    time_s: np.ndarray
    q: np.ndarray
    marker_labels: tuple[str, ...]
    residuals_m: np.ndarray
    held_joints: tuple[str, ...] = ()
    converged: np.ndarray | None = None
    notes: tuple[str, ...] = ()
    marker_offsets: Mapping[str, tuple[str, np.ndarray]] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        t = np.asarray(self.time_s, float)
        q = np.asarray(self.q, float)
        r = np.asarray(self.residuals_m, float)
        if q.ndim != 2 or q.shape[0] != t.shape[0]:
            raise ValueError(f"Motion: q has shape {q.shape}; expected ({t.shape[0]}, nq).")
        if r.shape != (t.shape[0], len(self.marker_labels)):
            raise ValueError(f"Motion: residuals have shape {r.shape}; expected ({t.shape[0]}, {len(self.marker_labels)}).")
        conv = np.ones(t.shape[0], bool) if self.converged is None else np.asarray(self.converged, bool)
        object.__setattr__(self, "time_s", _readonly(t))
        object.__setattr__(self, "q", _readonly(q))
        object.__setattr__(self, "residuals_m", _readonly(r))
        object.__setattr__(self, "converged", _readonly(conv))
        object.__setattr__(self, "marker_labels", tuple(self.marker_labels))
        object.__setattr__(self, "held_joints", tuple(self.held_joints))
        object.__setattr__(self, "notes", tuple(self.notes))
        object.__setattr__(self, "warnings", tuple(self.warnings))
        offsets = {k: (str(seg), _readonly(np.asarray(p, float))) for k, (seg, p) in dict(self.marker_offsets).items()}
        object.__setattr__(self, "marker_offsets", offsets)  # a plain dict: a Motion pickles (batch workers)

    @property
    def n_frames(self) -> int:
        return self.q.shape[0]

    @property
    def fitted(self) -> np.ndarray:
        """(T,) bool: frames with 3 or more markers present, the ones the fit solved (the others repeat the last posture)."""
        return np.isfinite(self.residuals_m).sum(axis=1) >= 3

    @property
    def rms_per_frame_m(self) -> np.ndarray:
        """(T,) marker RMS per frame over markers present, m."""
        with np.errstate(invalid="ignore"):
            return np.sqrt(np.nanmean(self.residuals_m**2, axis=1))

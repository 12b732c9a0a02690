"""Read what the pipeline wrote: a per-trial results folder, a batch of them, or a kb file.

Readers here are tolerant on purpose (docs/results.md): a half-written or failed trial still
opens, showing the files that exist and saying which are missing or unreadable.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pandas as pd

from skeletons.errors import PostureError, ViewerError

#: files of a trial folder, in the order docs/results.md lists them, with what each gives the viewer
RESULT_FILES: dict[str, str] = {
    "summary.json": "subject, rates and summary (the trial finished)",
    "angles.csv": "the 20 angles over time",
    "torques.csv": "joint torques",
    "contacts.csv": "contact force arrows",
    "residuals.csv": "marker residuals",
    "coordinates.mot": "joint coordinates (OpenSim)",
    "q.npy": "the fitted posture of the manikin",
    "markers.npz": "measured markers",
    "comfort.csv": "the trial's seated comfort verdicts (the viewer recomputes them per frame)",
}


@dataclass(frozen=True, eq=False)
class MarkerTrack:
    """Measured markers of a trial: labels (M,), positions_m (T, M, 3), rate_hz."""

    labels: tuple[str, ...]
    positions_m: np.ndarray
    rate_hz: float


@dataclass(eq=False)
class TrialResults:
    """Everything readable in one trial folder; ``None`` where a file is missing or unreadable."""

    folder: Path
    summary: dict[str, Any] | None = None
    angles: pd.DataFrame | None = None
    torques: pd.DataFrame | None = None
    contacts: pd.DataFrame | None = None
    residuals: pd.DataFrame | None = None
    q: np.ndarray | None = None
    markers: MarkerTrack | None = None
    missing: tuple[str, ...] = ()
    #: file name -> why it could not be read
    unreadable: dict[str, str] = field(default_factory=dict)

    @property
    def name(self) -> str:
        return str((self.summary or {}).get("trial") or self.folder.name)

    @property
    def finished(self) -> bool:
        """summary.json is written last: its presence means the trial finished."""
        return self.summary is not None

    @property
    def rate_hz(self) -> float | None:
        """Capture rate, from summary.json, markers.npz or the angle table's time column."""
        rate = ((self.summary or {}).get("capture") or {}).get("rate_hz")
        if rate:
            return float(rate)
        if self.markers is not None:
            return self.markers.rate_hz
        for table in (self.angles, self.residuals):
            if table is not None and "time_s" in table and len(table) > 1:
                dt = float(np.median(np.diff(table["time_s"].to_numpy(float))))
                if dt > 0:
                    return 1.0 / dt
        return None

    @property
    def n_frames(self) -> int:
        """Frames the viewer can step through (the longest per-frame data present)."""
        lengths = [len(t) for t in (self.angles, self.residuals, self.contacts, self.torques) if t is not None]
        if self.q is not None:
            lengths.append(self.q.shape[0])
        if self.markers is not None:
            lengths.append(self.markers.positions_m.shape[0])
        return max(lengths, default=0)

    def problems(self) -> list[str]:
        """One line per missing or unreadable file, saying what the viewer cannot show."""
        lines = [f"{f} is missing: no {RESULT_FILES[f]}." for f in self.missing]
        lines += [f"{f} is unreadable ({why}): no {RESULT_FILES[f]}." for f, why in self.unreadable.items()]
        return lines


def _read_json(path: Path) -> dict[str, Any]:
    with open(path, encoding="utf-8") as f:
        obj = json.load(f)
    if not isinstance(obj, dict):
        raise ValueError("not a JSON object")
    return obj


def _read_csv(path: Path) -> pd.DataFrame:
    table = pd.read_csv(path)
    if table.columns.empty:
        raise ValueError("no columns")
    return table


def _read_q(path: Path) -> np.ndarray:
    q = np.load(path, allow_pickle=False)
    if q.ndim != 2:
        raise ValueError(f"shape {q.shape}, expected (frames, nq)")
    return np.asarray(q, float)


def _read_markers(path: Path) -> MarkerTrack:
    with np.load(path, allow_pickle=False) as z:
        labels = tuple(str(s) for s in z["labels"])
        pos = np.asarray(z["positions_m"], float)
        rate = float(z["rate_hz"])
    if pos.ndim != 3 or pos.shape[1:] != (len(labels), 3):
        raise ValueError(f"positions_m shape {pos.shape} does not match {len(labels)} labels")
    return MarkerTrack(labels, pos, rate)


#: file -> (attribute of TrialResults, reader)
_READERS: dict[str, tuple[str, Callable[[Path], Any]]] = {
    "summary.json": ("summary", _read_json),
    "angles.csv": ("angles", _read_csv),
    "torques.csv": ("torques", _read_csv),
    "contacts.csv": ("contacts", _read_csv),
    "residuals.csv": ("residuals", _read_csv),
    "q.npy": ("q", _read_q),
    "markers.npz": ("markers", _read_markers),
}


def read_trial(folder: str | Path) -> TrialResults:
    """Read a trial folder; never raises for a missing or damaged file, records it instead."""
    folder = Path(folder)
    trial = TrialResults(folder=folder)
    missing = []
    for name in RESULT_FILES:
        path = folder / name
        if not path.is_file():
            missing.append(name)
            continue
        if name not in _READERS:
            continue
        attr, reader = _READERS[name]
        try:
            setattr(trial, attr, reader(path))
        except Exception as exc:  # a half-written file of any kind: say so, keep going
            trial.unreadable[name] = f"{type(exc).__name__}: {exc}".splitlines()[0][:120]
    trial.missing = tuple(missing)
    return trial


def is_trial_folder(path: Path) -> bool:
    return path.is_dir() and any((path / f).is_file() for f in RESULT_FILES)


def list_trials(results_dir: str | Path) -> list[Path]:
    """Trial folders under ``results_dir``: itself if it is one, else its subfolders that are."""
    root = Path(results_dir)
    if is_trial_folder(root):
        return [root]
    return sorted(p for p in root.iterdir() if is_trial_folder(p)) if root.is_dir() else []


@dataclass(eq=False)
class Source:
    """What ``posture view`` was pointed at: trial folders, or a knowledge base, or nothing yet."""

    path: Path | None
    trials: list[Path] = field(default_factory=list)
    kb: Any = None
    #: why the knowledge base could not be opened, if one was asked for
    kb_problem: str | None = None

    def describe(self) -> str:
        if self.path is None:
            return "No results folder or knowledge base given."
        if self.kb is not None:
            return f"Knowledge base {self.path.name}."
        if self.kb_problem:
            return self.kb_problem
        if not self.trials:
            return (f"{self.path}: no trial folders yet (none holds {', '.join(list(RESULT_FILES)[:3])}, ...). "
                    "Run 'posture process' or 'posture batch' into it.")
        return f"{self.path}: {len(self.trials)} trial(s)."


def open_kb(path: Path) -> Any:
    """``kb.open(path)``; raises ViewerError naming the file when the kb package cannot read it."""
    try:
        import kb
        opener = getattr(kb, "open")
    except (ImportError, AttributeError):
        raise ViewerError(f"{path}: the knowledge-base module (kb.open) is not available in this "
                          "checkout. Update the project, or view a results folder instead.") from None
    try:
        return opener(path)
    except PostureError:
        raise
    except Exception as exc:
        raise ViewerError(f"{path}: cannot open as a knowledge base ({type(exc).__name__}: {exc}). "
                          "Pass a file written by 'posture kb build'.") from None


def open_source(path: str | Path | None) -> Source:
    """A results folder (one trial or a batch) or a kb file; a missing path is a ViewerError."""
    if path is None:
        return Source(None)
    path = Path(path)
    if not path.exists():
        raise ViewerError(f"{path}: no such results folder or knowledge-base file. "
                          "Pass the --out folder of 'posture process'/'posture batch' or a kb file.")
    if path.is_dir():
        return Source(path, trials=list_trials(path))
    try:
        return Source(path, kb=open_kb(path))
    except PostureError as exc:
        return Source(path, kb_problem=str(exc))

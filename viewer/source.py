"""What ``posture view`` is pointed at: trial results folders, a knowledge base, or both.

The trial folders are found and read through ``posture.results`` (``find_results``,
``read_summary``, ``read_results``), tolerant on purpose: a half-written or failed trial still
opens, showing the files that exist and saying which are missing or unreadable. The trials are
listed best first: by quality status (``summary.json`` "status": ok, predicted, poor, failed; a
summary without one counts as ok; no summary: unfinished), the folders of a status before the
batch rows of that status that wrote none (``batch_summary.csv``: failed before a results folder,
listed with their reason and nothing to draw), then by marker r.m.s. error.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from posture.results import BATCH_SUMMARY, FILES, find_results, read_summary
from skeletons.errors import PostureError, ViewerError

#: quality status -> rank in the trial list (lower first)
#: list order of the trials by status: a prediction (``posture predict``: no quality gate) after the measured ok ones
STATUS_ORDER = {"ok": 0, "predicted": 1, "poor": 2, "failed": 3, "unfinished": 4}


@dataclass(frozen=True)
class TrialEntry:
    """One trial of the list: its folder (None for a batch row that failed before writing one, named by
    ``trial``), quality status and why, and its fit error."""

    folder: Path | None
    status: str
    reasons: tuple[str, ...] = ()
    marker_rms_m: float | None = None
    trial: str = ""

    @property
    def name(self) -> str:
        return self.folder.name if self.folder is not None else self.trial

    @property
    def label(self) -> str:
        """What the trial picker shows: ``S05 · ok · 1.6 mm``; ``GONE · failed · no folder``."""
        rms = f" · {1e3 * self.marker_rms_m:.1f} mm" if self.marker_rms_m is not None else ""
        return f"{self.name} · {self.status}{rms}" + (" · no folder" if self.folder is None else "")

    def sort_key(self) -> tuple:
        rms = self.marker_rms_m if self.marker_rms_m is not None else math.inf
        return STATUS_ORDER.get(self.status, len(STATUS_ORDER)), self.folder is None, rms, self.name


def trial_entry(folder: Path) -> TrialEntry:
    """A folder's list entry from its summary.json (a missing ``status`` reads as ok)."""
    summary = read_summary(folder)
    if summary is None:
        return TrialEntry(folder, "unfinished", ("no summary.json: the trial did not finish",))
    status = str(summary.get("status", "ok"))
    reasons = summary.get("status_reasons") or ()
    rms = summary.get("marker_rms_m")
    ok_rms = isinstance(rms, (int, float)) and not isinstance(rms, bool) and math.isfinite(rms)
    return TrialEntry(folder, status, tuple(str(r) for r in reasons) if isinstance(reasons, (list, tuple)) else (str(reasons),),
                      float(rms) if ok_rms else None)


def rank_trials(folders: list[Path], not_run: list[tuple[str, str]] = ()) -> list[TrialEntry]:
    """The trials best first (module docstring): the folders, and the batch rows ``(trial, reason)`` that
    failed before writing one (``failed_before_folder``)."""
    rows = [TrialEntry(None, "failed", (why,), trial=trial) for trial, why in not_run]
    return sorted([trial_entry(f) for f in folders] + rows, key=TrialEntry.sort_key)


@dataclass(eq=False)
class Source:
    """What ``posture view`` was pointed at: trial folders and/or a knowledge base."""

    path: Path | None
    entries: list[TrialEntry] = field(default_factory=list)
    kb: Any = None
    #: why the knowledge base could not be opened, if one was asked for
    kb_problem: str | None = None
    kb_path: Path | None = None
    #: batch_summary.csv rows that failed before writing a results folder: (trial, reasons); also in ``entries``
    not_run: list[tuple[str, str]] = field(default_factory=list)

    @property
    def trials(self) -> list[Path]:
        """The trial folders, best first."""
        return [e.folder for e in self.entries if e.folder is not None]

    def describe(self, *, folder_name_only: bool = False) -> str:
        """What the viewer shows, in a line: the results folder (its name only with ``folder_name_only``, for the
        panel's header, which a long path overflowed) and its trials; the batch rows that wrote no folder are
        counted, not explained (the trial list names them and gives their reasons)."""
        if self.path is None and self.kb_path is None:
            return "No results folder or knowledge base given."
        parts = []
        where = self.path.name if folder_name_only and self.path is not None else self.path
        if self.path is not None and self.kb_path != self.path:
            if self.trials:
                parts.append(f"{where}: {len(self.trials)} trial(s).")
            else:
                parts.append(f"{where}: no trial folders yet (none holds {', '.join(list(FILES)[:3])}, ...). "
                             "Run 'posture process' or 'posture batch' into it.")
        if self.not_run:
            parts.append(f"{len(self.not_run)} batch row(s) failed before writing a folder (listed as failed).")
        if self.kb is not None:
            parts.append(f"Knowledge base {self.kb_path.name}.")
        elif self.kb_problem:
            parts.append(self.kb_problem)
        return " ".join(parts)


def open_kb(path: Path) -> Any:
    """``kb.open(path)``; raises ViewerError naming the file when it is not a knowledge base."""
    import kb

    try:
        return kb.open(path)
    except PostureError:
        raise
    except Exception as exc:
        raise ViewerError(f"{path}: cannot open as a knowledge base ({type(exc).__name__}: {exc}). "
                          "Pass a file written by 'posture kb build'.") from None


def failed_before_folder(path: Path) -> list[tuple[str, str]]:
    """The rows of ``path/batch_summary.csv`` whose trial failed without a results folder (a capture
    not found, a bad row): the trial list shows them as failed, with their reason. An unreadable
    summary gives none (the folders are still shown)."""
    try:
        with open(path / BATCH_SUMMARY, newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
    except (OSError, UnicodeDecodeError, csv.Error):
        return []
    out = []
    for row in rows:
        folder = (row.get("folder") or "").strip()
        if (row.get("status") or "").strip() == "failed" and not (folder and (path / Path(folder).name).is_dir()):
            out.append(((row.get("trial") or "?").strip(), (row.get("status_reasons") or "no reason recorded").strip()))
    return out


def _missing(path: Path, what: str) -> ViewerError:
    return ViewerError(f"{path}: no such {what}. Pass the --out folder of 'posture process'/'posture batch' "
                       "or a knowledge base written by 'posture kb build'.")


def open_source(path: str | Path | None, kb_path: str | Path | None = None) -> Source:
    """A results folder (one trial or a batch) or a kb file, and optionally a kb beside the results.

    A path that does not exist is a ViewerError, and so is a file given alone that is not a knowledge
    base (there would be nothing to show); a ``--kb`` beside results that cannot be opened is reported
    in the viewer (``kb_problem``), not fatal: the results are still shown.
    """
    if path is None and kb_path is None:
        return Source(None)
    path = Path(path) if path is not None else None
    if path is not None and not path.exists():
        raise _missing(path, "results folder or knowledge-base file")
    if kb_path is not None and not Path(kb_path).exists():
        raise _missing(Path(kb_path), "knowledge-base file")
    if path is not None and path.is_file():
        if kb_path is not None:
            raise ViewerError(f"{path}: a file, and --kb {kb_path} names a knowledge base too. Pass a results "
                              "folder first and the knowledge base with --kb.")
        return Source(path, kb=open_kb(path), kb_path=path)  # alone: a file that is no knowledge base is an error
    is_dir = path is not None and path.is_dir()
    not_run = failed_before_folder(path) if is_dir else []
    source = Source(path, entries=rank_trials(find_results(path), not_run) if is_dir else [], not_run=not_run)
    if kb_path is not None:
        source.kb_path = Path(kb_path)
        try:
            source.kb = open_kb(source.kb_path)
        except PostureError as exc:
            source.kb_problem = str(exc)
    return source

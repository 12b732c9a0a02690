"""Build the knowledge base from per-trial results folders (docs/results.md) into SQLite.

The folders are found and read through ``posture.results`` (``find_results``, ``read_results``).

What goes in (``BuildReport`` says what was left out and why):

- **Quality**: a trial whose summary.json ``status`` (the quality gate) is ``failed`` never goes
  in; ``poor`` goes in only with ``include_poor``; a summary without ``status`` (older results)
  counts as ``ok``.
- **One task**: postures of different tasks (driving, sit-to-stand, ...) are not interpolated
  together. Without ``task`` a build whose trials have several tasks is refused, naming them;
  ``build_per_task`` writes one knowledge base per task. A knowledge base keeps its task: adding
  trials of another task to it is refused too.
- **Seat position** (H-point, eye point, hip-to-eye angle): only from trials whose coordinates
  are in a vehicle package's frame, which the build is told (``package``) or a trial's seat.json
  says (``"source": "package"``); a trial whose H-point lies far from the package's seat travel
  is named and keeps its angles only.

The build works on an in-memory copy of the existing database (if any), adds the new trials,
refits the models, and writes the result beside the file under a temporary name that is renamed
onto it only when complete (``posture.atomic.atomic_path``; no SQLite journal): a build killed
half way leaves the previous database as it was and nothing else, except when killed during the
final copy, whose temporary file the next build removes. A build that would store no trial or no
model is refused. The same trial (capture sha256 + subject) is stored once.
"""
from __future__ import annotations

import json
import math
import os
import re
import shlex
import sqlite3
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from enum import Enum
from pathlib import Path
from typing import Any, Iterable

import numpy as np
import pandas as pd

from posture.angle_names import ANGLE_COLUMNS, ANGLE_NAMES
from posture.atomic import atomic_path
from posture.driver_points import hip_to_eye_deg, seated_points
from posture.hashing import file_sha256
from posture.package import Package
from posture.quality import reasons_text
from posture.results import SEAT, SUMMARY, TrialResult, find_results, read_results
from posture.seated import seated_stats, summarised_columns
from skeletons.errors import KnowledgeBaseError, PostureError
from skeletons.types import check_body, check_sex

from . import interpolate, schema

#: summary.json "vibration" sub-dicts: key -> (quantity name template)
VIBRATION_PER_MASS = {"resonance_hz": "resonance_{}_hz", "peak_transmissibility": "peak_transmissibility_{}"}
#: (summary.json key, TrialResult table, kind) for per-trial seated medians
SEATED_MEDIANS = (
    ("torques_seated_median_nm", "torques", "torque"),
    ("contacts_seated_median_n", "contacts", "contact"),
)
#: seat-position quantities (vehicle frame: x forward of the AHP, z up), kind "position"
POSITIONS = ("h_point_x_m", "h_point_z_m", "eye_x_m", "eye_z_m", "hip_to_eye_deg")
#: a trial's H-point further than this from its package's seat travel is not in the package's frame, m
MAX_OFF_TRAVEL_M = 0.25
#: seated frames used for the seat position (evenly spaced), at most
POSITION_FRAMES = 60
#: a temporary file of an interrupted build not touched for this long is removed, s
LEFTOVER_AGE_S = 60.0
STATUSES = ("ok", "poor", "failed")


class SkipCode(Enum):
    """Why ``collect`` skipped a results folder (``KnowledgeBaseError.code`` of ``read_trial``'s refusal), as far as
    a refusal of the whole build words it: a trial without a seated frame is said so in a few words (a walkthrough's
    walking trials were told only "4 skipped ... Pass folders of finished trials of this task"); any other reason in
    the first sentence of its error."""

    NO_SEATED_FRAME = "no seated frame"
    OTHER = "other"


@dataclass
class TrialRecord:
    """What the knowledge base keeps of one results folder."""

    folder: Path
    summary: dict[str, Any]
    name: str
    sex: str
    stature_m: float
    mass_kg: float
    sha256: str
    values: dict[str, tuple[str, float]]          # quantity -> (kind, value)
    comfort_rows: pd.DataFrame | None = None
    task: str = ""
    status: str = "ok"
    status_reasons: tuple[str, ...] = ()
    position_note: str | None = None               # why the seat position was not taken, if it was asked for
    #: the vehicle package its seat position is in (--package, or seat.json's); None: no position asked for
    package_name: str | None = None

    @property
    def in_package(self) -> bool:
        """Its seat position was asked for (a package given, or its seat came from one)."""
        return self.package_name is not None


@dataclass(frozen=True)
class LeftOut:
    """A trial folder the quality gate kept out: its ``status`` ('poor' or 'failed') and the sentence why."""

    folder: Path
    status: str
    why: str


@dataclass(frozen=True)
class Skipped:
    """A results folder ``collect`` could not read: the error's sentence why, and its ``SkipCode``."""

    folder: Path
    why: str
    code: SkipCode = SkipCode.OTHER


@dataclass
class BuildReport:
    """Outcome of a build: trial folders added, already stored, skipped or left out (with the reason)."""

    out: Path
    task: str | None = None
    added: list[Path] = field(default_factory=list)
    duplicates: list[Path] = field(default_factory=list)
    skipped: list[Skipped] = field(default_factory=list)
    left_out: list[LeftOut] = field(default_factory=list)
    other_tasks: dict[str, int] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    n_trials: int = 0
    n_subjects: int = 0
    n_models: int = 0

    def lines(self) -> list[str]:
        task = f" (task {self.task!r})" if self.task else ""
        out = [f"{self.out}{task}: {len(self.added)} trial(s) added, {len(self.duplicates)} already stored, "
               f"{len(self.left_out) + sum(self.other_tasks.values())} left out, {len(self.skipped)} skipped; "
               f"{self.n_trials} trials of {self.n_subjects} subjects, {self.n_models} quantities modelled."]
        # a reason from read_trial already starts with the folder
        pairs = (("left out", [(lo.folder, lo.why) for lo in self.left_out]),
                 ("skipped", [(sk.folder, sk.why) for sk in self.skipped]))
        for what, items in pairs:
            out += [f"  {what} {why}" if why.startswith(str(p)) else f"  {what} {p}: {why}" for p, why in items]
        if self.other_tasks:
            out.append(f"  left out {sum(self.other_tasks.values())} trial(s) of other tasks: {_describe(self.other_tasks)}")
        return out + [f"  note: {n}" for n in self.notes]


@dataclass
class Collected:
    """The readable trials under the results folders, before the task is chosen."""

    folders: list[Path]
    records: list[TrialRecord]
    skipped: list[Skipped]
    left_out: list[LeftOut]


def results_paths(results: str | os.PathLike | Iterable[str | os.PathLike]) -> list[Path]:
    """``results`` as a list of paths: one path (str or PathLike) is a list of one (a walkthrough's
    ``kb.build("results", out)`` iterated the characters of the str and searched ``/`` for results)."""
    if isinstance(results, (str, os.PathLike)):
        return [Path(results)]
    if isinstance(results, bytes) or not isinstance(results, Iterable):
        raise TypeError(f"results: expected a results folder (str or Path) or a list of them, got "
                        f"{type(results).__name__}.")
    return [Path(p) for p in results]


def find_trial_folders(paths: str | os.PathLike | Iterable[str | os.PathLike]) -> list[Path]:
    """Results folders under ``paths`` (one folder or several), searched recursively (``posture.results.find_results``)."""
    found: set[Path] = set()
    for p in results_paths(paths):
        if not p.is_dir():
            raise KnowledgeBaseError(f"{p}: results folder not found. Pass folders written by "
                                     "'posture process' or 'posture batch --out'.")
        found.update(find_results(p, recursive=True))
    return sorted(found)


def _number(v: Any) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return math.nan
    return f if math.isfinite(f) else math.nan


def _seated_median(table: pd.DataFrame | None, seated: np.ndarray | None) -> dict[str, float]:
    """Median over seated frames (all frames without a mask) of the quantities summary.json keeps."""
    if table is None:
        return {}
    rows = seated if seated is not None and len(seated) == len(table) and seated.any() else np.ones(len(table), bool)
    return seated_stats(table, rows, summarised_columns(table))[0]


def _trial_values(folder: Path, summary: dict[str, Any]) -> dict[str, tuple[str, float]]:
    """Indexed values of one trial; results tables fill what summary.json lacks."""
    values: dict[str, tuple[str, float]] = {}
    angles = summary.get("angles_seated_median_deg") or {}
    fallback = len(angles) < len(ANGLE_NAMES) or not all(summary.get(k) for k, _, _ in SEATED_MEDIANS)
    tables = read_results(folder, fields=("angles", "torques", "contacts")) if fallback else TrialResult()
    angles_table = tables.angles
    seated = angles_table["seated"].to_numpy() > 0.5 if angles_table is not None and "seated" in angles_table else None
    if len(angles) < len(ANGLE_NAMES):
        medians = _seated_median(angles_table, seated)
        angles = {**{n: medians.get(c) for n, c in zip(ANGLE_NAMES, ANGLE_COLUMNS)}, **angles}
    for name, col in zip(ANGLE_NAMES, ANGLE_COLUMNS):
        values[col] = ("angle", _number(angles.get(name)))
    for key, table, kind in SEATED_MEDIANS:
        got = summary.get(key) or _seated_median(getattr(tables, table), seated)
        values.update({q: (kind, _number(v)) for q, v in got.items()})
    comfort = summary.get("comfort") or {}
    for key in ("discomfort_index", "rula_grand_score"):
        if key in comfort:
            values[key] = ("comfort", _number(comfort[key]))
    vib = summary.get("vibration") or {}
    for key, template in VIBRATION_PER_MASS.items():
        values.update({template.format(m): ("vibration", _number(v)) for m, v in (vib.get(key) or {}).items()})
    if "reference_aw_ms2" in vib:
        values["reference_aw_ms2"] = ("vibration", _number(vib["reference_aw_ms2"]))
    return values


#: the package of a seat.json that came from one but, written before stop 32, does not name it
UNNAMED_PACKAGE = "(a package seat.json does not name)"


def _seat_package(folder: Path) -> str | None:
    """The package the trial's seat.json says its seat came from (its frame is the package's), else None."""
    try:
        seat = json.loads((folder / SEAT).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(seat, dict) or seat.get("source") != "package":
        return None
    return str(seat.get("package") or UNNAMED_PACKAGE)


def _off_travel_m(package: Package, h_point: np.ndarray) -> float:
    """Distance (x-z) of an H-point from the package's H-point travel segment, m."""
    a, b = package.h_point_front_m[[0, 2]], package.h_point_rear_m[[0, 2]]
    p = np.asarray(h_point)[[0, 2]]
    t = float(np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * (b - a))))


def _positions(folder: Path, package: Package | None) -> tuple[dict[str, tuple[str, float]], str | None]:
    """Seated medians of the seat-position quantities, or ({}, why not)."""
    trial = read_results(folder, fields=("summary", "q", "skeleton", "angles"))
    if trial.q is None or trial.skeleton is None:
        return {}, f"{folder}: no q.npy or no skeleton, so no seat position"
    q = np.asarray(trial.q, float)
    seated = np.ones(len(q), bool)
    if trial.angles is not None and "seated" in trial.angles and len(trial.angles) == len(q):
        seated = trial.angles["seated"].to_numpy() > 0.5
    rows = np.flatnonzero(seated)
    if not rows.size:
        return {}, f"{folder}: no seated frame, so no seat position"
    rows = rows[np.unique(np.linspace(0, rows.size - 1, min(POSITION_FRAMES, rows.size)).round().astype(int))]
    try:
        pts = seated_points(trial.skeleton, q[rows])
    except (ValueError, RuntimeError) as exc:  # a q of another model
        return {}, f"{folder}: q.npy does not fit the skeleton ({exc}), so no seat position"
    h = np.median(pts["h_point"], axis=0)
    eye = np.median(pts["eye"], axis=0)
    if package is not None:
        off = _off_travel_m(package, h)
        if off > MAX_OFF_TRAVEL_M:
            return {}, (f"{folder}: the H-point lies {off:.2f} m from the seat travel of package {package.name!r}, so "
                        "the capture is not in that package's frame; its seat position is left out")
    recline = float(np.median(hip_to_eye_deg(pts["h_point"], pts["eye"])))
    values = dict(zip(POSITIONS, (h[0], h[2], eye[0], eye[2], recline)))
    return {k: ("position", float(v)) for k, v in values.items()}, None


def read_trial(folder: str | Path, *, package: Package | None = None) -> TrialRecord:
    """Read one results folder (``posture.results.read_results``: its summary and comfort table).

    ``package``: the trial's coordinates are in this package's vehicle frame, so its seat
    position is read too (as it is when the folder's seat.json says ``"source": "package"``).

    Raises
    ------
    KnowledgeBaseError
        No summary.json (an unfinished trial), unreadable JSON, or a subject, status or capture
        hash that is missing or impossible.
    """
    folder = Path(folder)
    trial = read_results(folder, fields=("summary", "comfort"))
    path = folder / SUMMARY
    if SUMMARY in trial.unreadable:
        raise KnowledgeBaseError(f"{path}: not valid JSON ({trial.unreadable[SUMMARY]}). "
                                 "Rerun 'posture process' on the trial.")
    if not trial.finished:
        raise KnowledgeBaseError(f"{folder}: no summary.json, so the trial did not finish. Rerun 'posture process' on it.")
    summary = trial.summary
    try:
        subject = summary["subject"]
        capture = summary.get("capture") or {}
        name = str(subject.get("name") or summary.get("trial") or folder.name)
        stature_m, mass_kg = _number(subject["stature_m"]), _number(subject["mass_kg"])
        check_body(stature_m, mass_kg, where=f"{path} subject")
        sex = check_sex(subject["sex"], where=f"{path} subject")
    except (KeyError, TypeError, AttributeError) as exc:
        raise KnowledgeBaseError(f"{path}: no subject stature_m, mass_kg and sex ({exc!r} missing). "
                                 "Rerun 'posture process' with the subject given.") from None
    except PostureError as exc:
        raise KnowledgeBaseError(str(exc)) from None
    status = summary.get("status", "ok")  # older results have no quality gate: ok (WAVE_CONTRACTS)
    if status == "predicted":  # posture predict --out: no capture to learn from
        raise KnowledgeBaseError(f"{path}: a predicted posture ('posture predict'), not a measured trial; a knowledge "
                                 "base is built from processed captures ('posture process').")
    if status not in STATUSES:
        raise KnowledgeBaseError(f"{path}: status={status!r} is not one of {', '.join(STATUSES)}. "
                                 "Rerun 'posture process' on the trial.")
    reasons = summary.get("status_reasons") or []
    reasons = tuple(str(r) for r in reasons) if isinstance(reasons, list) else (str(reasons),)
    if summary.get("seated_frames") == 0:
        raise KnowledgeBaseError(f"{folder}: no seated frame in this trial (summary.json seated_frames=0), so it "
                                 "holds no seated posture and is left out. Check the trial with 'posture view'.",
                                 code=SkipCode.NO_SEATED_FRAME)
    sha = capture.get("sha256") or file_sha256(capture.get("file") or None)
    if not sha:
        raise KnowledgeBaseError(f"{path}: capture has no sha256 and its file {capture.get('file')} is not "
                                 "readable. Rerun 'posture process', which records the hash.")
    values = _trial_values(folder, summary)
    note = None
    package_name = package.name if package is not None else _seat_package(folder)
    if package_name is not None:
        positions, note = _positions(folder, package)
        values.update(positions)
    return TrialRecord(folder, summary, name, sex, stature_m, mass_kg, str(sha), values, trial.comfort,
                       task=str(summary.get("task") or ""), status=status, status_reasons=reasons, position_note=note,
                       package_name=package_name)


def collect(results: str | os.PathLike | Iterable[str | os.PathLike], *, include_poor: bool = False,
            package: Package | None = None) -> Collected:
    """Read every results folder under ``results`` and apply the quality gate (module docstring)."""
    folders = find_trial_folders(results)
    records, skipped, left_out = [], [], []
    for folder in folders:
        try:
            rec = read_trial(folder, package=package)
        except KnowledgeBaseError as exc:
            skipped.append(Skipped(folder, str(exc), exc.code if isinstance(exc.code, SkipCode) else SkipCode.OTHER))
            continue
        why = reasons_text(rec.status_reasons).rstrip(".") or "no reason recorded"
        if rec.status == "failed":
            left_out.append(LeftOut(folder, "failed", f"status failed ({why}); a failed trial never enters a knowledge base"))
        elif rec.status == "poor" and not include_poor:
            left_out.append(LeftOut(folder, "poor", f"status poor ({why}); pass --include-poor to keep poor trials"))
        else:
            records.append(rec)
    return Collected(folders, records, skipped, left_out)


def _left_out_names(left_out: list[LeftOut], most: int = 3) -> str:
    """'Left out: A (poor), B (failed) and 2 more. ' for a refusal's line, or '' when none was left out."""
    if not left_out:
        return ""
    named = ", ".join(f"{Path(lo.folder).name} ({lo.status})" for lo in left_out[:most])
    more = f" and {len(left_out) - most} more" if len(left_out) > most else ""
    return f"Left out: {named}{more}. "


def _first_sentence(skip: Skipped) -> str:
    """A skipped trial's error in a few words: its first sentence, without the folder it starts with."""
    folder, why = Path(skip.folder), skip.why
    for prefix in (f"{folder / SUMMARY} subject: ", f"{folder / SUMMARY}: ", f"{folder}: "):
        if why.startswith(prefix):
            why = why[len(prefix):]
            break
    return why.split(". ")[0].rstrip(".")


def _skip_group(skip: Skipped) -> tuple[SkipCode, str | None]:
    """The group of a skipped trial in a refusal's line: its code; a reason without its own words (``OTHER``) is
    said in the error's, so trials skipped for the same words are named together."""
    return (skip.code, _first_sentence(skip) if skip.code is SkipCode.OTHER else None)


def _skipped_names(skipped: list[Skipped], most: int = 3) -> str:
    """'Skipped: A, B and 2 more have no seated frame (...): ...; C (no summary.json, ...). ' for a refusal's
    line, the trials grouped by their reason (at most ``most`` names and reasons), or '' when none was skipped."""
    if not skipped:
        return ""
    groups: dict[tuple[SkipCode, str | None], list[str]] = {}
    for skip in skipped:
        groups.setdefault(_skip_group(skip), []).append(Path(skip.folder).name)
    parts = []
    for (code, words), names in list(groups.items())[:most]:
        named = ", ".join(names[:most]) + (f" and {len(names) - most} more" if len(names) > most else "")
        parts.append(f"{named} {'has' if len(names) == 1 else 'have'} no seated frame (summary.json seated_frames=0): "
                     "the knowledge base holds seated postures, and walking or standing trials have none"
                     if code is SkipCode.NO_SEATED_FRAME else f"{named} ({words})")
    rest = sum(len(names) for names in list(groups.values())[most:])
    other = f"; {rest} more for other reasons" if rest else ""
    return f"Skipped: {'; '.join(parts)}{other}. "


def _task_counts(records: list[TrialRecord]) -> dict[str, int]:
    counts: dict[str, int] = {}
    for r in records:
        counts[r.task] = counts.get(r.task, 0) + 1
    return counts


def _describe(counts: dict[str, int]) -> str:
    return ", ".join(f"{t or 'not recorded'!r} ({n} trial{'s' if n > 1 else ''})" for t, n in
                     sorted(counts.items(), key=lambda kv: (-kv[1], kv[0])))


def _matching(task: str, tasks: Iterable[str]) -> set[str]:
    """Tasks that ``--task`` names: the one equal to it (case-insensitive), else those containing it."""
    tasks = set(tasks)
    exact = {t for t in tasks if t.lower() == task.lower()}
    return exact or {t for t in tasks if task.lower() in t.lower()}


def _choose_task(records: list[TrialRecord], task: str | None, stored: str | None, out: Path
                 ) -> tuple[str, list[TrialRecord], dict[str, int]]:
    """The one task of this build, its records, and the counts of the other tasks' trials left out."""
    counts = _task_counts(records)
    if task is None:
        chosen = set(counts) | ({stored} if stored is not None else set())
        if len(chosen) > 1:
            first = max(counts, key=counts.get) if counts else stored
            raise KnowledgeBaseError(
                f"{out}: the trials have {len(chosen)} tasks, {_describe(counts)}"
                f"{f', and the knowledge base holds {stored!r}' if stored is not None and stored not in counts else ''}; "
                f"postures of different tasks are not interpolated together. Pass --task {first or 'TASK'!r} "
                "to keep one, or --per-task to build one knowledge base per task.")
        keep = next(iter(chosen)) if chosen else ""
    else:
        names = _matching(task, counts)
        if len(names) > 1:
            raise KnowledgeBaseError(f"{out}: --task {task!r} matches {len(names)} tasks, "
                                     f"{_describe({t: counts[t] for t in names})}. Give one of them in full.")
        keep = next(iter(names)) if names else task
        if stored is not None and keep != stored and names:
            raise KnowledgeBaseError(f"{out}: the knowledge base holds task {stored!r}; the trials of --task {task!r} "
                                     f"are {keep!r}. Build them into another file (--out).")
    mine = [r for r in records if r.task == keep]
    return keep, mine, {t: n for t, n in counts.items() if t != keep}


def _subject_id(con: sqlite3.Connection, rec: TrialRecord) -> int:
    key = (rec.name, rec.sex, rec.stature_m, rec.mass_kg)
    con.execute("INSERT OR IGNORE INTO subjects (name, sex, stature_m, mass_kg) VALUES (?, ?, ?, ?)", key)
    return con.execute("SELECT subject_id FROM subjects WHERE name=? AND sex=? AND stature_m=? AND mass_kg=?",
                       key).fetchone()[0]


def _variant_note(con: sqlite3.Connection, rec: TrialRecord) -> list[str]:
    """Why a trial already stored from another results folder was not added (a batch variant of one
    capture: other static trial, hips or inertia); nothing when the same folder is added again."""
    row = con.execute("SELECT results_dir, trial FROM trials WHERE capture_sha256 = ? AND subject_id = ?",
                      (rec.sha256, _subject_id(con, rec))).fetchone()
    if row is None or Path(row[0]) == rec.folder.resolve():
        return []
    return [f"{rec.folder}: the same capture and subject as {row[1]} ({row[0]}), already stored: not added, as a "
            "knowledge base counts each recording once. Build a variant processed with other settings into a "
            "knowledge base of its own."]


def insert_trial(con: sqlite3.Connection, rec: TrialRecord) -> bool:
    """Store one trial; False when it is already stored (same capture sha256 and subject)."""
    sid = _subject_id(con, rec)
    s, cap = rec.summary, rec.summary.get("capture") or {}
    cur = con.execute(
        "INSERT OR IGNORE INTO trials (subject_id, trial, capture_sha256, capture_file, capture_format, rate_hz, "
        "frames, seated_frames, marker_rms_m, results_dir, task, status, status_reasons, summary_json, added_utc) "
        "VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)",
        (sid, str(s.get("trial", rec.folder.name)), rec.sha256, cap.get("file"), cap.get("format"),
         _number(cap.get("rate_hz")), s.get("frames"), s.get("seated_frames"), _number(s.get("marker_rms_m")),
         str(rec.folder.resolve()), rec.task or None, rec.status, json.dumps(list(rec.status_reasons)), json.dumps(s),
         datetime.now(timezone.utc).isoformat(timespec="seconds")))
    if cur.rowcount == 0:
        return False
    tid = cur.lastrowid
    con.executemany("INSERT INTO trial_values (trial_id, quantity, kind, value) VALUES (?, ?, ?, ?)",
                    [(tid, q, k, None if math.isnan(v) else v) for q, (k, v) in rec.values.items()])
    if rec.comfort_rows is not None:
        cols = ["angle", "value_deg", "low_deg", "high_deg", "verdict", "distance_deg", "discomfort_score", "source", "evidence"]
        rows = [(tid, *(None if pd.isna(v) else v for v in r))
                for r in rec.comfort_rows.reindex(columns=cols).itertuples(index=False)]
        con.executemany(f"INSERT OR REPLACE INTO trial_comfort (trial_id, {', '.join(cols)}) "
                        f"VALUES (?{', ?' * len(cols)})", rows)
    return True


def fit_models(con: sqlite3.Connection) -> tuple[int, list[str]]:
    """Choose and store the model of every quantity (``models`` table and metadata); returns their
    count and the build's note on the quantities left unmodelled (``_unmodelled_note``)."""
    subjects, values, kinds = schema.subject_table(con)
    con.execute("DELETE FROM models")
    if len(subjects) == 0:
        return 0, []
    scaling = interpolate.Scaling.of(subjects["stature_m"].to_numpy(), subjects["mass_kg"].to_numpy())
    z = scaling(subjects["stature_m"], subjects["mass_kg"])
    sex = subjects["sex"].to_numpy()
    choices = interpolate.select(z, values, sex)
    con.executemany("INSERT INTO models VALUES (?, ?, ?, ?, ?, ?, ?)",
                    [interpolate.choice_to_row(q, kinds[q], c) for q, c in choices.items()])
    schema.set_meta(con, "input_scaling", {"mean": scaling.mean, "sd": scaling.sd})
    schema.set_meta(con, "method_choice", interpolate.method_summary(choices))
    unmodelled = sorted(set(values.columns) - set(choices))
    schema.set_meta(con, "unmodelled", unmodelled)
    if choices:
        loso = interpolate.loso_table(values, choices, z, sex)
        corr = interpolate.residual_correlation((values[loso.columns] - loso).to_numpy(float))
        schema.set_meta(con, "residual_correlation", {"quantities": list(loso.columns),
                                                      "matrix": np.round(corr, 4).tolist()})
    return len(choices), _unmodelled_note(values[unmodelled].notna().sum(), len(subjects))


def _package_argument(package: Package) -> str:
    """How to name ``package`` on a command line: its file when it has one, else its name (quoted)."""
    return shlex.quote(str(package.source) if package.source is not None else package.name)


def _one_package(out: Path, records: list[TrialRecord], stored: dict | None, n_positions: int,
                 package: Package | None) -> dict | None:
    """The package metadata of the build (None: no seat position in it). Seat positions of two
    vehicle packages are never interpolated together: trials of another package than the stored
    positions' (given by --package or named by their seat.json), or trials naming two packages,
    are refused (a review: without --package a base of sedan positions took SUV trials silently)."""
    frames = {r.package_name: r.folder for r in records if r.package_name is not None}
    if isinstance(stored, dict) and stored.get("name"):
        frames = {stored["name"]: None, **frames}
    if len(frames) > 1:
        (a, fa), (b, fb) = list(frames.items())[:2]
        where = lambda name, folder: (f"the {n_positions} stored trial(s) with a seat position" if folder is None  # noqa: E731
                                      else f"{folder}")
        raise KnowledgeBaseError(f"{out}: seat positions in two vehicle packages, {a!r} ({where(a, fa)}) and {b!r} "
                                 f"({where(b, fb)}); they are not interpolated together. Build one knowledge base "
                                 f"per package (--package, and --out a file of its own).")
    if package is not None:
        return {"name": package.name, "file": None if package.source is None else str(package.source)}
    if isinstance(stored, dict):
        return stored
    return {"name": next(iter(frames)), "file": None} if frames else None


def _unmodelled_note(counts: pd.Series, n_subjects: int, most: int = 6) -> list[str]:
    """The quantities some trials hold that too few subjects have a value for to be modelled (a
    walkthrough: one trial's missing knee_l and another's 'abc' took both knees out of the models,
    and the build only said '93 quantities modelled'). ``counts``: unmodelled quantity -> subjects
    with a value."""
    left = [q for q in counts.index if counts[q] > 0]
    if not left:
        return []
    named = ", ".join(f"{q} ({counts[q]} of {n_subjects})" for q in left[:most])
    more = f" and {len(left) - most} more" if len(left) > most else ""
    return [f"not modelled, too few subjects with a value (at least {interpolate.MIN_SUBJECTS + 1} needed; a cell "
            f"that is not a number counts as none): {named}{more}"]


def remove_leftovers(out: Path) -> list[Path]:
    """Temporary files of interrupted builds of ``out`` (not touched for ``LEFTOVER_AGE_S``), removed."""
    gone = []
    now = time.time()
    for pattern in (f".{out.stem}.*.tmp{out.suffix}", f".{out.stem}.*.tmp{out.suffix}-journal"):
        for f in out.parent.glob(pattern):
            try:
                if now - f.stat().st_mtime > LEFTOVER_AGE_S:
                    f.unlink()
                    gone.append(f)
            except OSError:
                pass
    return gone


def _write(con: sqlite3.Connection, out: Path) -> None:
    """Copy the in-memory database ``con`` onto ``out`` atomically, without a journal file."""
    with atomic_path(out) as tmp:
        disk = sqlite3.connect(tmp)
        try:
            disk.execute("PRAGMA journal_mode=OFF")
            con.backup(disk)
        finally:
            disk.close()


def _existing(out: Path) -> sqlite3.Connection | None:
    """The knowledge base already at ``out`` (None when absent); a file that is not one is refused."""
    if out.is_dir():
        raise KnowledgeBaseError(f"{out}: is a folder; --out names the knowledge-base file. "
                                 f"Use 'posture kb build RESULTS --out {out / 'kb.sqlite'}'.")
    if not out.exists():
        return None
    try:
        return schema.connect(out)
    except KnowledgeBaseError as exc:
        raise KnowledgeBaseError(f"{out}: exists and is not a knowledge base this posture can add to "
                                 f"({str(exc).removeprefix(f'{out}: ').split('. ')[0]}); it is left as it is. "
                                 f"Build into a new file: 'posture kb build RESULTS --out {schema.free_name(out)}'.") from None


def store(collected: Collected, out: str | Path, *, task: str | None = None, package: Package | None = None
          ) -> BuildReport:
    """Add the collected trials of one task to the knowledge base ``out`` (created if absent) and refit.

    Raises
    ------
    KnowledgeBaseError
        ``out`` is not a knowledge base; the trials mix tasks (module docstring); the build
        would store no trial or no model (nothing is written then).
    """
    out = Path(out)
    existing = _existing(out)
    mem = sqlite3.connect(":memory:")
    try:
        stored_task, stored_package, n_stored, n_positions = None, None, 0, 0
        if existing is not None:
            existing.backup(mem)
            existing.close()
            n_stored = mem.execute("SELECT COUNT(*) FROM trials").fetchone()[0]
            if n_stored:
                stored_task = schema.get_meta(mem, "task", "") or ""
                stored_package = schema.get_meta(mem, "package")
                n_positions = mem.execute("SELECT COUNT(DISTINCT trial_id) FROM trial_values "
                                          "WHERE kind = 'position'").fetchone()[0]
        frame = _one_package(out, collected.records, stored_package if n_positions else None, n_positions, package)
        keep, records, others = _choose_task(collected.records, task, stored_task, out)
        report = BuildReport(out, task=keep or None, skipped=list(collected.skipped),
                             left_out=list(collected.left_out), other_tasks=others)
        report.notes += [f"removed {f.name}, left by an interrupted build" for f in remove_leftovers(out)]
        report.notes += [r.position_note for r in records if r.position_note]
        schema.create(mem)
        added = []
        for rec in records:
            if insert_trial(mem, rec):
                report.added.append(rec.folder)
                added.append(rec)
            else:
                report.duplicates.append(rec.folder)
                report.notes += _variant_note(mem, rec)
        # said of the trials added only: a rerun that adds nothing said "no H-point stored" of a base that held them
        if package is None and added and not any(r.in_package for r in added):
            kept = (f" (the {n_positions} stored before keep theirs, package {stored_package})"
                    if n_positions and stored_package else "")
            report.notes.append(f"no H-point or eye point stored for the {len(added)} trial(s) added{kept}: no added "
                                "trial's seat came from a vehicle package (seat.json source), so their coordinates are "
                                "not known to be in a vehicle frame; if the captures are, pass --package (e.g. "
                                "data/packages/sedan.json)")
        if package is not None and n_stored > n_positions:
            report.notes.append(
                f"{n_stored - n_positions} of the {n_stored} trial(s) stored before have no H-point or eye point and "
                f"keep none (a stored trial is not read again); to store their seat positions, build into a new file: "
                f"'posture kb build RESULTS --package {_package_argument(package)} --out "
                f"{shlex.quote(str(schema.free_name(out)))}'")
        report.n_trials = mem.execute("SELECT COUNT(*) FROM trials").fetchone()[0]
        report.n_subjects = mem.execute("SELECT COUNT(*) FROM subjects").fetchone()[0]
        if report.n_trials == 0:
            unseated = sum(sk.code is SkipCode.NO_SEATED_FRAME for sk in report.skipped)
            other_tasks = (f"Left out {sum(others.values())} trial(s) of other tasks: {_describe(others)}. "
                           if others else "")
            fix = ("Pass folders of trials with seated frames (driving, sitting, sit-to-stand)"
                   if unseated and unseated == len(report.skipped) and not report.left_out else
                   f"Pass folders of finished trials{' of this task' if task else ''}"
                   f"{'' if not report.left_out else ' (see why they were left out with --include-poor or --task)'}")
            raise KnowledgeBaseError(
                f"{out}: no trial to store ({len(collected.folders)} results folder(s) found, {len(report.skipped)} "
                f"skipped, {len(report.left_out) + sum(others.values())} left out); an empty knowledge base is not written. "
                f"{_skipped_names(report.skipped)}{_left_out_names(report.left_out)}{other_tasks}{fix}.")
        report.n_models, unmodelled = fit_models(mem)
        report.notes += unmodelled
        if report.n_models == 0:
            poor = sum(lo.status == "poor" for lo in report.left_out)
            raise KnowledgeBaseError(
                f"{out}: {report.n_subjects} subject(s) hold too few values to fit any model (at least "
                f"{interpolate.MIN_SUBJECTS + 1} subjects are needed); nothing is written. "
                f"{_left_out_names(report.left_out)}Add trials of more subjects"
                + (f" ({len(report.left_out)} trial(s) were left out"
                   + (f", {poor} of them poor: --include-poor keeps those)." if poor else ").") if report.left_out else "."))
        schema.set_meta(mem, "n_trials", report.n_trials)
        schema.set_meta(mem, "n_subjects", report.n_subjects)
        schema.set_meta(mem, "sexes", sorted({r[0] for r in mem.execute("SELECT sex FROM subjects")}))
        schema.set_meta(mem, "task", keep)
        if frame is not None:
            schema.set_meta(mem, "package", frame)
        schema.set_meta(mem, "built_utc", datetime.now(timezone.utc).isoformat(timespec="seconds"))
        mem.commit()
        _write(mem, out)
    finally:
        mem.close()
    return report


def build(results: str | os.PathLike | Iterable[str | os.PathLike], out: str | Path, *, task: str | None = None,
          include_poor: bool = False, package: Package | None = None) -> BuildReport:
    """Add the trials under ``results`` to the knowledge base ``out`` (created if absent) and refit.

    Parameters
    ----------
    results : a results folder or a list of them (searched recursively)
    out : the knowledge-base file
    task : keep the trials of this task: the one whose summary.json ``task`` equals it
        (case-insensitive), else the one containing it; needed when the trials have several
    include_poor : keep trials of quality status ``poor`` too (``failed`` never)
    package : the trials' coordinates are in this vehicle package's frame: store their seat position

    Raises
    ------
    KnowledgeBaseError
        A results folder does not exist, ``out`` exists and is not a knowledge base, the
        trials mix tasks, or nothing could be stored.
    """
    return store(collect(results, include_poor=include_poor, package=package), out, task=task, package=package)


def task_path(out: Path, task: str) -> Path:
    """The file of one task's knowledge base: ``kb.sqlite`` -> ``kb.driving-sedan.sqlite``."""
    slug = re.sub(r"[^a-z0-9]+", "-", task.lower()).strip("-") or "no-task"
    return out.with_name(f"{out.stem}.{slug}{out.suffix or '.sqlite'}")


def build_per_task(results: str | os.PathLike | Iterable[str | os.PathLike], out: str | Path, *,
                   include_poor: bool = False, package: Package | None = None) -> list[BuildReport]:
    """One knowledge base per task found (``task_path``); a task whose build fails is reported, the others built."""
    out = Path(out)
    collected = collect(results, include_poor=include_poor, package=package)
    tasks = sorted(_task_counts(collected.records))
    if not tasks:
        return [store(collected, out, package=package)]  # raises: nothing to store
    reports = []
    for t in tasks:
        path = task_path(out, t)
        try:
            reports.append(store(collected, path, task=t, package=package))
        except KnowledgeBaseError as exc:
            failed = BuildReport(path, task=t or None)
            failed.notes.append(f"not built: {exc}")
            reports.append(failed)
    return reports

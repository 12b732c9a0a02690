"""Batch processing of a manifest of trials: one folder per trial, resumable, in parallel, nothing lost.

The runner is generic: it calls a per-trial function ``trial_fn(trial, out_dir, **options)``
(by default :func:`posture.process.process_manifest_trial`) in a process pool or on a Dask
cluster, records the outcome of every trial in ``batch_summary.csv`` and carries on when a trial
fails. Each row of the summary says what the run did (``run``: ``done``, ``kept`` from an earlier
run, ``error``, ``duplicate``) and the trial's quality (``status`` ok, poor or failed, with
``status_reasons``: posture.quality; a row that could not be processed is ``failed`` with the error).

Nothing finished is lost:

- a bad row (a missing cell or column, an unknown sex, an impossible body, a missing, unreadable
  or folder capture, a duplicate) gets its line in batch_summary.csv and on the terminal; the
  other rows still run;
- a trial is written into a staging folder beside its results and swapped in only when complete
  (``posture.results.staged_folder``): a failing rerun leaves the finished result as it was;
- ``resume=True`` keeps a finished trial only when its inputs' fingerprint (file hashes, subject,
  options) matches the one recorded beside it (``inputs.json``) and its outputs still match the
  hashes in its summary.json (``posture.results.verify_outputs``); otherwise it is redone;
- batch_summary.csv is merged: rows of trials this batch does not run are kept;
- a lock (``<out>/.batch.lock``, ``fcntl.flock``) keeps two batches from writing the same folder at
  once; the second one is told who holds it (pid, host, start time). The lock of a process that
  died is released by the system and taken over.

Manifest (CSV): ``capture``, ``subject``, ``stature_m``, ``mass_kg``, ``sex``, optionally
``static``, ``grf``, ``task``, ``up_axis``, ``units``, ``seated``; relative paths are resolved against the
manifest's folder. From Python the manifest may be a DataFrame with the same columns (read and
checked alike; relative paths against the current folder).
"""
from __future__ import annotations

import csv
import json
import os
import re
import socket
import sys
import time
from concurrent.futures import CancelledError, ProcessPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Mapping

import pandas as pd

from skeletons.errors import BatchError, PostureError
from skeletons.types import GIRDLE_CHOICES, Subject, body_note, sex_note

from . import results
from .atomic import write_csv
from .hashing import code_sha256, file_sha256
from .io.separators import separator_hint
from .quality import reasons_text

__all__ = ["REQUIRED_COLUMNS", "OPTIONAL_COLUMNS", "LIST_COLUMNS", "SUMMARY_COLUMNS", "SUMMARY_FILE", "LOCK_FILE", "Trial",
           "read_manifest", "bundled_trial", "fingerprint", "is_finished", "run_trial", "run_batch"]

REQUIRED_COLUMNS = ("capture", "subject", "stature_m", "mass_kg", "sex")
OPTIONAL_COLUMNS = ("static", "grf", "inertia")
#: optional columns holding several paths separated by ';': ``hips_from``, motion trials of the subject
#: to locate the hips on (``posture process --hips-from``; the row's own capture may be one)
LIST_COLUMNS = ("hips_from",)
#: optional text columns: ``task`` says what the subject did (``driving (sedan)``, ``sit-to-stand``),
#: so a knowledge base can be built from one task (``posture kb build --task``)
#: ``up_axis`` overrides the reader's guess; ``forward_axis`` states the file's axis the subject faces when the
#: reader cannot find it (no ASIS/PSIS markers, no walking); ``units`` states the capture's length unit (mm, cm, m, in);
#: ``seated`` = all declares every frame seated (no legs measured); ``girdle`` = auto, on or off (the
#: shoulder girdle, ``posture process --girdle``)
TEXT_COLUMNS = ("trial", "task", "up_axis", "forward_axis", "units", "seated", "girdle")

SUMMARY_FILE = results.BATCH_SUMMARY
LOCK_FILE = ".batch.lock"
#: batch_summary.csv's columns; ``folder`` is where the row's results are, empty for a row that wrote none
#: (``run`` = error: a walkthrough's rows named folders that did not exist)
SUMMARY_COLUMNS = ("trial", "row", "subject", "capture", "run", "status", "status_reasons", "notes", "runtime_s",
                   "frames", "seated_frames", "marker_rms_m", "marker_max_m", "folder")
#: summary.json keys copied into batch_summary.csv when the trial function returns them
_SUMMARY_KEYS = ("frames", "seated_frames", "marker_rms_m", "marker_max_m")

TrialFn = Callable[..., Mapping[str, Any]]


@dataclass(frozen=True)
class Trial:
    """One manifest row, paths resolved. ``problem`` is set when the row itself is invalid;
    ``duplicate_of`` when it repeats an earlier row (it is reported and skipped)."""

    name: str
    row: int  # the manifest's line (header = line 1), or the DataFrame's index label
    capture: Path
    subject: Subject | None
    static: Path | None = None
    grf: Path | None = None
    inertia: Path | None = None
    hips_from: tuple[Path, ...] = ()
    problem: str | None = None
    subject_name: str = field(default="")
    task: str = ""
    up_axis: str = ""
    forward_axis: str = ""
    units: str = ""
    seated: str = ""
    girdle: str = ""
    notes: tuple[str, ...] = ()
    duplicate_of: int | None = None


def _cell(value: Any) -> str:
    return "" if value is None or (isinstance(value, float) and value != value) else str(value).strip()


def _path(base: Path, text: str) -> Path | None:
    if not text:
        return None
    p = Path(text).expanduser()
    return p if p.is_absolute() else (base / p)


def _read_rows(path: Path) -> tuple[list[str], list[tuple[int, list[str]]]]:
    """Header (lower-case) and (line number, cells) of every non-blank row."""
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            reader = csv.reader(f, skipinitialspace=True)
            lines = []
            for cells in reader:
                if any(c.strip() for c in cells):
                    lines.append((reader.line_num, [c.strip() for c in cells]))
    except (UnicodeDecodeError, csv.Error) as exc:
        raise BatchError(f"{path}: cannot be read as CSV ({type(exc).__name__}: {str(exc).strip()}). "
                         "Save the manifest as comma-separated UTF-8 text.") from None
    except OSError as exc:
        raise BatchError(f"{path}: cannot be read ({exc.strerror or type(exc).__name__}). Check its permissions.") from None
    if not lines:
        raise BatchError(f"{path}: the manifest is empty. Write a header ({', '.join(REQUIRED_COLUMNS)}) "
                         "and one row per capture file.")
    return [c.lower() for c in lines[0][1]], lines[1:]


#: how the errors of a manifest given as a DataFrame name it (a CSV's name the file)
FRAME_MANIFEST = "the manifest DataFrame"


def _frame_rows(frame: pd.DataFrame) -> tuple[list[str], list[tuple[int, list[str]]]]:
    """``_read_rows`` of a DataFrame: its column names (lower-case) and (row, cells) of every non-blank row, the
    row being the index label when the index is unique integers (what a print of the frame shows), else the
    position."""
    if not len(frame.columns):
        raise BatchError(f"{FRAME_MANIFEST}: the manifest is empty. Give it the columns {', '.join(REQUIRED_COLUMNS)} "
                         "and one row per capture file.")
    labels = (list(frame.index) if pd.api.types.is_integer_dtype(frame.index) and frame.index.is_unique
              else range(len(frame)))
    rows = []
    for label, values in zip(labels, frame.itertuples(index=False, name=None)):
        cells = ["" if _missing(v) else str(v).strip() for v in values]
        if any(cells):
            rows.append((int(label), cells))
    return [str(c).strip().lower() for c in frame.columns], rows


def _missing(value: Any) -> bool:
    """An empty cell of a DataFrame: None, NaN, NaT or pd.NA."""
    try:
        return bool(pd.isna(value))
    except (TypeError, ValueError):  # a list in a cell: not a missing value (its text is the cell)
        return False


def read_manifest(path: str | os.PathLike | pd.DataFrame) -> list[Trial]:
    """Read a batch manifest.

    Parameters
    ----------
    path : path of the CSV manifest, or a DataFrame with its columns (one row per trial; the errors name
        'the manifest DataFrame' and its rows by index label; relative paths are resolved against the
        current folder).

    Returns
    -------
    list of Trial, in manifest order. A row that cannot be run (a required column or cell missing,
    a value that is not a number, an unknown sex, an implausible body: ``skeletons.types.check_body``)
    becomes a Trial with ``problem`` set: it is reported as failed and the other rows still run. A
    row repeating an earlier one (same capture, subject and settings) gets ``duplicate_of``. A missing capture
    file is found when the trial runs.

    Raises
    ------
    BatchError
        The file is missing, unreadable, empty or has no rows, or its header is wrong (a required
        column missing, ';'-separated cells, a misspelt column: ``_check_header``).

    Examples
    --------
    >>> from posture import read_manifest
    >>> from skeletons.datafiles import data_path
    >>> [t.name for t in read_manifest(data_path("demo/manifest_real.csv"))]
    ['STS1', 'STSAsym1', 'STSweakLegs1', 'subject01_walk1', 'PiG_Motion-FlatFoot-Full', 'subject2_STS1']
    """
    if isinstance(path, pd.DataFrame):
        header, rows = _frame_rows(path)
        return _trials_of(FRAME_MANIFEST, FRAME_MANIFEST, Path.cwd(), header, rows)
    path = Path(path)
    if path.is_dir():
        raise BatchError(f"{path}: is a folder, not a manifest. Pass the path of a CSV with columns "
                         f"{', '.join(REQUIRED_COLUMNS)}.")
    if not path.is_file():
        raise BatchError(f"{path}: manifest not found. Pass the path of a CSV with columns {', '.join(REQUIRED_COLUMNS)}.")
    capture = (f"{path}: is a capture, not a manifest. Process it with 'posture process', or list it in the capture "
               f"column of a CSV manifest ({', '.join(REQUIRED_COLUMNS)}; posture batch --help).")
    if path.suffix.lower() in (".c3d", ".trc"):  # a walkthrough's TRC was told its cells are separated by tabs
        raise BatchError(capture)
    header, rows = _read_rows(path)
    if header[0].startswith("pathfiletype"):  # a TRC under another name (the header is lower-cased)
        raise BatchError(capture)
    # absolute: workers on other machines or folders see the same paths
    return _trials_of(str(path), path.name, path.resolve().parent, header, rows)


def _trials_of(where: str, name: str, base: Path, header: list[str], rows: list[tuple[int, list[str]]]) -> list[Trial]:
    """The trials of a manifest's header and rows (a CSV's or a DataFrame's): ``where`` names the manifest in
    its own errors, ``name`` in a row's (``<name> row <line>``); relative paths are resolved against ``base``."""
    if not rows:
        raise BatchError(f"{where}: the manifest has no trials. Add one row per capture file.")
    _check_header(where, header)
    trials = [_trial_of_row(base, name, line, header, cells) for line, cells in rows]
    return _unique_names(_mark_duplicates(_one_body_per_subject(trials, name)))


#: every column a manifest may have
KNOWN_COLUMNS = REQUIRED_COLUMNS + OPTIONAL_COLUMNS + LIST_COLUMNS + TEXT_COLUMNS


def _check_header(path: str, header: list[str]) -> None:
    """One error for the whole manifest when its header is wrong: a required column missing (every row
    would fail alike), the cells separated by ';' or tabs, or a column that is a misspelling of a known
    one (it would be ignored, and the trials run without it). Other columns (notes ...) are ignored."""
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        separator = separator_hint(header)
        if separator:
            raise BatchError(f"{path}: the header is not comma-separated ({header[0][:60]!r}...).{separator}")
        raise BatchError(f"{path}: no column {', '.join(missing)} in the header (found {', '.join(header)}). "
                         f"A manifest needs {', '.join(REQUIRED_COLUMNS)} (optional: "
                         f"{', '.join(KNOWN_COLUMNS[len(REQUIRED_COLUMNS):])}).")
    for column in header:
        meant = _misspelt(column, [c for c in KNOWN_COLUMNS if c not in header])
        if meant:
            raise BatchError(f"{path}: unknown column {column!r} (did you mean {meant!r}?). Rename it: a "
                             "misspelt column is not read, and its trials would run without it.")


def _misspelt(column: str, known: list[str]) -> str | None:
    """The known column ``column`` is a misspelling of: the same with spaces or dashes for ``_``
    (``up axis``), or one letter off (``statik``, ``girdel``, ``tasks``: a similarity ratio of 0.8 or
    more and at most one letter longer or shorter); None for a column of the user's own (``seat``,
    ``notes``, ``date`` are not taken for ``seated``, ``units``)."""
    import difflib

    if column in KNOWN_COLUMNS:
        return None
    normal = re.sub(r"[\s\-]+", "_", column.strip())
    for c in known:
        if normal == c or (abs(len(c) - len(normal)) <= 1 and difflib.SequenceMatcher(None, normal, c).ratio() >= 0.8):
            return c
    return None


def bundled_trial(name: str) -> Trial:
    """A bundled real trial with its subject's documented body: the row named ``name`` of
    data/demo/manifest_real.csv, whose sources data/demo/SOURCES.md gives.

    Examples
    --------
    >>> s = bundled_trial("STS1").subject
    >>> (s.stature_m, s.mass_kg, s.sex)
    (1.68, 62.6, 'female')
    """
    from skeletons.datafiles import data_path

    trials = read_manifest(data_path("demo/manifest_real.csv"))
    for t in trials:
        if t.name == name:
            return t
    raise BatchError(f"{name!r} is not a bundled trial. Use one of {', '.join(t.name for t in trials)}.")


#: the subject of a row whose subject cell is empty (such rows are not one person)
UNNAMED_SUBJECT = "subject"


def _trial_of_row(base: Path, manifest: str, line: int, header: list[str], cells: list[str]) -> Trial:
    where = f"{manifest} row {line}"  # the line of the file (header = line 1), or the DataFrame's row
    row = dict(zip(header, cells + [""] * (len(header) - len(cells))))
    capture_text = _cell(row.get("capture"))
    trial_text = _cell(row.get("trial"))
    subject_name = _cell(row.get("subject")) or UNNAMED_SUBJECT
    capture = _path(base, capture_text) or base / f"<row {line}: no capture>"
    extra = {c: _path(base, _cell(row.get(c))) for c in OPTIONAL_COLUMNS}
    hips_from = tuple(_path(base, t.strip()) for t in _cell(row.get("hips_from")).split(";") if t.strip())
    problem, subject, notes = None, None, ()
    if len(cells) > len(header):
        problem = (f"{where}: {len(cells)} cells for the {len(header)} columns of the header. "
                   "Quote a cell that contains a comma, or remove the extra cells.")
    elif not capture_text:
        problem = f"{where}: the capture cell is empty. Give the capture file's path."
    else:  # every bad cell of the row at once (a walkthrough fixed up_axis, units, seated and girdle one run each)
        problems = _cell_problems(row, trial_text)
        try:
            subject = Subject(stature_m=_number(row["stature_m"], "stature_m", where),
                              mass_kg=_number(row["mass_kg"], "mass_kg", where),
                              sex=_cell(row["sex"]), name=subject_name)
        except PostureError as exc:  # _number's errors already name the row
            problems.insert(0, str(exc).removeprefix(f"{where}: "))
            subject = None
        else:
            notes = tuple(f"{where}: {note}" for note in (sex_note(row["sex"]), body_note(subject.stature_m, subject.mass_kg))
                          if note)
        if problems:
            text = "; ".join(p.rstrip(".") for p in problems)
            problem = f"{where}: {text}{'' if text.endswith('?') else '.'}"  # "Stature is in metres; 1.75?" ends there
            subject = None
    return Trial(name=trial_text or Path(capture_text).stem or f"row{line}", row=line, capture=capture, subject=subject,
                 static=extra["static"], grf=extra["grf"], inertia=extra["inertia"], hips_from=hips_from,
                 problem=problem, subject_name=subject_name,
                 task=_cell(row.get("task")), up_axis=_cell(row.get("up_axis")),
                 forward_axis=_cell(row.get("forward_axis")), units=_cell(row.get("units")),
                 seated=_cell(row.get("seated")).lower(), girdle=_cell(row.get("girdle")).lower(),
                 notes=notes)


def _cell_problems(row: Mapping[str, Any], trial_text: str) -> list[str]:
    """What is wrong with the row's optional cells, each as its own sentence (none when all are usable)."""
    from .io._frames import parse_axis
    from .io._units import unit_scale

    out = []
    if _cell(row.get("girdle")).lower() not in GIRDLE_CHOICES:
        out.append(f"girdle={_cell(row.get('girdle'))!r} is not a choice: write auto, on or off (or leave the cell "
                   "empty for auto)")
    if trial_text and (trial_text.startswith(".") or any(c in trial_text for c in '/\\:*?"<>|')):
        out.append(f"trial {trial_text!r} is not a folder name: use letters, digits, '-' and '_' (or leave the cell "
                   "empty for the capture file's name)")
    seated = _cell(row.get("seated")).lower()
    if seated not in ("", "auto", "all"):
        out.append(f"seated={_cell(row.get('seated'))!r} is not a choice: write auto or all (or leave the cell empty "
                   "for auto)")
    for column, check in (("up_axis", lambda t: parse_axis(t, "up_axis")),
                          ("forward_axis", lambda t: parse_axis(t, "forward_axis", kind="forward")),
                          ("units", lambda t: unit_scale(t, "units", what="unit"))):
        text = _cell(row.get(column))
        if text:
            try:
                check(text)
            except PostureError:
                hint = "mm, cm, m or in" if column == "units" else "x, y, z, +x ... -z"
                out.append(f"{column}={text!r} is not one of {hint}")
    return out


#: two rows of one subject whose statures or masses differ by more than this give it two bodies
SAME_BODY_M, SAME_BODY_KG = 0.005, 0.5


def _one_body_per_subject(trials: list[Trial], manifest: str) -> list[Trial]:
    """A subject has one body: a row giving an earlier row's subject another stature, mass or sex is that
    row's problem (its trials would share a name, and a knowledge base its subject, with two bodies); a
    row within ``SAME_BODY_M`` / ``SAME_BODY_KG`` of it (the same body rounded otherwise) takes the earlier
    row's values, with a note, so that the knowledge base sees one subject."""
    first: dict[str, Trial] = {}
    out = []
    for t in trials:
        s, seen = t.subject, first.get(t.subject_name) if t.subject_name != UNNAMED_SUBJECT else None
        if t.problem is None and s is not None and seen is not None:
            o = seen.subject
            dh, dm = round(abs(s.stature_m - o.stature_m), 9), round(abs(s.mass_kg - o.mass_kg), 9)  # 1.685 - 1.68 is 5 mm
            if dh > SAME_BODY_M or dm > SAME_BODY_KG or s.sex != o.sex:
                t = replace(t, problem=(
                    f"{manifest} row {t.row}: subject {t.subject_name} is {s.stature_m:g} m, {s.mass_kg:g} kg, {s.sex} "
                    f"here but {o.stature_m:g} m, {o.mass_kg:g} kg, {o.sex} in row {seen.row}: a subject has one body. "
                    "Correct the cells, or give this row another subject name."))
            elif dh or dm:
                t = replace(t, subject=replace(s, stature_m=o.stature_m, mass_kg=o.mass_kg), notes=t.notes + (
                    f"{manifest} row {t.row}: subject {t.subject_name}'s {s.stature_m:g} m, {s.mass_kg:g} kg read as row "
                    f"{seen.row}'s {o.stature_m:g} m, {o.mass_kg:g} kg (a subject has one body)",))
        elif t.problem is None and s is not None:
            first[t.subject_name] = t
        out.append(t)
    return out


def _number(text: Any, column: str, where: str) -> float:
    try:
        return float(_cell(text))
    except ValueError:
        raise BatchError(f"{where}: {column}={_cell(text)!r} is not a number. Write it in SI units "
                         "(stature in m, mass in kg).") from None


def _settings_key(t: Trial) -> tuple:
    """What makes two rows the same job: the capture, the subject and its body, and every setting that
    changes the result (rows that differ only in their ``trial`` name are the same job)."""
    body = (t.subject.stature_m, t.subject.mass_kg, t.subject.sex) if t.subject else ()
    text = tuple(v.strip().lower() for v in (t.up_axis, t.forward_axis, t.units, t.seated, t.girdle))  # case-blind
    return (_resolved(t.capture), t.subject_name, body, _resolved(t.static), _resolved(t.grf), _resolved(t.inertia),
            tuple(_resolved(p) for p in t.hips_from), t.task.strip(), *text)


def _resolved(path: Path | None) -> str:
    """A path as a key: resolved, or absolute when it cannot be (a symlink loop is the trial's error to report)."""
    if path is None:
        return ""
    try:
        return str(path.resolve())
    except (OSError, RuntimeError):
        return os.path.abspath(path)


def _mark_duplicates(trials: list[Trial]) -> list[Trial]:
    """A row repeating an earlier row's job (``_settings_key``) is a duplicate of it (skipped, reported);
    rows of one capture and subject with other settings (another static trial, hips, inertia ...) are
    variants, each processed into its own folder."""
    first: dict[tuple, Trial] = {}
    out = []
    for t in trials:
        key = _settings_key(t)
        if t.problem is None and key in first:
            t = replace(t, duplicate_of=first[key].row)
        elif t.problem is None:
            first[key] = t
        out.append(t)
    return out


def _unique_names(trials: list[Trial]) -> list[Trial]:
    """Folder names: the capture's stem, prefixed by the subject where stems repeat, then by the
    capture's folder, then suffixed by the row; a duplicate shares the name of the row it repeats.

    A row that cannot run (``problem``) takes part like any other: the names depend on the manifest's rows only,
    not on which of them are valid, so correcting a bad row renames no trial and ``resume`` keeps the others. A
    trial renamed because of such a row says so in its notes (a walkthrough: a row with the mass in grams, of the
    capture STS1, renamed the good STS1 Subject4_STS1 while its siblings kept their names, without a word why).
    """
    live = [t for t in trials if t.duplicate_of is None]
    names = {t.row: t.name for t in live}
    for rename in (lambda t: f"{t.subject_name}_{t.name}", lambda t: f"{t.subject_name}_{t.capture.parent.name}_{t.name}",
                   lambda t: f"{t.subject_name}_{t.name}_row{t.row}"):
        counts = pd.Series(list(names.values())).value_counts()
        repeated = set(counts[counts > 1].index)
        if not repeated:
            break
        names = {t.row: (rename(t) if names[t.row] in repeated else names[t.row]) for t in live}
    by_row = {t.row: t for t in trials}
    out = []
    for t in trials:
        name = names[t.row] if t.duplicate_of is None else names[by_row[t.duplicate_of].row]
        said: tuple[str, ...] = ()
        if t.duplicate_of is None and name != t.name:
            bad = [o.row for o in live if o.problem is not None and o.name == t.name and o.row != t.row]
            if bad and t.problem is None:
                many = len(bad) > 1
                said += (f"row{'s' if many else ''} {', '.join(map(str, bad))} {'have' if many else 'has'} the same trial "
                         f"name {t.name!r} and cannot run; the names are given as if {'they' if many else 'it'} ran, so "
                         f"correcting {'them' if many else 'it'} renames no trial (--resume keeps this one)",)
            # said in the row's notes (a walkthrough: two rows named t1 became S4_t1_row2, S4_t1_row3 without a word)
            said += (f"trial name {t.name!r} is another row's too: this row's folder and name are {name!r}",)
        out.append(replace(t, name=name, notes=t.notes + said))
    return out


def fingerprint(trial: Trial, options: Mapping[str, Any]) -> dict[str, Any]:
    """What a finished trial depends on: input file hashes, subject and options (a gate table by its hash too)."""
    s = trial.subject
    gate = options.get("gate")
    return {
        "capture_sha256": file_sha256(trial.capture),
        "static_sha256": file_sha256(trial.static),
        "grf_sha256": file_sha256(trial.grf),
        **({"inertia_sha256": file_sha256(trial.inertia)} if trial.inertia else {}),  # only when given: as units
        **({"hips_from_sha256": [file_sha256(p) for p in trial.hips_from]} if trial.hips_from else {}),  # likewise
        "subject": None if s is None else [s.name, s.stature_m, s.mass_kg, s.sex, s.population],
        "task": trial.task,
        "up_axis": trial.up_axis,
        **({"forward_axis": trial.forward_axis} if trial.forward_axis else {}),  # only when given, as units
        "seated": trial.seated,
        **({"units": trial.units} if trial.units else {}),  # only when given: earlier results keep their fingerprint
        **({"girdle": trial.girdle} if trial.girdle not in ("", "auto") else {}),  # likewise
        "options": {k: options[k] for k in sorted(options)},
        **({"gate_sha256": file_sha256(gate)} if gate else {}),
        "code_sha256": code_sha256(),
    }


def _resume_problems(trial_dir: Path, inputs: Mapping[str, Any]) -> list[str]:
    """Why a trial's folder cannot be kept by ``--resume`` (empty when it can)."""
    if not results.is_finished(trial_dir):
        return ["not finished"]
    recorded = results.read_inputs(trial_dir)
    if recorded is None:
        return ["no record of its inputs"]
    inputs = json.loads(json.dumps(inputs))
    if recorded != inputs:
        other = {k for k in set(recorded) | set(inputs) if recorded.get(k) != inputs.get(k)}
        return ["made by other code (posture was upgraded or changed since)" if other == {"code_sha256"}
                else "its inputs changed"]
    return results.verify_outputs(trial_dir)


def is_finished(trial_dir: Path, inputs: Mapping[str, Any]) -> bool:
    """True when the trial's results are finished, were made from the same inputs and are intact."""
    return not _resume_problems(Path(trial_dir), inputs)


def _record(trial: Trial, trial_dir: Path, **values: Any) -> dict[str, Any]:
    return {"trial": trial.name, "row": trial.row, "subject": trial.subject_name, "capture": str(trial.capture),
            "notes": "; ".join(trial.notes), "folder": str(trial_dir), **values}


def _check_inputs(trial: Trial) -> None:
    """The row's files exist and are readable, before any work (``posture.process.existing_file``)."""
    from .process import existing_file

    existing_file(trial.capture, "capture")
    existing_file(trial.static, "static")
    existing_file(trial.grf, "grf")
    existing_file(trial.inertia, "inertia")
    for p in trial.hips_from:
        existing_file(p, "hips_from")


def run_trial(trial_fn: TrialFn, trial: Trial, trial_dir: Path, options: Mapping[str, Any]) -> dict[str, Any]:
    """Run one trial, never raise: a record with ``run`` (done or error), ``status``, its reasons and run time.

    The trial is written into a staging folder (``posture.results.staged_folder``) with the record of
    its inputs (``inputs.json``) and swapped in only when ``trial_fn`` returned: an error leaves a
    previous result of the trial as it was.
    """
    t0 = time.perf_counter()
    record = _record(trial, trial_dir, run="done", status="ok", status_reasons="", folder="")  # set once written
    try:
        if trial.problem:
            raise BatchError(trial.problem)
        _check_inputs(trial)
        results.refuse_another_trial(
            trial_dir, capture=trial.capture, label="", recorded_only=True,
            fix=f"Give row {trial.row}'s trial another name in the manifest, or remove that folder first.")
        inputs = fingerprint(trial, options)
        with results.staged_folder(trial_dir) as staged:
            summary = trial_fn(trial, staged, **options) or {}
            results.write_inputs(staged, inputs)
        record.update({k: summary.get(k) for k in _SUMMARY_KEYS if k in summary})
        record.update(status=summary.get("status", "ok"), status_reasons=reasons_text(summary.get("status_reasons", [])))
        record["folder"] = str(results.written_to(trial_dir, record["status"]))  # a failed one lands beside a usable one
    except PostureError as exc:
        record.update(run="error", status="failed", status_reasons=str(exc))
    except Exception as exc:  # a bug in one trial must not stop the batch; keep the evidence
        record.update(run="error", status="failed", status_reasons=f"internal error: {type(exc).__name__}: {exc}")
    record["runtime_s"] = round(time.perf_counter() - t0, 3)
    return record


def _kept_record(trial: Trial, trial_dir: Path) -> dict[str, Any]:
    summary = results.read_summary(trial_dir) or {}
    return _record(trial, trial_dir, run="kept", status=summary.get("status", "ok"),
                   status_reasons=reasons_text(summary.get("status_reasons", [])), runtime_s=0.0,
                   **{k: summary.get(k) for k in _SUMMARY_KEYS if k in summary})


def _duplicate_record(trial: Trial, trial_dir: Path) -> dict[str, Any]:
    why = (f"row {trial.row} repeats row {trial.duplicate_of} (same capture, subject and settings): skipped. "
           "Remove the duplicate row from the manifest.")
    # not "failed": the job is done in the row it repeats (whose folder it names); filtering the failed rows must
    # not give the good trial's name
    return _record(trial, trial_dir, run="duplicate", status="skipped", status_reasons=why, runtime_s=0.0)


def _summary_table(records: Iterable[Mapping[str, Any]]) -> pd.DataFrame:
    table = pd.DataFrame(list(records), columns=list(SUMMARY_COLUMNS))
    for col in ("row", "frames", "seated_frames"):  # counts stay integers beside failed (empty) rows
        table[col] = pd.to_numeric(table[col], errors="coerce").round().astype("Int64")
    return table.reset_index(drop=True)


def _earlier_rows(path: Path, names: set[str]) -> list[dict[str, Any]]:
    """Rows of an existing batch_summary.csv for trials this batch does not run (merged, not overwritten)."""
    try:
        old = pd.read_csv(path, dtype=str, keep_default_na=False)
    except (OSError, ValueError, pd.errors.ParserError):
        return []
    if "trial" not in old.columns:
        return []
    return [r for r in old.to_dict("records") if r["trial"] not in names]


@contextmanager
def _batch_lock(out_dir: Path) -> Iterator[None]:
    """Hold ``out_dir/.batch.lock`` for the batch (``fcntl.flock``: released by the system if the process dies).

    Raises BatchError naming the holder (pid, host, start) when another batch holds it.
    """
    import fcntl

    path = out_dir / LOCK_FILE
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _lock_holder(fd)
            raise BatchError(f"{out_dir}: another posture batch is writing here ({holder}). Wait for it to finish, "
                             "or give this batch another --out.") from None
        previous = _lock_holder(fd, default="")
        if previous:  # the lock is free but names a holder: that process died without releasing it
            print(f"posture batch: {out_dir}: took over the lock of a batch that stopped without releasing it "
                  f"({previous}).", file=sys.stderr)
        info = {"pid": os.getpid(), "host": socket.gethostname(),
                "started": datetime.now(timezone.utc).astimezone().isoformat(timespec="seconds")}
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(info) + "\n").encode(), 0)
        try:
            yield
        finally:
            os.ftruncate(fd, 0)
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


def _lock_holder(fd: int, default: str = "holder unknown") -> str:
    try:
        info = json.loads(os.pread(fd, 4096, 0).decode() or "null")
        return f"pid {info['pid']} on {info['host']}, started {info['started']}"
    except (ValueError, TypeError, KeyError, UnicodeDecodeError):
        return default


def _prepare_out(out_dir: str | Path) -> Path:
    out = results.check_out_folder(out_dir).resolve()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BatchError(f"--out {out}: cannot create the folder ({exc.strerror or type(exc).__name__}).") from None
    return out


def run_batch(
    trials: list[Trial] | str | os.PathLike | pd.DataFrame,
    out_dir: str | Path,
    trial_fn: TrialFn | None = None,
    *,
    workers: int = 1,
    resume: bool = False,
    scheduler: str | None = None,
    options: Mapping[str, Any] | None = None,
    progress: bool = True,
    parquet: bool = False,
) -> pd.DataFrame:
    """Run every trial; write ``out_dir/<trial>/`` and merge ``out_dir/batch_summary.csv``.

    Parameters
    ----------
    trials : from :func:`read_manifest`, or the manifest itself (a CSV's path or a DataFrame), read with it.
    out_dir : results folder (created; a file there is an error).
    trial_fn : ``trial_fn(trial, trial_dir, **options) -> summary dict``; a module-level
        function (it is pickled to the workers). Default: ``posture.process.process_manifest_trial``.
    workers : processes of the local pool (1 runs in this process).
    resume : keep trials already finished with the same inputs and intact outputs (``run`` = kept).
    scheduler : address of a Dask distributed scheduler; runs the trials there instead.
    options : keyword options passed to ``trial_fn`` and recorded in the fingerprint.
    progress : show a tqdm bar on stderr.
    parquet : also write the tidy Parquet tables of the batch's finished trials that are not failed to
        ``out_dir/parquet/`` (``posture.parquet.write_summary_parquet``; ``posture batch --parquet``).

    Returns
    -------
    DataFrame with columns ``SUMMARY_COLUMNS``, one row per manifest row in manifest order;
    batch_summary.csv holds these rows and, after them, the rows of earlier batches for trials
    this one did not run. It is rewritten after every trial, so an interrupted batch keeps it.
    With ``parquet``, ``table.attrs["parquet"]`` is ``{table name: path}`` of the Parquet files written.

    Raises
    ------
    BatchError : bad options, ``out_dir`` unusable, or another batch is writing there.

    Examples
    --------
    >>> from posture import read_manifest, run_batch
    >>> table = run_batch(read_manifest("cohort/manifest.csv"), "results", workers=2)  # doctest: +SKIP
    >>> table["status"].value_counts()["ok"]  # doctest: +SKIP
    8
    """
    if isinstance(trials, (str, os.PathLike, pd.DataFrame)):  # not the characters of a path
        trials = read_manifest(trials)
    trials = list(trials)
    other = next((t for t in trials if not isinstance(t, Trial)), None)
    if other is not None:
        raise TypeError(f"run_batch: trials holds a {type(other).__name__}; expected the Trials of read_manifest, or a "
                        "manifest (the path of a CSV, or a DataFrame).")
    if int(workers) < 1:
        raise BatchError(f"--workers {workers}: needs at least 1 worker. Pass --workers 1 or more.")
    options = dict(options or {})
    out_dir = _prepare_out(out_dir)
    with _batch_lock(out_dir):
        table = _run_locked(trials, out_dir, trial_fn, int(workers), resume, scheduler, options, progress)
        if parquet:  # under the lock: no other batch rewrites the folders while they are read
            from .parquet import write_summary_parquet

            table.attrs["parquet"] = write_summary_parquet(table, out_dir)
        return table


def _run_locked(trials: list[Trial], out_dir: Path, trial_fn: TrialFn | None, workers: int, resume: bool,
                scheduler: str | None, options: dict[str, Any], progress: bool) -> pd.DataFrame:
    from tqdm import tqdm

    if trial_fn is None:
        from .process import process_manifest_trial as trial_fn
    summary_path = out_dir / SUMMARY_FILE
    earlier = _earlier_rows(summary_path, {t.name for t in trials})
    records: dict[int, dict[str, Any]] = {}
    todo = []
    for t in trials:
        trial_dir = out_dir / t.name
        if t.duplicate_of is not None:
            records[t.row] = _duplicate_record(t, trial_dir)
        elif resume and t.problem is None:
            redo = _resume_problems(trial_dir, fingerprint(t, options)) if trial_dir.is_dir() else ["not finished"]
            if not redo:
                records[t.row] = _kept_record(t, trial_dir)
                continue
            if redo != ["not finished"]:
                t = replace(t, notes=t.notes + (f"redone: {'; '.join(redo)}",))
            todo.append(t)
        else:
            todo.append(t)
    rows = [t.row for t in trials]

    def table() -> pd.DataFrame:
        return _summary_table([records[r] for r in rows if r in records])

    def save() -> None:
        write_csv(summary_path, pd.concat([table(), _summary_table(earlier)], ignore_index=True)
                  if earlier else table())

    bar = tqdm(total=len(trials), initial=len(records), desc="posture batch", unit="trial",
               file=sys.stderr, disable=not progress, dynamic_ncols=True)

    def done(record: dict[str, Any]) -> None:
        records[record["row"]] = record
        save()
        bar.set_postfix_str(f"{record['trial']}: {record['status']}", refresh=False)
        bar.update(1)

    try:
        save()
        if scheduler:
            _run_dask(scheduler, trial_fn, todo, out_dir, options, done)
        elif workers == 1 or len(todo) <= 1:
            from threadpoolctl import threadpool_limits

            _warm_up(trial_fn)
            with threadpool_limits(1):  # the trials' matrices are small: threads cost more than they give (6 %)
                for t in todo:
                    done(run_trial(trial_fn, t, out_dir / t.name, options))
        else:
            _run_pool(workers, trial_fn, todo, out_dir, options, done)
    finally:
        import gc

        gc.unfreeze()  # what a warm-up froze goes back to the collector (a script may run more after the batch)
        bar.close()
        save()
    return table()


def _lost_record(t: Trial, out_dir: Path, exc: BaseException) -> dict[str, Any]:
    """A trial whose worker died (killed, out of memory) before it could report."""
    return _record(t, out_dir / t.name, run="error", status="failed", runtime_s=None, folder="",
                   status_reasons=f"worker lost: {type(exc).__name__}: {exc}")


def _one_thread_per_worker() -> None:
    """Each worker process does one trial at a time on one core: multi-threaded BLAS in every
    worker oversubscribes the cores (measured: each trial 35 % slower with 2 workers on 2 cores).

    Ctrl-C reaches the whole process group; the workers ignore it and the parent stops them
    (``_stop_children``): a KeyboardInterrupt raised in a worker came back through the pool's
    thread as a traceback and left the batch waiting for a child that would never report."""
    import signal

    from threadpoolctl import threadpool_limits

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threadpool_limits(1)


def _stop_children(pool: ProcessPoolExecutor) -> None:
    """Terminate the pool's worker processes (an interrupted batch: their trials are lost, and
    ``--resume`` redoes them) and let the pool go without waiting."""
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        if proc.is_alive():
            proc.terminate()
    pool.shutdown(wait=False, cancel_futures=True)


def _warm_up(trial_fn: TrialFn) -> None:
    """Import what ``trial_fn`` needs before the trials (and before the workers are forked: they start
    warm and share the pages).

    A trial function's module may define ``warm_up()`` (``posture.process.warm_up`` imports the analysis
    and freezes it out of the garbage collector's reach; ``run_batch`` unfreezes on return).
    """
    import importlib

    hook = getattr(importlib.import_module(trial_fn.__module__), "warm_up", None)
    if callable(hook):
        hook()


def _run_pool(workers: int, trial_fn: TrialFn, todo: list[Trial], out_dir: Path,
              options: Mapping[str, Any], done: Callable[[dict[str, Any]], None]) -> None:
    """``workers`` trials at a time: this process runs trials itself beside ``workers - 1`` forked ones.

    The children are forked once, after ``_warm_up`` (no import in them, the imported pages shared),
    and kept busy from one queue, longest trial first: each finished child trial starts the next
    pending one from the pool's thread while this process works through the same queue. One
    process fewer than one per worker plus an idle parent (memory), and no serial start-up in the
    children. A child that dies fails its trial only; this process then runs the rest.
    """
    import queue
    import threading

    from threadpoolctl import threadpool_limits

    _warm_up(trial_fn)
    # longest first, so that the last trial to finish is a short one: the size of the capture and of the
    # static trial as the proxy (personalising from the static trial is half a trial's time)
    pending = sorted(todo, key=lambda t: -sum(p.stat().st_size for p in (t.capture, t.static) if p and p.is_file()))
    lock = threading.Lock()
    finished: queue.Queue = queue.Queue()
    in_flight = [0]
    broken = [False]
    stopping = [False]
    submitted: list[Trial] = []  # trials given to a child
    reported: set[int] = set()  # rows whose record reached ``done``

    def next_trial() -> Trial | None:
        with lock:
            return pending.pop(0) if pending else None

    def feed_child() -> None:
        t = None if broken[0] or stopping[0] else next_trial()
        if t is None:
            return
        with lock:
            in_flight[0] += 1  # counted before it is submitted: the wait below never misses it
        try:
            fut = pool.submit(run_trial, trial_fn, t, out_dir / t.name, options)
        except RuntimeError:  # the pool broke (a child died) or is shutting down: this process takes the trial
            broken[0] = True
            with lock:
                pending.insert(0, t)
                in_flight[0] -= 1
            return
        with lock:
            submitted.append(t)
        fut.add_done_callback(lambda f, t=t: child_done(f, t))

    def child_done(fut, t: Trial) -> None:
        try:
            finished.put(fut.result())
        except CancelledError:  # an interrupted batch cancelled it before it started
            pass
        except BaseException as exc:  # BrokenProcessPool, a child that died: report the trial, keep the others'
            if stopping[0]:  # its child was stopped by the interrupt: not a failure, --resume redoes it
                return
            broken[0] = True
            finished.put(_lost_record(t, out_dir, exc))
        feed_child()  # before this one leaves the count
        with lock:
            in_flight[0] -= 1

    def report(record: dict[str, Any]) -> None:
        reported.add(record["row"])
        done(record)

    def drain(block: bool = False) -> None:
        while True:
            try:
                report(finished.get(block=block, timeout=0.5 if block else None))
            except queue.Empty:
                return
            block = False

    def finished_on_disk() -> None:
        """After an interrupt: a child's trial whose results are in place but whose record had not come back
        (the child was stopped between writing its folder and reporting) is recorded from its folder."""
        for t in submitted:
            trial_dir = out_dir / t.name
            if t.row not in reported and trial_dir.is_dir() and is_finished(trial_dir, fingerprint(t, options)):
                report({**_kept_record(t, trial_dir), "run": "done"})

    pool = ProcessPoolExecutor(max_workers=workers - 1, initializer=_one_thread_per_worker)
    try:
        for _ in range(workers - 1):
            feed_child()
        with threadpool_limits(1):
            while True:
                t = next_trial()
                if t is not None:
                    report(run_trial(trial_fn, t, out_dir / t.name, options))
                    drain()
                    continue
                with lock:
                    busy = in_flight[0] > 0
                if not busy and finished.empty():
                    break
                drain(block=True)
    except BaseException:  # Ctrl-C: do not wait for queued trials; --resume picks them up
        stopping[0] = True
        _stop_children(pool)
        drain()  # the trials the children finished before the interrupt stay in the summary ...
        finished_on_disk()  # ... and those whose report the interrupt cut off
        raise
    pool.shutdown(wait=True)


def _run_dask(address: str, trial_fn: TrialFn, todo: list[Trial], out_dir: Path,
              options: Mapping[str, Any], done: Callable[[dict[str, Any]], None]) -> None:
    try:
        from distributed import Client, as_completed as dask_completed
    except ImportError:
        raise BatchError("--scheduler needs dask.distributed. Install it with: pip install 'posture[cluster]'.") from None
    try:
        _probe(address)
        client = Client(address, timeout="10s", set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise BatchError(f"--scheduler {address}: cannot connect ({type(exc).__name__}: {exc}). "
                         "Check the address (tcp://host:8786) and that the scheduler is running.") from None
    try:
        futures = {client.submit(run_trial, trial_fn, t, out_dir / t.name, options, pure=False): t
                   for t in todo}
        for fut in dask_completed(list(futures), loop=client.loop):
            try:
                done(fut.result())
            except Exception as exc:
                done(_lost_record(futures[fut], out_dir, exc))
    finally:
        client.close()


def _probe(address: str) -> None:
    """Fail fast (connection refused) instead of waiting for Dask's connect timeout."""
    import socket
    from urllib.parse import urlsplit

    if address.startswith("tcp://"):
        parts = urlsplit(address)
        with socket.create_connection((parts.hostname, parts.port or 8786), timeout=5):
            pass

"""The per-trial results folder (docs/results.md), and the one code that knows it.

``TrialResult`` is everything known of one trial: its tables, its posture ``q``, its markers and
its summary. ``write_results`` writes one as a folder, each file atomically and ``summary.json``
last, so that its presence means the trial finished; ``read_results`` reads a folder back and
never raises for a missing or damaged file, it records which ones instead. Nothing else in the
project names a result file: ``posture process``, ``posture batch`` and ``posture predict --out``
write through ``write_results``; the knowledge base, the viewer, the demo and the benchmarks read
through ``read_results`` (or ``read_summary`` when the summary is all they need).

A results folder holds the trial files of ``FILES``; with a static trial also
``personalisation.json`` (``PERSONALISATION``: the skeleton ``q`` belongs to), beside it the
batch's ``inputs.json`` (``INPUTS``) and, when ``posture gap kinematics --report <folder>/gap``
was run, the gap report (``GAP_FOLDER``). A batch keeps each subject's personalisation in
``<out>/subjects/`` (``SUBJECTS_FOLDER``).

Nothing finished is lost: a folder is rewritten by writing the new one beside it (``staged_folder``:
a hidden sibling ``.<name>.staging-<pid>-<n>``) and swapping it in only when complete; the old
folder's other content (a gap report) moves into the new one. A ``failed`` result never replaces a
finished ``ok`` or ``poor`` one: it is written beside it, as ``<name>.failed`` (``written_to``
says where a result went). summary.json records the sha256 of
every file written (``files_sha256``), so ``verify_outputs`` finds a deleted or damaged output.
"""
from __future__ import annotations

import ctypes
import errno
import itertools
import json
import os
import shutil
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterable, Iterator, Mapping

import numpy as np
import pandas as pd

from skeletons.errors import PostureError
from skeletons.types import Subject

from .atomic import atomic_path, check_out_folder, write_csv, write_json
from .hashing import file_sha256

if TYPE_CHECKING:  # imported where used: reading a summary needs neither Pinocchio nor the capture readers
    from skeletons.skeleton import Skeleton

__all__ = ["SCHEMA", "FILES", "SUMMARY", "SEAT", "RESIDUALS", "PERSONALISATION", "INPUTS", "GAP_FOLDER", "DIAGNOSIS", "SUBJECTS_FOLDER",
           "MarkerTrack", "TrialResult", "write_results", "read_results", "read_summary", "is_finished",
           "mark_unfinished", "write_inputs", "read_inputs", "is_results_folder", "find_results", "subject_block",
           "staged_folder", "verify_outputs", "check_out_folder", "written_to", "FAILED_SUFFIX"]

#: version of summary.json; bumped when an existing key is renamed (docs/results.md); 2: the
#: torque keys follow the coordinates' OpenSim names (``torque_knee_angle_l_nm``)
SCHEMA = 2
#: the summary, written last: its presence means the trial finished
SUMMARY = "summary.json"
#: a batch's outcome per manifest row, beside its trials' folders (``posture.batch``)
BATCH_SUMMARY = "batch_summary.csv"
#: where the body rested (``posture.seat.SeatGeometry.to_dict``); the viewer and kb read it
SEAT = "seat.json"
RESIDUALS = "residuals.csv"
#: trial files in the order they are written, each -> (``TrialResult`` field, what it gives a reader)
FILES: Mapping[str, tuple[str, str]] = {
    "angles.csv": ("angles", "joint angles over time (the 20 angles)"),
    "torques.csv": ("torques", "joint torques"),
    "contacts.csv": ("contacts", "contact force arrows"),
    RESIDUALS: ("residuals", "marker residuals"),
    "coordinates.mot": ("coordinates", "joint coordinates (OpenSim)"),
    "q.npy": ("q", "fitted posture for the manikin"),
    "markers.npz": ("markers", "measured markers"),
    "comfort.csv": ("comfort", "seated comfort verdicts"),
    SEAT: ("seat", "seat pan, backrest or floor under the body"),
    SUMMARY: ("summary", "subject, rates and summary (the trial finished)"),
}
#: the personalised skeleton of a trial with a static trial (``posture.scale.save_personalisation``)
PERSONALISATION = "personalisation.json"
#: what a batch trial depended on (``posture batch --resume`` compares it)
INPUTS = "inputs.json"
#: where ``posture gap kinematics --report`` puts a trial's gap report, and its diagnosis file
GAP_FOLDER = "gap"
DIAGNOSIS = "diagnosis.json"
#: folder of a batch's results where each subject's personalisation is kept (not a trial folder)
SUBJECTS_FOLDER = "subjects"


@dataclass(frozen=True, eq=False)
class MarkerTrack:
    """Markers of a trial: ``labels`` (M,), ``positions_m`` (T, M, 3) lab frame, ``rate_hz``."""

    labels: tuple[str, ...]
    positions_m: np.ndarray
    rate_hz: float


@dataclass(frozen=True, eq=False)  # eq=False: DataFrames and arrays have no single-bool ==
class TrialResult:
    """One trial's results: what ``write_results`` writes and ``read_results`` reads back.

    Attributes
    ----------
    summary : the summary.json content (keys of docs/results.md), without ``files``
    angles : ``time_s``, ``seated``, the 20 ``<angle>_deg`` columns, one row per frame
    torques : ``time_s``, ``torque_<coordinate>_nm`` per degree of freedom, ``torque_l5s1_nm``
    contacts : ``time_s``, ``<contact>_f{x,y,z}_n``, ``<contact>_p{x,y,z}_m``, ``residual_n``
    residuals : ``time_s``, ``rms_m``, ``max_m``, ``<marker>_m`` (None without a measurement)
    coordinates : ``time`` and the joint coordinates as OpenSim names them (deg, m)
    comfort : one row per angle (``posture.comfort.COMFORT_COLUMNS``)
    seat : the seat.json document (``posture.seat.SeatGeometry.to_dict``): pan, backrest, floor, wheel
    q : (T, nq) Pinocchio configuration
    markers : the measured markers (the model's for a predicted posture)
    skeleton : the skeleton ``q`` belongs to; written as personalisation.json when it was
        personalised (``Skeleton.personalised``: a static trial's), rebuilt from it on reading
    gap : the gap diagnosis of the trial (``<folder>/gap/diagnosis.json``), read only
    folder : where it was read from; ``missing``, ``unreadable`` (file -> why): what it lacks

    Any field may be None: a predicted posture has no residuals, a half-written folder lacks
    what was not written yet. ``vibration`` (the vibration indices) is ``summary["vibration"]``.
    """

    summary: dict[str, Any] | None = None
    angles: pd.DataFrame | None = None
    torques: pd.DataFrame | None = None
    contacts: pd.DataFrame | None = None
    residuals: pd.DataFrame | None = None
    coordinates: pd.DataFrame | None = None
    comfort: pd.DataFrame | None = None
    seat: dict[str, Any] | None = None
    q: np.ndarray | None = None
    markers: MarkerTrack | None = None
    skeleton: Skeleton | None = field(default=None, repr=False)
    gap: dict[str, Any] | None = None
    folder: Path | None = None
    missing: tuple[str, ...] = ()
    unreadable: Mapping[str, str] = field(default_factory=dict)

    @property
    def name(self) -> str:
        """The trial's name: summary.json ``trial``, else the folder's name."""
        return str((self.summary or {}).get("trial") or (self.folder.name if self.folder else "trial"))

    @property
    def finished(self) -> bool:
        """summary.json is written last: its presence means the trial finished."""
        return self.summary is not None

    @property
    def vibration(self) -> dict[str, Any] | None:
        """The trial's vibration indices (summary.json ``vibration``)."""
        return (self.summary or {}).get("vibration")

    @property
    def subject(self) -> Subject | None:
        """The subject named by summary.json, None when it names none or an impossible one."""
        s = (self.summary or {}).get("subject")
        try:
            return Subject(float(s["stature_m"]), float(s["mass_kg"]), s["sex"], name=str(s.get("name", "subject")),
                           population=s.get("population", "deleva"))
        except (KeyError, TypeError, ValueError, PostureError):
            return None

    @property
    def rate_hz(self) -> float | None:
        """Capture rate, from summary.json, markers.npz or the time column of a table."""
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
        """Frames there are data for (the longest per-frame table, q or markers present)."""
        lengths = [len(t) for t in (self.angles, self.residuals, self.contacts, self.torques) if t is not None]
        if self.q is not None:
            lengths.append(self.q.shape[0])
        if self.markers is not None:
            lengths.append(self.markers.positions_m.shape[0])
        return max(lengths, default=0)

    @property
    def files(self) -> tuple[str, ...]:
        """The trial files this result has (summary.json last), as ``write_results`` writes them: personalisation.json
        first when the skeleton was personalised (a walkthrough found it written but not listed)."""
        own = (PERSONALISATION,) if self.skeleton is not None and self.skeleton.personalised else ()
        return own + tuple(name for name, (attr, _) in FILES.items() if attr == "summary" or getattr(self, attr) is not None)

    def problems(self) -> list[str]:
        """One line per missing or unreadable trial file, saying what a reader cannot show."""
        what = {name: w for name, (_, w) in FILES.items()} | {PERSONALISATION: "personalised skeleton"}
        lines = [f"{f} is missing: no {what[f]}." for f in self.missing]
        lines += [f"{f} is unreadable ({why}): no {what.get(f, f)}." for f, why in self.unreadable.items()]
        return lines

    def with_summary(self, **changes: Any) -> TrialResult:
        """A copy whose summary has these keys set (an existing key keeps its place)."""
        return replace(self, summary={**(self.summary or {}), **changes})

    def to_dict(self) -> dict[str, Any]:
        """The summary.json document: the summary with ``files`` (``runtime_s``, if any, stays last)."""
        summary = dict(self.summary or {})
        summary.pop("files_sha256", None)  # written by write_results for the files it wrote
        runtime = {"runtime_s": summary.pop("runtime_s")} if "runtime_s" in summary else {}
        return {**summary, "files": list(self.files), **runtime}


def subject_block(subject: Subject) -> dict[str, Any]:
    """The summary.json ``subject`` block."""
    return {"name": subject.name, "stature_m": subject.stature_m, "mass_kg": subject.mass_kg,
            "sex": subject.sex, "population": subject.population}


# -- writing ------------------------------------------------------------------------------------------

def _save_npy(path: Path, array: np.ndarray) -> None:
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        np.save(f, array)


def _save_markers(path: Path, markers: MarkerTrack) -> None:
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        np.savez_compressed(f, labels=np.array(markers.labels), positions_m=markers.positions_m,
                            rate_hz=np.float64(markers.rate_hz))


def _mot():
    from .io import mot

    return mot


_WRITERS: dict[str, Callable[[Path, Any], Any]] = {
    ".csv": write_csv,
    ".json": write_json,
    ".mot": lambda path, table: _mot().write_mot(path, table, in_degrees=True),
    ".npy": _save_npy,
    ".npz": _save_markers,
}


def write_results(result: TrialResult, out_dir: str | os.PathLike) -> dict[str, Any]:
    """Write ``result`` as the results folder ``out_dir``; return the summary written.

    The files are written into a fresh sibling folder (``staged_folder``) that replaces ``out_dir``
    only once every file is complete, summary.json last: until then a previous result stays whole,
    and a crash leaves it as it was. summary.json (``result.to_dict()`` with ``files_sha256``, the
    hash of every other file written) marks the trial finished. The skeleton is saved as
    personalisation.json when it was personalised (``Skeleton.personalised``).

    A rerun of the same capture (or prediction) replaces its folder; a folder holding another
    capture's results, a batch's folder or files of the results' names that posture did not write is
    refused, as ``posture process --out`` refuses it (``refuse_another_trial``): to replace them on
    purpose, remove that folder first. A failed result that lands beside a finished one
    (``written_to``) replaces nothing there, and is written.

    Raises
    ------
    PostureError : ``out_dir`` is a file, or holds what this result would replace (above).

    Examples
    --------
    >>> import tempfile
    >>> import pandas as pd
    >>> from posture import TrialResult, read_results, write_results
    >>> folder = tempfile.mkdtemp()
    >>> written = write_results(TrialResult(summary={"schema": 1, "trial": "t1"},
    ...                                     angles=pd.DataFrame({"time_s": [0.0], "knee_l_deg": [95.0]})), folder)
    >>> written["files"], sorted(written["files_sha256"])
    (['angles.csv', 'summary.json'], ['angles.csv'])
    >>> back = read_results(folder, fields=("summary", "angles"))
    >>> back.finished, back.angles["knee_l_deg"].tolist(), back.missing
    (True, [95.0], ())
    """
    from .scale import save_personalisation

    _refuse_to_replace(result, out_dir)
    with staged_folder(out_dir) as out:
        written = []
        if result.skeleton is not None and result.skeleton.personalised:
            save_personalisation(out / PERSONALISATION, result.skeleton)
            written.append(PERSONALISATION)
        for name, (attr, _) in FILES.items():
            value = getattr(result, attr)
            if attr != "summary" and value is not None:
                _WRITERS[Path(name).suffix](out / name, value)
                written.append(name)
        summary = result.to_dict()
        tail = {k: summary.pop(k) for k in ("files", "runtime_s") if k in summary}
        summary = {**summary, "files_sha256": {name: file_sha256(out / name) for name in written}, **tail}
        write_json(out / SUMMARY, summary)
    return summary


#: how the library's refusals end (``posture process`` says "--out"; a script names the argument)
_API_FIX = "Give another out_dir, or remove that folder first."


def _refuse_to_replace(result: TrialResult, out_dir: str | os.PathLike) -> None:
    """``refuse_another_trial`` for the result's own capture (its summary's ``capture`` block), or, without one, for a
    prediction of its subject and trial (a walkthrough: a script's loop over subjects who each had an ``STS1.trc``
    wrote each over the last, without a word, where ``posture process`` refuses)."""
    summary = result.summary or {}
    if written_to(out_dir, summary.get("status")) != Path(out_dir):  # kept: the failed result goes beside it
        return
    capture = summary.get("capture") if isinstance(summary.get("capture"), dict) else {}
    if capture.get("file"):
        refuse_another_trial(out_dir, capture=capture["file"], capture_sha256=capture.get("sha256"),
                             label="out_dir ", fix=_API_FIX)
    else:
        refuse_another_trial(out_dir, capture=None, subject=result.subject, trial=summary.get("trial"),
                             label="out_dir ", fix=_API_FIX)


# -- folders replaced whole -----------------------------------------------------------------------------

#: entries of a results folder the results module writes; anything else is carried over on a rewrite
_OWNED = frozenset(FILES) | {PERSONALISATION, INPUTS}
_STAGING = ".staging-"
_counter = itertools.count()
#: suffix of the folder a failed result goes to when the target holds a usable (ok or poor) one
FAILED_SUFFIX = ".failed"


def _status(folder: Path) -> str | None:
    """The status of a finished folder (a summary without one is ``ok``, as the readers treat old
    results); None when it holds no readable summary."""
    try:
        summary = _read_json(folder / SUMMARY)
    except (OSError, ValueError):
        return None
    return str(summary.get("status", "ok")) if isinstance(summary, dict) else None


def written_to(target: str | os.PathLike, status: str | None) -> Path:
    """Where a result of ``status`` written for ``target`` lands: ``<target>.failed`` when it is
    failed and ``target`` holds a finished ok or poor result (kept), else ``target``."""
    target = Path(target)
    if status == "failed" and _status(target) in ("ok", "poor"):
        return target.with_name(target.name + FAILED_SUFFIX)
    return target


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _remove_stale_staging(target: Path) -> None:
    """Staging folders of ``target`` left by a process that died (SIGKILL, power loss)."""
    for p in target.parent.glob(f".{target.name}{_STAGING}*"):
        try:
            pid = int(p.name[len(f".{target.name}{_STAGING}"):].split("-")[0])
        except ValueError:
            continue
        if not _pid_alive(pid):
            shutil.rmtree(p, ignore_errors=True)


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux ``renameat2(RENAME_EXCHANGE)``); False where unsupported."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    if renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.EPERM, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(a))


def _swap_in(staged: Path, target: Path) -> None:
    """Put the complete ``staged`` folder at ``target``; the old folder's foreign entries move into it."""
    if not target.exists():
        os.rename(staged, target)
        return
    if not _exchange(staged, target):  # two renames: the old folder is away only between them
        old = target.parent / f".{target.name}{_STAGING}{os.getpid()}-old-{next(_counter)}"
        os.rename(target, old)
        os.rename(staged, target)
        staged = old
    for entry in staged.iterdir():  # staged now holds the old folder
        if entry.name not in _OWNED and not (target / entry.name).exists():
            os.rename(entry, target / entry.name)
    shutil.rmtree(staged, ignore_errors=True)


@contextmanager
def staged_folder(target: str | os.PathLike) -> Iterator[Path]:
    """Yield a fresh hidden sibling folder of ``target``; it replaces ``target`` when the block succeeds.

    On an exception the staging folder is removed and ``target`` is untouched; a staged ``failed``
    result lands beside a usable one (``written_to``), never over it, and any other result written to
    ``target`` removes the ``<target>.failed`` it supersedes. Staging folders of
    dead processes are removed first. ``find_results`` never lists staging folders.
    """
    target = check_out_folder(target).absolute()
    target.parent.mkdir(parents=True, exist_ok=True)
    _remove_stale_staging(target)
    staged = target.parent / f".{target.name}{_STAGING}{os.getpid()}-{next(_counter)}"
    staged.mkdir()
    try:
        yield staged
        destination = written_to(target, _status(staged))
        _swap_in(staged, destination)
        stale = target.with_name(target.name + FAILED_SUFFIX)
        if destination == target and stale.is_dir():  # a failed attempt that this result supersedes
            shutil.rmtree(stale, ignore_errors=True)
    except BaseException:
        shutil.rmtree(staged, ignore_errors=True)
        raise


def verify_outputs(folder: str | os.PathLike) -> list[str]:
    """One line per output of a finished folder that is missing or no longer matches its recorded hash.

    The hashes are summary.json's ``files_sha256``; a summary without them (older results) is
    checked for presence of its ``files`` only. An unfinished folder gives one line.
    """
    folder = Path(folder)
    summary = read_summary(folder)
    if summary is None:
        return [f"{folder}: no readable {SUMMARY} (the trial did not finish)."]
    hashes = summary.get("files_sha256")
    if not isinstance(hashes, dict):
        return [f"{folder / name}: missing." for name in summary.get("files", []) if not (folder / name).is_file()]
    out = []
    for name, digest in hashes.items():
        actual = file_sha256(folder / name)
        if actual is None:
            out.append(f"{folder / name}: missing.")
        elif actual != digest:
            out.append(f"{folder / name}: changed since it was written (sha256 differs).")
    return out


def mark_unfinished(folder: str | os.PathLike) -> None:
    """Remove the folder's summary.json, so that its trial no longer counts as finished.

    ``write_results`` does not need it (it replaces a folder whole); it is for a caller that knows
    a finished folder is wrong."""
    (Path(folder) / SUMMARY).unlink(missing_ok=True)


def write_inputs(folder: str | os.PathLike, inputs: Mapping[str, Any]) -> Path:
    """Record what a batch trial depends on (inputs.json), for ``posture batch --resume``."""
    return write_json(Path(folder) / INPUTS, inputs)


# -- reading ------------------------------------------------------------------------------------------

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


_READERS: dict[str, Callable[[Path], Any]] = {
    ".json": _read_json, ".csv": _read_csv, ".mot": lambda path: _mot().read_mot(path), ".npy": _read_q,
    ".npz": _read_markers,
}
#: every field ``read_results`` can read
FIELDS = tuple(attr for attr, _ in FILES.values()) + ("skeleton", "gap")


def _why(exc: Exception) -> str:
    return f"{type(exc).__name__}: {exc}".splitlines()[0][:120]


def read_results(folder: str | os.PathLike, *, fields: Iterable[str] | None = None) -> TrialResult:
    """Read a results folder; never raises for a missing or damaged file in it, records it instead.

    Parameters
    ----------
    folder : a trial's results folder.
    fields : the ``TrialResult`` fields to read (default all of ``FIELDS``); the knowledge base
        reads ``("summary", "comfort")``, not the markers. ``skeleton`` is rebuilt from
        personalisation.json when there is one, else from the summary's subject.

    Raises
    ------
    PostureError : ``folder`` does not exist, is a file, or is a batch's folder (a folder of trial
        folders: read each of ``find_results(folder)``). A folder that exists is read whatever it lacks.

    Examples
    --------
    >>> from posture import read_results
    >>> trial = read_results("results/STS1")  # doctest: +SKIP
    >>> trial.summary["angles_seated_median_deg"]["knee_l"], trial.q.shape  # doctest: +SKIP
    (83.5, (1399, 42))
    >>> from posture.results import find_results
    >>> trials = [read_results(f) for f in find_results("batch_out")]  # a batch's folder: one per trial  # doctest: +SKIP
    """
    folder = Path(folder)
    wanted = set(FIELDS if fields is None else fields)
    unknown = wanted - set(FIELDS)
    if unknown:
        raise ValueError(f"read_results: unknown field(s) {', '.join(sorted(unknown))}; use {', '.join(FIELDS)}.")
    _check_trial_folder(folder)
    values: dict[str, Any] = {}
    missing, unreadable = [], {}
    for name, (attr, _) in FILES.items():
        if attr not in wanted:
            continue
        path = folder / name
        if not path.is_file():
            missing.append(name)
            continue
        try:
            values[attr] = _READERS[path.suffix](path)
        except Exception as exc:  # a half-written file of any kind: say so, keep going
            unreadable[name] = _why(exc)
    if "gap" in wanted and (folder / GAP_FOLDER / DIAGNOSIS).is_file():
        try:
            values["gap"] = _read_json(folder / GAP_FOLDER / DIAGNOSIS)
        except (OSError, ValueError) as exc:
            unreadable[f"{GAP_FOLDER}/{DIAGNOSIS}"] = _why(exc)
    if "skeleton" in wanted:
        values["skeleton"] = _fitted_skeleton(folder, values.get("summary"), unreadable)
    written = (values.get("summary") or {}).get("files")
    if isinstance(written, list):  # a file this result never had (a prediction has no residuals) is not missing
        missing = [name for name in missing if name in written]
    return TrialResult(**values, folder=folder, missing=tuple(missing), unreadable=unreadable)


def _check_trial_folder(folder: Path) -> None:
    """A one-line PostureError when ``folder`` is no trial's folder at all: missing, a file, or a batch's folder
    (a walkthrough: each gave an empty result with ten 'x.csv is missing' lines, which a typo'd path does not deserve)."""
    if not folder.exists():
        raise PostureError(f"{folder}: no such results folder. Check the path (posture process --out, or the "
                           f"out_dir given to process_trial or write_results).")
    if not folder.is_dir():
        hint = f"give its folder, {folder.parent}" if folder.name in FILES or folder.name == PERSONALISATION else \
            "give the folder a trial's results were written to"
        raise PostureError(f"{folder}: is a file, not a results folder; {hint}.")
    if is_results_folder(folder):
        return
    trials = find_results(folder)
    if trials or (folder / BATCH_SUMMARY).is_file():
        shown = ", ".join(p.name for p in trials[:3]) + (f" and {len(trials) - 3} more" if len(trials) > 3 else "")
        raise PostureError(f"{folder}: is a batch's folder ({f'trial folders {shown}' if trials else BATCH_SUMMARY}), "
                           "not one trial's. Read each trial's: [read_results(f) for f in "
                           f"posture.results.find_results({str(folder)!r})].")


def _fitted_skeleton(folder: Path, summary: dict[str, Any] | None, unreadable: dict[str, str]) -> Skeleton | None:
    """The skeleton ``q`` was fitted with: personalisation.json, else the summary's subject's; with the
    summary's calibrated segment masses when the trial had them (``posture.inertia``)."""
    from .scale import load_personalisation, skeleton_for

    skeleton = None
    path = folder / PERSONALISATION
    if path.is_file():
        try:
            skeleton = load_personalisation(path)
        except PostureError as exc:
            unreadable[PERSONALISATION] = str(exc)
    subject = TrialResult(summary).subject
    if skeleton is None and subject is not None:
        try:
            skeleton = skeleton_for(subject)
        except PostureError:  # a subject outside the anthropometric tables: no skeleton to draw
            return None
    segments = ((summary or {}).get("inertia") or {}).get("segments")
    if skeleton is not None and segments:
        from .inertia import apply_inertia

        try:
            skeleton = apply_inertia(skeleton, segments, where=f"{folder / SUMMARY} inertia")
        except PostureError as exc:
            unreadable[SUMMARY] = str(exc)
    return skeleton


def read_summary(folder: str | os.PathLike) -> dict[str, Any] | None:
    """The folder's summary.json, None when there is none or it is unreadable."""
    try:
        return _read_json(Path(folder) / SUMMARY)
    except (OSError, ValueError):
        return None


def read_inputs(folder: str | os.PathLike) -> dict[str, Any] | None:
    """The inputs.json a batch recorded, None when there is none or it is unreadable."""
    try:
        return _read_json(Path(folder) / INPUTS)
    except (OSError, ValueError):
        return None


def is_finished(folder: str | os.PathLike) -> bool:
    """True when the folder holds a summary.json (written last)."""
    return (Path(folder) / SUMMARY).is_file()


def is_results_folder(path: str | os.PathLike) -> bool:
    """True when ``path`` is a folder holding at least one trial file (a hidden staging folder is not)."""
    path = Path(path)
    return path.is_dir() and _STAGING not in path.name and any((path / f).is_file() for f in FILES)


def refuse_another_trial(out_dir: str | os.PathLike, *, capture: str | os.PathLike | None,
                         label: str = "--out ", fix: str = "Give another --out, or remove that folder first.",
                         recorded_only: bool = False, subject: Subject | None = None,
                         trial: str | None = None, capture_sha256: str | None = None) -> None:
    """A one-line PostureError when writing one trial's results into ``out_dir`` would replace
    something else (walkthroughs lost a processed trial, a user's own angles.csv and another body's
    prediction to '--out' without a word):

    - ``out_dir`` is a batch's folder (it holds batch_summary.csv or trial folders);
    - it is not a results folder (no summary.json, no q.npy) and holds files of the results' names: the
      user's own (``angles.csv``), which the swap would replace;
    - its summary.json is of another capture: another file, unless the bytes are the same
      (``capture.sha256``: a capture moved or copied is the same recording);
    - a prediction (``capture`` None) over a processed trial, or a capture over a prediction;
    - a prediction over the prediction of another body or package (``subject``, ``trial``).

    A rerun of the same capture or prediction, an empty folder and one of other files only are not refused. ``label`` leads the
    message (a batch row names its manifest row), ``fix`` ends it. ``recorded_only`` (``posture
    batch``, whose trial function may be anyone's, and whose trial folder with its summary lost is a
    damaged result that ``--resume`` redoes) refuses only a summary that records another capture file.
    ``capture_sha256``: the capture's hash when it is known (a result's summary records it; the file need not exist)."""
    folder = Path(out_dir)
    if not folder.is_dir():
        return
    inside = find_results(folder)
    if (folder / BATCH_SUMMARY).is_file() or (inside and inside != [folder]):
        raise PostureError(f"{label}{folder}: is a batch's folder (it holds {BATCH_SUMMARY} or trial folders); one "
                           f"trial's results there would hide them. Give a folder of its own, e.g. {folder / 'trial'}.")
    old = read_summary(folder)
    if not isinstance(old, dict):
        # files of the results' names that no posture result wrote (it always writes q.npy): the user's own, which
        # the swap would replace; other entries (notes, a gap/ report) are carried over, and a result whose
        # summary was removed (``mark_unfinished``) or lost is rewritten
        clash = sorted(e.name for e in folder.iterdir() if e.name in _OWNED)
        if clash and not recorded_only and not (folder / "q.npy").is_file():
            shown = ", ".join(clash[:4]) + (f" and {len(clash) - 4} more" if len(clash) > 4 else "")
            raise PostureError(f"{label}{folder}: holds {shown} but no {SUMMARY}: not posture's results, and results "
                               f"written there would replace those files. Give a new or empty folder, "
                               f"e.g. {folder / 'trial'}.")
        return
    was = old.get("capture") if isinstance(old.get("capture"), dict) else {}
    old_file, old_sha = was.get("file"), was.get("sha256")
    if capture is None:
        same = old_file is None and _same_prediction(old, subject, trial)
    elif old_file is None:
        same = recorded_only
    else:
        same = Path(old_file).resolve() == Path(capture).resolve() or (
            old_sha is not None and old_sha == (capture_sha256 or file_sha256(capture)))
    if not same:
        if old_file:
            what = f"trial {old.get('trial') or folder.name}, capture {old_file}"
        else:
            what = f"prediction ({old.get('trial') or folder.name}{_body_words(old.get('subject'))})"
        raise PostureError(f"{label}{folder}: holds the results of another {what}, which this one would replace. {fix}")


def _same_prediction(old: Mapping[str, Any], subject: Subject | None, trial: str | None) -> bool:
    """The stored prediction is of the same body (stature, mass, sex) and package (its trial name)."""
    if subject is None:
        return True
    body = old.get("subject") if isinstance(old.get("subject"), dict) else {}
    try:
        same_body = (abs(float(body.get("stature_m")) - subject.stature_m) < 1e-9
                     and abs(float(body.get("mass_kg")) - subject.mass_kg) < 1e-9 and body.get("sex") == subject.sex)
    except (TypeError, ValueError):
        return False
    return same_body and (trial is None or old.get("trial") == trial)


def _body_words(body: Any) -> str:
    """', a 1.80 m, 80 kg male' from a summary's subject block, or '' when it is incomplete."""
    try:
        return f", a {float(body['stature_m']):.2f} m, {float(body['mass_kg']):g} kg {body['sex']}"
    except (TypeError, KeyError, ValueError):
        return ""


def results_file_kind(path: str | os.PathLike) -> str | None:
    """What ``path`` holds when it is one of the files of a results folder beside its summary.json
    (``'joint angles over time (the 20 angles)'``), else None: readers of captures use it to say
    that a user gave them an output, not a capture."""
    path = Path(path)
    return FILES[path.name][1] if path.name in FILES and (path.parent / SUMMARY).is_file() else None


def results_capture_hint(path: str | os.PathLike, what: str = "capture") -> str:
    """The one-line refusal for a results file given where a capture (or another input) is expected."""
    path = Path(path)
    capture = (read_summary(path.parent) or {}).get("capture")
    came_from = capture.get("file") if isinstance(capture, dict) else None
    named = {"static": "static trial", "grf": "force-plate file", "inertia": "calibration file"}.get(what, what)
    return (f"{path.name}: a results file of 'posture process' ({results_file_kind(path)}), not a {named}. "
            + (f"Its capture was {came_from}; " if came_from else "")
            + f"to look at the results, run 'posture view {path.parent}'.")


def find_results(path: str | os.PathLike, *, recursive: bool = False) -> list[Path]:
    """Results folders at ``path``, sorted: every folder below it holding a trial file with
    ``recursive`` (as ``posture kb build`` searches), else itself if it is one, or its sub-folders
    that are (a ``posture batch --out`` folder)."""
    root = Path(path)
    if not root.is_dir():
        return []
    if recursive:
        return sorted({f.parent for f in root.rglob("*") if f.name in FILES and f.is_file()
                       and not any(_STAGING in part for part in f.relative_to(root).parts)})
    if is_results_folder(root):
        return [root]
    return sorted(p for p in root.iterdir() if is_results_folder(p))

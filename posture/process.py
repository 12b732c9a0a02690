"""One trial, end to end: capture file -> fit -> angles, torques, contacts, comfort -> results folder.

``analyse_trial`` is the analysis of one capture with its skeleton, a pure function returning a
``posture.results.TrialResult``; ``process_trial`` composes the steps a user runs: read the
capture, build the subject's skeleton (``posture.scale.skeleton_for``), analyse, write the results
folder (``posture.results.write_results``).

What the analysis finds that the user should know (held joints, frames not fitted, contacts left
unbalanced) is in summary.json's ``warnings`` and, for a script, raised once each as an
``AnalysisWarning`` (the reader's notes, "capture: ...", are not warnings: they stay in the summary).
Both run with one BLAS thread (``threadpoolctl``): the contacts' many small least-squares solves
are 2-3 times slower with more (the batch's workers run so too).
"""
from __future__ import annotations

import dataclasses
import functools
import os
import time
import warnings
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

from skeletons.errors import CaptureError
from skeletons.skeleton import Skeleton
from skeletons.types import Subject

from .angle_names import ANGLE_COLUMNS, ANGLE_NAMES
from .filters import DEFAULT_CUTOFF_HZ
from .hashing import file_block
from .motion_tables import coordinates_table, residuals_table
from .plausibility import body_warnings, check_capture
from .quality import GateCriteria, assess, up_axis_guessed
from .results import (SCHEMA, SUBJECTS_FOLDER, MarkerTrack, TrialResult, check_out_folder, results_capture_hint,
                      results_file_kind, subject_block, write_results)
from .seated import body_cues, seated_mask, seated_on_plates, seated_stats, summarised_columns
from .types import Capture, Motion

__all__ = ["analyse_trial", "process_trial", "process_manifest_trial", "existing_file", "warm_up", "AnalysisWarning",
           "analysis_warnings", "NOTE_PREFIX"]

#: base wrench left unbalanced by the contacts, fraction of body weight, above which a frame is reported
UNBALANCED_FRACTION = 0.05
#: how the reader's notes (what it did: "y-up->z-up") begin in summary.json's ``warnings``; they are not warnings
NOTE_PREFIX = "capture: "


class AnalysisWarning(UserWarning):
    """What the analysis of a trial found that its user should know (held joints, frames not fitted, contacts left
    unbalanced): the lines of summary.json's ``warnings`` but the reader's notes, each raised once by
    ``analyse_trial`` and ``process_trial``, prefixed with the trial's name. ``warnings.simplefilter("ignore",
    posture.AnalysisWarning)`` silences them; the summary keeps them."""


def analysis_warnings(summary: Mapping[str, Any]) -> list[str]:
    """summary.json's ``warnings`` without the reader's notes (``NOTE_PREFIX``)."""
    return [w for w in summary.get("warnings") or () if not str(w).startswith(NOTE_PREFIX)]


def _warn(summary: Mapping[str, Any], stacklevel: int) -> None:
    """Raise each analysis warning once, as an ``AnalysisWarning`` at the caller's ``stacklevel``."""
    for line in analysis_warnings(summary):
        warnings.warn(f"{summary.get('trial')}: {line}", AnalysisWarning, stacklevel=stacklevel + 1)


def existing_file(path: str | os.PathLike | None, what: str) -> Path | None:
    """``path`` as a Path when it names a readable file (None stays None), else a one-line CaptureError."""
    if path is None:
        return None
    p = Path(path)
    if p.is_dir():
        raise CaptureError(f"{p}: is a folder, not a {what} file. Give the path of the {what} file itself.")
    if not p.is_file():
        raise CaptureError(f"{p}: {what} file not found. Check the path given as {what}.")
    try:
        with open(p, "rb") as f:
            f.read(1)
    except OSError as exc:
        raise CaptureError(f"{p}: {what} file cannot be read ({exc.strerror or type(exc).__name__}). "
                           "Check its permissions.") from None
    if results_file_kind(p):
        raise CaptureError(results_capture_hint(p, what))
    return p


def _grf_rotation(capture: Capture) -> np.ndarray | None:
    """File -> lab rotation the reader applied to the markers: the same applies to the GRF."""
    conv = capture.metadata.get("rotation")
    try:
        R = np.asarray(conv, float)
    except (TypeError, ValueError):
        return None
    return R if R.shape == (3, 3) else None


def _gaps(capture: Capture) -> dict[str, Any]:
    """The quality gate's ``unmatched`` (labels with samples no marker set names) and ``missing_share`` (samples
    missing in the markers that have any): whether frames without enough markers are gaps or labels to fix."""
    has = ~capture.missing.all(axis=0)
    unmatched = set(capture.metadata.get("unmatched") or ())
    missing = capture.missing[:, has]
    return {"unmatched": tuple(l for l, ok in zip(capture.labels, has) if ok and l in unmatched),
            "missing_share": float(missing.mean()) if missing.size else None}


def _warnings(capture: Capture, motion: Motion, contacts: pd.DataFrame, mass_kg: float) -> list[str]:
    """What the user should know beyond the status reasons (held joints, convergence, contacts, the reader's notes)."""
    out = []
    if motion.held_joints:
        out.append(f"held near the neutral posture (too few markers): {', '.join(motion.held_joints)}; their angles and "
                   "torques, and those of the joints beyond them, are not reported, and the contacts rest on the "
                   "assumed posture.")
    fitted = motion.fitted
    bad = int((~motion.converged & fitted).sum())
    if bad:
        out.append(f"inverse kinematics did not converge on {bad} of {int(fitted.sum())} frames with markers.")
    if not fitted.all():
        out.append(f"{int((~fitted).sum())} of {motion.n_frames} frames have fewer than 3 markers: not fitted; their "
                   "angles and torques are NaN (q.npy and coordinates.mot repeat the last fitted posture there).")
    out += [f"fit: {w}" for w in motion.warnings]
    weight = mass_kg * 9.81
    residual = contacts["residual_n"].to_numpy(float)
    unbalanced = int((residual > UNBALANCED_FRACTION * weight).sum())
    if unbalanced:
        out.append(f"contacts leave more than {UNBALANCED_FRACTION:.0%} of body weight unbalanced on {unbalanced} of "
                   f"{residual.size} frames (median {np.median(residual):.1f} N; contacts.csv residual_n): "
                   "the supports (or measured forces) and the model's dynamics disagree there.")
    out += [f"{NOTE_PREFIX}{n}" for n in capture.notes]
    return out



#: a trunk leaning forward by more than this from vertical, deg, is no quiet sitting (a project choice)
LEAN_DEG = 20.0
#: share of the seated frames past ``LEAN_DEG`` above which the seated medians are said to describe a lean
LEAN_SHARE = 0.5


def _lean_note(trunk_inclination_deg: np.ndarray, seated: np.ndarray, found: bool = True) -> list[str]:
    """A note when most seated frames lean forward: the seated medians then describe a lean, not
    upright sitting (a walkthrough: the OpenCap subject2's sit-to-stand, 77 % of its seated frames past
    20 deg, median trunk -34 deg; Subject4's three sit-to-stands: 9-26 %). ``found``: the seated
    frames were detected (plates, kinematics), so a rise may be among them; declared ones
    (``--seated all``: a wheelchair racer, a desk) get no such hint."""
    trunk = np.asarray(trunk_inclination_deg, float)[np.asarray(seated, bool)]
    trunk = trunk[np.isfinite(trunk)]
    if not trunk.size:
        return []
    share = float(np.mean(trunk < -LEAN_DEG))
    if share <= LEAN_SHARE:
        return []
    text = (f"the trunk leans forward more than {LEAN_DEG:g} deg on {share:.0%} of the seated frames (median "
            f"{np.median(trunk):.0f} deg): the seated medians describe that lean, not upright sitting.")
    if found:
        text += (" A rise may be among the frames found seated: check them with 'posture view'; to summarise "
                 "quiet sitting, trim the capture to it.")
    return [text]


def _landmark_shift(skeleton: Skeleton, motion: Motion) -> float | None:
    """90th percentile of the distance, m, between where the skeleton puts its own landmark markers and
    where the fit registered them on the motion (registration moves a landmark at most 2.5 cm unless it
    is plainly elsewhere; a body of the wrong size moves many; ``assess``)."""
    from .fit import skeleton_placements

    known = [l for l in motion.marker_labels if l in skeleton.marker_frames and l in motion.marker_offsets]
    if not known:
        return None
    base = skeleton_placements(skeleton, known)
    return float(np.quantile([np.linalg.norm(np.asarray(motion.marker_offsets[l][1]) - np.asarray(base[l][1]))
                              for l in known], 0.9))


def _static_change(static: Capture | None, capture: Capture) -> float | None:
    """``posture.static_match.distance_change`` of the static trial to the capture (None without one)."""
    if static is None:
        return None
    from .static_match import distance_change

    change = distance_change(static, capture)
    return None if change is None else change[0]


def _torque_p99(torques: pd.DataFrame, mass_kg: float) -> float | None:
    """99th percentile over the frames of the largest joint torque, N.m per kg (``assess``'s plausibility)."""
    cols = [c for c in torques.columns if c.startswith("torque_") and c.endswith("_nm")]
    if not cols or not len(torques):
        return None
    peak = np.abs(torques[cols].to_numpy(float))
    peak = np.where(np.isfinite(peak), peak, 0.0).max(axis=1)
    return float(np.quantile(peak, 0.99)) / mass_kg


def _recorded(t_grf: np.ndarray, time_s: np.ndarray) -> np.ndarray:
    """(T,) the motion's frames inside the force plates' recording."""
    return (time_s >= t_grf.min()) & (time_s <= t_grf.max()) if t_grf.size else np.zeros(len(time_s), bool)


def _grf_span(t_grf: np.ndarray, time_s: np.ndarray) -> dict[str, float]:
    """How the force plates' recording covers the capture (``posture.quality.assess``'s ``grf_span``)."""
    return {"grf_s": float(np.ptp(t_grf)) if t_grf.size else 0.0,
            "capture_s": float(np.ptp(time_s)) if time_s.size else 0.0,
            "coverage": float(_recorded(t_grf, time_s).mean()) if time_s.size else 0.0,
            # a capture that starts after the plates began was cut from a longer recording (its clock says so)
            "capture_start_s": float(time_s[0] - t_grf.min()) if time_s.size and t_grf.size else 0.0}


def _check_seated(seated: object) -> None:
    if isinstance(seated, str) and seated not in ("auto", "all"):
        raise CaptureError(f"seated={seated!r}: use 'auto' (detect the seated frames) or 'all' (every frame is seated).")


def _feet_force(grf: tuple[np.ndarray, list], time_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Summed vertical force of the plates (``read_grf``'s pair) at the motion's frames (N) and the
    frames they recorded."""
    from .torques import plates_at

    t_grf, plates = grf
    fz = np.zeros(len(time_s))
    for p in plates_at(t_grf, plates, time_s):
        fz += p["force"][:, 2]
    return fz, _recorded(t_grf, time_s)


def _seated_frames(angles: pd.DataFrame, seated: str | np.ndarray | None, cues: pd.DataFrame,
                   plates: tuple[np.ndarray, np.ndarray] | None, mass_kg: float) -> tuple[np.ndarray, str]:
    """(T,) bool and how it was found: the force plates, the body, every frame declared ("all") or the mask given."""
    if seated is None or isinstance(seated, str):
        _check_seated(seated)
        if seated == "all":
            return np.ones(len(angles), bool), "declared"
        if plates is not None:
            return seated_on_plates(cues, plates[0], mass_kg, recorded=plates[1]), "force plates"
        return np.asarray(seated_mask(angles, cues), bool), "kinematics"
    mask = np.asarray(seated, bool)
    if mask.shape != (len(angles),):
        raise CaptureError(f"seated mask has shape {mask.shape}; the capture has {len(angles)} frames. Give one value per frame.")
    return mask, "given"


def _marker_errors(r: np.ndarray, seated: np.ndarray) -> dict[str, float | None]:
    """Marker RMS and max over every frame and over the seated frames, m."""
    finite, rs = r[np.isfinite(r)], r[seated][np.isfinite(r[seated])]
    return {"marker_rms_m": float(np.sqrt(np.mean(finite**2))) if finite.size else float("nan"),
            "marker_max_m": float(finite.max()) if finite.size else float("nan"),
            "marker_rms_seated_m": float(np.sqrt(np.mean(rs**2))) if rs.size else None,
            "marker_max_seated_m": float(rs.max()) if rs.size else None}


def _unfitted_to_nan(table: pd.DataFrame, fitted: np.ndarray, columns: Sequence[str]) -> pd.DataFrame:
    """``table`` with NaN in ``columns`` on the frames the fit could not solve (``Motion.fitted`` False): they hold
    the last fitted posture, which no marker measured (a walkthrough: the knee constant at 91.33 deg over 50 frames
    without markers, non-zero torques, no flag), as a held joint's angles and torques are NaN."""
    unfitted = ~np.asarray(fitted, bool)
    if unfitted.any():
        table.loc[unfitted, list(columns)] = np.nan
    return table


def _check_analysis_inputs(capture: object, skeleton: object, static: object) -> None:
    """One-line TypeErrors for what a script may pass by mistake (a walkthrough: a path gave "'str' object has no
    attribute 'positions_m'", a Subject "'Subject' object has no attribute 'subject'")."""
    if static is not None and not isinstance(static, Capture):
        raise TypeError(f"analyse_trial's static takes a Capture, not a {type(static).__name__}: pass "
                        "static=posture.read_capture(static_path).")
    if isinstance(capture, (str, os.PathLike)):
        raise TypeError(f"analyse_trial takes a Capture, not the path {str(capture)!r}: read it with "
                        "posture.read_capture(path), or process the file with posture.process_trial(path, subject, "
                        "out_dir=...).")
    if not isinstance(capture, Capture):
        raise TypeError(f"analyse_trial takes a Capture (posture.read_capture(path)), not a {type(capture).__name__}.")
    if isinstance(skeleton, Subject):
        raise TypeError("analyse_trial takes the subject's Skeleton, not a Subject: pass posture.skeleton_for(subject) "
                        "(with static= the subject's static trial).")
    if not isinstance(skeleton, Skeleton):
        raise TypeError(f"analyse_trial takes a Skeleton (posture.skeleton_for(subject)), not a {type(skeleton).__name__}.")


def _static_unknown(skeleton: Skeleton) -> list[str]:
    """A warning for a skeleton scaled on a static trial that ``analyse_trial`` was not given and does not know."""
    if not any(abs(f - 1.0) > 1e-9 for f in skeleton.scale.values()):
        return []
    return ["the skeleton was scaled on a static trial that was not given (static=): the check that the static trial "
            "is this subject's (posture.static_match) was skipped. Pass static=posture.read_capture(static_path), "
            "or build the skeleton with posture.skeleton_for(subject, static=static_path)."]


def analyse_trial(capture: Capture, skeleton: Skeleton, *, grf: str | os.PathLike | None = None,
                  seated: str | np.ndarray | None = None, reference_seat: str | os.PathLike | None = None,
                  task: str | None = None, cutoff_hz: float | None = DEFAULT_CUTOFF_HZ, wheel: bool = False,
                  comfort_source: str = "consensus", package=None, gate: GateCriteria | None = None,
                  name: str | None = None, static: Capture | None = None) -> TrialResult:
    """Fit a capture with a skeleton and compute everything the results folder holds; writes nothing.

    Parameters
    ----------
    capture : the trial's markers (``posture.io.read_capture``).
    skeleton : the subject's skeleton (``posture.scale.skeleton_for``).
    grf : measured ground reaction forces (OpenSim GRF .mot or C3D); otherwise the feet are estimated.
        The seated frames are then those where the plates leave weight to the seat (``posture.seated``).
    seated : None or "auto" detects the seated frames (the plates with ``grf``, else the body:
        ``posture.seated``); "all" declares every frame seated (legs not measured: a wheelchair,
        upper body only); or a (T,) bool mask.
    reference_seat : CSV (``time_s``, ``z_ms2``) of the seat acceleration the vibration indices are
        computed for; the bundled synthetic road signal when omitted.
    task : what the subject did (``driving (sedan)``, ``sit-to-stand``), recorded in the summary.
    cutoff_hz : low-pass cut-off of the joint coordinates before inverse dynamics.
    wheel : the hands hold a steering wheel (bilateral hand contacts).
    comfort_source : comfort ranges (``posture.comfort.load_ranges``).
    package : the vehicle package the subject sat in (``posture.package.Package`` or its file): the
        seat, backrest, floor and wheel come from it (the capture must be in the vehicle frame);
        without it they are estimated from the capture (``posture.seat``; seat.json says how).
    gate : the quality gate's limits (``posture.quality.GateCriteria``; default the bundled table).
    name : the trial's name in summary.json (a batch gives the manifest's ``trial`` or its folder's name);
        default the capture file's stem.
    static : the static trial the skeleton was personalised on: the gate checks that its markers are
        this capture's subject's (``posture.static_match``); default the one ``skeleton_for(subject,
        static=...)`` personalised ``skeleton`` on (``posture.scale.static_trial``).

    Returns
    -------
    TrialResult with every table, ``q``, the markers and the summary (keys of docs/results.md;
    ``status`` and ``status_reasons`` from ``posture.quality.assess``; ``static`` the static trial's
    file and sha256, ``process_trial`` adds whether its personalisation was reused). Frames the fit
    could not solve (fewer than 3 markers) have NaN angles and torques.

    Raises
    ------
    TypeError : ``capture`` is not a Capture (a path: ``process_trial``), ``skeleton`` not a Skeleton.
    CaptureError, FitError : the capture does not fit the body (``posture.plausibility``), the GRF
        file is unusable, the fit fails.

    Warns
    -----
    AnalysisWarning : once per line of the summary's ``warnings`` but the reader's notes.

    Examples
    --------
    >>> from posture import Subject, analyse_trial, read_capture, skeleton_for
    >>> capture = read_capture("trial.c3d")  # doctest: +SKIP
    >>> result = analyse_trial(capture, skeleton_for(Subject(1.75, 70.0, "male")), seated="all")  # doctest: +SKIP
    >>> result.angles.shape, result.summary["comfort"]["rula_grand_score"]  # doctest: +SKIP
    ((315, 22), 3)
    """
    _check_analysis_inputs(capture, skeleton, static)
    unknown = []
    if static is None:
        from .scale import static_trial

        static = static_trial(skeleton)
        unknown = _static_unknown(skeleton) if static is None else []
    result = _analyse_trial(capture, skeleton, grf=grf, seated=seated, reference_seat=reference_seat, task=task,
                            cutoff_hz=cutoff_hz, wheel=wheel, comfort_source=comfort_source, package=package, gate=gate,
                            name=name, static=static)
    if unknown:
        result = result.with_summary(warnings=result.summary["warnings"] + unknown)
    _warn(result.summary, stacklevel=2)
    return result


def _one_thread(func):
    """``func`` run under ``threadpool_limits(1)``, as ``run_batch`` runs its trials: the contacts' many small least
    squares (``posture.contacts``) are 2-3 times slower with more BLAS threads (a walkthrough: STS1's analysis took
    4.0 s with one, 4-11 s with the default). The pools are looked up at each call (``threadpool_limits.wrap`` looks
    them up once, when the module is imported, and misses a library loaded later)."""
    @functools.wraps(func)
    def limited(*args: Any, **kwargs: Any) -> Any:
        with threadpool_limits(limits=1):
            return func(*args, **kwargs)

    return limited


@_one_thread
def _analyse_trial(capture: Capture, skeleton: Skeleton, *, grf, seated, reference_seat, task, cutoff_hz, wheel,
                   comfort_source, package, gate, name, static) -> TrialResult:
    """``analyse_trial`` without the checks of its arguments and without raising its warnings."""
    from .angles import joint_angles
    from .comfort import comfort_summary, comfort_table
    from .fit import fit
    from .package import Package, load_package
    from .scale import with_markers
    from .seat import estimate_seat
    from .torques import contact_shares, joint_torques
    from .vibration.indices import trial_indices

    grf = existing_file(grf, "grf")
    check_capture(capture, skeleton)
    motion = fit(capture, skeleton)
    angles = joint_angles(skeleton, motion)
    measured = None  # the plates, read once for the seated frames and the torques
    if grf is not None:
        from .io import read_grf

        measured = read_grf(grf, rotation=_grf_rotation(capture))
    plates = _feet_force(measured, motion.time_s) if measured is not None and not isinstance(seated, np.ndarray) else None
    mask, seated_source = _seated_frames(angles, seated, body_cues(skeleton, motion), plates, skeleton.subject.mass_kg)
    angles.insert(1, "seated", mask.astype(int))
    if package is not None and not isinstance(package, Package):
        package = load_package(package)
    trunk_deg = np.array(angles["trunk_inclination_deg"], dtype=float)  # a copy: the table's unfitted frames become NaN
    seat = estimate_seat(skeleton, motion.q, mask, trunk_inclination_deg=trunk_deg,
                         held_joints=motion.held_joints, package=package, wheel=wheel)
    torques, contacts = joint_torques(skeleton, motion, grf=measured, cutoff_hz=cutoff_hz, seated=mask,
                                      wheel=wheel, seat=seat)
    # the seated frames, the seat and the gate's plausibility of the body (its trunk, its torques) come from every
    # frame's posture, as before; the tables and their medians from the fitted frames
    torque_p99 = _torque_p99(torques, skeleton.subject.mass_kg)
    angles = _unfitted_to_nan(angles, motion.fitted, ANGLE_COLUMNS)
    torques = _unfitted_to_nan(torques, motion.fitted, [c for c in torques.columns if c != "time_s"])
    angle_med, angle_rng = seated_stats(angles, mask, ANGLE_COLUMNS)
    angles_deg = {name: angle_med[col] for name, col in zip(ANGLE_NAMES, ANGLE_COLUMNS)}
    torque_med, _ = seated_stats(torques, mask, summarised_columns(torques))
    contact_med, _ = seated_stats(contacts, mask, summarised_columns(contacts))
    comfort = comfort_table({k: (np.nan if v is None else v) for k, v in angles_deg.items()}, source=comfort_source)
    errors = _marker_errors(motion.residuals_m, mask)
    verdict = assess(marker_rms_m=errors["marker_rms_m"], marker_max_m=errors["marker_max_m"], converged=motion.converged,
                     fitted=motion.fitted, held_joints=motion.held_joints, seated=mask, seated_source=seated_source, task=task,
                     up_guessed=up_axis_guessed(capture.metadata, capture.notes),
                     units_overruled=capture.metadata.get("units_overruled"),
                     grf_span=None if measured is None else _grf_span(measured[0], motion.time_s),
                     trunk_inclination_deg=trunk_deg, torque_p99_nm_per_kg=torque_p99,
                     landmark_shift_m=_landmark_shift(skeleton, motion),
                     static_distance_change=_static_change(static, capture), **_gaps(capture),
                     contacts=contacts, weight_n=skeleton.subject.mass_kg * 9.81, criteria=gate)
    source = Path(capture.source) if capture.source is not None else Path("capture")
    static_source = None if static is None or static.source is None else Path(static.source)
    summary = {
        "schema": SCHEMA,
        "trial": name or source.stem,
        **verdict.to_dict(),
        "subject": subject_block(skeleton.subject),
        "capture": {**(file_block(source) if capture.source is not None else {"file": None, "sha256": None}),
                    "format": capture.metadata.get("format", source.suffix.lstrip(".").lower()),
                    "rate_hz": capture.rate_hz, "markers": capture.n_markers},
        "static": dict(file_block(static_source)) if static_source is not None and static_source.is_file() else None,
        "grf": file_block(grf),
        "task": task or None,
        "frames": motion.n_frames,
        "seated_frames": int(mask.sum()),
        "seated_source": seated_source,
        **errors,
        "angles_seated_median_deg": angles_deg,
        "angles_seated_range_deg": {name: angle_rng[col] for name, col in zip(ANGLE_NAMES, ANGLE_COLUMNS)},
        "torques_seated_median_nm": torque_med,
        "contacts_seated_median_n": contact_med,
        "contacts_source": "measured feet (GRF) + estimated seat" if grf else "estimated (contact QP)",
        "contact_shares_seated": contact_shares(contacts, mask, skeleton.subject.mass_kg * 9.81),
        "seat": {"source": seat.source, "how": seat.how},
        "cutoff_hz": cutoff_hz,
        "comfort": comfort_summary(comfort, angles_deg={k: v for k, v in angles_deg.items() if v is not None},
                                   torques_nm={k: v for k, v in torque_med.items() if v is not None},
                                   subject=skeleton.subject),
        "vibration": trial_indices(skeleton.subject,
                                   reference_signal=None if reference_seat is None else Path(reference_seat)),
        "held_joints": list(motion.held_joints),
        "quality": dict(verdict.measures),
        "warnings": (body_warnings(capture, skeleton.subject) + _warnings(capture, motion, contacts, skeleton.subject.mass_kg)
                     + list(seat.notes)
                     + _lean_note(angles["trunk_inclination_deg"].to_numpy(float), mask,
                                  found=seated_source in ("force plates", "kinematics"))),
        "girdle": skeleton.has_girdle,
    }
    return TrialResult(summary=summary, angles=angles, torques=torques, contacts=contacts,
                       residuals=residuals_table(motion), coordinates=coordinates_table(skeleton, motion),
                       comfort=comfort, seat=seat.to_dict(), q=motion.q,
                       markers=MarkerTrack(capture.labels, capture.positions_m, capture.rate_hz),
                       skeleton=with_markers(skeleton, motion.marker_offsets))


#: ``Subject``'s default name: ``process_trial`` names such a subject after the capture, as ``posture process`` does
_UNNAMED = next(f.default for f in dataclasses.fields(Subject) if f.name == "name")


@_one_thread  # the personalisation's small solves too
def process_trial(capture_path: str | os.PathLike, subject: Subject, *, static: str | os.PathLike | None = None,
                  grf: str | os.PathLike | None = None, out_dir: str | os.PathLike,
                  cutoff_hz: float | None = DEFAULT_CUTOFF_HZ, wheel: bool = False,
                  comfort_source: str = "consensus",
                  subjects_dir: str | os.PathLike | None = None, task: str | None = None,
                  reference_seat: str | os.PathLike | None = None, up_axis: str | None = None,
                  units: str | None = None, seated: str = "auto", package: str | os.PathLike | None = None,
                  gate: str | os.PathLike | GateCriteria | None = None,
                  girdle: bool | None = None, inertia: str | os.PathLike | None = None,
                  hips_from: Sequence[str | os.PathLike] = (), name: str | None = None,
                  forward_axis: str | None = None, name_after_capture: bool = True,
                  warn: bool = True) -> dict[str, Any]:
    """Process one capture and write its results folder: read, skeleton, analyse, write.

    Every input is checked before anything is written, and the new folder is written beside the
    old one and swapped in only when complete (``posture.results.write_results``): a missing,
    moved or empty capture never costs a finished result, and a folder holding another capture's
    results is refused when the results would replace them, as ``posture process --out`` refuses it
    (remove it first to replace it; a failed result lands beside a finished one, as for a rerun).

    Parameters
    ----------
    capture_path : C3D or TRC file of the trial.
    subject : who was measured. A subject left with ``Subject``'s default name ("subject") is named
        after the capture's stem, as ``posture process`` names it (a knowledge base lists subjects by
        name); its personalisation in ``subjects_dir`` is kept under the name given.
    static : static trial of the same subject, to personalise the skeleton (``posture.scale``).
    out_dir : the trial's results folder (created; a file there is an error, and so is a folder
        holding another capture's results, a batch's folder or files of the results' names that
        posture did not write: ``posture.results.write_results``).
    up_axis : the captures' up axis ('y', '+z', ...) when the reader's guess is wrong (it warns).
    forward_axis : the capture's axis the subject faces ('-x', 'z', ...) when the reader cannot find it (no ASIS/PSIS
        markers and no walking: it keeps the file's +x). Only the motion's axes need it: the static trial's
        personalisation, its marker distances and located hips do not depend on the lab's axes.
    units : the capture's length unit ('mm', 'cm', 'm', 'in') when its file states none or a wrong one
        (a file whose stated unit its markers contradict is read in the unit that fits them, but
        the trial is ``failed`` until ``units`` confirms it).
    subjects_dir : where a subject's personalisation from ``static`` is kept and reused by the
        subject's other trials (``posture.scale.personalise_cached``); the trial folder always
        gets its own ``personalisation.json``.
    gate : the quality gate's limits: a ``GateCriteria`` or the path of a gate table
        (``posture.quality.GateCriteria.from_file``); default the bundled one.
    girdle : give the arms a shoulder girdle (True: scapulae turning about the sternoclavicular joints,
        carrying the acromion markers), never (False), or (None) when the capture's acromion markers
        move against its thorax markers (``posture.scale.acromion_moves``: arms overhead) or the static
        trial, else the capture, has scapula cluster markers (``posture.scale.needs_girdle``).
    inertia : the subject's segment masses and centres of mass calibrated on trials with force plates
        (``posture calibrate``, ``posture.inertia``); default the anthropometric tables'.
    hips_from : motion trials of the subject (the capture itself may be one) to locate the hips'
        placement on the pelvis on (each hip with its leg, ``posture.hip_centres``) before the fit;
        needs ``static`` (without it the skeleton does not know the trials' thigh markers); default
        the static trial's hips.
    grf, cutoff_hz, wheel, comfort_source, seated, reference_seat, task, package, name : as ``analyse_trial``.
    name_after_capture : a subject with ``Subject``'s default name is named after the capture (False: kept, as a
        batch's manifest rows keep theirs).
    warn : raise the summary's analysis warnings as ``AnalysisWarning`` (False: the summary keeps them; a batch
        prints none).

    Returns
    -------
    dict, the content of ``summary.json`` (keys of docs/results.md; ``status`` ok, poor or failed).

    Raises
    ------
    TypeError : ``subject`` is not a ``Subject``, or ``capture_path`` is a ``Capture`` (``analyse_trial``).
    CaptureError, FitError, SkeletonError : a file is missing or unusable, the fit fails.
    PostureError : ``out_dir`` is a file or holds what this trial would replace, or the gate table is unusable.

    Warns
    -----
    AnalysisWarning : as ``analyse_trial``.

    Examples
    --------
    >>> from posture import Subject, process_trial
    >>> s = process_trial("STS1.trc", Subject(1.68, 62.6, "female"), static="static1.trc", grf="STS1_grf.mot",
    ...                   out_dir="results/STS1")  # doctest: +SKIP
    >>> s["subject"]["name"], s["seated_frames"], s["files"][-1]  # doctest: +SKIP
    ('STS1', 549, 'summary.json')
    """
    if isinstance(capture_path, Capture):
        raise TypeError("process_trial takes the capture's path; for a Capture already read, use "
                        "posture.analyse_trial(capture, posture.skeleton_for(subject, static=...)), then "
                        "posture.write_results(result, out_dir).")
    from .scale import check_subject

    check_subject(subject, "process_trial")
    from .io import read_capture
    from .scale import acromion_moves, needs_girdle, personalisation_cache, skeleton_for

    t0 = time.perf_counter()
    check_out_folder(out_dir)
    capture_path = existing_file(capture_path, "capture")
    static = existing_file(static, "static")
    grf = existing_file(grf, "grf")
    inertia = existing_file(inertia, "inertia")
    hips_from = [existing_file(p, "hips-from trial") for p in hips_from]
    if hips_from:
        from .hip_centres import require_static

        require_static(hips_from, static)  # fail before the fit
    calibration = None
    if inertia is not None:
        from .inertia import read_inertia

        calibration = read_inertia(inertia)  # fail before the fit
    _check_seated(seated)  # fail before the fit
    criteria = gate if isinstance(gate, GateCriteria) or gate is None else GateCriteria.from_file(gate)
    if package is not None:
        from .package import load_package

        package = load_package(package)  # fail before the fit
    capture = read_capture(capture_path, up_axis=up_axis, units=units, forward_axis=forward_axis)
    if girdle is None and acromion_moves(capture.labels, capture.positions_m):
        girdle = True  # the motion shows the shoulder girdle moving, whatever the static trial shows
    elif girdle is None and static is None:  # no static trial to decide from: the motion's markers decide
        girdle = needs_girdle(capture.labels)
    static_block = None if static is None else dict(file_block(static))  # a copy: file_block's are cached
    if static_block is not None:
        cache = personalisation_cache(subject, static_block["sha256"], subjects_dir, girdle=girdle)
        static_block["personalisation"] = "reused" if cache is not None and cache.is_file() else "fitted"
    # read once, for the personalisation, the gate and the hips (read twice, its warnings were printed twice)
    static_capture = None if static is None else read_capture(static, up_axis=up_axis)
    skeleton = skeleton_for(subject, static=static, up_axis=up_axis, cache_dir=subjects_dir, girdle=girdle,
                            static_capture=static_capture)
    if name_after_capture and subject.name == _UNNAMED:  # after the cache's lookup, which keeps the name given
        skeleton = dataclasses.replace(skeleton, subject=dataclasses.replace(subject, name=capture_path.stem))
    hips_block = None
    if hips_from:
        from .hip_centres import locate_on_files

        located, hips_block = locate_on_files(skeleton, hips_from, static=static, up_axis=up_axis, units=units,
                                              read={capture_path.resolve(): capture}, static_capture=static_capture,
                                              static_limit=(criteria or GateCriteria.default()).static_distance_change_failed)
        skeleton = located.skeleton
    inertia_block = None
    if calibration is not None:
        from .inertia import apply_inertia

        skeleton = apply_inertia(skeleton, calibration, where=str(inertia))
        inertia_block = {**file_block(inertia), "mass_kg": calibration.mass_kg, "table_mass_kg": calibration.table_mass_kg,
                         "segments": calibration.segments}  # the skeleton's masses, for posture.results to rebuild it
    result = _analyse_trial(capture, skeleton, grf=grf, seated=seated, reference_seat=reference_seat, task=task,
                            cutoff_hz=cutoff_hz, wheel=wheel, comfort_source=comfort_source, package=package,
                            gate=criteria, name=name, static=static_capture)
    result = result.with_summary(static=static_block, girdle=skeleton.has_girdle, inertia=inertia_block, hips=hips_block,
                                 runtime_s=round(time.perf_counter() - t0, 3))
    summary = write_results(result, out_dir)
    if warn:
        _warn(summary, stacklevel=3)  # past process_trial and its thread limit (_one_thread)
    return summary


def warm_up() -> None:
    """Import every module a trial uses, load the compiled IK kernel, then freeze what is there out of
    the garbage collector's reach (``gc.unfreeze()`` gives it back; ``run_batch`` does on return).

    ``posture process`` and ``posture batch`` call it once before their trials, the batch before it
    forks its workers: they share those pages instead of each loading its own copy. The collector's
    passes over the millions of imported objects cost each trial about a fifth of its time (10
    synthetic trials, one process: 54.6 s of trials unfrozen, 43.6 s frozen; one ``posture process``,
    3 runs each: 7.0 s vs 7.8 s), and in a forked child they copy the pages those objects sit on.
    """
    import gc
    import importlib

    for name in ("angles", "comfort", "fit", "torques", "seat", "package", "vibration.indices", "io", "scale", "io.grf"):
        importlib.import_module(f"posture.{name}")
    importlib.import_module("posture.fit").warm_up()
    gc.collect()
    gc.freeze()


def process_manifest_trial(trial, trial_dir: str | os.PathLike, **options: Any) -> Mapping[str, Any]:
    """The batch runner's default trial function: one manifest row through :func:`process_trial`."""
    from skeletons.types import GIRDLE_CHOICES

    options = {"subjects_dir": Path(trial_dir).parent / SUBJECTS_FOLDER, "task": trial.task or None,
               "up_axis": trial.up_axis or None, "forward_axis": trial.forward_axis or None, "units": trial.units or None,
               "seated": trial.seated or "auto",
               "girdle": GIRDLE_CHOICES[trial.girdle], **options}
    # a manifest's row keeps its subject's name ("subject" for a row without one); the batch keeps the summaries'
    # warnings in its table and prints none
    return process_trial(trial.capture, trial.subject, static=trial.static, grf=trial.grf, inertia=trial.inertia,
                         hips_from=trial.hips_from, out_dir=trial_dir, name=trial.name, name_after_capture=False,
                         warn=False, **options)

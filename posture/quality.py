"""The quality gate of a processed trial: ``ok``, ``poor`` or ``failed``, and why (docs/quality.md).

Every trial ``posture.process.analyse_trial`` computes gets a status in summary.json
(``status``, ``status_reasons``), batch_summary.csv and on the terminal:

- ``failed``: the results are wrong, not merely imprecise: the fit misses the markers by more
  than any capture fitted to the right body does (``marker_rms_failed_m``), or the file's stated
  length unit was contradicted by its markers and the reader had to read them in another unit
  (``units_overruled_failed``; a TRC in mm labelled m) until the user confirms the unit, or the loads cannot be
  right: the contacts leave more than the body's weight unbalanced (``unbalanced_failed_bw``) or a joint torque is
  far beyond any human's (``torque_failed_nm_per_kg``), while the joint angles may still be usable. A failed trial keeps
  its results folder, to be looked at, but ``posture process`` exits non-zero and a knowledge base
  leaves it out. (Captures whose size does not fit the stated body are refused before the fit:
  ``posture.plausibility``.)
- ``poor``: usable with care: marker RMS or max error above OpenSim's acceptance (2 cm, 4 cm),
  too many frames where inverse kinematics did not converge or that have too few markers to be
  fitted, joints held for lack of markers
  beyond the head and hands, an up axis the reader had to guess, a share of seated frames that
  does not fit the task, loads left unbalanced (a body that steps off the measured plates says so) or
  torques beyond a human's.
- ``ok``: none of these.

The limits are data: ``data/reference/quality_gate.csv`` (criterion, value, source) and
``data/reference/seated_share_by_task.csv``; ``GateCriteria.from_file`` reads a user's table of
the same columns (any subset of the criteria) over the defaults (``posture process --gate FILE``).
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass, field, fields, replace
from functools import lru_cache
from pathlib import Path
from typing import Any, Mapping, NamedTuple

import numpy as np
import pandas as pd

from skeletons.datafiles import read_reference
from skeletons.errors import PostureError

from .io.separators import separator_hint

__all__ = ["STATUSES", "GateCriteria", "TaskShare", "Verdict", "assess", "worst", "up_axis_guessed"]

#: the statuses, best first
STATUSES = ("ok", "poor", "failed")
#: OpenSim's documentation page the marker limits come from (data/reference/quality_gate.csv)
OPENSIM_PAGE = "OpenSim's 'Simulation with OpenSim - Best Practices'"
#: a frame is off the measured plates when they carry less than this share of body weight (project choice,
#: docs/quality.md: on Plug-in Gait's walk they carry 0-0.19 on its frames off them, 0.25-1.46 on them)
OFF_PLATES_BW = 0.2
#: stepping off the plates explains an unbalanced trial only when they carry the body on at least this share of
#: its frames (fewer: the GRF file itself is suspect, its unit, channels or trial; project choice)
ON_PLATES_MIN_SHARE = 0.05


def _limit_source(criteria: "GateCriteria", name: str) -> str:
    """Where a marker limit comes from: OpenSim's page for the bundled value, the user's gate file for
    another (a walkthrough read its own 5 cm credited to OpenSim)."""
    return OPENSIM_PAGE if getattr(criteria, name) == getattr(GateCriteria.default(), name) else "your limit, not OpenSim's"


@dataclass(frozen=True)
class TaskShare:
    """Expected share of seated frames for the tasks named by ``keywords`` (word starts)."""

    keywords: tuple[str, ...]
    min_share: float
    max_share: float

    def matches(self, task: str) -> bool:
        return any(re.search(rf"\b{re.escape(k)}", task) for k in self.keywords)

    def describe(self) -> str:
        if self.max_share <= 0:
            return "no seated frame"
        if self.min_share < 0.01 and self.max_share >= 1:
            return "some seated frames"
        return f"{self.min_share:.0%}-{self.max_share:.0%} of frames seated"


@dataclass(frozen=True)
class GateCriteria:
    """The limits of the gate (defaults: ``data/reference/quality_gate.csv``)."""

    marker_rms_poor_m: float
    marker_max_poor_m: float
    marker_rms_failed_m: float
    unconverged_poor_share: float
    held_joints_allowed: tuple[str, ...]
    up_axis_guessed_poor: bool
    units_overruled_failed: bool = True
    unfitted_poor_share: float = 0.10
    unbalanced_poor_bw: float = 0.20
    unbalanced_failed_bw: float = 1.0
    grf_coverage_poor_share: float = 0.80
    grf_duration_ratio_poor: float = 1.5
    trunk_beyond_90_poor_share: float = 0.10
    landmark_shift_poor_m: float = 0.05
    torque_poor_nm_per_kg: float = 10.0
    torque_failed_nm_per_kg: float = 15.0
    static_distance_change_failed: float = 0.10
    #: expected seated share per task, first match wins; the ``("*",)`` row applies to any other task
    seated_share: tuple[TaskShare, ...] = field(default=())

    @classmethod
    def default(cls) -> GateCriteria:
        """The bundled criteria."""
        return _DEFAULT if _DEFAULT is not None else _load_default()

    @classmethod
    def from_file(cls, path: str | os.PathLike | None) -> GateCriteria:
        """The defaults with the rows of a user's CSV (``criterion,value``; ``#`` lines skipped) over them."""
        base = cls.default()
        if path is None:
            return base
        path = Path(path)
        try:
            table = pd.read_csv(path, comment="#", dtype=str, keep_default_na=False)
        except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
            raise PostureError(f"{path}: cannot be read as a gate table ({type(exc).__name__}). "
                               "Write a CSV with columns criterion,value (see data/reference/quality_gate.csv).") from None
        if not {"criterion", "value"} <= set(table.columns):
            raise PostureError(f"{path}: a gate table needs the columns criterion,value; found {', '.join(table.columns)}."
                               + (separator_hint(table.columns) or " See data/reference/quality_gate.csv."))
        return base.with_values(dict(zip(table["criterion"].str.strip(), table["value"])), where=str(path))

    def with_values(self, values: Mapping[str, Any], *, where: str = "gate") -> GateCriteria:
        """A copy with some criteria changed (values as text or numbers)."""
        known = {f.name: f for f in fields(self) if f.name != "seated_share"}
        changes = {}
        for name, value in values.items():
            if name not in known:
                raise PostureError(f"{where}: unknown gate criterion {name!r}. Use one of {', '.join(known)}.")
            changes[name] = _parse(name, value, where)
        return replace(self, **changes)

    def task_rule(self, task: str | None) -> TaskShare | None:
        """The seated-share row that applies to ``task`` (None when the table has none)."""
        text = (task or "").strip().lower()
        for rule in self.seated_share:
            if rule.keywords != ("*",) and text and rule.matches(text):
                return rule
        return next((r for r in self.seated_share if r.keywords == ("*",)), None)

    def to_dict(self) -> dict[str, Any]:
        """The limits used, for summary.json (``quality.criteria``)."""
        return {name: list(v) if isinstance(v, tuple) else v for name in CRITERIA for v in [getattr(self, name)]}


def _parse(name: str, value: Any, where: str) -> Any:
    text = str(value).strip()
    if name == "held_joints_allowed":
        return tuple(j for j in re.split(r"[\s,|]+", text) if j)
    if name in ("up_axis_guessed_poor", "units_overruled_failed"):
        if text.lower() not in ("0", "1", "true", "false", "yes", "no"):
            raise PostureError(f"{where}: {name}={text!r}: use 1 (the criterion applies) or 0 (it does not).")
        return text.lower() in ("1", "true", "yes")
    unit = _unit_of(name)
    try:
        x = float(text)
    except ValueError:
        raise PostureError(f"{where}: {name}={text!r} is not a number. Give it in {unit} "
                           "(data/reference/quality_gate.csv).") from None
    if not (np.isfinite(x) and x >= 0):
        raise PostureError(f"{where}: {name}={text!r} must be a number >= 0 ({unit}).")
    if name == "static_distance_change_failed" and x > 1:
        raise PostureError(f"{where}: {name}={text!r} is a fraction of the static trial's distances, from 0 to 1 "
                           "(write 0.1 for 10 %).")
    if name.endswith("_share") and x > 1:
        raise PostureError(f"{where}: {name}={text!r} is a share of frames, from 0 to 1 (write 0.8 for 80 %).")
    if name == "grf_duration_ratio_poor" and 0 < x < 1:
        raise PostureError(f"{where}: {name}={text!r}: a ratio of the plates' recording to the capture's length is "
                           "at least 1 (0 turns the check off).")
    return x


def _unit_of(name: str) -> str:
    """The unit column of data/reference/quality_gate.csv for a criterion."""
    return _UNITS().get(name, "the unit of data/reference/quality_gate.csv")


@lru_cache(maxsize=1)
def _UNITS() -> dict[str, str]:  # noqa: N802 (a constant read once)
    table = _gate_table()
    return {str(k): str(u) for k, u in zip(table["criterion"], table["unit"])}


@lru_cache(maxsize=1)
def _gate_table() -> pd.DataFrame:
    """data/reference/quality_gate.csv, read once (the defaults and the units of the error messages)."""
    return read_reference("quality_gate.csv")


_DEFAULT: GateCriteria | None = None
#: the criteria of data/reference/quality_gate.csv (every field but the seated-share table)
CRITERIA = tuple(f.name for f in fields(GateCriteria) if f.name != "seated_share")


def _load_default() -> GateCriteria:
    global _DEFAULT
    table = _gate_table()
    values = dict(zip(table["criterion"], table["value"]))
    shares = read_reference("seated_share_by_task.csv")
    rules = tuple(TaskShare(tuple(k.strip().lower() for k in str(row.task_keywords).split("|")),
                            float(row.min_share), float(row.max_share)) for row in shares.itertuples())
    base = GateCriteria(**{name: _parse(name, values[name], "data/reference/quality_gate.csv") for name in CRITERIA},
                        seated_share=rules)
    _DEFAULT = base
    return base


@dataclass(frozen=True)
class Verdict:
    """A trial's status, the one-line reasons (empty when ok) and what was measured."""

    status: str
    reasons: tuple[str, ...]
    measures: Mapping[str, Any]

    def to_dict(self) -> dict[str, Any]:
        return {"status": self.status, "status_reasons": list(self.reasons)}


def reasons_text(reasons) -> str:
    """A trial's reasons on one line (batch_summary.csv, the viewer): each sentence's full stop dropped before
    the '; ' that joins them, one at the end ("... or none; marker RMS ..." rather than "... or none.; ...")."""
    parts = [str(r).strip().rstrip(".") for r in reasons if str(r).strip()]
    return "; ".join(parts) + ("." if parts else "")


def worst(statuses) -> str:
    """The worst of some statuses (``ok`` < ``poor`` < ``failed``); ``ok`` for none."""
    return max(statuses, key=STATUSES.index, default="ok")


def up_axis_guessed(metadata: Mapping[str, Any], notes) -> bool:
    """True when the capture reader had to guess the up axis (metadata ``up_axis_guessed``, else its notes)."""
    if "up_axis_guessed" in metadata:
        return bool(metadata["up_axis_guessed"])
    return any(re.search(r"\bup axis\b.*\bguessed\b", str(n)) for n in notes)


def _cm(x: float) -> str:
    return f"{100 * x:.2f} cm" if x < 10 else f"{100 * x:.3g} cm"


def assess(*, marker_rms_m: float, marker_max_m: float, converged: np.ndarray, held_joints, seated: np.ndarray,
           seated_source: str, task: str | None, up_guessed: bool, fitted: np.ndarray | None = None,
           units_overruled: str | None = None, unbalanced_bw: float | None = None,
           grf_span: Mapping[str, float] | None = None, trunk_inclination_deg: np.ndarray | None = None,
           torque_p99_nm_per_kg: float | None = None, landmark_shift_m: float | None = None,
           static_distance_change: float | None = None, contacts: pd.DataFrame | None = None,
           weight_n: float | None = None, unmatched: tuple[str, ...] = (), missing_share: float | None = None,
           criteria: GateCriteria | None = None) -> Verdict:
    """The status of a fitted trial.

    Parameters
    ----------
    marker_rms_m, marker_max_m : marker error over all frames, m.
    converged : (T,) bool, frames where inverse kinematics converged.
    fitted : (T,) bool, frames the fit solved (enough markers); the converged share is taken over
        these only (a frame not fitted is not a frame that did not converge). Default: every frame.
    held_joints : joints the fit held near the neutral posture.
    seated : (T,) bool, the seated frames; ``seated_source`` how they were found
        (``declared`` when the user said every frame is seated: the task check is then skipped).
    task : what the subject did (manifest ``task``), or None.
    up_guessed : the reader guessed the capture's up axis.
    units_overruled : the reader's warning when the file's stated length unit disagreed with its
        markers and another unit was used (``Capture.metadata["units_overruled"]``), else None.
    unbalanced_bw : median over the frames of the base wrench the contacts leave unbalanced, in body
        weights (None: not computed), for a caller without the contacts table: with ``contacts`` (a ``residual_n``
        column) and ``weight_n`` it is derived from them, and one given beside them must agree with it.
    grf_span : measured force plates: ``grf_s`` (their recording's length), ``capture_s`` and
        ``coverage`` (share of the capture's frames inside the recording), ``capture_start_s`` (the capture's first
        time after the plates' first: a cut of a longer recording past ``CUT_CAPTURE_START_S``); None without plates.
    trunk_inclination_deg : (T,) the trunk's inclination from the vertical (angles.csv), or None.
    torque_p99_nm_per_kg : 99th percentile over the frames of the largest joint torque, per kg of
        body mass, or None.
    landmark_shift_m : 90th percentile of the distances the fit moved the skeleton's own landmark markers
        to meet the capture's (``Motion.marker_offsets`` against the skeleton's placements), m, or None.
    static_distance_change : median relative change of the same-segment marker distances from the static
        trial to the motion (``posture.static_match.distance_change``), or None (no static trial, or too
        few common markers).
    contacts, weight_n : the contacts table (contacts.csv: ``foot_l_fz_n``, ``foot_r_fz_n``, ``residual_n``, N) and
        the body's weight, N: the median unbalanced wrench is theirs (median of ``residual_n`` / ``weight_n``). With
        ``grf_span`` (measured plates, so the feet's forces are the plates') they tell frame by frame whether the body
        is on the plates: when most unbalanced frames are off them, the reason says the body stepped off, and the
        failed criterion is judged on the frames on the plates. None: not used.
    unmatched : the capture's labels with samples that no marker set names (``Capture.metadata["unmatched"]``):
        with none, frames with too few markers are gaps in the labelled markers, not labels to fix.
    missing_share : share of the samples missing in the capture's markers that have any, or None.
    criteria : the limits (default ``GateCriteria.default()``).

    Raises
    ------
    ValueError
        ``unbalanced_bw`` given beside ``contacts`` and ``weight_n`` disagrees with their median.

    Returns
    -------
    Verdict: ``failed`` if any failed criterion holds, else ``poor`` if any poor one does, else ``ok``;
    the reasons of the failed criteria come first (``measures["failed_reasons"]`` of them).
    """
    c = criteria or GateCriteria.default()
    unbalanced_bw = _unbalanced_of(contacts, weight_n, unbalanced_bw)
    failed, poor = [], []
    rms, peak = float(marker_rms_m), float(marker_max_m)
    # the static trial first: a wrong one is the cause of the marker errors that follow
    if (static_distance_change is not None and np.isfinite(static_distance_change)
            and static_distance_change > c.static_distance_change_failed):
        failed.append(f"the static trial is probably not this subject's (or its markers were placed otherwise): the "
                      f"distances between markers on one segment differ from the static trial's by a median "
                      f"{static_distance_change:.0%} (limit {c.static_distance_change_failed:.0%}; a subject's own static "
                      "trial 2-5 %, another person's 19-24 %). Give this subject's static trial (--static, manifest column "
                      "static), or none.")
    if units_overruled and c.units_overruled_failed:
        failed.append(f"{units_overruled.rstrip('.')} (manifest column units in a batch), or correct the file's header: "
                      "a file whose stated unit its data contradict fails until then.")
    if not np.isfinite(rms):
        failed.append("no marker error could be computed (no marker of the skeleton has a sample). "
                      "Check the labels with 'posture inspect'.")
    elif rms > c.marker_rms_failed_m:
        failed.append(f"marker RMS {_cm(rms)} is above {_cm(c.marker_rms_failed_m)}, which no capture fitted to the "
                      "right body reaches: the markers and the model disagree (units, labels, up axis or subject). "
                      "Check them with 'posture inspect' and the subject's stature.")
    elif rms > c.marker_rms_poor_m:
        poor.append(f"marker RMS {_cm(rms)} is above {_cm(c.marker_rms_poor_m)} ({_limit_source(c, 'marker_rms_poor_m')}): "
                    "without a static trial, personalise the skeleton with one (--static); with one, check that it "
                    "is this subject's, and check the marker labels.")
    if np.isfinite(peak) and peak > c.marker_max_poor_m and not failed:
        poor.append(f"marker max error {_cm(peak)} is above {_cm(c.marker_max_poor_m)} ({_limit_source(c, 'marker_max_poor_m')}): "
                    "residuals.csv shows which markers and frames.")
    converged = np.asarray(converged, bool)
    total = converged.size
    if fitted is not None:
        converged = converged[np.asarray(fitted, bool)]
    unfitted = total - converged.size
    if total and unfitted / total > c.unfitted_poor_share:
        # the markers matched but missing there (type-2a.c3d: 70 % of its samples) are gaps, not labels to fix
        why = (f"Check the labels with 'posture inspect' (unmatched markers: {', '.join(unmatched[:6])}"
               f"{', ...' if len(unmatched) > 6 else ''})." if unmatched else
               "The markers are missing in those frames (gaps"
               + (f"; {missing_share:.0%} of the capture's samples are missing" if missing_share is not None else "")
               + "): fill the gaps in the capture software, or cut the trial to the frames that have its markers.")
        poor.append(f"{unfitted} of {total} frames ({unfitted / total:.0%}; limit {c.unfitted_poor_share:.0%}) have too "
                    f"few of the skeleton's markers to be fitted: their angles and torques are NaN. {why}")
    n = converged.size
    bad = int((~converged).sum())
    share = bad / n if n else 0.0
    if share > c.unconverged_poor_share:
        poor.append(f"inverse kinematics did not converge on {bad} of {n} fitted frames ({share:.0%}; limit "
                    f"{c.unconverged_poor_share:.0%}).")
    extra = [j for j in held_joints if j not in c.held_joints_allowed]
    if extra:
        poor.append(f"joints held near the neutral posture for lack of markers: {', '.join(extra)} "
                    "(their angles are left empty).")
    if up_guessed and c.up_axis_guessed_poor:
        poor.append("the up axis of the capture was guessed: pass --up-axis (manifest column up_axis) to state it.")
    if grf_span is not None:
        poor += _grf_reasons(grf_span, c)
    plates = (_plate_loads(contacts, weight_n, c.unbalanced_poor_bw, np.asarray(seated, bool))
              if grf_span is not None and contacts is not None and weight_n else None)
    f, p = _unbalanced_reasons(unbalanced_bw, plates, grf_span, c)
    failed, poor = failed + f, poor + p
    trunk = np.asarray(trunk_inclination_deg if trunk_inclination_deg is not None else [], float)
    trunk = trunk[np.isfinite(trunk)]
    n_beyond_90 = int(np.sum(np.abs(trunk) > 90))
    f, p = _implausible_body(n_beyond_90, trunk.size, torque_p99_nm_per_kg, c, up_stated=not up_guessed)
    failed, poor = failed + f, poor + p
    if landmark_shift_m is not None and np.isfinite(landmark_shift_m) and landmark_shift_m > c.landmark_shift_poor_m:
        poor.append(f"the stated body does not fit the markers: the fit moved a tenth of the skeleton's landmarks by "
                    f"{_cm(landmark_shift_m)} or more (limit {_cm(c.landmark_shift_poor_m)}) to meet them. Check the subject's "
                    "stature and mass, and that the static trial is this subject's.")
    seated = np.asarray(seated, bool)
    seated_share = float(seated.mean()) if seated.size else 0.0
    rule = c.task_rule(task)
    if seated_source != "declared" and rule is not None and not rule.min_share <= seated_share <= rule.max_share:
        what = f"for the task {task!r}" if task and rule.keywords != ("*",) else "without a task"
        if not seated.any():
            poor.append(f"no seated frame detected ({rule.describe()} expected {what}): the seated summaries are empty. "
                        "If the subject sat throughout (a wheelchair, no leg markers), pass --seated all.")
        else:
            poor.append(f"{seated_share:.0%} of frames detected seated ({int(seated.sum())} of {seated.size}) where "
                        f"{rule.describe()} is expected {what}: check the task or the seated detection ({seated_source}).")
    status = "failed" if failed else "poor" if poor else "ok"
    measures = {"failed_reasons": len(failed), "units_overruled": bool(units_overruled), "unfitted_frames": unfitted, "unconverged_frames": bad, "unconverged_share": round(share, 4), "held_joints_not_allowed": extra,
                "up_axis_guessed": bool(up_guessed), "seated_share": round(seated_share, 4), "seated_source": seated_source,
                "task_rule": None if rule is None else "|".join(rule.keywords),
                "unbalanced_median_bw": None if unbalanced_bw is None else round(float(unbalanced_bw), 4),
                "off_plates_share": None if plates is None else round(plates.off / plates.frames, 4),
                "unbalanced_on_plates_median_bw": (None if plates is None or not np.isfinite(plates.on_median_bw)
                                                   else round(plates.on_median_bw, 4)),
                "grf_coverage": None if grf_span is None else round(float(grf_span["coverage"]), 4),
                "torque_p99_nm_per_kg": None if torque_p99_nm_per_kg is None else round(float(torque_p99_nm_per_kg), 3),
                "trunk_beyond_90_share": round(n_beyond_90 / trunk.size, 4) if trunk.size else None,
                "landmark_shift_p90_m": None if landmark_shift_m is None else round(float(landmark_shift_m), 4),
                "static_distance_change": None if static_distance_change is None else round(float(static_distance_change), 4),
                "criteria": c.to_dict()}
    return Verdict(status, tuple(failed + poor), measures)


def _unbalanced_of(contacts: pd.DataFrame | None, weight_n: float | None, given: float | None) -> float | None:
    """``assess``' median over the frames of the base force and moment the contacts leave unbalanced, in body
    weights: the contacts table's (``residual_n`` / ``weight_n``; None for a table without frames) when there is one
    and a weight, else ``given``."""
    if contacts is None or "residual_n" not in contacts.columns or not (weight_n and np.isfinite(weight_n)
                                                                        and weight_n > 0):
        return given
    residual = contacts["residual_n"].to_numpy(float)
    median = float(np.median(residual)) / weight_n if residual.size else None
    if given is not None and median is not None and np.isfinite(median) and \
            not np.isclose(given, median, rtol=1e-3, atol=1e-4):  # a caller's rounded copy (4 decimals) agrees
        raise ValueError(f"assess: unbalanced_bw={given!r} disagrees with the contacts' median {median:.4f} body "
                         "weights; give the contacts and the weight, or the median alone.")
    return median


#: what a failed load criterion leaves of the trial (the angles come from the markers, not from the dynamics)
_ANGLES_MAY_DO = "though its joint angles, which come from the markers alone, may still be usable (see the other reasons)"


def _implausible_body(n_beyond_90: int, n_trunk: int, torque_p99: float | None,
                      c: GateCriteria, up_stated: bool = False) -> tuple[list[str], list[str]]:
    """(failed, poor) reasons: a trunk beyond the horizontal on many frames (a body facing backwards, lying or upside
    down: the capture's axes; ``n_beyond_90`` of the ``n_trunk`` frames with a trunk angle), joint torques no human
    produces (failed far beyond that: the dynamics are wrong, not merely imprecise)."""
    failed, out = [], []
    if n_trunk and n_beyond_90 / n_trunk > c.trunk_beyond_90_poor_share:
        axes = ("the capture's forward axis is probably wrong (its up axis was stated), or the body really lies or "
                "leans that far. The reader's notes say how it found the forward axis" if up_stated else
                "the capture's forward or up axis is probably wrong. The reader's notes say how it found them: state "
                "the up axis with --up-axis")
        out.append(f"the trunk leans more than 90 deg from the vertical on {n_beyond_90} of {n_trunk} "
                   f"frames (limit {c.trunk_beyond_90_poor_share:.0%}): {axes}; a capture with neither "
                   "pelvis (ASIS, PSIS) markers nor walking takes the file's +x as forward: state the axis the subject faces with "
                   "--forward-axis (manifest column forward_axis).")
    if torque_p99 is None or not np.isfinite(torque_p99):
        return failed, out
    if torque_p99 > c.torque_failed_nm_per_kg:
        failed.append(f"joint torques reach {torque_p99:.0f} N.m per kg of body mass (99th percentile over the frames; "
                      f"failed above {c.torque_failed_nm_per_kg:g}, far beyond any human joint): the body's dynamics are "
                      f"wrong, so its torques, contact forces and loads are too, {_ANGLES_MAY_DO}; check the capture's "
                      "up and forward axes, its rate and the subject's mass.")
    elif torque_p99 > c.torque_poor_nm_per_kg:
        out.append(f"joint torques reach {torque_p99:.0f} N.m per kg of body mass (99th percentile over the frames; "
                   f"limit {c.torque_poor_nm_per_kg:g}): no human joint produces that; check the capture's axes, its "
                   "rate and the subject's mass.")
    return failed, out


class _PlateLoads(NamedTuple):
    """How the measured plates carry the body, frame by frame (``_plate_loads``)."""

    frames: int  #: frames with an unbalanced wrench
    off: int  #: frames where the plates carry less than ``OFF_PLATES_BW`` of body weight
    unbalanced: int  #: frames the contacts leave unbalanced by more than the poor limit
    unbalanced_off: int  #: of those, frames off the plates
    on_median_bw: float  #: median unbalanced wrench over the frames on the plates, body weights (NaN: none)

    def explain(self) -> bool:
        """True when stepping off the plates explains the unbalance: the plates carry the body on some frames
        (``ON_PLATES_MIN_SHARE``) and most unbalanced frames are off them."""
        return (self.frames - self.off >= ON_PLATES_MIN_SHARE * self.frames > 0
                and self.unbalanced_off > self.unbalanced / 2)


def _plate_loads(contacts: pd.DataFrame, weight_n: float, limit_bw: float,
                 seated: np.ndarray | None = None) -> _PlateLoads | None:
    """The plates' vertical load (``foot_l_fz_n + foot_r_fz_n``) against the unbalanced wrench (``residual_n``) of
    each frame, a frame unbalanced above ``limit_bw`` body weights; None without those columns or a weight. A
    ``seated`` frame is never off the plates: the seat carries the body there (a review: STS1 is 33 % 'off' its
    plates by their load alone, and a sit-to-stand was told it stepped off them)."""
    feet = [f"foot_{s}_fz_n" for s in "lr" if f"foot_{s}_fz_n" in contacts.columns]
    if not feet or "residual_n" not in contacts.columns or not (np.isfinite(weight_n) and weight_n > 0):
        return None
    residual = contacts["residual_n"].to_numpy(float) / weight_n
    load = np.nan_to_num(contacts[feet].to_numpy(float)).sum(axis=1) / weight_n  # NaN: no measured load
    sitting = np.zeros(residual.size, bool) if seated is None or seated.shape != residual.shape else seated
    keep = np.isfinite(residual)
    residual, load, sitting = residual[keep], load[keep], sitting[keep]
    off, unbalanced = (load < OFF_PLATES_BW) & ~sitting, residual > limit_bw
    return _PlateLoads(int(residual.size), int(off.sum()), int(unbalanced.sum()), int((unbalanced & off).sum()),
                      float(np.median(residual[~off])) if (~off).any() else float("nan"))


def _unbalanced_reasons(unbalanced_bw: float | None, plates: _PlateLoads | None, span: Mapping[str, float] | None,
                        c: GateCriteria) -> tuple[list[str], list[str]]:
    """(failed, poor) reasons of the base wrench the contacts leave unbalanced: a body off the measured plates
    (``plates``) is judged on its frames on them."""
    if unbalanced_bw is None or not np.isfinite(unbalanced_bw) or unbalanced_bw <= c.unbalanced_poor_bw:
        return [], []
    poor = []
    where, median = "", float(unbalanced_bw)
    if plates is not None and plates.explain():
        outside = ", or frames outside their recording" if span is not None and float(span["coverage"]) < 1 else ""
        poor.append(f"the body is off the measured plates on {plates.off / plates.frames:.0%} of frames ({plates.off} of "
                    f"{plates.frames}: steps off the plates{outside}): there the measured forces cannot balance it, so its "
                    "joint torques and loads are wrong on those frames, not its joint angles (the contacts leave a median "
                    f"{unbalanced_bw:.0%} of body weight unbalanced, {plates.on_median_bw:.0%} on the frames on the plates; "
                    f"the plates carry under {OFF_PLATES_BW:.0%} of it on {plates.unbalanced_off} of the "
                    f"{plates.unbalanced} unbalanced frames); trim the trial to the frames on the plates, or process it "
                    "without --grf to have the feet's loads estimated.")
        where, median = " on the frames on the plates", plates.on_median_bw
        if not median > c.unbalanced_poor_bw:
            return [], poor
    check = ("the GRF file, the subject's mass and the capture's axes" if span is not None
             else "the capture's up and forward axes (--up-axis), its rate and the subject's mass")
    if median > c.unbalanced_failed_bw:
        return [f"the contacts leave a median {median:.0%} of body weight unbalanced{where} (failed above "
                f"{c.unbalanced_failed_bw:.0%}; contacts.csv residual_n): the body's motion and its supports disagree by "
                f"more than its whole weight, so its joint torques, contact forces and loads are wrong, {_ANGLES_MAY_DO}; "
                f"check {check}."], poor
    return [], poor + [f"the contacts leave a median {median:.0%} of body weight unbalanced{where} (limit "
                       f"{c.unbalanced_poor_bw:.0%}; contacts.csv residual_n): the "
                       f"{'measured forces, the supports' if span is not None else 'estimated supports'} and the "
                       f"body's motion disagree. Check {check}."]


#: a capture starting this long after its plates began is a cut of a longer recording (``_grf_reasons``), s
CUT_CAPTURE_START_S = 1.0


def _grf_reasons(span: Mapping[str, float], c: GateCriteria) -> list[str]:
    """Force plates that do not cover the capture, or last much longer than it (another trial's file)."""
    out = []
    grf_s, capture_s, coverage = float(span["grf_s"]), float(span["capture_s"]), float(span["coverage"])
    if coverage < c.grf_coverage_poor_share:
        out.append(f"the force plates cover {coverage:.0%} of the capture ({grf_s:.2f} s recorded for a {capture_s:.2f} s "
                   f"capture; limit {c.grf_coverage_poor_share:.0%}): outside it the feet carry no measured load. Check "
                   "that the GRF file is whole and belongs to this trial.")
    # a capture cut from a longer recording (it starts a second or more after the plates began, on its own
    # clock) is shorter than its plates by nature
    cut = float(span.get("capture_start_s", 0.0)) >= CUT_CAPTURE_START_S
    if not cut and c.grf_duration_ratio_poor > 0 and capture_s > 0 and grf_s > c.grf_duration_ratio_poor * capture_s + 1.0:
        out.append(f"the force plates recorded {grf_s:.1f} s for a {capture_s:.1f} s capture (more than "
                   f"{c.grf_duration_ratio_poor:g} x + 1 s): check that the GRF file belongs to this trial "
                   "(gate criterion grf_duration_ratio_poor, 0 to turn this off).")
    return out

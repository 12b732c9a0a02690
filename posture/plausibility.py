"""Does a capture fit the body it is said to be of? Checked where the data meet the model, before the fit.

A file in the wrong units (millimetres labelled metres), coordinates of 1e30 or a subject whose
stated stature is far from the markers' would otherwise be fitted, and its nonsense results
reported with a huge marker error. Three checks, each against the stated body:

- every coordinate lies within ``LAB_EXTENT_MAX_M`` of the lab origin (no capture volume is larger),
- the markers of one frame span at most ``EXTENT_MAX_STATURES`` statures (a standing body spans
  about one: 0.5-1.0 over the captures of ``data/mocap``),
- markers on the same segment lie as far apart as the model's markers of the subject's skeleton do:
  the median ratio over such pairs lies within ``PAIR_RATIO_RANGE`` (0.87-1.28 over the captures of
  ``data/mocap``; 1000 for millimetres read as metres).

``recorded_body_note`` compares the stated body with the one the file records (a Vicon C3D's
``PROCESSING:Bodymass`` and ``Height``): a warning, not a refusal, as the subject may have been
weighed again; a capture processed with another body gets the wrong segment masses and skeleton size.

``capture_problems`` lists what fails, ``check_capture`` raises a one-line ``CaptureError`` naming
the file, the values and the likely unit. ``posture process``, ``posture batch`` and
``posture gap kinematics`` run it (through ``analyse_trial`` and ``gap.read_trial``).
"""
from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

from skeletons.errors import CaptureError
from skeletons.skeleton import Skeleton

from .types import Capture

__all__ = ["LAB_EXTENT_MAX_M", "EXTENT_MAX_STATURES", "PAIR_RATIO_RANGE", "capture_problems", "check_capture",
           "check_stated_units", "body_warnings", "recorded_body_note", "segment_pair_ratio"]

#: no coordinate of a real capture lies farther from the lab origin, m
LAB_EXTENT_MAX_M = 100.0
#: largest span of one frame's skeleton markers, in statures
EXTENT_MAX_STATURES = 2.0
#: allowed median ratio measured / model distance of markers on one segment
PAIR_RATIO_RANGE = (0.5, 2.0)
#: model distance below which a marker pair is too close to compare, m
_PAIR_MIN_M = 0.05
#: frames sampled for the span (it is a median)
_SPAN_FRAMES = 50
#: stated and recorded body differ: mass by more than this share, stature by more than this, m (project choices:
#: a 5 % mass error scales every torque by 5 %; 3 cm is about a shoe and a day's stature change)
RECORDED_MASS_SHARE = 0.05
RECORDED_STATURE_M = 0.03
#: unit errors recognised from the ratio: (what the file probably holds, factor to metres)
_UNITS = (("millimetres", 1000.0), ("centimetres", 100.0), ("inches", 1 / 0.0254), ("decimetres", 10.0))


def _where(capture: Capture) -> str:
    return str(capture.source) if capture.source is not None else "capture"


def recorded_body_note(capture: Capture, stature_m: float, mass_kg: float) -> str | None:
    """A warning when the body given differs from the one the capture records (module docstring), else None."""
    body = capture.metadata.get("recorded_body") or {}
    h, m = body.get("stature_m"), body.get("mass_kg")
    off = []
    if m is not None and abs(mass_kg - m) > RECORDED_MASS_SHARE * m:
        off.append(f"{m:g} kg (given {mass_kg:g} kg)")
    if h is not None and abs(stature_m - h) > RECORDED_STATURE_M:
        off.append(f"{h:.3f} m (given {stature_m:.3f} m)")
    if not off:
        return None
    return (f"{Path(_where(capture)).name} records the subject as {' and '.join(off)} (C3D PROCESSING:Bodymass, "
            "Height): the torques scale with the mass and the skeleton with the stature. If the file's values are "
            "this subject's, pass them (--stature, --mass, or the manifest's columns); from Python, "
            f"Subject({h if h is not None else stature_m:g}, {m if m is not None else mass_kg:g}, ...).")


def body_warnings(capture: Capture, subject) -> list[str]:
    """``recorded_body_note`` of a ``Subject`` as the warnings list of process, gap kinematics and calibrate."""
    note = recorded_body_note(capture, subject.stature_m, subject.mass_kg)
    return [] if note is None else [f"subject: {note}"]


def segment_pair_ratio(capture: Capture, skeleton: Skeleton) -> tuple[float | None, int]:
    """Median over marker pairs on one segment of measured / model distance, and the number of pairs."""
    model = skeleton.marker_positions(skeleton.neutral_q())
    labels = [l for l in capture.labels if l in skeleton.marker_frames]
    ratios = []
    for a, b in itertools.combinations(labels, 2):
        if skeleton.marker_segments.get(a) != skeleton.marker_segments.get(b):
            continue
        d_model = float(np.linalg.norm(model[a] - model[b]))
        if d_model < _PAIR_MIN_M:
            continue
        d = np.linalg.norm(capture.marker(a) - capture.marker(b), axis=1)
        d = d[np.isfinite(d)]
        if d.size:
            ratios.append(float(np.median(d)) / d_model)
    return (float(np.median(ratios)) if ratios else None), len(ratios)


def _span_m(capture: Capture, skeleton: Skeleton) -> float | None:
    """Median over sampled frames of the largest extent (x, y or z) of the skeleton's markers, m."""
    cols = [i for i, l in enumerate(capture.labels) if l in skeleton.marker_frames] or list(range(capture.n_markers))
    step = max(1, capture.n_frames // _SPAN_FRAMES)
    spans = []
    for frame in capture.positions_m[::step, cols]:
        x = frame[np.isfinite(frame).all(axis=1)]
        if len(x) > 1:
            spans.append(float(np.max(x.max(axis=0) - x.min(axis=0))))
    return float(np.median(spans)) if spans else None


def _unit_hint(ratio: float, capture: Capture) -> str:
    """What to fix: the unit the user gave (``--units``) when one was given, else the file's header."""
    md = capture.metadata
    if md.get("units_given"):
        found = md.get("units_found")
        used = str(md.get("units_used"))
        fix = f": the unit {used} was given (--units or a manifest's units column)" + (
            f" and the file says {found!r}; drop the given unit" if found and found.strip().lower() != used.lower()
            else "; give the file's real unit" if not found
            else " as the file says; check the file's data and the subject's stature")
    else:
        fix = ": fix the file's units (TRC Units, C3D POINT:UNITS)"
    for name, factor in _UNITS:
        if factor / 1.5 < ratio < factor * 1.5:
            return f" The coordinates look like {name} read as metres{fix}."
        if factor / 1.5 < 1 / ratio < factor * 1.5:
            return f" The coordinates look like metres read as {name}{fix}."
    return " Check the file's units and the subject's stature."


def capture_problems(capture: Capture, skeleton: Skeleton) -> list[str]:
    """What makes ``capture`` implausible for ``skeleton``'s body: one sentence each (empty when plausible)."""
    stature = skeleton.subject.stature_m
    pos = capture.positions_m
    if capture.n_frames == 0:
        return ["the capture has no frames. Export it again with its marker data."]
    finite = pos[np.isfinite(pos)]
    if finite.size == 0:
        return ["no marker has a sample (every coordinate is missing). Check the file with 'posture inspect'."]
    with np.errstate(over="ignore", invalid="ignore"):  # coordinates of 1e200 are reported, not warned about
        ratio, pairs = segment_pair_ratio(capture, skeleton)
        span = _span_m(capture, skeleton)
    lo, hi = PAIR_RATIO_RANGE
    if ratio is not None and not lo <= ratio <= hi:
        return [f"markers on the same segment are {ratio:.3g} times as far apart as on the skeleton of a "
                f"{stature:.2f} m subject (median of {pairs} pairs; {lo:g}-{hi:g} expected)." + _unit_hint(ratio, capture)]
    far = float(np.abs(finite).max())
    if far > LAB_EXTENT_MAX_M:
        return [f"coordinates reach {far:.3g} m from the lab origin; no capture volume is larger than "
                f"{LAB_EXTENT_MAX_M:.0f} m. Check the file's units and data with 'posture inspect'."]
    if span is not None and span > EXTENT_MAX_STATURES * stature:
        return [f"the markers of one frame span {span:.3g} m, {span / stature:.3g} statures of the stated "
                f"{stature:.2f} m (at most {EXTENT_MAX_STATURES:g} expected)." + _unit_hint(span / stature, capture)]
    return []


def check_capture(capture: Capture, skeleton: Skeleton) -> None:
    """Raise a one-line CaptureError when ``capture`` does not fit ``skeleton``'s body (``capture_problems``)."""
    problems = capture_problems(capture, skeleton)
    if problems:
        raise CaptureError(f"{_where(capture)}: {' '.join(problems)}")


#: how to lift a contradicted unit: the capture's own --units (``units=`` of ``process_trial`` and ``read_capture``)
UNITS_FIX = "Pass --units (units= from Python) to confirm the unit, or correct the file's header."


def check_stated_units(capture: Capture, *, what: str = "no result is computed", fix: str = UNITS_FIX) -> None:
    """Raise a one-line CaptureError when the reader replaced the file's stated length unit by the one
    its markers fit (``Capture.metadata["units_overruled"]``: a TRC in mm labelled m); the caller's
    ``units`` confirms a unit and lifts it. ``posture gap kinematics`` refuses such files;
    ``posture process`` computes them and fails the trial (``posture.quality``)."""
    overruled = capture.metadata.get("units_overruled")
    if overruled:
        raise CaptureError(f"{str(overruled).rstrip('.')}; {what} from a file whose stated unit its data contradict. {fix}")


def read_plausible(path, skeleton: Skeleton, *, up_axis: str | None = None, units: str | None = None,
                   what: str = "no result is computed", fix: str = UNITS_FIX) -> Capture:
    """Read a capture and refuse it (one-line CaptureError) when its stated unit was overruled
    (``check_stated_units``) or it does not fit ``skeleton``'s body (``check_capture``): the reading
    of a trial that only informs another (a held-out fold, hips located on it)."""
    from .io import read_capture

    capture = read_capture(path, up_axis=up_axis, units=units)
    check_stated_units(capture, what=what, fix=fix)
    check_capture(capture, skeleton)
    return capture

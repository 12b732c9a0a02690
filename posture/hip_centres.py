"""The legs' placement on the pelvis located on motion: each hip joint, with its whole leg, moved to
where a trial's markers put it relative to the pelvis markers.

A static trial places each hip where the anthropometric landmark table puts it in the scaled
pelvis (``posture.scale``). The leg markers of a motion can disagree: on the three sit-to-stand
trials of the AddBiomechanics subject bundled in data/mocap, the gap diagnosis's joint-centre
candidate asks for the right hip 22.6-25.7 mm from the static trial's, in the same direction on
each trial (measured, stop 28: STS1 (-14.7, -13.0, -16.6) mm, STSweakLegs1 (-11.2, -13.9, -13.9),
STSAsym1 (-12.4, -10.8, -18.3), pelvis frame).

What moves is the hip joint's placement in the pelvis frame, and with it the whole leg: the thigh,
shank and foot markers and joint centres live in their own segments' frames and ride along (the
same model as the gap's ``joint_centre`` effect). This is **not a functional hip centre** (a new
centre of rotation with the leg's markers kept where the static trial saw them, as a laboratory's
functional hip calibration finds, e.g. Motek HBM2 reference manual, 2018, section 3.2): the leg is
translated against the pelvis markers, so the static trial fits worse afterwards (on Subject4,
0.28 -> 5.6 mm RMS; ``HipLocation.static_rms_m``). It absorbs whatever displaces the legs against
the pelvis markers between the static trial and the motion: a hip centre the table misplaced, or
pelvis markers that slide on the skin when the subject sits (which these markers cannot tell apart).
A centre-of-rotation fit was tried on STS1 (stop 28 review) and put the lateral component at the
5 cm bound: sit-to-stand turns the hip almost only about its lateral axis, which leaves the centre's
place along that axis undetermined.

Method: the placements (three numbers per side, pelvis frame) minimise the markers' residual
distances over frames sampled across the given trials, the posture of every frame refitted for
each trial value (bounded least squares, scipy ``least_squares``; the scale fit of ``posture.scale``
refits the static pose the same way). A placement that ends on the bound is refused. The result is
a new skeleton built with ``joint_centres=`` (``skeletons.build_skeleton``).

Use trials other than the one being judged when the hip's place is the question (the gap
diagnosis): a trial fitted with hips located on itself has had its own hip error absorbed.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
from scipy.optimize import least_squares

from skeletons.anthropometry import segment_table
from skeletons.errors import CaptureError, FitError
from skeletons.landmarks import read_landmarks
from skeletons.skeleton import Skeleton

from .fit import fit
from .hashing import file_block
from .scale import rebuilt
from .types import Capture

__all__ = ["HipLocation", "locate_hip_centres", "locate_on_files", "require_static", "with_hip_centres", "SIDES",
           "BOUND_M"]

SIDES = ("l", "r")
#: each hip may move this far from the static trial's along each pelvis axis, m
BOUND_M = 0.05
#: frames sampled per trial (evenly over the frames where the hip's markers are seen)
N_FRAMES = 60
#: thigh markers a side needs in a sampled frame (a thigh cluster, or a thigh and a knee marker)
MIN_THIGH_MARKERS = 2
#: residual evaluations of the search (each refits every sampled frame)
MAX_NFEV = 60
#: a placement this close to BOUND_M (m) is on the bound: refused
AT_BOUND_M = 0.001


@dataclass(frozen=True)
class HipLocation:
    """Hips located on motion: the skeleton built with them, each side's move from the skeleton's hip
    (m, pelvis frame), the RMS marker residual over the sampled frames before and after, and (when a
    static trial was given) the static trial's RMS residual before and after."""

    skeleton: Skeleton
    shift_m: dict[str, tuple[float, float, float]]
    rms_before_m: float
    rms_after_m: float
    frames: int
    trials: tuple[str, ...]
    static_rms_m: tuple[float, float] | None = None

    def lines(self) -> list[str]:
        out = [f"hips located on {self.frames} frames of {', '.join(self.trials)}: marker RMS "
               f"{1000 * self.rms_before_m:.1f} -> {1000 * self.rms_after_m:.1f} mm"
               + ("" if self.static_rms_m is None else
                  f"; the static trial's {1000 * self.static_rms_m[0]:.1f} -> {1000 * self.static_rms_m[1]:.1f} mm "
                  "(the legs move with the hips)")]
        for side, v in self.shift_m.items():
            out.append(f"  hip_{side} moved ({', '.join(f'{1000 * x:+.1f}' for x in v)}) mm in the pelvis frame, "
                       f"{1000 * float(np.linalg.norm(v)):.1f} mm")
        return out

    def to_dict(self) -> dict:
        """The numbers of the ``hips`` block of summary.json and of a gap diagnosis (``locate_on_files``
        adds the trials' files)."""
        return {"frames": self.frames, "shift_m": {k: list(v) for k, v in self.shift_m.items()},
                "rms_before_m": self.rms_before_m, "rms_after_m": self.rms_after_m,
                "static_rms_before_m": None if self.static_rms_m is None else self.static_rms_m[0],
                "static_rms_after_m": None if self.static_rms_m is None else self.static_rms_m[1]}


def _hip_positions(skeleton: Skeleton) -> dict[str, np.ndarray]:
    """Each hip centre's position in the pelvis frame as ``skeleton`` has it, m."""
    model = skeleton.model
    return {s: np.array(model.jointPlacements[skeleton.joint_ids(f"hip_{s}")[0]].translation, float) for s in SIDES}


def with_hip_centres(skeleton: Skeleton, shift_m: dict[str, Sequence[float]], *, tables: tuple | None = None) -> Skeleton:
    """``skeleton`` with each named hip (``'l'``, ``'r'``) moved by ``shift_m`` (m, pelvis frame), its
    leg with it; scale, marker offsets, girdle and other located centres kept (``posture.scale.rebuilt``,
    whose ``tables`` this passes on: calibrated segment masses are not kept, apply them after)."""
    if not shift_m:
        return skeleton
    at = _hip_positions(skeleton)
    return rebuilt(skeleton, centres={f"hip_{side}": at[side] + np.asarray(v, float) for side, v in shift_m.items()},
                   tables=tables)


def _sampled(capture: Capture, skeleton: Skeleton, sides: Sequence[str], n: int) -> Capture:
    """``n`` frames of ``capture`` spread over those where every side's thigh is seen."""
    seen = {}
    for side in sides:
        thigh = [i for i, l in enumerate(capture.labels) if skeleton.marker_segments.get(l) == f"thigh_{side}"]
        seen[side] = (~capture.missing[:, thigh]).sum(axis=1) >= MIN_THIGH_MARKERS
    good = np.flatnonzero(np.logical_and.reduce(list(seen.values())))
    if len(good) < 10:
        lacking = [f"thigh_{s}" for s, m in seen.items() if m.sum() < 10]
        raise FitError(f"{capture.source or 'capture'}: {len(good)} frames show {MIN_THIGH_MARKERS} thigh markers on "
                       f"each side ({', '.join(lacking) or 'not on both at once'}); locating the "
                       "hips needs a motion trial with the thigh markers seen. Pick another trial of the subject.")
    idx = good[np.linspace(0, len(good) - 1, min(n, len(good))).astype(int)]
    return replace(capture, positions_m=capture.positions_m[idx], filled=capture.filled[idx],
                   metadata=dict(capture.metadata))


def _rms(r: np.ndarray, present: np.ndarray) -> float:
    return float(np.sqrt(np.mean(r[present] ** 2)))


def _static_rms(static: Capture, skeleton: Skeleton) -> float:
    """RMS marker residual of ``skeleton`` fitted to every frame of the static trial, m."""
    return float(np.sqrt(np.nanmean(fit(static, skeleton, register=False).residuals_m ** 2)))


def locate_hip_centres(skeleton: Skeleton, captures: Sequence[Capture], *, sides: Sequence[str] = SIDES,
                       n_frames: int = N_FRAMES, static: Capture | None = None) -> HipLocation:
    """Locate the hips of ``skeleton`` on the motion of ``captures`` (trials of the same subject);
    ``static``: the static trial, to report how much worse it fits afterwards.

    Raises
    ------
    FitError
        No trial, an unknown side, a trial whose thigh markers are seen in too few frames, or a
        placement on the bound (the trials ask for a leg further than ``BOUND_M`` from the static
        trial's: another subject's trial, or markers renamed).
    """
    sides = tuple(sides)
    if not captures:
        raise FitError("locate_hip_centres: no trial given. Give one or more motion trials of the subject.")
    if not sides or any(s not in SIDES for s in sides):
        raise FitError(f"locate_hip_centres: sides {sides!r}; use 'l', 'r' or both.")
    samples = [_sampled(c, skeleton, sides, n_frames) for c in captures]

    def shifts(x: np.ndarray) -> dict[str, np.ndarray]:
        return {s: x[3 * i:3 * i + 3] for i, s in enumerate(sides)}

    tables = (segment_table(skeleton.subject), read_landmarks())  # read once for the search's rebuilds

    def residuals(x: np.ndarray) -> np.ndarray:
        sk = with_hip_centres(skeleton, shifts(x), tables=tables) if np.any(x) else skeleton
        return np.concatenate([np.nan_to_num(fit(c, sk, register=False).residuals_m).ravel() for c in samples])

    x0 = np.zeros(3 * len(sides))
    r0 = residuals(x0)
    sol = least_squares(residuals, x0, bounds=(-BOUND_M, BOUND_M), x_scale=0.01, diff_step=0.005,
                        max_nfev=MAX_NFEV)
    names = tuple(str(getattr(c.source, "name", None) or "capture") for c in captures)
    on_bound = [f"hip_{s}" for s, v in shifts(sol.x).items() if np.any(np.abs(v) > BOUND_M - AT_BOUND_M)]
    if on_bound:
        raise FitError(f"{', '.join(names)}: {', '.join(on_bound)} would move {1000 * BOUND_M:.0f} mm or more from the "
                       "static trial's (on the bound): these trials' legs do not sit on this skeleton's pelvis. "
                       "Check that they are trials of this subject, with the static trial's marker names.")
    present = r0 != 0.0
    located = with_hip_centres(skeleton, shifts(sol.x), tables=tables)
    static_rms = None if static is None else (_static_rms(static, skeleton), _static_rms(static, located))
    return HipLocation(located, {s: tuple(float(v) for v in d) for s, d in shifts(sol.x).items()},
                       _rms(r0, present), _rms(sol.fun, present), sum(c.n_frames for c in samples), names, static_rms)


def require_static(paths: Sequence, static) -> None:
    """One-line CaptureError when hips are to be located without the subject's static trial: without
    it the skeleton does not know the trials' thigh cluster markers."""
    if paths and static is None:
        raise CaptureError(f"{paths[0]}: locating the hips needs the subject's static trial, which places the "
                           "trials' thigh markers on the skeleton. Give the static trial (--static, or a "
                           "manifest's static column).")


def locate_on_files(skeleton: Skeleton, paths: Sequence, *, static, up_axis: str | None = None,
                    units: str | None = None, read: Mapping | None = None, static_capture: Capture | None = None,
                    static_limit: float | None = None) -> tuple[HipLocation, dict]:
    """``locate_hip_centres`` on trial files (each read and checked, ``posture.plausibility.read_plausible``;
    ``read`` maps resolved paths to captures already read; ``static_capture`` the static trial when it is),
    with the static trial's cost; returns the location and its record (``to_dict`` with the trials' ``file`` and ``sha256``). A trial that is not the
    static trial's subject is refused (``posture.static_match``, over ``static_limit``: default the bundled
    gate's)."""
    from .io import read_capture
    from .plausibility import read_plausible
    from .static_match import require_same_subject

    require_static(paths, static)
    read = dict(read or {})
    fix = "Correct the file's header: --units states the capture's unit and applies to every trial given with it."
    captures = [read[Path(p).resolve()] if Path(p).resolve() in read else
                read_plausible(p, skeleton, up_axis=up_axis, units=units, what="no hip is located", fix=fix)
                for p in paths]
    if static_capture is None:
        static_capture = read_capture(static, up_axis=up_axis)
    require_same_subject(static_capture, zip(paths, captures),
                         fix="Give other trials of this subject as --hips-from (manifest column hips_from), and "
                             "check that --static is this subject's.", limit=static_limit)
    located = locate_hip_centres(skeleton, captures, static=static_capture)
    return located, {"trials": [file_block(p) for p in paths], **located.to_dict()}

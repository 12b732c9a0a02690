"""Explain the frames of a fit whose largest marker error is large: which markers, the likely cause.

A frame whose worst marker is farther than ``WARN_ERROR_M`` from the model is never left silent:
consecutive such frames are grouped, and each group gets one line naming its frames and times,
the peak error, the markers beyond the limit and what the fit saw there (frames that did not
converge, joints held at a range limit, a marker trajectory that jumps between two frames, too
few markers, or otherwise markers moving on their segment more than a rigid segment allows).
"""
from __future__ import annotations

import numpy as np

from skeletons.skeleton import Skeleton

__all__ = ["large_error_warnings", "WARN_ERROR_M"]

#: a frame whose largest marker error exceeds this is explained, m
WARN_ERROR_M = 0.10
#: bad frames closer than this many frames apart are one group
MERGE_GAP = 3
#: groups listed one by one (the worst ones), the rest in one line
MAX_GROUPS = 6
#: a marker moving more than this between two consecutive frames has jumped (a swap or a mislabel), m
JUMP_M = 0.05
#: segments whose pose the others hang from: fewer than ANCHOR_MARKERS of their own markers in a bad
#: frame is named as a cause (the racing propulsion capture's sternum marker is missing in 97 % of frames)
ANCHORED_SEGMENTS = ("thorax",)
ANCHOR_MARKERS = 2
#: a coordinate within this of its range limit is at the limit, rad
AT_LIMIT_RAD = 1e-6


def _groups(bad: np.ndarray) -> list[tuple[int, int]]:
    """[(first, last)] frame ranges of ``bad`` (T,) bool, merging gaps under MERGE_GAP frames."""
    idx = np.flatnonzero(bad)
    if not idx.size:
        return []
    breaks = np.flatnonzero(np.diff(idx) > MERGE_GAP)
    starts = np.r_[idx[0], idx[breaks + 1]]
    ends = np.r_[idx[breaks], idx[-1]]
    return list(zip(starts.tolist(), ends.tolist()))


def _at_limits(skeleton: Skeleton, q: np.ndarray) -> list[str]:
    model = skeleton.model
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    out = []
    for j in range(2, model.njoints):
        i = model.joints[j].idx_q
        if q[i] <= lo[i] + AT_LIMIT_RAD or q[i] >= hi[i] - AT_LIMIT_RAD:
            out.append(model.names[j])
    return out


def _unanchored(labels, segments, R_peak: np.ndarray) -> list[str]:
    """Trunk segments with fewer than ANCHOR_MARKERS markers of their own present at a frame."""
    out = []
    for seg in ANCHORED_SEGMENTS:
        own = [i for i, l in enumerate(labels) if segments.get(l) == seg]
        here = int(np.isfinite(R_peak[own]).sum()) if own else 0
        if here < ANCHOR_MARKERS:
            out.append(f"the {seg} has {here} marker{'s' if here != 1 else ''} of its own in this frame "
                       f"({len(own)} in the fit): its pose rests on the segments around it")
    return out


def _causes(skeleton: Skeleton, labels, Q, R, conv, X, a: int, b: int, offenders: list[str],
            segments=None) -> list[str]:
    causes = []
    n = b - a + 1
    failed = int((~conv[a: b + 1]).sum())
    if failed > n // 2:
        causes.append(f"the fit did not converge on {failed} of {n} frames")
    peak = a + int(np.nanargmax(np.nanmax(np.nan_to_num(R[a: b + 1], nan=0.0), axis=1)))
    limits = _at_limits(skeleton, Q[peak])
    if limits:
        causes.append(f"joints at their range limit ({', '.join(limits[:4])}{', ...' if len(limits) > 4 else ''}): "
                      "the motion goes beyond the model's range or a marker pulls it there")
    cols = [labels.index(l) for l in offenders]
    lo, hi = max(a - 1, 0), min(b + 1, X.shape[0] - 1)
    with np.errstate(invalid="ignore"):
        steps = np.linalg.norm(np.diff(X[lo: hi + 1][:, cols], axis=0), axis=2)
    jumped = [l for l, s in zip(offenders, np.nanmax(np.nan_to_num(steps, nan=0.0), axis=0) if steps.size else [])
              if s > JUMP_M]
    if jumped:
        causes.append(f"the trajectory of {', '.join(jumped)} jumps by more than {JUMP_M * 100:.0f} cm between two "
                      "frames (a swapped or mislabelled marker)")
    if segments is not None:
        causes += _unanchored(labels, segments, R[peak])
    present = int(np.isfinite(R[peak]).sum())
    if present < 0.5 * len(labels):
        causes.append(f"only {present} of {len(labels)} markers are present")
    if not causes:
        causes.append(f"{', '.join(offenders)} move on their segment more than a rigid segment allows "
                      "(skin or cluster motion, a degree of freedom the model lacks, or a mislabelled marker)")
    return causes


def large_error_warnings(skeleton: Skeleton, labels, Q: np.ndarray, R: np.ndarray, conv: np.ndarray,
                         X: np.ndarray, time_s: np.ndarray, *, limit_m: float = WARN_ERROR_M,
                         segments=None) -> tuple[str, ...]:
    """One line per group of frames whose largest marker error exceeds ``limit_m``.

    Parameters: the fit's marker labels (M), postures Q (T, nq), residuals R (T, M) m (NaN where
    missing), converged (T,), the measured markers X (T, M, 3) m and the frame times (T,) s;
    ``segments``, label -> its segment, names a thorax with too few markers of its own.
    """
    labels = list(labels)
    worst = np.nanmax(np.nan_to_num(R, nan=0.0), axis=1) if R.size else np.zeros(len(Q))
    groups = _groups(worst > limit_m)
    if not groups:
        return ()
    peaks = [float(worst[a: b + 1].max()) for a, b in groups]
    order = sorted(range(len(groups)), key=lambda g: -peaks[g])
    shown = sorted(order[:MAX_GROUPS])
    lines = []
    for g in shown:
        a, b = groups[g]
        over = np.nan_to_num(R[a: b + 1], nan=0.0) > limit_m
        counts = over.sum(axis=0)
        offenders = [labels[i] for i in np.argsort(-counts) if counts[i]][:4]
        peak_frame = a + int(np.argmax(worst[a: b + 1]))
        peak_marker = labels[int(np.nanargmax(np.nan_to_num(R[peak_frame], nan=0.0)))]
        n = b - a + 1
        where = f"frame {a}" if n == 1 else f"frames {a}-{b}"
        listed = ", ".join(f"{labels[i]} {counts[i]}" for i in np.argsort(-counts)[:4] if counts[i])
        lines.append(
            f"{where} ({time_s[a]:.2f}-{time_s[b]:.2f} s, {int((worst[a: b + 1] > limit_m).sum())} frames): "
            f"marker error up to {peaks[g] * 100:.1f} cm ({peak_marker}); over {limit_m * 100:.0f} cm: {listed} "
            f"(frames); likely: {'; '.join(_causes(skeleton, labels, Q, R, conv, X, a, b, offenders, segments))}."
        )
    rest = [g for g in order[MAX_GROUPS:]]
    if rest:
        n_frames = sum(int((worst[groups[g][0]: groups[g][1] + 1] > limit_m).sum()) for g in rest)
        lines.append(f"{len(rest)} more groups of frames ({n_frames} frames) with a marker error over "
                     f"{limit_m * 100:.0f} cm, up to {max(peaks[g] for g in rest) * 100:.1f} cm.")
    return tuple(lines)

"""Detect the seated frames of a trial from its joint angles.

A frame is seated when the knees are bent and the hips flexed as on a seat: the mean of the
left and right included knee angles is below ``KNEE_MAX_DEG`` (125 deg; standing is ~170-180,
the driving-comfort ranges end at 135-145) and the mean trunk-thigh angle below
``TRUNK_THIGH_MAX_DEG`` (135 deg; standing ~175). Runs shorter than ``MIN_DURATION_S`` are
dropped, so a sit-to-stand transition or a squat passing through the thresholds is not
counted. A side whose angle is NaN is ignored; a frame with neither side is not seated.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["seated_mask", "KNEE_MAX_DEG", "TRUNK_THIGH_MAX_DEG", "MIN_DURATION_S"]

KNEE_MAX_DEG = 125.0
TRUNK_THIGH_MAX_DEG = 135.0
MIN_DURATION_S = 0.5


def _side_mean(table: pd.DataFrame, angle: str) -> np.ndarray:
    cols = [c for c in (f"{angle}_l_deg", f"{angle}_r_deg") if c in table]
    values = table[cols].to_numpy(float) if cols else np.full((len(table), 1), np.nan)
    finite = np.isfinite(values)
    count = finite.sum(axis=1)
    total = np.where(finite, values, 0.0).sum(axis=1)
    return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def _drop_short_runs(mask: np.ndarray, min_frames: int) -> np.ndarray:
    out = mask.copy()
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(int), 0]))
    for start, stop in zip(edges[::2], edges[1::2]):
        if stop - start < min_frames:
            out[start:stop] = False
    return out


def seated_mask(angles_table: pd.DataFrame, *, knee_max_deg: float = KNEE_MAX_DEG,
                trunk_thigh_max_deg: float = TRUNK_THIGH_MAX_DEG,
                min_duration_s: float = MIN_DURATION_S) -> np.ndarray:
    """(T,) bool: True on seated frames of an angles table (``posture.angles.joint_angles``)."""
    knee = _side_mean(angles_table, "knee")
    hip = _side_mean(angles_table, "trunk_thigh")
    with np.errstate(invalid="ignore"):
        mask = (knee < knee_max_deg) & (hip < trunk_thigh_max_deg)
    t = angles_table["time_s"].to_numpy(float) if "time_s" in angles_table else np.arange(len(mask))
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    return _drop_short_runs(mask, max(1, int(round(min_duration_s / dt))))

"""C3D through ezc3d: the reading done inside the guarded worker, and the writer.

``read_c3d_fields`` runs in a separate process (``posture._c3d_guard``) because a malformed
parameter section can crash ezc3d itself; it returns plain picklable values only.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

#: POINT groups in which Vicon lists model outputs stored as points (not markers)
MODEL_OUTPUT_GROUPS = ("ANGLES", "FORCES", "MOMENTS", "POWERS")


def _param(params: dict, group: str, name: str) -> list:
    try:
        value = params[group][name]["value"]
    except (KeyError, TypeError):
        return []
    return list(np.atleast_1d(value)) if not isinstance(value, list) else value


def _labels(point: dict) -> list[str]:
    """POINT:LABELS, LABELS2, LABELS3 ... joined (files with > 255 points split them)."""
    out = [str(l) for l in point.get("LABELS", {}).get("value", [])]
    k = 2
    while f"LABELS{k}" in point:
        out += [str(l) for l in point[f"LABELS{k}"]["value"]]
        k += 1
    return out


def _manufacturer(params: dict) -> str:
    group = {k.upper(): v for k, v in params.get("MANUFACTURER", {}).items() if isinstance(v, dict)}
    parts = []
    for key in ("COMPANY", "SOFTWARE"):
        value = group.get(key, {}).get("value", [])
        if len(value) and str(value[0]).strip():
            parts.append(str(value[0]).strip())
    return " / ".join(parts) if parts else "unknown"


def read_c3d_fields(path: str) -> dict[str, Any]:
    """Everything ``posture.capture`` needs from a C3D, as numpy arrays, strings and numbers."""
    import ezc3d

    c = ezc3d.c3d(path, extract_forceplat_data=False)
    params = c["parameters"]
    point = params.get("POINT", {})
    points = np.asarray(c["data"]["points"], dtype=float)           # (4, N, T), file units
    residuals = np.asarray(c["data"]["meta_points"]["residuals"], dtype=float) if points.shape[1] else np.empty((1, 0, points.shape[2]))
    used = _param(params, "POINT", "USED")
    n_used = int(used[0]) if used else points.shape[1]
    labels = _labels(point)
    units = _param(params, "POINT", "UNITS")
    return {
        "positions": np.ascontiguousarray(points[:3].transpose(2, 1, 0)),   # (T, N, 3)
        "residuals": np.ascontiguousarray(residuals[0].T),                 # (T, N)
        "labels": labels,
        "n_used": n_used,
        "rate_hz": float(c["header"]["points"]["frame_rate"]),
        "first_frame": int(c["header"]["points"]["first_frame"]),
        "units": str(units[0]).strip() if units else None,
        "x_screen": str(_param(params, "POINT", "X_SCREEN")[0]) if _param(params, "POINT", "X_SCREEN") else None,
        "y_screen": str(_param(params, "POINT", "Y_SCREEN")[0]) if _param(params, "POINT", "Y_SCREEN") else None,
        "model_outputs": sorted({str(n).strip() for g in MODEL_OUTPUT_GROUPS for n in _param(params, "POINT", g)}),
        "vendor": _manufacturer(params),
        "analog_channels": int(np.asarray(c["data"]["analogs"]).shape[1]),
        "analog_rate_hz": float(c["header"]["analogs"]["frame_rate"]),
    }


def write_c3d_file(path: Path, labels: list[str], positions_mm: np.ndarray, rate_hz: float, first_frame: int = 0) -> None:
    """Write markers (T, M, 3) in mm as a float C3D, z up; NaN samples get residual -1."""
    import ezc3d

    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [float(rate_hz)]
    c["parameters"]["POINT"]["LABELS"]["value"] = list(labels)
    c["parameters"]["POINT"]["DESCRIPTIONS"]["value"] = [""] * len(labels)
    c["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    c.add_parameter("POINT", "X_SCREEN", ["+X"])
    c.add_parameter("POINT", "Y_SCREEN", ["+Z"])
    c.add_parameter("MANUFACTURER", "COMPANY", ["posture"])
    c.add_parameter("MANUFACTURER", "SOFTWARE", ["posture.capture.write_c3d"])
    n_frames, n_markers = positions_mm.shape[:2]
    pts = np.ones((4, n_markers, n_frames))
    pts[:3] = positions_mm.transpose(2, 1, 0)
    missing = np.isnan(pts[:3]).any(axis=0)
    pts[:3, missing] = 0.0
    c["data"]["points"] = pts
    residuals = np.where(missing, -1.0, 0.0)[np.newaxis]
    c["data"]["meta_points"] = {"residuals": residuals, "camera_masks": np.zeros((7, n_markers, n_frames), bool)}
    c["header"]["points"]["first_frame"] = int(first_frame)
    c.write(str(path))

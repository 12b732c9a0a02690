"""Measured ground reaction forces: OpenSim GRF ``.mot`` tables and C3D force platforms, in lab axes."""
from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pandas as pd

from skeletons.errors import CaptureError

from ._frames import OPENSIM_TO_PROJECT
from ._units import unit_scale
from .mot import read_mot

__all__ = ["OPENSIM_TO_LAB", "read_grf"]

#: OpenSim ground (x forward, y up, z right) -> lab (x forward, y left, z up), column vectors
OPENSIM_TO_LAB = OPENSIM_TO_PROJECT


def read_grf(grf: str | os.PathLike | pd.DataFrame, *, rotation: np.ndarray | None = None) -> tuple[np.ndarray, list[dict[str, np.ndarray]]]:
    """Force plates of a GRF table (OpenSim ``*_grf.mot``) or of a C3D: time and, per plate, lab-frame arrays.

    Columns ``<p>vx, <p>vy, <p>vz`` (force, N), ``<p>px..`` (centre of pressure, m) and, when
    present, ``<p>mx..`` or ``<p'>torque_x..`` (free moment, N.m). A ``.c3d`` path gives its force
    platforms (ezc3d: force on the body, centre of pressure, free moment) on the clock
    ``read_capture`` gives its markers: its first frame at the header's first frame / rate (1.47 s
    for a file starting at frame 148 at 100 Hz). ``rotation`` maps the file's axes to the lab
    (default ``OPENSIM_TO_LAB`` for a .mot, the y-up OpenSim ground; identity for a C3D).

    Returns
    -------
    time (N,), plates: list of {"name", "force" (N, 3), "point" (N, 3), "moment" (N, 3)}.
    """
    if not isinstance(grf, pd.DataFrame) and Path(grf).suffix.lower() == ".c3d":
        time, plates = _read_c3d_plates(Path(grf))
        R = np.eye(3) if rotation is None else np.asarray(rotation, float)
        for p in plates:
            for k in ("force", "point", "moment"):
                p[k] = p[k] @ R.T
        return time, plates
    table = grf if isinstance(grf, pd.DataFrame) else read_mot(grf)
    where = getattr(table, "attrs", {}).get("source", "GRF table") if isinstance(grf, pd.DataFrame) else Path(grf).name
    R = OPENSIM_TO_LAB if rotation is None else np.asarray(rotation, float)
    cols = set(table.columns)
    plates = []
    for col in table.columns:
        m = re.fullmatch(r"(.*)vx", str(col))
        if not m or not {f"{m[1]}v{a}" for a in "yz"} <= cols:
            continue
        stem = m[1]
        point_cols = [f"{stem}p{a}" for a in "xyz"]
        if not set(point_cols) <= cols:
            raise CaptureError(f"{where}: force {stem}v* has no centre-of-pressure columns {', '.join(point_cols)}. "
                               "Export the GRF with points (OpenSim ExternalLoads format).")
        moment_cols = next((c for c in ([f"{stem}m{a}" for a in "xyz"],
                                        [f"{stem.replace('force', 'torque')}{a}" for a in "xyz"]) if set(c) <= cols), None)
        arr = lambda names: table[names].to_numpy(float) @ R.T  # noqa: E731 (row vectors)
        plates.append({"name": stem.rstrip("_"), "force": arr([f"{stem}v{a}" for a in "xyz"]), "point": arr(point_cols),
                       "moment": arr(moment_cols) if moment_cols else np.zeros((len(table), 3))})
    if not plates:
        raise CaptureError(f"{where}: no force columns (<name>_vx, _vy, _vz with _px, _py, _pz) found. "
                           "Pass an OpenSim GRF .mot such as STS1_grf.mot.")
    if "time" not in cols:
        raise CaptureError(f"{where}: no 'time' column. A GRF .mot starts with a time column.")
    for p in plates:
        bad = ~np.isfinite(p["point"]).all(axis=1)
        p["point"][bad] = 0.0
        p["force"][~np.isfinite(p["force"]).all(axis=1)] = 0.0
        p["moment"][~np.isfinite(p["moment"]).all(axis=1)] = 0.0
    return table["time"].to_numpy(float), plates


def _read_c3d_plates(path: Path) -> tuple[np.ndarray, list[dict[str, np.ndarray]]]:
    """Force platforms of a C3D (ezc3d: force on the body, centre of pressure, free moment), file axes."""
    import ezc3d

    try:
        c3d = ezc3d.c3d(str(path), extract_forceplat_data=True)
    except Exception as exc:  # ezc3d raises bare RuntimeError/IOError for bad files
        raise CaptureError(f"{path.name}: force platforms cannot be read ({exc}). Export the forces as an "
                           "OpenSim GRF .mot and pass that.") from None
    platforms = c3d["data"].get("platform", [])
    rate = float(c3d["header"]["analogs"]["frame_rate"])
    if not platforms or rate <= 0 or platforms[0]["force"].shape[1] == 0:
        raise CaptureError(f"{path.name}: the C3D has no force platform data. Pass a GRF .mot or leave --grf out "
                           "to estimate the support.")
    plates = []
    for i, p in enumerate(platforms, start=1):
        pos = unit_scale(str(p["unit_position"]), path.name, what="force-plate position unit")
        mom = 1e-3 if str(p["unit_moment"]).strip().lower() == "nmm" else 1.0
        plates.append({"name": f"platform_{i}", "force": np.asarray(p["force"], float).T,
                       "point": np.asarray(p["center_of_pressure"], float).T * pos,
                       "moment": np.asarray(p["Tz"], float).T * mom})
    for p in plates:
        for k in ("force", "point", "moment"):
            p[k][~np.isfinite(p[k]).all(axis=1)] = 0.0
    n = plates[0]["force"].shape[0]
    first, point_rate = int(c3d["header"]["points"]["first_frame"]), float(c3d["header"]["points"]["frame_rate"])
    per_frame = rate / point_rate if point_rate > 0 else 0.0
    if per_frame >= 1 and per_frame == round(per_frame):  # whole samples per frame: the markers' times exactly
        return (first * round(per_frame) + np.arange(n)) / rate, plates
    return (first / point_rate if point_rate > 0 else 0.0) + np.arange(n) / rate, plates

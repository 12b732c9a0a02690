"""What a format reader hands to ``posture.io.capture``: marker data in the file's own units and axes."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class RawCapture:
    """Markers as stored in a file, before units, axes and names are made the project's.

    ``positions`` is (T, M, 3) in the file's units and axes, NaN where missing (the reader has
    already applied its format's own missing-data rule, e.g. C3D residual < 0).
    """

    format: str                      # "c3d", "trc" or "csv"
    labels: list[str]
    positions: np.ndarray
    rate_hz: float
    units: str | None                # as written in the file ("mm", "m", "mete", ...), None if absent
    vendor: str = "unknown"
    reader: str = "posture"          # what read the file: "ezc3d 1.7.2", "c3d 0.6.0", "posture TRC reader", ...
    up_hint: str | None = None       # the file's own statement of its up axis ("+z", "+y", ...)
    up_hint_source: str = ""         # where up_hint comes from ("POINT:Y_SCREEN", "OpenSim TRC")
    first_frame: int = 0               # 0-based index of the first frame in the recording
    time_origin_s: float = 0.0         # the file's clock at frame 0 when it is not the frame numbers' (``Capture``)
    dropped: list[str] = field(default_factory=list)   # model outputs left out (not markers)
    notes: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)   # what the user must hear about (also in notes)
    extras: dict[str, Any] = field(default_factory=dict)

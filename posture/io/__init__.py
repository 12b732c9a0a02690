"""Capture I/O: marker files in, marker and coordinate files out, in the project's units and axes.

Everything that reads or writes a measurement file lives here, below the analysis modules
(fit, angles, torques, ...), which receive plain ``Capture`` values and tables:

- ``read_capture`` / ``write_trc`` / ``write_c3d`` / ``inspect_file`` (``capture.py``): C3D, TRC and
  wide CSV marker files; units and up axis converted here and only here (metres; x forward,
  y left, z up), every decision recorded in ``Capture.notes``;
- ``read_mot`` / ``write_mot`` (``mot.py``): OpenSim ``.mot`` / ``.sto`` tables;
- ``read_grf`` (``grf.py``): measured ground reaction forces (GRF ``.mot``, C3D force platforms);
- ``fill_gaps`` (``fill.py``): cubic-spline filling of short interior marker gaps.

The format readers (``_c3d``, ``_trc``, ``_wide_csv``) and their helpers (``_c3d_readers``: ezc3d and
the ``c3d`` package; ``_c3d_checks``: a reading against the header, the parameters and the file size;
``_c3d_guard``: the child process with its time and memory limits; ``_c3d_header``; ``_units``;
``_plausible``: a body's size, a capture volume, a frame rate; ``_duplicates``: labels a file repeats; ``_frames``;
``_raw``) are private to
this package. The names are
imported on first use, so a command that only reads a TRC file imports neither pandas nor scipy.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from skeletons.lazy import lazy_exports

#: public name -> module it lives in
_EXPORTS: dict[str, str] = {
    "FORMATS": ".capture", "CaptureWarning": ".capture", "inspect_file": ".capture", "read_capture": ".capture",
    "write_c3d": ".capture", "write_trc": ".capture", "fill_gaps": ".fill", "read_grf": ".grf",
    "read_mot": ".mot", "write_mot": ".mot",
}
__all__ = sorted(_EXPORTS)

if TYPE_CHECKING:  # for editors and type checkers; at run time the names are lazy
    from .capture import FORMATS, CaptureWarning, inspect_file, read_capture, write_c3d, write_trc
    from .fill import fill_gaps
    from .grf import read_grf
    from .mot import read_mot, write_mot


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, namespace=globals())

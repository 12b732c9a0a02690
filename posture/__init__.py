"""posture: seated-posture biomechanics, from capture files to a results folder and beyond.

The handful of calls a script needs, by task (each has an example in its docstring and in
``examples/``; the command line ``posture ...`` is built from the same calls):

Read
    read_capture(path)                  C3D / TRC / CSV markers -> ``Capture`` (m, x forward, z up)
    read_results(folder)                a results folder -> ``TrialResult`` (tolerant of missing files)

One trial
    skeleton_for(subject, static=...)   the subject's skeleton, personalised on a static trial
    analyse_trial(capture, skeleton)    fit, 20 angles, torques, contacts, comfort, vibration -> ``TrialResult``
    write_results(result, out_dir)      the results folder (docs/results.md), summary.json last
    process_trial(path, subject, out_dir=...)   all of the above in one call

Many trials
    read_manifest(csv or DataFrame) -> [Trial], run_batch(trials, out_dir, parquet=True)
                                        resumable, parallel, one folder per trial; tidy Parquet tables

Predict
    load_package(path), predict_posture(subject, package), prediction_result(prediction)

Modules for the rest: ``posture.io`` (capture files), ``posture.vibration`` (5-DOF model,
``LumpedModel``, ISO 2631-1 in ``posture.vibration.iso2631``), ``posture.gap`` (sim-to-real
diagnosis); the knowledge base is ``kb``, the viewer ``viewer``.

Values: ``Subject`` (from ``skeletons``), ``Capture``, ``Motion``, ``TrialResult``; every error the
project raises on purpose is a ``PostureError``. What a trial's analysis finds that its user should
know (held joints, frames not fitted, unbalanced contacts) is raised once as an ``AnalysisWarning``
and kept in its summary's ``warnings``; a reader's guesses are ``posture.io.CaptureWarning``.
``posture.__version__`` is the installed version.

>>> import posture
>>> from posture import Subject
>>> skeleton = posture.skeleton_for(Subject(1.75, 75.0, "male"))
>>> skeleton.model.name
'subject'

``import posture`` is cheap: the names above are imported when first used.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from skeletons.lazy import lazy_exports

#: public name -> module it lives in (imported on first use, so ``import posture`` stays cheap)
_EXPORTS: dict[str, str] = {
    "Subject": "skeletons.types",
    "PostureError": "skeletons.errors",
    "AnalysisWarning": "posture.process",
    "Capture": "posture.types",
    "Motion": "posture.types",
    "TrialResult": "posture.results",
    "read_capture": "posture.io",
    "read_results": "posture.results",
    "write_results": "posture.results",
    "skeleton_for": "posture.scale",
    "analyse_trial": "posture.process",
    "process_trial": "posture.process",
    "read_manifest": "posture.batch",
    "run_batch": "posture.batch",
    "Trial": "posture.batch",
    "load_package": "posture.package",
    "predict_posture": "posture.predict",
    "prediction_result": "posture.predict",
}
#: sub-packages reached as attributes (``posture.vibration``)
_SUBMODULES = ("io", "vibration", "gap")

__all__ = sorted(_EXPORTS) + list(_SUBMODULES)

if TYPE_CHECKING:  # for editors and type checkers; at run time the names are lazy
    from skeletons.errors import PostureError
    from skeletons.types import Subject

    from . import gap, io, vibration
    from .batch import Trial, read_manifest, run_batch
    from .io import read_capture
    from .package import load_package
    from .predict import predict_posture, prediction_result
    from .process import AnalysisWarning, analyse_trial, process_trial
    from .results import TrialResult, read_results, write_results
    from .scale import skeleton_for
    from .types import Capture, Motion


_lazy_getattr, __dir__ = lazy_exports(__name__, _EXPORTS, _SUBMODULES, namespace=globals())


def __getattr__(name: str):
    """The lazy names, and ``__version__`` from the installed metadata (read on first use: ``importlib.metadata``
    costs a few milliseconds that ``import posture`` does not pay)."""
    if name != "__version__":
        return _lazy_getattr(name)
    from importlib.metadata import PackageNotFoundError, version

    try:
        value = version(__name__)
    except PackageNotFoundError:  # a source tree that was never installed
        value = "0+unknown"
    globals()["__version__"] = value
    return value

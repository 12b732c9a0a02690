"""Sim-to-real gap diagnosis: where model and measurement disagree, which unmodelled effect causes it,
how far adding it closes the gap on held-out data.

- :func:`diagnose` (engine, domain-agnostic) on a :class:`Problem` of :class:`Candidate` models;
- :func:`vibration_case` / :func:`read_measurement`: the 5-DOF vibration domain;
- :func:`run_selftest` / :func:`score`: inject a known effect (or none), hide it, score the diagnosis;
- :func:`write_report`: Markdown report with plots.
"""
from .engine import Candidate as Candidate
from .engine import Diagnosis as Diagnosis
from .engine import Problem as Problem
from .engine import diagnose as diagnose
from .selftest import run_selftest as run_selftest
from .selftest import score as score
from .vibration_domain import read_measurement as read_measurement
from .vibration_domain import vibration_case as vibration_case

__all__ = ["Candidate", "Diagnosis", "Problem", "diagnose", "run_selftest", "score", "read_measurement",
           "vibration_case"]

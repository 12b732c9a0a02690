"""Sim-to-real gap diagnosis: where model and measurement disagree, which unmodelled effect causes it,
how far adding it closes the gap on held-out data.

- :func:`diagnose` (engine, domain-agnostic) on a :class:`Problem` of :class:`Candidate` models;
- :func:`vibration_case` / :func:`read_measurement`: the 5-DOF vibration domain;
- :func:`kinematics_case` / :func:`diagnose_kinematics` / :func:`read_trial`: the kinematics domain
  (a capture and its IK fit);
- :func:`run_selftest` / :func:`score`: inject a known effect (or none), hide it, score the diagnosis
  (``domain="vibration"`` or ``"kinematics"``);
- ``posture.gap.report.write_report`` / ``write_kinematics_report``: Markdown report with plots
  (not imported here: it loads matplotlib).
"""
from .engine import Candidate as Candidate
from .engine import Diagnosis as Diagnosis
from .engine import Problem as Problem
from .engine import diagnose as diagnose
from .kinematics_domain import KinematicsCase as KinematicsCase
from .kinematics_domain import diagnose_kinematics as diagnose_kinematics
from .kinematics_domain import kinematics_case as kinematics_case
from .kinematics_domain import read_trial as read_trial
from .selftest import run_selftest as run_selftest
from .selftest import score as score
from .vibration_domain import read_measurement as read_measurement
from .vibration_domain import vibration_case as vibration_case

__all__ = ["Candidate", "Diagnosis", "Problem", "diagnose", "run_selftest", "score", "read_measurement",
           "vibration_case", "KinematicsCase", "kinematics_case", "diagnose_kinematics", "read_trial"]

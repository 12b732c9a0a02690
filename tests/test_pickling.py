"""Capture, Skeleton and TrialResult pickle and deep-copy, so a user's own process pool (or joblib, or a cache)
can pass them: the copies hold the same numbers, their mappings are still read-only, and a trial analysed in a
worker process from a pickled skeleton equals the one analysed here.

A walkthrough found ``pickle.dumps(capture)`` and ``copy.deepcopy(skeleton)`` failing with "cannot pickle
'mappingproxy' object" (the frozen mappings of ``Capture.metadata`` and of the skeleton's tables).
"""
from __future__ import annotations

import copy
import multiprocessing
import pickle
import warnings
from concurrent.futures import ProcessPoolExecutor
from types import MappingProxyType

import numpy as np
import pandas as pd
import pinocchio as pin
import pytest

from _paths import MOCAP, STATIC1, STS1
from posture.io import read_capture
from posture.io.capture import CaptureWarning
from skeletons import Subject, build_skeleton

GRF = MOCAP / "nimblephysics/data/grf/Subject4/ID/STS1_grf.mot"
PIG = MOCAP / "BTKData/Input/C3DSamples/PiG/PiG_Motion-FlatFoot-Full.c3d"
SUBJECT = Subject(1.80, 62.6, "male", name="S4")
TABLES = ("angles", "torques", "contacts", "residuals", "coordinates", "comfort")


def _analyse(capture, skeleton, static=None):
    """``analyse_trial`` with the STS1 plates, its analysis warnings (held joints) not shown: they are not tested here.
    Module level, so that a spawned worker process imports it."""
    from posture.process import analyse_trial

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return analyse_trial(capture, skeleton, grf=GRF, static=static)


def _in_worker(capture, skeleton, static):
    """What a user's worker does: analyse what the pool pickled, send the result (and its skeleton) back."""
    r = _analyse(capture, skeleton, static)
    return r, r.skeleton


def _copies(obj):
    """(pickled and read back, deep copy)."""
    return pickle.loads(pickle.dumps(obj)), copy.deepcopy(obj)


def _assert_same_capture(back, c):
    assert type(back) is type(c) and back is not c
    assert back.labels == c.labels and back.rate_hz == c.rate_hz and back.source == c.source
    assert back.notes == c.notes and (back.first_frame, back.time_origin_s) == (c.first_frame, c.time_origin_s)
    np.testing.assert_array_equal(back.positions_m, c.positions_m)
    np.testing.assert_array_equal(back.filled, c.filled)
    np.testing.assert_array_equal(back.time_s, c.time_s)
    assert dict(back.metadata) == dict(c.metadata)
    assert isinstance(back.metadata, MappingProxyType)  # still frozen
    assert not back.positions_m.flags.writeable


@pytest.mark.parametrize("path", [STS1, PIG], ids=["trc", "c3d"])
def test_a_read_capture_pickles_and_deep_copies(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CaptureWarning)
        capture = read_capture(path).frames(20, 80)  # a slice: its clock must survive too
    for back in _copies(capture):
        _assert_same_capture(back, capture)


def _assert_same_skeleton(back, sk):
    assert type(back) is type(sk) and back is not sk
    assert back.model == sk.model  # pin.Model's own comparison: joints, frames, inertias, limits
    assert back.subject == sk.subject and back.personalised == sk.personalised
    pd.testing.assert_frame_equal(back.segments, sk.segments)
    for name in ("marker_frames", "joint_centre_frames", "marker_segments", "joints", "joint_segments", "scale",
                 "located_centres"):
        assert dict(getattr(back, name)) == dict(getattr(sk, name)), name
        assert isinstance(getattr(back, name), MappingProxyType), name
    np.testing.assert_array_equal(back.neutral, sk.neutral)
    bent = pin.integrate(sk.model, sk.neutral_q(), 0.3 * np.random.default_rng(3).standard_normal(sk.model.nv))
    for q in (sk.neutral_q(), bent):
        ours, theirs = sk.model.createData(), back.model.createData()
        pin.framesForwardKinematics(sk.model, ours, q)
        pin.framesForwardKinematics(back.model, theirs, q)
        for f in range(sk.model.nframes):  # every frame at the same place, to the bit
            np.testing.assert_array_equal(theirs.oMf[f].homogeneous, ours.oMf[f].homogeneous)
        np.testing.assert_array_equal(pin.rnea(back.model, theirs, q, np.zeros(sk.model.nv), np.zeros(sk.model.nv)),
                                      pin.rnea(sk.model, ours, q, np.zeros(sk.model.nv), np.zeros(sk.model.nv)))


def test_a_built_skeleton_pickles_and_deep_copies():
    sk = build_skeleton(SUBJECT, girdle=True)
    for back in _copies(sk):
        _assert_same_skeleton(back, sk)


@pytest.fixture(scope="module")
def personalised():
    from posture.scale import skeleton_for

    return skeleton_for(SUBJECT, static=STATIC1)


@pytest.mark.slow
def test_a_personalised_skeleton_pickles_and_deep_copies(personalised):
    assert personalised.personalised
    for back in _copies(personalised):
        _assert_same_skeleton(back, personalised)
        q = personalised.neutral_q()
        for name, p in personalised.marker_positions(q).items():
            np.testing.assert_array_equal(back.marker_positions(q)[name], p)


def _assert_same_result(back, r):
    assert back.summary == r.summary and back.seat == r.seat and back.folder == r.folder
    assert back.missing == r.missing and dict(back.unreadable) == dict(r.unreadable)
    for name in TABLES:
        if getattr(r, name) is None:
            assert getattr(back, name) is None
        else:
            pd.testing.assert_frame_equal(getattr(back, name), getattr(r, name))
    np.testing.assert_array_equal(back.q, r.q)
    assert back.markers.labels == r.markers.labels
    np.testing.assert_array_equal(back.markers.positions_m, r.markers.positions_m)


def test_a_read_back_trial_result_pickles_and_deep_copies(make_trial, tmp_path):
    from posture.results import read_results

    result = read_results(make_trial(tmp_path / "t"))
    for back in _copies(result):
        _assert_same_result(back, result)


@pytest.mark.slow
def test_a_read_back_result_with_its_personalised_skeleton_pickles(personalised, tmp_path):
    from posture.results import read_results, write_results

    write_results(_analyse(read_capture(STS1).frames(0, 60), personalised), tmp_path / "sts1")
    result = read_results(tmp_path / "sts1")
    assert result.skeleton is not None and result.skeleton.personalised and not result.problems()
    for back in _copies(result):
        _assert_same_result(back, result)
        _assert_same_skeleton(back.skeleton, result.skeleton)


@pytest.mark.slow
def test_a_trial_analysed_in_a_worker_process_equals_the_one_analysed_here(personalised):
    capture = read_capture(STS1).frames(0, 60)
    # the static trial is passed: a skeleton remembers the one it was personalised on by identity only
    # (posture.scale.static_trial), and a pickled copy is another object
    static = read_capture(STATIC1)
    here = _analyse(capture, personalised, static)
    # spawn: a fresh interpreter, as on macOS and Windows; every argument and the result cross by pickle
    with ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn")) as pool:
        there, skeleton = pool.submit(_in_worker, capture, personalised, static).result(timeout=300)
    for name in TABLES:
        pd.testing.assert_frame_equal(getattr(there, name), getattr(here, name), check_exact=True)
    np.testing.assert_array_equal(there.q, here.q)
    assert there.summary == here.summary
    _assert_same_skeleton(skeleton, here.skeleton)

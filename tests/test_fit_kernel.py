"""The compiled IK kernel against Pinocchio: marker positions, the normal equations, the sparse solve, one frame.

Pinocchio (``framesForwardKinematics``, ``getFrameJacobian`` in LOCAL_WORLD_ALIGNED: columns over
Pinocchio's tangent, the free flyer's body-frame twist first) is the reference the kernel is not
built from: equal to 1e-10 on random postures.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from posture import ik_kernel as kernel
from posture.fit import marker_set, skeleton_placements
from skeletons import Subject, build_skeleton


@pytest.fixture(scope="module")
def skeleton():
    return build_skeleton(Subject(1.75, 70.0, "female"))


def _random_q(skeleton, rng) -> np.ndarray:
    model = skeleton.model
    q = pin.randomConfiguration(model, np.r_[-np.ones(3), -np.ones(4), model.lowerPositionLimit[7:]],
                                np.r_[np.ones(3), np.ones(4), model.upperPositionLimit[7:]])
    q[3:7] = rng.normal(size=4)
    q[3:7] /= np.linalg.norm(q[3:7])
    return q


def _pinocchio(skeleton, labels, q):
    model, data = skeleton.model, skeleton.model.createData()
    pin.framesForwardKinematics(model, data, q)
    pin.computeJointJacobians(model, data, q)
    P = np.array([data.oMf[skeleton.marker_frames[l]].translation for l in labels])
    J = np.vstack([pin.getFrameJacobian(model, data, skeleton.marker_frames[l], pin.LOCAL_WORLD_ALIGNED)[:3]
                   for l in labels])
    return P, J


def test_positions_and_normal_equations_equal_pinocchio(skeleton) -> None:
    rng = np.random.default_rng(3)
    labels = sorted(skeleton.marker_frames)
    ms = marker_set(skeleton, skeleton_placements(skeleton, labels))
    tree, markers = kernel.tree_of(skeleton.model), kernel.marker_model(ms.joint, ms.offset)
    for _ in range(5):
        q = _random_q(skeleton, rng)
        P_ref, J_ref = _pinocchio(skeleton, labels, q)
        assert np.abs(kernel.positions(tree, markers, q) - P_ref).max() < 1e-10
        X = P_ref + rng.normal(scale=0.02, size=P_ref.shape)
        present = rng.random(len(labels)) > 0.2
        H, g = kernel.normal_equations(tree, markers, q, X, present)
        rows = np.repeat(present, 3)
        Jp = J_ref[rows]
        assert np.abs(H - Jp.T @ Jp).max() < 1e-10
        assert np.abs(g - Jp.T @ (X - P_ref)[present].ravel()).max() < 1e-10
        # the sparse LTDL solve of a damped normal matrix equals a dense solve
        A = H + np.diag(1e-3 + np.diag(H))
        b = rng.normal(size=A.shape[0])
        assert np.abs(kernel.solve_normal(tree, A, b) - np.linalg.solve(A, b)).max() < 1e-8


def test_one_frame_recovers_a_posture_inside_the_limits(skeleton) -> None:
    rng = np.random.default_rng(7)
    labels = sorted(skeleton.marker_frames)
    ms = marker_set(skeleton, skeleton_placements(skeleton, labels))
    tree, markers = kernel.tree_of(skeleton.model), kernel.marker_model(ms.joint, ms.offset)
    truth = skeleton.neutral_q()
    truth[7:] += rng.normal(scale=0.15, size=truth.size - 7)
    lo, hi = skeleton.model.lowerPositionLimit[7:], skeleton.model.upperPositionLimit[7:]
    truth[7:] = np.clip(truth[7:], lo + 0.05, hi - 0.05)
    X = kernel.positions(tree, markers, truth)
    start = skeleton.neutral_q()
    prior = np.zeros(skeleton.model.nv)
    q, r, ok, iterations = kernel.solve_frame(tree, markers, start, X, np.ones(len(labels), bool), prior=prior,
                                              q0=skeleton.neutral_q(), max_iter=100, tol_m=1e-7)
    assert ok and iterations < 100
    assert np.nanmax(r) < 1e-5
    assert np.all(q[7:] >= lo - 1e-12) and np.all(q[7:] <= hi + 1e-12)


def test_the_root_offset_is_the_log_of_the_relative_rotation():
    """``_root_offset`` (the root's pull towards the previous frame) against Pinocchio's log3, from
    tiny to nearly half-turn rotations."""
    rng = np.random.default_rng(3)
    for angle in (1e-10, 1e-4, 0.3, 2.0, 3.1):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        target = pin.exp3(rng.normal(size=3))
        R = target @ pin.exp3(angle * axis)
        out = np.empty(3)
        kernel._root_offset(R, target, out)
        assert out == pytest.approx(pin.log3(target.T @ R), abs=1e-9)


def test_a_root_rotation_no_marker_sees_keeps_the_previous_frames():
    """Markers on the thorax alone, the lumbar joints free: turning the pelvis against the lumbar
    moves no marker. With ``temporal[3:6]`` the fitted pelvis stays where the first frame put it
    while the thorax turns; without it, the constant-velocity guess lets it drift."""
    sk = build_skeleton(Subject(1.75, 70.0, "male"))
    model = sk.model
    tree = kernel.tree_of(model)
    placements = skeleton_placements(sk, ("STRN", "CLAV", "C7", "T10", "LSHO", "RSHO"))
    ms = marker_set(sk, placements)
    markers = kernel.marker_model(ms.joint, ms.offset)
    q0 = sk.neutral_q()
    T = 40
    Q = np.tile(q0, (T, 1))
    jid = model.getJointId("lumbar_rotation")
    Q[:, model.joints[jid].idx_q] = np.radians(np.linspace(0.0, 30.0, T))  # the trunk twists, the pelvis does not
    X = np.array([kernel.positions(tree, markers, q) for q in Q])
    present = np.ones(X.shape[:2], bool)
    enough = np.ones(T, bool)
    prior = np.full(model.nv, 1e-6)
    prior[:6] = 0.0
    pelvis = {}
    for label, w in (("pulled", 0.05**2), ("free", 0.0)):
        temporal = np.zeros(model.nv)
        temporal[3:6] = w
        Qf, R, _, _ = kernel.fit_sequence(tree, markers, q0, X, present, enough, prior=prior, q0=q0, temporal=temporal)
        assert np.nanmax(np.abs(R)) < 1e-3  # both fit the markers
        turned = [np.degrees(np.linalg.norm(pin.log3(pin.Quaternion(Qf[0, 3:7]).matrix().T @ pin.Quaternion(q[3:7]).matrix())))
                  for q in Qf]
        pelvis[label] = max(turned)
    assert pelvis["pulled"] < 1.0
    assert pelvis["free"] > 2.0 * pelvis["pulled"]

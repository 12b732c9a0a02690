"""Kinematics domain of the gap diagnosis: rows in the segment frame, the one-step q refit, the
noise floor, where the gap lies, and one-line errors."""
import numpy as np
import pytest

from posture.gap.engine import BASE
from posture.gap.kinematics_domain import EFFECTS, kinematics_case
from posture.gap.simulate_kinematics import KinematicTruth, simulate_trial
from skeletons.errors import GapError
from skeletons.types import Subject

SUBJECT = Subject(stature_m=1.72, mass_kg=70.0, sex="male", name="k")


@pytest.fixture(scope="module")
def offset_case():
    # LKNE moved 15 mm along its thigh's x axis in the truth's model geometry
    truth = KinematicTruth("marker_offset", 0.015, "LKNE", (1.0, 0.0, 0.0))
    capture, skeleton, moved = simulate_trial(SUBJECT, truth, np.random.default_rng(4))
    return kinematics_case(capture, skeleton, n_frames=36), moved


def test_rows_and_noise_floor(offset_case):
    case, _ = offset_case
    p = case.problem
    n_markers = len(case.labels)
    assert len(case.frames) == 36 and n_markers >= 40
    assert len(p.sigma) == 36 * n_markers * 3  # no marker missing in the simulation
    assert set(np.unique(p.part)) == set(range(5))
    assert [pl["marker"] for pl in p.places] == list(case.labels)
    # white marker noise of 1 mm, of which the IK absorbs a little: the floor sits at 0.7-1.0 mm
    assert 0.0007 < np.median(case.sigma_m) < 0.001
    assert {c.name for c in p.candidates} == set(EFFECTS)
    assert case.choices["marker_offset"] == "LKNE"


def test_one_step_refit_explains_a_known_offset(offset_case):
    case, _ = offset_case
    base = case.residual_of(BASE, [0.0])
    rows = case.row_marker == case.labels.index("LKNE")
    x_rows = rows & (case.row_axis == 0)
    # residual = model - measured: the model marker sits 15 mm behind, less what the refit absorbs
    assert -0.015 < np.mean(base[x_rows]) < -0.008
    fixed = case.residual_of("marker_offset", [0.0, 0.015, 0.0, 0.0])
    # the first-order model with the true offset leaves only noise on the marker
    assert np.sqrt(np.mean(fixed[rows] ** 2)) < 1.3 * case.sigma_m[case.labels.index("LKNE")]
    assert np.sqrt(np.mean(fixed ** 2)) < np.sqrt(np.mean(base ** 2))


def test_shares_by_marker_segment_and_frames(offset_case):
    case, _ = offset_case
    r = case.residual_of(BASE, [0.0])
    for by in ("marker", "segment", "frames"):
        shares = case.shares(r, by)
        assert sum(w["share"] for w in shares) == pytest.approx(1.0)
        assert [w["share"] for w in shares] == sorted((w["share"] for w in shares), reverse=True)
    assert case.shares(r, "marker")[0]["marker"] == "LKNE"
    assert case.shares(r, "segment")[0]["segment"] == "thigh_l"
    first = case.shares(r, "frames")[0]["frames"]
    assert first[0] <= first[1]
    with pytest.raises(GapError, match="by='band' is unknown"):
        case.shares(r, "band")


def test_unknown_effect_and_too_few_frames():
    capture, skeleton, _ = simulate_trial(SUBJECT, KinematicTruth(None), np.random.default_rng(0), duration_s=0.2)
    with pytest.raises(GapError, match="unknown effect.*backrest"):
        kinematics_case(capture, skeleton, effects=("backrest",))
    with pytest.raises(GapError, match="only 8 frames.*needs at least 10"):
        kinematics_case(capture, skeleton)

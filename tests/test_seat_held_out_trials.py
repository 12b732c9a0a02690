"""The seat-load model on Subject4's two other sit-to-stand trials with force plates: STSweakLegs1
(rising with weak legs), on which nothing in the model was chosen (its ischial node layout and the
pan's gate were chosen on STS1), and STSAsym1 (rising with the weight on one side), after whose failure
the heel's gate (``posture.contacts.HEEL_GATE_M``) was written, so it is held out for the rest only. Loads estimated without the
plates against the plates; torques against OpenSim 4.6 Inverse Dynamics with them
(benchmarks/bench_seat.py). The criteria are STS1's: its test functions are imported and run here on
this module's fixtures, so they cannot drift apart."""
from __future__ import annotations

import sys

import pytest

from _paths import ROOT
from posture.contacts import HEEL_GATE_M

pytest.importorskip("opensim")
sys.path.insert(0, str(ROOT))
from benchmarks import bench_seat  # noqa: E402
from test_seat_sts1_against_plates_and_opensim import (  # noqa: E402,F401  (collected here, on these fixtures)
    test_leg_torques_within_5_nm_rms_of_opensim_on_all_frames_and_8_during_the_rise,
    test_no_estimate_without_the_plates_can_meet_the_hip_criterion,
    test_quiet_sitting_ankle_torques_within_5_nm_rms_of_opensim, test_the_ankle_torque_has_the_sign_of_opensims_over_the_trial,
    test_the_l5s1_moment_follows_opensim_without_a_phantom_backrest, test_the_peer_matches_our_dynamics_when_both_have_the_plates)

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module", params=bench_seat.HELD_OUT)
def trial(request):
    return request.param


@pytest.fixture(scope="module")
def case(trial, tmp_path_factory):
    return bench_seat.trial_case(tmp_path_factory.mktemp(trial), trial)


@pytest.fixture(scope="module")
def numbers(case):
    return bench_seat.summary(case)


def test_the_chair_has_no_backrest_in_the_held_out_trials_either(case):
    assert case.seat.to_dict()["source"] == "estimated" and case.seat.to_dict()["backrest"] is None


#: the worse knee's RMS from OpenSim on all frames before the pan's gate (posture.contacts.PAN_GATE_M),
#: N.m: STSAsym1 29.6 (right), STSweakLegs1 20.1 (left); with it 20.8 and 14.1
KNEE_RMS_WITHOUT_GATE_NM = {"STSAsym1": 29.6, "STSweakLegs1": 20.1}


def test_the_knees_follow_opensim_better_once_the_pan_lets_go(trial, numbers):
    """The gate was set on STS1: here it must still bring the worse knee at least 20 % closer to OpenSim."""
    worst = max(numbers["joints"][j]["rms_all_nm"] for j in ("knee_l", "knee_r"))
    assert worst < 0.8 * KNEE_RMS_WITHOUT_GATE_NM[trial]


def test_quiet_sitting_feet_share_within_3_percent_of_the_plates(trial, numbers):
    """STSweakLegs1: 9.5 % estimated, 9.1 % on the plates (114 quiet frames). STSAsym1: 16.8 % against
    15.0 % (20 quiet frames); it was 19.8 % until the heel's gate (``posture.contacts.HEEL_GATE_M``):
    the subject sits with the left heel raised 2-6 cm, the foot on its forefoot (the plate's centre of
    pressure 13 cm ahead of the ankle), and the old rule put that foot's load under the ankle. The gate
    was written after this trial failed, so STSAsym1 is no longer held out for it; STS1 and
    STSweakLegs1 do not change (their seated heels stay under 1.3 cm)."""
    assert numbers["quiet_frames"] >= 20
    heels = numbers["seated_heel_height_mm"]
    gate_mm = 1000 * HEEL_GATE_M
    if trial == "STSAsym1":  # the left heel raised on every seated frame (21-60 mm), the right one flat
        assert heels["l"]["min"] > gate_mm and heels["r"]["p99"] < gate_mm - 5.0
    else:  # both flat: the gate changes nothing
        assert max(heels[s]["p99"] for s in "lr") < gate_mm - 5.0
    assert abs(numbers["feet_share_quiet_estimated"] - numbers["feet_share_quiet_plates"]) < 0.03


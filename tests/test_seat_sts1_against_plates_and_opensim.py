"""STS1: loads estimated without the force plates against the plates, torques against OpenSim 4.6.

The peer: OpenSim's InverseDynamicsTool WITH the plates on the project's own exported model and
its own coordinates.mot (benchmarks/bench_seat.py; coordinate names and signs are found by moving
each degree of freedom, never written down). The estimate: ``posture.torques.joint_torques``
WITHOUT the plates, on the seat ``posture.seat`` finds in the capture.

What is asked and what is met is printed; the criterion not met is kept as a strict xfail
so that it turns into a failure the day it passes (then the mark must go).
"""
from __future__ import annotations

import sys

import pytest

from _paths import ROOT

pytest.importorskip("opensim")
sys.path.insert(0, str(ROOT))
from benchmarks import bench_seat  # noqa: E402

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    return bench_seat.trial_case(tmp_path_factory.mktemp("sts1_seat"))


@pytest.fixture(scope="module")
def numbers(case):
    s = bench_seat.summary(case)
    print(f"\nSTS1 quiet sitting ({s['quiet_frames']} frames): feet {s['feet_share_quiet_estimated']:.3f} body weight "
          f"estimated, {s['feet_share_quiet_plates']:.3f} plates; seated shares {s['shares_seated']}")
    for joint, r in s["joints"].items():
        print(f"  {joint:8s} RMS vs OpenSim: all {r['rms_all_nm']:5.1f}  rise {r['rms_rise_nm']:5.1f}  seated {r['rms_seated_nm']:5.1f}"
              f"  quiet {r['rms_quiet_nm']:4.1f}  (ours with the plates {r['rms_with_plates_nm']:4.1f}); corr all {r['corr_all']:+.2f}"
              f" seated {r['corr_seated']:+.2f}")
    print(f"  OpenSim's pelvis residual moment off the seat (kinematics vs plates): {s['opensim_pelvis_residual_moment_rms_off_seat_nm']:.1f} N.m RMS")
    return s


def test_seat_is_estimated_without_a_backrest(case):
    seat = case.seat.to_dict()
    assert seat["source"] == "estimated" and seat["backrest"] is None
    assert "backrest_fx_n" not in case.contacts  # STS1's chair has none: no phantom backrest force
    assert abs(seat["pan"]["normal"][2]) > 0.99  # a level chair: the thighs' pitch is about 0


def test_quiet_sitting_feet_share_is_within_3_percent_of_body_weight_of_the_plates(numbers):
    assert numbers["quiet_frames"] > 50
    # both heels flat on every seated frame (under 12.6 mm at the 99th percentile): the heel's gate does nothing
    assert max(numbers["seated_heel_height_mm"][s]["p99"] for s in "lr") < 15.0
    assert abs(numbers["feet_share_quiet_estimated"] - numbers["feet_share_quiet_plates"]) < 0.03


def test_the_peer_matches_our_dynamics_when_both_have_the_plates(numbers):
    """The comparison's set-up: with the same plates, knee and ankle agree (the hip sees the
    estimated thigh support, which OpenSim's pelvis residual does not give the thighs)."""
    for joint in ("knee_l", "knee_r", "ankle_l", "ankle_r"):
        assert numbers["joints"][joint]["rms_with_plates_nm"] < 1.5, joint


def test_the_l5s1_moment_follows_opensim_without_a_phantom_backrest(numbers):
    lumbar = numbers["joints"]["lumbar"]
    assert lumbar["rms_all_nm"] < 2.0  # 12.7 N.m with the old least-torque contacts and their backrest
    assert abs(lumbar["median_quiet_estimated_nm"] - lumbar["median_quiet_opensim_nm"]) < 1.0


def test_quiet_sitting_ankle_torques_within_5_nm_rms_of_opensim(numbers):
    for joint in ("ankle_l", "ankle_r"):
        assert numbers["joints"][joint]["rms_quiet_nm"] < 5.0, joint


def test_the_ankle_torque_has_the_sign_of_opensims_over_the_trial(numbers):
    for joint in ("ankle_l", "ankle_r"):
        assert numbers["joints"][joint]["corr_all"] > 0.3, joint


def test_the_knees_follow_opensim_once_the_pan_lets_go_at_seat_off(numbers):
    """The pan pushes only while the buttocks are at it (``posture.contacts.PAN_GATE_M``). Without that
    gate it held up to half the body weight for the frames after seat-off that are still flagged seated,
    and the knees were 21.8 / 17.2 N.m RMS from OpenSim on all frames; with it 15.1 / 10.8 (the gate
    was set on this trial: the held-out trials check it too)."""
    for joint in ("knee_l", "knee_r"):
        assert numbers["joints"][joint]["rms_all_nm"] < 16.0, joint


@pytest.mark.xfail(strict=True, reason="the 5 / 8 N.m criterion is not met, and for the hips it cannot be: where only "
                   "the feet can push, the plates and the kinematics disagree by 14 N.m on AddBiomechanics' own model "
                   "too, which forces 9.0 N.m RMS over the rise and 6.5 over all frames on the two hips of any "
                   "exact-equilibrium estimate with its loads at the feet (test above); the knees and ankles have no "
                   "such floor and miss by 10-19 N.m (docs/contacts.md)")
def test_leg_torques_within_5_nm_rms_of_opensim_on_all_frames_and_8_during_the_rise(numbers):
    for joint in ("hip_l", "hip_r", "knee_l", "knee_r", "ankle_l", "ankle_r"):
        assert numbers["joints"][joint]["rms_all_nm"] < 5.0, joint
        assert numbers["joints"][joint]["rms_rise_nm"] < 8.0, joint


def test_no_estimate_without_the_plates_can_meet_the_hip_criterion(numbers):
    """Where only the feet can push (benchmarks/torque_floor.py ``off_seat``: both feet on the plates, the
    centre of mass 10 cm or more above its seated height), OpenSim's ID leaves the disagreement between
    plates and kinematics in the pelvis residual, and an estimate that keeps exact equilibrium with its
    loads at the feet must carry it into its joints. The disagreement is the data's, not our model's:
    AddBiomechanics' own model, its momentum computed by OpenSim, leaves a sagittal moment of 14.1 N.m
    RMS there (ours 16.6, r = 0.96; STSAsym1 16.3 / 17.2; STSweakLegs1 16.7 / 19.5). The least change of
    the two hips' torques it forces, over any foot loads: STS1 9.9 N.m RMS for the hips together on those
    frames, 9.0 over the rise, 6.5 over all frames (STSAsym1 10.6 / 9.5 / 6.8, STSweakLegs1 11.6 / 10.4 /
    7.2). So at least one hip misses 8 N.m in the rise and 5 N.m overall, whatever such an estimator does.
    The knees' and ankles' own floor is 0: this bound says nothing about them."""
    f = numbers["floor"]
    residual = f["residual_moment_off_seat_nm"]
    assert f["off_seat_frames"] > 400
    assert residual["opensim"] > 10.0 and residual["correlation"] > 0.95
    assert abs(residual["ours"] - residual["opensim"]) < 0.25 * residual["opensim"]
    assert f["hips_floor_rise_nm"] > 8.0 and f["hips_floor_all_nm"] > 5.0
    # nothing in exact equilibrium beats the floor (on the frames where our contacts reach it)
    assert f["hips_ours_vs_plates_off_seat_exact_nm"] >= f["hips_floor_off_seat_exact_nm"] - 1e-6
    assert f["knees_ankles_floor_off_seat_nm"] < 0.5


def test_the_hips_are_at_their_floor_on_sts1(numbers):
    f = numbers["floor"]
    assert f["hips_ours_vs_plates_off_seat_nm"] < 1.05 * f["hips_floor_off_seat_nm"]  # 10.2 against 9.9


def published_feet_range_pct() -> tuple[float, float]:
    """Lowest and highest feet share of the checked or derived rows of seated_load_shares.csv, %."""
    from skeletons.datafiles import read_reference

    table = read_reference("seated_load_shares.csv")
    usable = table[table["evidence"].str.startswith(("checked_abstract", "derived"))]
    values = [float(x) for cell in usable["feet_share_pct"].dropna().astype(str)
              for x in cell.replace("to", " ").split() if x.replace(".", "").isdigit()]
    return min(values), max(values)


def test_quiet_sitting_shares_lie_in_the_published_range_of_seated_feet_loads(numbers):
    low, high = published_feet_range_pct()
    assert (low, high) == (5.53, 30.4)  # the foot-weight-bearing study's lowest mean, Mbada's ischial sitting
    print(f"\npublished feet shares {low}-{high} %; STS1 estimated {100 * numbers['feet_share_quiet_estimated']:.1f} %, "
          f"plates {100 * numbers['feet_share_quiet_plates']:.1f} %")
    assert low < 100 * numbers["feet_share_quiet_estimated"] < high
    assert numbers["shares_seated"]["pan"] > 0.6  # Mbada's seat 69.6-80.5 % of seat + feet

"""The quality gate's loads: contacts that leave more than the body's weight unbalanced, or joint torques far beyond
a human's, fail a trial (its angles may still be usable); a body that steps off the measured plates is told so."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from _paths import MOCAP, ROOT
from posture.quality import GateCriteria, assess
from skeletons.errors import PostureError

T = 100
WEIGHT_N = 70.0 * 9.81
PIG = MOCAP / "BTKData/Input/C3DSamples/PiG"
KTK = MOCAP / "kineticstoolkit/data"
#: Plug-in Gait's walk: its two plates recorded throughout the capture (docs/quality.md)
WHOLE = {"grf_s": 3.14, "capture_s": 3.14, "coverage": 1.0}


def verdict(**changes):
    """A trial that passes every criterion, with some measures changed (as tests/test_quality_gate.py)."""
    values = dict(marker_rms_m=0.010, marker_max_m=0.030, converged=np.ones(T, bool), held_joints=("neck", "wrist_l"),
                  seated=np.r_[np.ones(60, bool), np.zeros(40, bool)], seated_source="kinematics", task=None,
                  up_guessed=False)
    return assess(**{**values, **changes})


def contacts_bw(plates_bw, residual_bw) -> pd.DataFrame:
    """A contacts table of measured feet: the plates' vertical load and the unbalanced wrench per frame, in body weights
    (split between the feet as the plates' load may be)."""
    plates_bw, residual_bw = np.asarray(plates_bw, float), np.asarray(residual_bw, float)
    n = plates_bw.size
    return pd.DataFrame({"time_s": np.arange(n) / 100, "foot_l_fx_n": 0.0, "foot_l_fy_n": 0.0,
                         "foot_l_fz_n": 0.6 * plates_bw * WEIGHT_N, "foot_r_fx_n": 0.0, "foot_r_fy_n": 0.0,
                         "foot_r_fz_n": 0.4 * plates_bw * WEIGHT_N, "residual_n": residual_bw * WEIGHT_N})


def walk_off_plates(on: int = 100, off: int = 200, residual_on: float = 0.06, residual_off: float = 1.05):
    """A walk whose body is on the plates on ``on`` frames (0.9 body weights on them), off them on ``off`` (nothing)."""
    plates = np.r_[np.full(on, 0.9), np.zeros(off)]
    residual = np.r_[np.full(on, residual_on), np.full(off, residual_off)]
    return contacts_bw(plates, residual), float(np.median(residual))


@pytest.mark.parametrize("criterion, measure, limit, at_limit, poor_start, beyond, reason", [
    # data/reference/quality_gate.csv: bundled real trials 0-0.053 (Plug-in Gait's walk off its plates: 0.88, judged
    # on its frames on the plates); the racing capture with its static trial 3.83 (2.61 at 61910f6)
    ("unbalanced_failed_bw", "unbalanced_bw", 1.0, 1.0, "the contacts leave a median 100% of body weight unbalanced "
     "(limit 20%", 2.61,
     "the contacts leave a median 261% of body weight unbalanced (failed above 100%; contacts.csv residual_n): the "
     "body's motion and its supports disagree by more than its whole weight, so its joint torques, contact forces and "
     "loads are wrong, though its joint angles, which come from the markers alone, may still be usable (see the other "
     "reasons); check the capture's up and forward axes (--up-axis), its rate and the subject's mass."),
    # bundled real trials 0.27-3.73 N.m/kg (99th percentile); the racing capture with its static trial 18.3 (25.2 at
    # 61910f6); the poor band: above 10, up to 15
    ("torque_failed_nm_per_kg", "torque_p99_nm_per_kg", 15.0, 15.0, "joint torques reach 15 N.m per kg of body mass "
     "(99th percentile over the frames; limit 10)", 25.17,
     "joint torques reach 25 N.m per kg of body mass (99th percentile over the frames; failed above 15, far beyond "
     "any human joint): the body's dynamics are wrong, so its torques, contact forces and loads are too, though its "
     "joint angles, which come from the markers alone, may still be usable (see the other reasons); check the "
     "capture's up and forward axes, its rate and the subject's mass."),
], ids=["unbalanced contacts", "joint torques"])
def test_loads_beyond_a_humans_fail_the_trial(criterion, measure, limit, at_limit, poor_start, beyond, reason):
    """Contacts that leave more than the body's weight unbalanced, or joint torques far beyond a human's: failed,
    with one reason (at the limit itself: poor)."""
    assert getattr(GateCriteria.default(), criterion) == limit
    at = verdict(**{measure: at_limit})
    assert at.status == "poor" and at.reasons[0].startswith(poor_start)
    v = verdict(**{measure: beyond})
    assert v.status == "failed" and v.measures["failed_reasons"] == 1 and len(v.reasons) == 1
    assert v.reasons[0] == reason
    assert criterion in v.measures["criteria"]


def test_with_plates_but_no_contacts_table_the_median_alone_fails_the_trial():
    with_plates = verdict(unbalanced_bw=1.5, grf_span=WHOLE)
    assert with_plates.status == "failed" and with_plates.reasons[0].endswith(
        "check the GRF file, the subject's mass and the capture's axes.")


def test_the_racing_captures_loads_fail_it_and_their_reasons_come_first():
    """The walkthrough's numbers (median 383 %, 31 N.m/kg), at 61910f6 (261 %, 25) and at 3e7f953 (383 %, 18.3):
    failed, not poor."""
    for unbalanced, torque in ((3.83, 31.0), (2.61, 25.17), (3.83, 18.28)):
        v = verdict(unbalanced_bw=unbalanced, torque_p99_nm_per_kg=torque, marker_max_m=0.081,
                    held_joints=("hip_l", "knee_l"), up_guessed=True)
        assert v.status == "failed" and v.measures["failed_reasons"] == 2
        assert v.reasons[0].startswith("the contacts leave a median") and v.reasons[1].startswith("joint torques reach")
        assert not any("limit 20%" in r or "limit 10)" in r for r in v.reasons)  # no poor duplicate of a failed one


def test_the_failed_load_limits_are_configurable():
    lax = GateCriteria.default().with_values({"unbalanced_failed_bw": "5", "torque_failed_nm_per_kg": "50"})
    v = verdict(unbalanced_bw=2.61, torque_p99_nm_per_kg=25.17, criteria=lax)
    assert v.status == "poor" and v.measures["failed_reasons"] == 0
    with pytest.raises(PostureError, match=r"torque_failed_nm_per_kg='-1' must be a number >= 0 \(N.m per kg\)"):
        GateCriteria.default().with_values({"torque_failed_nm_per_kg": "-1"}, where="g.csv")
    with pytest.raises(PostureError, match=r"unbalanced_failed_bw='x' is not a number. Give it in body weights"):
        GateCriteria.default().with_values({"unbalanced_failed_bw": "x"}, where="g.csv")


def test_the_median_unbalanced_wrench_comes_from_the_contacts_table():
    """assess took the median (process computed it from contacts.csv's residual_n) and the table it came from; the
    table is now the one source: the median is derived from it, and a median given beside it must agree."""
    contacts = contacts_bw(np.full(T, 0.9), np.r_[np.full(40, 0.30), np.full(60, 0.35)])
    v = verdict(contacts=contacts, weight_n=WEIGHT_N)
    assert v.status == "poor" and v.measures["unbalanced_median_bw"] == 0.35
    assert v.reasons[0].startswith("the contacts leave a median 35% of body weight unbalanced (limit 20%")
    assert verdict(contacts=contacts, weight_n=WEIGHT_N, unbalanced_bw=0.35).reasons == v.reasons
    with pytest.raises(ValueError, match=r"unbalanced_bw=0\.1 disagrees with the contacts' median 0\.3500 body"):
        verdict(contacts=contacts, weight_n=WEIGHT_N, unbalanced_bw=0.1)


def test_a_body_off_the_measured_plates_is_told_so_and_is_not_failed():
    """Plug-in Gait's walk steps off its two plates: a median 88 % unbalanced (here 105 %, above the failed limit),
    6 % on the frames on the plates. The reason says so, and blames neither the file, the mass nor the axes."""
    contacts, median = walk_off_plates()
    assert median > 1.0
    old = verdict(unbalanced_bw=median, grf_span=WHOLE)  # without the contacts: the file, mass and axes are blamed
    assert old.status == "failed"
    v = verdict(unbalanced_bw=median, grf_span=WHOLE, contacts=contacts, weight_n=WEIGHT_N)
    assert v.status == "poor" and len(v.reasons) == 1, v.reasons
    assert v.reasons[0] == (
        "the body is off the measured plates on 67% of frames (200 of 300: steps off the plates): there the measured "
        "forces cannot balance it, so its joint torques and loads are wrong on those frames, not its joint angles (the "
        "contacts leave a median 105% of body weight unbalanced, 6% on the frames on the plates; the plates carry under "
        "20% of it on 200 of the 200 unbalanced frames); trim the trial to the frames on the plates, or process it "
        "without --grf to have the feet's loads estimated.")
    assert "Check the GRF file" not in v.reasons[0]
    assert v.measures["off_plates_share"] == 0.6667 and v.measures["unbalanced_on_plates_median_bw"] == 0.06
    cut = verdict(unbalanced_bw=median, grf_span={**WHOLE, "coverage": 0.9}, contacts=contacts, weight_n=WEIGHT_N)
    assert "(200 of 300: steps off the plates, or frames outside their recording)" in cut.reasons[0]


def test_off_the_plates_the_frames_on_them_are_still_judged():
    # unbalanced on the plates too: the file, the mass or the axes, as before, on those frames
    contacts, median = walk_off_plates(residual_on=0.5)
    v = verdict(unbalanced_bw=median, grf_span=WHOLE, contacts=contacts, weight_n=WEIGHT_N)
    assert v.status == "poor" and v.reasons[0].startswith("the body is off the measured plates on 67% of frames")
    assert v.reasons[1].startswith("the contacts leave a median 50% of body weight unbalanced on the frames on the "
                                   "plates (limit 20%") and "Check the GRF file" in v.reasons[1]
    contacts, median = walk_off_plates(residual_on=1.3)
    v = verdict(unbalanced_bw=median, grf_span=WHOLE, contacts=contacts, weight_n=WEIGHT_N)
    assert v.status == "failed" and v.reasons[0].startswith(
        "the contacts leave a median 130% of body weight unbalanced on the frames on the plates (failed above 100%")
    assert v.reasons[1].startswith("the body is off the measured plates")


def test_plates_that_never_carry_the_body_or_no_plates_are_not_stepping_off():
    # plates that carry under 20 % of body weight on every frame (a GRF in the wrong unit, another channel): the file
    contacts = contacts_bw(np.full(300, 0.01), np.full(300, 1.05))
    v = verdict(unbalanced_bw=1.05, grf_span=WHOLE, contacts=contacts, weight_n=WEIGHT_N)
    assert v.status == "failed" and "check the GRF file" in v.reasons[0] and len(v.reasons) == 1
    assert v.measures["off_plates_share"] == 1.0 and v.measures["unbalanced_on_plates_median_bw"] is None
    # unbalanced frames on the plates, not off them: the file, the mass or the axes
    on = contacts_bw(np.r_[np.full(200, 0.9), np.zeros(100)], np.r_[np.full(200, 0.5), np.zeros(100)])
    v = verdict(unbalanced_bw=0.5, grf_span=WHOLE, contacts=on, weight_n=WEIGHT_N)
    assert v.status == "poor" and v.reasons[0].startswith("the contacts leave a median 50% of body weight unbalanced (limit")
    # estimated feet (no plates): the contacts table says nothing about plates
    contacts, median = walk_off_plates()
    v = verdict(unbalanced_bw=median, contacts=contacts, weight_n=WEIGHT_N)
    assert v.status == "failed" and v.measures["off_plates_share"] is None
    # balanced: nothing to explain
    contacts, _ = walk_off_plates(residual_off=0.05)
    v = verdict(unbalanced_bw=0.05, grf_span=WHOLE, contacts=contacts, weight_n=WEIGHT_N)
    assert v.status == "ok" and v.measures["off_plates_share"] == 0.6667


@pytest.fixture(scope="module")
def pig_walk():
    """Vicon's Plug-in Gait walk with its own plates and static trial (3-10 s to process)."""
    from posture.io import read_capture
    from posture.process import analyse_trial
    from posture.scale import skeleton_for
    from skeletons import Subject

    body = Subject(1.505, 47.5, "female")  # the body the C3D records (PROCESSING)
    skeleton = skeleton_for(body, static=PIG / "PiG_Calibration-FlatFoot-Full.c3d")
    motion = PIG / "PiG_Motion-FlatFoot-Full.c3d"
    return analyse_trial(read_capture(motion), skeleton, grf=motion), body.mass_kg * 9.81


@pytest.mark.slow  # the module's walk: 3-10 s
def test_plug_in_gaits_walk_steps_off_its_plates(pig_walk):
    """The gate on the real contacts of the walk: off the plates on 67 % of its frames (they carry load on about a
    third), a median 88 % unbalanced, 6 % on the frames on the plates (measured at 61910f6)."""
    result, weight = pig_walk
    q = result.summary["quality"]
    v = verdict(unbalanced_bw=q["unbalanced_median_bw"], grf_span={"grf_s": 3.14, "capture_s": 3.14, "coverage": 1.0},
                contacts=result.contacts, weight_n=weight)
    assert v.status == "poor" and len(v.reasons) == 1, v.reasons
    assert v.reasons[0].startswith("the body is off the measured plates on ") and "steps off the plates)" in v.reasons[0]
    assert "Check the GRF file" not in v.reasons[0]
    assert 0.55 < v.measures["off_plates_share"] < 0.8 and v.measures["unbalanced_on_plates_median_bw"] < 0.2


@pytest.mark.slow  # the module's walk: 3-10 s
def test_plug_in_gaits_walk_steps_off_its_plates_end_to_end(pig_walk):
    """The same in analyse_trial's summary. Needs posture.process to give the gate its contacts table and the body's
    weight (``assess(..., contacts=contacts, weight_n=skeleton.subject.mass_kg * 9.81)``)."""
    s = pig_walk[0].summary
    assert s["status"] == "poor"
    assert any(r.startswith("the body is off the measured plates on 67% of frames") for r in s["status_reasons"]), \
        s["status_reasons"]
    assert not any("Check the GRF file" in r for r in s["status_reasons"])


@pytest.mark.slow  # one run of the command: 6-15 s
def test_the_racing_capture_with_its_static_trial_fails_on_its_loads(tmp_path):
    """The walkthrough's command: its forward axis is not found (no pelvis markers, no walking), and its loads cannot
    be right (measured at 3e7f953: a median 383 % of body weight unbalanced, 18.3 N.m/kg; at 61910f6 261 %, 25; the
    walkthrough's 383 %, 31)."""
    cmd = [sys.executable, "-m", "posture", "process", str(KTK / "kinematics_racing_propulsion.c3d"), "--stature", "1.75",
           "--mass", "70", "--sex", "male", "--task", "wheelchair racing", "--static",
           str(KTK / "kinematics_racing_static.c3d"), "--seated", "all", "--out", str(tmp_path / "racing")]
    run = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert run.returncode == 1, run.stderr
    summary = json.loads((tmp_path / "racing" / "summary.json").read_text())
    q = summary["quality"]
    assert summary["status"] == "failed" and q["unbalanced_median_bw"] > 1.0 and q["torque_p99_nm_per_kg"] > 15
    assert q["failed_reasons"] == 2, summary["status_reasons"]
    first, second = summary["status_reasons"][:2]
    assert first.startswith("the contacts leave a median") and "(failed above 100%" in first
    assert second.startswith("joint torques reach") and "(99th percentile over the frames; failed above 15" in second
    assert "may still be usable" in first and "failed: the contacts leave a median" in run.stderr


def test_a_seated_frame_the_plates_do_not_carry_is_not_off_the_plates():
    """A review: STS1 is 33 % 'off' its plates by their load alone (the seat carries the body there), and a
    sit-to-stand unbalanced on its seated frames was told it stepped off the plates and to trim to them."""
    seated = np.r_[np.ones(200, bool), np.zeros(100, bool)]
    plates = np.r_[np.full(200, 0.12), np.full(100, 0.95)]  # feet lightly loaded while seated, then standing
    residual = np.r_[np.full(200, 0.5), np.full(100, 0.04)]
    v = verdict(unbalanced_bw=float(np.median(residual)), grf_span=WHOLE, contacts=contacts_bw(plates, residual),
                weight_n=WEIGHT_N, seated=seated, converged=np.ones(300, bool))
    assert v.status == "poor" and not any("off the measured plates" in r for r in v.reasons), v.reasons
    assert v.measures["off_plates_share"] == 0.0
    assert v.reasons[0].startswith("the contacts leave a median 50% of body weight unbalanced (limit 20%")


def test_an_unbalanced_trial_without_plates_is_not_sent_to_a_grf_file():
    """A review: Anto.trc (no --grf, legs held) was told to 'Check the GRF file'."""
    v = verdict(unbalanced_bw=0.35)
    assert v.status == "poor" and "GRF" not in v.reasons[0]
    assert v.reasons[0].endswith("the estimated supports and the body's motion disagree. Check the capture's up and "
                                 "forward axes (--up-axis), its rate and the subject's mass.")
    assert verdict(unbalanced_bw=0.35, grf_span=WHOLE).reasons[0].endswith("Check the GRF file, the subject's mass and "
                                                                            "the capture's axes.")

"""fit on the bundled captures of other vendors and marker sets: it runs and the residuals are sensible.

Subjects are not given with these files: stature and mass are stated per case (gait2354:
subject01 of the OpenSim tutorial, 1.80 m / 72.6 kg; the others assumed). The thresholds are
the measured values plus a margin; the wheelchair trial has no pelvis or leg markers and only
3 anatomical landmarks (STRN, LELB, RELB), so its legs are held and its residuals are larger.
"""
from __future__ import annotations

import numpy as np
import pytest

from posture.io import read_capture
from posture.fit import fit
from posture.scale import personalise
from skeletons import Subject, build_skeleton

from _paths import MOCAP

GAIT2354 = MOCAP / "opensim-models/Pipelines/Gait2354_Simbody"
PIG = MOCAP / "BTKData/Input/C3DSamples/PiG"
RACING = MOCAP / "kineticstoolkit/data"

CASES = {
    # name: (motion, static or None, subject, read options, frames, rms limit m, held joints expected)
    "gait2354": (GAIT2354 / "subject01_walk1.trc", GAIT2354 / "subject01_static.trc",
                 Subject(1.80, 72.6, "male"), {}, 151, 0.035, {"wrist_l", "wrist_r"}),
    "plug-in-gait": (PIG / "PiG_Motion-FlatFoot-Full.c3d", PIG / "PiG_Calibration-FlatFoot-Full.c3d",
                     Subject(1.505, 47.5, "female"), {}, 150, 0.02, set()),  # the body the C3D records (PROCESSING)
    "motion-analysis": (MOCAP / "BTKData/Input/TRCSamples/Gait.trc", None, Subject(1.75, 70.0, "male"), {}, 200,
                        0.045, {"neck", "wrist_l", "wrist_r"}),
    "wheelchair": (RACING / "kinematics_racing_propulsion.c3d", RACING / "kinematics_racing_static.c3d",
                   Subject(1.75, 70.0, "male"), {"up_axis": "y"}, 200, 0.08, {"hip_l", "knee_r", "ankle_l"}),
}


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::UserWarning")
@pytest.mark.parametrize("name", CASES)
def test_fit_runs_with_sensible_residuals(name: str) -> None:
    motion_path, static_path, subject, options, frames, rms_limit, held = CASES[name]
    skeleton = build_skeleton(subject)
    if static_path is not None:
        skeleton = personalise(skeleton, read_capture(static_path, **options))
    capture = read_capture(motion_path, **options)
    capture = capture.frames(0, min(frames, capture.n_frames))
    motion = fit(capture, skeleton)
    rms = np.sqrt(np.nanmean(motion.residuals_m**2))
    assert rms <= rms_limit, rms
    assert motion.q.shape == (capture.n_frames, skeleton.model.nq) and np.isfinite(motion.q).all()
    assert held <= set(motion.held_joints)


@pytest.fixture(scope="module")
def anto():
    """The fit of Anto.trc's first 40 frames (Motion Analysis, a wheelchair user; no static trial)."""
    capture = read_capture(MOCAP / "BTKData/Input/TRCSamples/Anto.trc", up_axis="z").frames(0, 40)
    return fit(capture, build_skeleton(Subject(1.75, 70.0, "male")))


@pytest.mark.slow
def test_equipment_markers_whose_labels_read_as_body_markers_are_left_out_and_named(anto) -> None:
    """Anto.trc (Motion Analysis, a wheelchair user) labels two wheelchair-frame markers R.FRM / L.FRM; the
    registry reads them as the forearms' RFRM / LFRM, and they were registered on the forearms 33-34 cm
    from the bone (measured), where no marker on a body sits (the skeleton's farthest, STRN, 13 cm)."""
    motion = anto
    assert "RFRM" not in motion.marker_offsets and "LFRM" not in motion.marker_offsets
    [warning] = [w for w in motion.warnings if w.startswith("not used, too far")]
    assert "R.FRM (read as RFRM) 3" in warning and "cm from the forearm_r's" in warning and "L.FRM (read as LFRM)" in warning
    assert {"RUPA", "STRN", "RELB"} <= set(motion.marker_offsets)  # the body's markers stay


def test_a_marker_labelled_arm_on_the_forearm_is_fitted_on_the_forearm(anto) -> None:
    """Anto.trc's R.Arm / L.Arm stay half way from the lateral epicondyle to the radial styloid (48-51 % in every
    frame): forearm markers. The registry read them as the upper arm's RUPA2 / LUPA2, registered 33 cm down the upper
    arm, beyond its elbow (offset (0.149, -0.046, -0.326) m, 16 cm from the bone; measured). On the forearm the fit
    puts them 54 % (right) and 52 % (left) of the way from the elbow to the wrist marker, 5-6 cm from the bone."""
    for side in "RL":
        segment, offset = anto.marker_offsets[f"{side}FRM2"]
        wrist_segment, wrist = anto.marker_offsets[f"{side}WRA"]
        assert segment == wrist_segment == f"forearm_{side.lower()}"
        assert 0.4 < offset @ wrist / (wrist @ wrist) < 0.65
    assert not {"RUPA2", "LUPA2"} & set(anto.marker_offsets)


@pytest.mark.slow
def test_a_fit_without_static_trial_says_which_segments_no_landmark_fixes() -> None:
    """OpenSim's subject01 walk carries only clusters on its thighs and shanks (no knee or ankle marker): without
    its static trial the fit's left knee is 16.9 deg off OpenSim's own IK on average over the 0.4-1.6 s that IK
    covers (0.3 with it; measured at 61910f6), and nothing said so. The warning names the segments, the shanks
    included, whose clusters the whole walk's registration leaves out (a review: a first version named only the
    segments that kept a registered marker); with the static trial there is none."""
    capture = read_capture(GAIT2354 / "subject01_walk1.trc")
    bare = build_skeleton(Subject(1.80, 72.6, "male"))
    [warning] = [w for w in fit(capture, bare).warnings if w.startswith("no static trial")]
    assert warning.startswith("no static trial, and thigh_l, thigh_r, shank_l, shank_r carry no landmark")
    assert "pelvis" not in warning and "foot_l" not in warning and "hand" not in warning  # the hands are held
    assert warning.endswith("Give the static trial (--static).")
    personalised = personalise(bare, read_capture(GAIT2354 / "subject01_static.trc"))
    assert not [w for w in fit(capture, personalised).warnings if w.startswith("no static trial")]

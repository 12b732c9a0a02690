"""The OpenSim hand-off as a user makes it: ``posture export osim --static static1.trc`` and
``posture process STS1.trc``, then OpenSim 4.6's InverseKinematicsTool with the exported model on
the user's own STS1.trc (no renaming, no task file: OpenSim tracks every marker the model and the
file share). Reference: AddBiomechanics' STS1_ik.mot (its Rajagopal/Lai-Arnold model; OpenSim
with that model reaches 0.98 cm marker RMS on this file, AddBiomechanics' README)."""
from __future__ import annotations

import re
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

from posture.io import read_mot

from _paths import MOCAP, STATIC1, STS1
from posture.batch import bundled_trial

AB_IK = MOCAP / "nimblephysics/data/grf/Subject4/IK/STS1_ik.mot"
AB_MODEL = MOCAP / "nimblephysics/data/grf/Subject4/Models/optimized_scale_and_markers.osim"
_BODY = bundled_trial("STS1").subject
SUBJECT = ["--stature", str(_BODY.stature_m), "--mass", str(_BODY.mass_kg), "--sex", _BODY.sex]
#: the coordinates with large excursions on this trial (SD 10-37 deg, 0.17 m), where the two models'
#: different anatomy (joint axes, segment frames) does not hide the motion
LARGE = ("pelvis_tx", "pelvis_ty", "pelvis_tilt", "hip_flexion_l", "hip_flexion_r", "knee_angle_l", "knee_angle_r")
#: how lumbar and thorax share a trunk bending or rotation is not fixed by the markers (both fits
#: regularise it their own way)
TRUNK_SPLIT = ("lumbar_bending", "lumbar_rotation", "thorax_bending", "thorax_rotation", "thorax_extension")


def _posture(*args: str) -> subprocess.CompletedProcess:
    r = subprocess.run([sys.executable, "-m", "posture", *args], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return r


@pytest.fixture(scope="module")
def handoff(tmp_path_factory):
    osim = pytest.importorskip("opensim")
    osim.Logger.setLevelString("error")
    work = tmp_path_factory.mktemp("opensim")
    _posture("export", "osim", *SUBJECT, "--static", str(STATIC1), "--out", str(work / "S4.osim"))
    _posture("process", str(STS1), *SUBJECT, "--static", str(STATIC1), "--out", str(work / "STS1"))
    # the model the trial was fitted with: the static trial's, its markers registered again on the motion
    _posture("export", "osim", "--results", str(work / "STS1"), "--out", str(work / "fitted.osim"))

    def ik(model_file: Path, name: str) -> None:
        (work / name).mkdir()
        model = osim.Model(str(model_file))
        model.initSystem()
        tool = osim.InverseKinematicsTool()
        tool.setModel(model)
        tool.setMarkerDataFileName(str(STS1))  # the user's own file, as AddBiomechanics gave it
        tool.setStartTime(0.0)
        tool.setEndTime(100.0)
        tool.set_report_errors(True)
        tool.setResultsDir(str(work / name))
        tool.setOutputMotionFileName(str(work / name / "ik.mot"))
        assert tool.run()

    ik(work / "S4.osim", "static_model")
    ik(work / "fitted.osim", "fitted_model")
    return {"work": work, "errors": read_mot(work / "static_model" / "_ik_marker_errors.sto"),
            "opensim": read_mot(work / "fitted_model" / "ik.mot"),
            "ours": read_mot(work / "STS1" / "coordinates.mot"), "addb": read_mot(AB_IK)}


@pytest.mark.slow
def test_opensim_ik_with_the_exported_model_tracks_the_users_own_trc(handoff):
    errors = handoff["errors"]
    assert len(errors) == 1399  # every frame solved
    assert errors["marker_error_RMS"].mean() <= 0.011  # m; OpenSim with the reference model: 0.0098
    assert errors["marker_error_max"].max() <= 0.04  # OpenSim's own acceptance for the worst marker


@pytest.mark.slow
def test_coordinates_mot_is_what_opensim_solves_on_the_exported_model(handoff):
    ours, theirs = handoff["ours"], handoff["opensim"]
    assert ours.attrs["in_degrees"] and theirs.attrs["in_degrees"]
    assert list(ours.columns) == list(theirs.columns)  # same names, same order as the model
    for c in ours.columns[1:]:
        if c in TRUNK_SPLIT or ours[c].std() == 0:  # held joints (neck, wrists) stay at 0 in both
            continue
        rms = float(np.sqrt(np.mean((ours[c] - theirs[c]) ** 2)))
        assert rms < (1e-3 if c in ("pelvis_tx", "pelvis_ty", "pelvis_tz") else 2.0), (c, rms)  # m, deg


@pytest.mark.slow
def test_shared_coordinates_follow_addbiomechanics_with_the_same_sign(handoff):
    ours, addb = handoff["ours"], handoff["addb"]
    shared = [c for c in ours.columns[1:] if c in addb.columns]
    assert len(shared) == 31
    r = {c: float(np.corrcoef(ours[c], addb[c])[0, 1]) for c in shared}
    # every sign agrees; the subtalar axes barely move on a sit-to-stand and are oblique in the reference
    # model (cos 0.79): subtalar_angle_r correlates 0.16 with the documented body (0.30 with a 1.73 m man)
    assert min(r.values()) > 0.0, sorted(r.items(), key=lambda kv: kv[1])[:3]
    assert min(r[c] for c in LARGE) >= 0.99, {c: r[c] for c in LARGE}


#: coordinates that reach r >= 0.99 against OpenSim 4.6's own IK with the reference model (ran: 12 of 31;
#: the ankles 0.991 / 0.994, 0.63 / 0.79 against STS1_ik.mot)
OPENSIM_REFERENCE_099 = LARGE + ("ankle_angle_l", "ankle_angle_r", "hip_adduction_l", "hip_adduction_r",
                                 "pelvis_rotation")


def opensim_reference_ik(trc: Path, out: Path, model_file: Path = AB_MODEL) -> dict:
    """OpenSim 4.6's InverseKinematicsTool with AddBiomechanics' own reference model (or ``model_file``) on a
    trial's TRC: the reference solution as OpenSim reads that model (the bundled ``*_ik.mot`` are not, see
    the tests below)."""
    osim = pytest.importorskip("opensim")
    osim.Logger.setLevelString("error")
    out.mkdir()
    model = osim.Model(str(model_file))
    model.initSystem()
    tool = osim.InverseKinematicsTool()
    tool.setModel(model)
    tool.setMarkerDataFileName(str(trc))
    tool.setStartTime(0.0)
    tool.setEndTime(100.0)
    tool.set_report_errors(True)
    tool.setResultsDir(str(out))
    tool.setOutputMotionFileName(str(out / "ik.mot"))
    assert tool.run()
    return {"ik": read_mot(out / "ik.mot"), "errors": read_mot(out / "_ik_marker_errors.sto")}


@pytest.fixture(scope="module")
def opensim_reference(handoff):
    return opensim_reference_ik(STS1, handoff["work"] / "reference_model")


@pytest.mark.slow
def test_shared_coordinates_follow_opensims_own_solution_with_the_reference_model(handoff, opensim_reference):
    """The same comparison against OpenSim's IK with the reference model (0.98 cm marker RMS, as the issue
    quotes): 12 of 31 coordinates reach r >= 0.99, the ankles among them, where STS1_ik.mot gives 8 of 31
    and the ankles 0.63 / 0.79. STS1_ik.mot's ankles and subtalars correlate only 0.66-0.82 with OpenSim's
    own solution on the same model and file: they are the solution of another reading of the model."""
    ours, ref, addb = handoff["ours"], opensim_reference["ik"], handoff["addb"]
    assert opensim_reference["errors"]["marker_error_RMS"].mean() < 0.0105
    r = {c: float(np.corrcoef(ours[c], ref[c])[0, 1]) for c in ours.columns[1:] if c in ref.columns and c in addb.columns}
    assert len(r) == 31
    assert min(r.values()) > 0.5, sorted(r.items(), key=lambda kv: kv[1])[:3]
    assert min(r[c] for c in OPENSIM_REFERENCE_099) >= 0.99, {c: r[c] for c in OPENSIM_REFERENCE_099}
    for c in ("ankle_angle_l", "ankle_angle_r", "subtalar_angle_l", "subtalar_angle_r"):
        assert float(np.corrcoef(addb[c], ref[c])[0, 1]) < 0.9, c


@pytest.mark.slow
def test_the_model_of_a_results_folder_is_the_one_coordinates_mot_belongs_to(handoff):
    """``export osim --results`` rebuilds the skeleton the trial was fitted with: the static trial's
    bones and marker names, with the markers where the fit registered them on the motion."""
    work = handoff["work"]
    direct, fitted = (work / "S4.osim").read_text(), (work / "fitted.osim").read_text()
    names = [re.findall(r'<Marker name="([^"]+)">', t) for t in (direct, fitted)]
    assert set(names[0]) <= set(names[1]) and "L.ASIS" in names[0]
    bodies = [re.findall(r'<Body name="([^"]+)">', t) for t in (direct, fitted)]
    assert bodies[0] == bodies[1]
    masses = [np.array(re.findall(r"<mass>([^<]+)</mass>", t), float) for t in (direct, fitted)]
    np.testing.assert_allclose(masses[0], masses[1], rtol=1e-12)
    where = [dict(re.findall(r'<Marker name="([^"]+)">.*?<location>([^<]+)</location>', t, re.S)) for t in (direct, fitted)]
    moved = [m for m in names[0] if not np.allclose(np.fromstring(where[0][m], sep=" "), np.fromstring(where[1][m], sep=" "))]
    assert moved, "the registration on the motion moved no marker"


def test_the_references_subtalar_swing_is_not_in_the_foot_markers():
    """Why 'every coordinate r >= 0.99 with STS1_ik.mot' is not a fair target for the small coordinates:
    AddBiomechanics' left subtalar swings by about 50 degrees (5th to 95th percentile) between sitting
    and standing, yet the left foot's own markers turn far less in the frontal plane: the line from the
    5th metatarsal head to the toe marker, 5.7 cm medial of it, tilts by 12 degrees over the trial (its
    height difference 2.4-3.6 cm). The reference's subtalar takes the shank's axial turn, which its 1-DOF
    knee cannot; our fit does not, and the two correlate 0.66 there. A check of the reference's data,
    not of this project's code."""
    from posture.io import read_capture

    addb = read_mot(AB_IK)
    swing = np.degrees(np.percentile(addb["subtalar_angle_l"], 95) - np.percentile(addb["subtalar_angle_l"], 5))
    assert swing > 40.0
    cap = read_capture(STS1)
    labels = list(cap.labels)
    toe, mt5, heel = (cap.positions_m[:, labels.index(n)] for n in ("LTOE", "LMT5", "LHEE"))
    forward = (toe - heel)[:, :2] / np.linalg.norm((toe - heel)[:, :2], axis=1)[:, None]
    across = np.abs(np.sum((toe - mt5)[:, :2] * np.stack([-forward[:, 1], forward[:, 0]], axis=1), axis=1))
    tilt = np.degrees(np.arctan2(toe[:, 2] - mt5[:, 2], across))
    assert np.percentile(tilt, 95) - np.percentile(tilt, 5) < 15.0 < swing / 2


def _replayed_marker_rms_m(osim, model_file: Path, every: int = 10) -> float:
    """Mean over frames (every ``every``-th) of the marker RMS of ``model_file`` driven by STS1_ik.mot's
    coordinates, against STS1.trc's markers (OpenSim's own kinematics of the model, no fit)."""
    model = osim.Model(str(model_file))
    state = model.initSystem()
    coords = model.getCoordinateSet()
    markers = model.getMarkerSet()
    trc = osim.TimeSeriesTableVec3(str(STS1))
    labels = list(trc.getColumnLabels())
    names = [markers.get(i).getName() for i in range(markers.getSize()) if markers.get(i).getName() in labels]
    mot = read_mot(AB_IK)
    degrees = bool(mot.attrs.get("in_degrees"))
    per_frame = []
    for k in range(0, len(mot), every):
        for c in mot.columns[1:]:
            if coords.contains(c):
                co, v = coords.get(c), float(mot[c].iloc[k])
                co.setValue(state, np.radians(v) if degrees and co.getMotionType() == 1 else v, False)
        model.realizePosition(state)
        row = trc.getRowAtIndex(k)
        err = [np.linalg.norm([row[labels.index(n)].get(i) - markers.get(n).getLocationInGround(state).get(i)
                               for i in range(3)]) for n in names]
        per_frame.append(np.sqrt(np.nanmean(np.square(err))))
    return float(np.mean(per_frame))


@pytest.mark.slow
def test_the_reference_solution_is_not_opensims_reading_of_its_own_model(tmp_path):
    """Why the knee-coupled columns of STS1_ik.mot (ankle, subtalar) are not a fair target: AddBiomechanics
    solved it with nimblephysics, which read OpenSim's PolynomialFunction coefficients in reverse order
    (nimblephysics issue #98, fixed by pull request #101 in January 2023; this data set came with its pull
    request #42, 2021). The reference model's walker knees couple the tibia's other rotations and
    translations to the knee angle through ten such polynomials. Replayed by OpenSim 4.6 as the file
    documents them (highest order first), the reference's own solution misses the markers by 2.8 cm RMS
    (its feet by about 6 cm); with the coefficients reversed, by 1.0 cm, the accuracy AddBiomechanics
    reports. A check of the reference's data, not of this project's code."""
    osim = pytest.importorskip("opensim")
    osim.Logger.setLevelString("error")
    text = AB_MODEL.read_text()
    pattern = re.compile(r"(<PolynomialFunction name=\"[^\"]*\">(?:\s|<!--.*?-->)*<coefficients>)([^<]*)(</coefficients>)")
    reversed_text, n = pattern.subn(lambda m: m.group(1) + " ".join(m.group(2).split()[::-1]) + m.group(3), text)
    assert n == 10  # the two knees' coupled rotations and translations
    (tmp_path / "reversed.osim").write_text(reversed_text)
    as_documented = _replayed_marker_rms_m(osim, AB_MODEL)
    as_solved = _replayed_marker_rms_m(osim, tmp_path / "reversed.osim")
    assert as_documented > 0.025
    assert as_solved < 0.011


def _trunk_pitch_deg(mot) -> np.ndarray:
    """The trunk's sagittal turn in the lab as a model's coordinates give it (OpenSim's signs: extension
    positive): the pelvis's tilt plus every extension between the pelvis and the arms' parent."""
    return (mot["pelvis_tilt"] + mot["lumbar_extension"] + (mot["thorax_extension"] if "thorax_extension" in mot
                                                              else 0.0)).to_numpy()


def _torso_markers_pitch_deg() -> np.ndarray:
    """The sagittal turn of STS1's five torso markers (C7, the two sternum and the two shoulder markers,
    the reference model's torso set) as a rigid cloud, from frame 0 (Kabsch): what the markers alone say
    the trunk does, with no model. Extension positive, as OpenSim's."""
    from posture.io import read_capture

    cap = read_capture(STS1)
    labels = list(cap.labels)
    cloud = np.stack([cap.positions_m[:, labels.index(n)] for n in ("C7", "LSTN", "RSTN", "LSHO", "RSHO")], axis=1)
    first = cloud[0] - cloud[0].mean(axis=0)
    pitch = []
    for frame in cloud:
        u, _, vt = np.linalg.svd((frame - frame.mean(axis=0)).T @ first)
        rot = u @ np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))]) @ vt
        pitch.append(np.degrees(np.arctan2(rot[2, 0], rot[0, 0])))  # z up, y lateral: a turn about y
    return np.array(pitch)


@pytest.mark.slow
def test_the_arms_flexion_differs_from_the_reference_by_the_trunk_alone(handoff, opensim_reference):
    """Why arm_flex (sd 13-15 degrees on this trial) reaches only r 0.92 / 0.94 against OpenSim's own IK
    with the reference model (ran): the humerus is measured from the trunk, and the two trunks turn
    differently. With the reference's trunk pitch put in place of ours, our arm_flex correlates 0.997 /
    0.998 with the reference's. Of the two trunks, ours turns as the torso's own five markers do (slope
    1.06 on their rigid turn), while the reference's one-joint torso, pivoting on the pelvis at L5/S1,
    overshoots them by 39 % (slope 1.39; it correlates a little better, 0.989 against our 0.977). A check
    of what the criterion compares, with the markers as the only independent party."""
    ours, ref = handoff["ours"], opensim_reference["ik"]
    t_ours, t_ref = _trunk_pitch_deg(ours), _trunk_pitch_deg(ref)
    for side in ("l", "r"):
        arm = f"arm_flex_{side}"
        assert np.corrcoef(ours[arm], ref[arm])[0, 1] < 0.97
        assert np.corrcoef(ours[arm], ref[arm] + t_ref - t_ours)[0, 1] >= 0.99
    markers = _torso_markers_pitch_deg()
    slope_ours, slope_ref = np.polyfit(markers, t_ours, 1)[0], np.polyfit(markers, t_ref, 1)[0]
    assert 0.9 < slope_ours < 1.2 and slope_ref > 1.3, (slope_ours, slope_ref)
    assert np.corrcoef(markers, t_ours)[0, 1] > 0.97


@pytest.mark.slow
def test_opensims_own_model_misses_the_criterion_with_its_markers_moved_5_mm(handoff, opensim_reference):
    """What 'every shared coordinate r >= 0.99' asks of two models: the reference model against itself,
    with each of its 49 markers moved by a random 5 mm (sd per axis, seed 0) in its body, solved by the
    same OpenSim IK on the same file. The small coordinates part first: ran, 28 of 31 reach 0.99
    (pro_sup_l 0.958, pelvis_list 0.977, pro_sup_r 0.983); with 10 mm, 19-22 of 31 over two seeds, and
    pelvis_list 0.90-0.91, as ours (0.91). Ours reaches 12 of 31. On the small coordinates the criterion
    measures where two models put their markers as much as the models (how far our registration lies
    from the reference model's placements is not measured here)."""
    osim = pytest.importorskip("opensim")
    model = osim.Model(str(AB_MODEL))
    rng = np.random.default_rng(0)
    markers = model.getMarkerSet()
    for i in range(markers.getSize()):
        marker = markers.get(i)
        loc, d = marker.get_location(), rng.normal(0.0, 0.005, 3)
        marker.set_location(osim.Vec3(loc.get(0) + d[0], loc.get(1) + d[1], loc.get(2) + d[2]))
    moved_file = handoff["work"] / "reference_moved_5mm.osim"
    model.printToXML(str(moved_file))
    moved = opensim_reference_ik(STS1, handoff["work"] / "reference_moved_5mm", model_file=moved_file)["ik"]
    ref, ours = opensim_reference["ik"], handoff["ours"]
    shared = [c for c in ours.columns[1:] if c in ref.columns and c in handoff["addb"].columns]
    r = {c: float(np.corrcoef(moved[c], ref[c])[0, 1]) for c in shared}
    assert len(shared) == 31
    assert 24 <= sum(v >= 0.99 for v in r.values()) <= 30, sorted(r.items(), key=lambda kv: kv[1])[:5]
    assert r["pelvis_list"] < 0.99 and min(r[c] for c in LARGE) > 0.999

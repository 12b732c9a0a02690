"""The optional shoulder girdle: a scapula per side turning about the sternoclavicular joint.

Truths: the geometry tests check the built model against itself with and without the girdle (same
body at q = 0, the motion each coordinate's name promises). The capture tests use Kinetics Toolkit's
wheelchair-racing and tennis-serve recordings (data/mocap/kineticstoolkit, Apache-2.0): their markers
are the truth, and the numbers before the girdle are the same fit without it, measured in the test.
"""
from __future__ import annotations

import dataclasses
import re
import warnings

import numpy as np
import pinocchio as pin
import pytest

from posture.fit import fit
from posture.io import read_capture
from posture.scale import load_personalisation, needs_girdle, personalisation_cache, personalise, save_personalisation
from skeletons import Subject, build_skeleton
from skeletons.osim import to_osim

from _paths import MOCAP

KTK = MOCAP / "kineticstoolkit/data"
SUBJECT = Subject(1.75, 70.0, "male")  # not given with the files (as in test_fit_full_body_captures)
GIRDLE_COORDS = ("clav_elev_l", "clav_prot_l", "clav_rot_l", "clav_elev_r", "clav_prot_r", "clav_rot_r")


def _positions(skeleton, q, names):
    data = skeleton.model.createData()
    pin.framesForwardKinematics(skeleton.model, data, q)
    return {n: data.oMf[skeleton.model.getFrameId(n)].translation.copy() for n in names}


def _set(skeleton, q, coordinate, deg):
    q = q.copy()
    q[skeleton.model.joints[skeleton.model.getJointId(coordinate)].idx_q] = np.radians(deg)
    return q


def test_the_girdle_adds_three_coordinates_per_side_and_changes_nothing_at_rest() -> None:
    plain, girdle = build_skeleton(SUBJECT), build_skeleton(SUBJECT, girdle=True)
    assert girdle.model.nq == plain.model.nq + 6
    assert [n for n in girdle.model.names if n.startswith("clav_")] == list(GIRDLE_COORDS)
    assert girdle.has_girdle and not plain.has_girdle
    assert girdle.segment_names[-2:] == ("scapula_l", "scapula_r")
    assert girdle.marker_segments["LSHO"] == "scapula_l" and plain.marker_segments["LSHO"] == "thorax"
    assert sum(i.mass for i in girdle.model.inertias) == pytest.approx(SUBJECT.mass_kg)
    names = [*plain.marker_frames, *(f"jc_{n}" for n in plain.joint_centre_frames)]
    qp, qg = plain.neutral_q(), girdle.neutral_q()
    assert np.allclose(qg[[girdle.model.joints[girdle.model.getJointId(c)].idx_q for c in GIRDLE_COORDS]], 0.0)
    a, b = _positions(plain, qp, names), _positions(girdle, qg, names)
    assert max(np.linalg.norm(a[n] - b[n]) for n in names) < 1e-12


@pytest.mark.parametrize("side, sign", [("l", 1.0), ("r", -1.0)])
def test_each_girdle_coordinate_moves_the_shoulder_the_way_its_name_says(side, sign) -> None:
    sk = build_skeleton(SUBJECT, girdle=True)
    q0 = sk.neutral_q()
    S, other = f"{side.upper()}SHO", f"{'R' if side == 'l' else 'L'}SHO"
    names = [S, other, f"jc_elbow_{side}"]
    rest = _positions(sk, q0, names)
    up = _positions(sk, _set(sk, q0, f"clav_elev_{side}", 20.0), names)
    fwd = _positions(sk, _set(sk, q0, f"clav_prot_{side}", 20.0), names)
    assert up[S][2] - rest[S][2] > 0.02 and up[f"jc_elbow_{side}"][2] > rest[f"jc_elbow_{side}"][2]
    assert fwd[S][0] - rest[S][0] > 0.02
    sc = _positions(sk, q0, [f"jc_sc_{side}"])[f"jc_sc_{side}"]
    assert np.linalg.norm(fwd[S] - sc) == pytest.approx(np.linalg.norm(rest[S] - sc))  # it turns about the joint
    assert sign * rest[S][1] > 0
    assert np.allclose(up[other], rest[other]) and np.allclose(fwd[other], rest[other])


def test_scapula_clusters_ask_for_the_girdle_and_plug_in_gait_does_not() -> None:
    assert needs_girdle(["LSCP1", "LSCP2", "STRN"])
    assert not needs_girdle(["LSHO", "RSHO", "C7", "CLAV", "LUPA", "LELB"])
    racing = read_capture(KTK / "kinematics_racing_static.c3d", up_axis="y")
    assert {"LSCP1", "RSCP3"} <= set(racing.labels)  # the file's ScapulaL1 ... ScapulaR3
    assert needs_girdle(racing.labels)


def test_a_personalisation_keeps_its_girdle_and_a_forced_choice_has_its_own_cache(tmp_path) -> None:
    static = read_capture(KTK / "kinematics_racing_static.c3d", up_axis="y")
    sk = personalise(build_skeleton(SUBJECT), static)
    assert sk.has_girdle and sk.marker_segments["LSCP1"] == "scapula_l"
    back = load_personalisation(save_personalisation(tmp_path / "p.json", sk))
    assert back.has_girdle and back.model.nq == sk.model.nq
    assert np.allclose(back.model.frames[back.model.getFrameId("RSCP2")].placement.translation,
                       sk.model.frames[sk.model.getFrameId("RSCP2")].placement.translation)
    off = personalise(build_skeleton(SUBJECT), static, girdle=False)
    assert not off.has_girdle and off.marker_segments["LSCP1"] == "thorax"
    names = {personalisation_cache(SUBJECT, "ab" * 32, tmp_path, girdle=g).name for g in (None, True, False)}
    assert len(names) == 3


def test_the_opensim_export_carries_the_scapulae(tmp_path) -> None:
    sk = build_skeleton(SUBJECT, girdle=True)
    text = to_osim(sk)
    assert '<Body name="scapula_l">' in text and '<Body name="scapula_r">' in text
    assert "<mass>0</mass>" in text.split('<Body name="scapula_l">')[1].split("</Body>")[0]
    for c in GIRDLE_COORDS:
        assert f'<Coordinate name="{c}">' in text
    assert "<socket_parent_frame>/bodyset/scapula_l</socket_parent_frame>" in text  # the arm hangs from it
    opensim = pytest.importorskip("opensim")
    path = tmp_path / "girdle.osim"
    path.write_text(text)
    model = opensim.Model(str(path))
    model.initSystem()
    assert model.getCoordinateSet().getSize() == sk.model.nv


def _hide_scapulae(capture):
    """The same capture with its scapula clusters under names the registry does not know (the fit then
    registers them on the thorax, as before the girdle)."""
    return dataclasses.replace(capture, labels=tuple(l.replace("SCP", "XSC") for l in capture.labels))


def _summary(motion):
    worst = np.nan_to_num(motion.residuals_m, nan=0.0).max(axis=1)
    rms = float(np.sqrt(np.nanmean(motion.residuals_m**2)))
    return motion.converged[motion.fitted].mean(), rms, worst.max(), int((worst > 0.10).sum())


def _pelvis_step_deg(motion) -> float:
    """Median rotation of the pelvis between consecutive frames, degrees."""
    R = [pin.Quaternion(q[3:7]).matrix() for q in motion.q]
    return float(np.median([np.degrees(np.linalg.norm(pin.log3(a.T @ b))) for a, b in zip(R[:-1], R[1:])]))


@pytest.mark.slow
def test_wheelchair_racing_follows_its_scapulae() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the up axis guess
        motion_cap = read_capture(KTK / "kinematics_racing_propulsion.c3d")
        static = read_capture(KTK / "kinematics_racing_static.c3d")
    girdle = personalise(build_skeleton(SUBJECT), static)
    plain = personalise(build_skeleton(SUBJECT), _hide_scapulae(static))
    assert girdle.has_girdle and not plain.has_girdle
    with_g = fit(motion_cap, girdle)
    without = fit(_hide_scapulae(motion_cap), plain)
    cg, rg, mg, og = _summary(with_g)
    cp, rp, mp, op = _summary(without)
    # measured: girdle 99.4 % converged, RMS 1.83 cm, max 12.4 cm, 5 frames over 10 cm; without it 98.4 %,
    # 3.35 cm, 20.7 cm, 92 frames. Before the unseen pelvis was held to its previous rotation: 2.15 cm,
    # 12.8 cm, 26 frames (girdle), the pelvis turning 14.4 deg per frame (median); now 3.8
    assert cg >= 0.98
    assert rg < rp - 0.008 and rg < 0.021
    assert mg < 0.15 and og <= 15 and op >= 2 * og
    assert _pelvis_step_deg(with_g) < 5.0 and _pelvis_step_deg(without) < 5.0
    # the sternum marker is missing in 679 of 700 frames: the warnings say the thorax is not anchored
    listed = [w for w in with_g.warnings if "more groups" not in w]
    assert listed and all(re.search(r"the thorax has [01] markers? of its own in this frame \(1 in the fit\)", w)
                          for w in listed), listed


@pytest.mark.slow
def test_a_tennis_serve_with_the_girdle_fits_its_acromion_markers() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cap = read_capture(KTK / "kinematics_tennis_serve.c3d")
    plain = fit(cap, build_skeleton(SUBJECT))
    girdle = fit(cap, build_skeleton(SUBJECT, girdle=True))
    _, rp, _, op = _summary(plain)
    cg, rg, _, og = _summary(girdle)
    # measured: 2.19 -> 1.47 cm RMS, 132 -> 5 frames over 10 cm
    assert rg < 0.016 and rp - rg > 0.005
    assert og <= 15 and op >= 100
    assert cg >= 0.99
    sho = girdle.marker_labels.index("LSHO")
    assert np.nanmean(girdle.residuals_m[:, sho]) < 0.5 * np.nanmean(plain.residuals_m[:, plain.marker_labels.index("LSHO")])


def test_the_glb_and_urdf_exports_take_a_girdle_skeleton() -> None:
    import io

    import trimesh

    from skeletons.export import segment_parents, to_glb, to_urdf

    sk = build_skeleton(SUBJECT, girdle=True)
    q = np.repeat(sk.neutral_q()[None], 2, axis=0)
    q[1] = _set(sk, q[1], "clav_elev_l", 20.0)
    scene = trimesh.load(io.BytesIO(to_glb(sk, q, rate_hz=100.0)), file_type="glb")
    assert len(scene.geometry) == 16  # one mesh per segment of the table; the scapulae are massless frames
    assert segment_parents(sk)["upper_arm_l"] == "thorax"
    urdf = to_urdf(sk)
    assert '<joint name="clav_elev_l" type="revolute"><parent link="thorax"/>' in urdf


@pytest.mark.slow
def test_process_with_the_girdle_on_writes_its_coordinates(tmp_path) -> None:
    from posture.process import process_trial

    s = process_trial(KTK / "kinematics_tennis_serve.c3d", SUBJECT, out_dir=tmp_path / "serve", girdle=True,
                      task="tennis serve")
    assert s["marker_rms_m"] < 0.016  # 2.19 cm without the girdle (test above)
    header = next(l for l in (tmp_path / "serve/coordinates.mot").read_text().splitlines() if l.startswith("time"))
    assert all(c in header.split("\t") for c in GIRDLE_COORDS)


def test_the_process_command_takes_the_girdle_choice() -> None:
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "posture", "process", "--help"], capture_output=True, text=True)
    assert "--girdle {auto,on,off}" in out.stdout
    bad = subprocess.run([sys.executable, "-m", "posture", "process", "x.c3d", "--stature", "1.7", "--mass", "70",
                          "--sex", "male", "--out", "o", "--girdle", "yes"], capture_output=True, text=True)
    assert bad.returncode == 2 and "invalid choice: 'yes'" in bad.stderr


@pytest.mark.slow
def test_only_a_capture_without_pelvis_markers_has_an_unseen_pelvis_rotation(monkeypatch) -> None:
    """``fit`` asks ``unseen_root_axes`` which of the pelvis' rotations no marker sees: all three for the
    racing capture (no pelvis or leg markers: the trunk joints can unwind any turn of the pelvis), none
    for the tennis serve's full Plug-in Gait set."""
    import posture.fit as fit_module

    seen = []
    real = fit_module.unseen_root_axes
    monkeypatch.setattr(fit_module, "unseen_root_axes", lambda *a, **k: seen.append(real(*a, **k)) or seen[-1])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        racing = read_capture(KTK / "kinematics_racing_propulsion.c3d")
        tennis = read_capture(KTK / "kinematics_tennis_serve.c3d")
    for capture, expected in ((racing, [True, True, True]), (tennis, [False, False, False])):
        seen.clear()
        short = dataclasses.replace(capture, positions_m=capture.positions_m[:30],
                                    filled=None if capture.filled is None else capture.filled[:30])
        fit(short, build_skeleton(SUBJECT))
        assert seen and all(s.tolist() == expected for s in seen), (capture.source, seen)


@pytest.mark.slow
def test_a_manifest_row_chooses_the_girdle_and_summary_json_says_which(tmp_path) -> None:
    """The racing static trial as a capture (it has scapula clusters): an empty ``girdle`` cell is auto
    (on), ``off`` turns it off; summary.json's ``girdle`` and the fingerprint follow the cell."""
    import json

    from posture.batch import fingerprint, read_manifest, run_batch

    manifest = tmp_path / "m.csv"
    capture = KTK / "kinematics_racing_static.c3d"
    manifest.write_text("capture,subject,stature_m,mass_kg,sex,trial,girdle,seated\n"
                        f"{capture},S1,1.75,70,male,auto_row,,all\n{capture},S2,1.75,70,male,off_row,off,all\n")
    trials = read_manifest(manifest)
    assert "girdle" not in fingerprint(trials[0], {}) and fingerprint(trials[1], {})["girdle"] == "off"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        table = run_batch(trials, tmp_path / "out", progress=False)
    assert list(table["run"]) == ["done", "done"], table.to_dict("records")
    girdle = {name: json.loads((tmp_path / "out" / name / "summary.json").read_text())["girdle"]
              for name in ("auto_row", "off_row")}
    assert girdle == {"auto_row": True, "off_row": False}


@pytest.mark.slow
def test_auto_turns_the_girdle_on_where_the_acromion_markers_move_against_the_thorax() -> None:
    """``acromion_moves``: the tennis serve's acromion markers move 6.1 cm (median spread) against its
    thorax markers; walking, sit-to-stand and static captures 2.4 cm or less. Only the serve is caught."""
    from posture.scale import acromion_moves

    files = {"tennis": KTK / "kinematics_tennis_serve.c3d",
             "sit-to-stand": MOCAP / "nimblephysics/data/grf/Subject4/MarkerData/STS1.trc",
             "walking": MOCAP / "BTKData/Input/C3DSamples/PiG/PiG_Motion-FlatFoot-Full.c3d",
             "static": MOCAP / "BTKData/Input/C3DSamples/PiG/PiG_Calibration-FlatFoot-Full.c3d"}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        moved = {k: acromion_moves(c.labels, c.positions_m) for k, c in ((k, read_capture(f)) for k, f in files.items())}
    assert moved == {"tennis": True, "sit-to-stand": False, "walking": False, "static": False}


@pytest.mark.slow
def test_posture_process_auto_gives_the_tennis_serve_its_girdle(tmp_path) -> None:
    from posture.process import process_trial

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = process_trial(KTK / "kinematics_tennis_serve.c3d", SUBJECT, out_dir=tmp_path / "serve")
    # measured: 1.47 cm RMS with the girdle (2.19 without)
    assert s["girdle"] is True and s["marker_rms_m"] < 0.016

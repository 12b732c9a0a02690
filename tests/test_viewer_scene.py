"""Viewer scene, server side (no browser): the skinned body as sent, the display toggles, the views'
ownership of their objects, the camera, the trial's seat (seat.json) and the trial list."""
from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from skeletons import Subject

from _viewer_support import FakeClient, shown_surface, skinned_vertices

SUBJECT = Subject(1.80, 72.0, "male", name="S4")


@pytest.fixture()
def session_of(tmp_path_factory):
    from viewer.app import ViewerApp
    from viewer.session import Session

    opened = []

    def make(source, **kw):
        app = ViewerApp(source, port=0, predict=False, **kw).start()
        s = Session(app, FakeClient(app.server))
        opened.append((app, s))
        return s

    yield make
    for app, s in opened:
        s.close()
        app.stop()


def test_skinned_body_as_sent_stands_at_the_subject_stature(session_of, make_trial, tmp_path: Path) -> None:
    s = session_of(make_trial(tmp_path / "T1", n_frames=6, subject=SUBJECT))
    body = s.trial_scene.figure.body
    assert body is not None and body.skin.handle.name == "/trial/body/skin"
    assert len(body.skin.handle.bones) == 19 and body.skin.handle.vertices.shape == (13348, 3)
    skeleton = s.trial_scene.figure.skeleton
    body.pose(pin.neutral(skeleton.model))  # the skeleton's standing reference
    standing = skinned_vertices(body.skin.handle)
    assert np.ptp(standing[:, 2]) == pytest.approx(SUBJECT.stature_m, abs=0.02)
    # four weights per vertex in the browser against all of them on the server: a few mm at most
    error = np.linalg.norm(standing - body.vertices(), axis=1)
    assert np.percentile(error, 99) < 0.002 and error.max() < 0.01
    # seated (the trial's first frame): the pelvis part sits on the skeleton's mid-hip
    body.pose(s.trial.q[0])
    seated = skinned_vertices(body.skin.handle)
    assert np.ptp(seated[:, 2]) < SUBJECT.stature_m - 0.3


def test_display_toggles_body_skeleton_and_comfort_colours(session_of, make_trial, tmp_path: Path) -> None:
    from viewer.panels import VERDICT_RGB

    s = session_of(make_trial(tmp_path / "T1", n_frames=6, subject=SUBJECT))
    figure = s.trial_scene.figure
    skin = figure.body.skin.handle
    assert skin.visible and not any(n.visible for n in figure.manikin.nodes.values()) and not s.markers.visible
    s.panels.display.skeleton.value = True  # capsules, markers and residuals; the skin turns see-through
    assert all(n.visible for n in figure.manikin.nodes.values()) and s.markers.measured.visible
    assert skin.opacity == pytest.approx(0.35)
    s.panels.display.comfort.value = True  # one colour per segment: the worst verdict of its angles
    pieces = figure.body.comfort
    assert not skin.visible and set(pieces) == set(figure.skeleton.segments.index)
    verdicts = figure.verdicts
    knee = verdicts["knee_l"]
    assert tuple(pieces["shank_l"].handle.color) == VERDICT_RGB[knee]
    assert tuple(figure.manikin.mesh_nodes["shank_l"].color) == VERDICT_RGB[knee]
    s.panels.display.body.value = False
    assert not any(p.handle.visible for p in pieces.values())
    s.panels.display.comfort.value = False
    s.panels.display.body.value = True
    assert skin.visible and not any(p.handle.visible for p in pieces.values())


def test_the_camera_is_framed_once_per_trial_and_on_reset(session_of, make_trial, tmp_path: Path) -> None:
    from viewer.session import CAMERA_FROM_PELVIS_M

    make_trial(tmp_path / "A", n_frames=8, subject=SUBJECT)
    make_trial(tmp_path / "B", n_frames=8, subject=Subject(1.62, 55.0, "female", name="F"))
    s = session_of(tmp_path)
    framed = np.array(s.client.camera.position)
    np.testing.assert_allclose(framed, s.trial.q[0][:3] + CAMERA_FROM_PELVIS_M)
    s.client.camera.position = (3.0, 3.0, 3.0)  # the user moved it
    for _ in range(5):
        s.panels.trial.step_fwd.value = True
    assert s.playback.frame == 5 and s.client.camera.position == (3.0, 3.0, 3.0)
    s.panels.display.reset_view.value = True
    np.testing.assert_allclose(s.client.camera.position, s.trial.q[5][:3] + CAMERA_FROM_PELVIS_M)
    s.client.camera.position = (3.0, 3.0, 3.0)
    s.panels.trial.picker.value = s.panels.trial.picker.options[1]  # another trial: framed again
    np.testing.assert_allclose(s.client.camera.position, s.trial.q[0][:3] + CAMERA_FROM_PELVIS_M)


def _set_status(folder: Path, status: str | None, rms_m: float | None, reasons: list[str] = ()) -> None:
    path = folder / "summary.json"
    summary = json.loads(path.read_text())
    if status is not None:
        summary.update(status=status, status_reasons=list(reasons))
    summary["marker_rms_m"] = rms_m
    path.write_text(json.dumps(summary))


def test_trials_are_listed_best_first_with_their_status(session_of, make_trial, tmp_path: Path) -> None:
    from viewer.source import open_source

    for name, status, rms in (("T1", "failed", 0.004), ("T2", "ok", 0.012), ("T3", "poor", 0.008),
                              ("T4", None, 0.009), ("T5", "ok", 0.006)):
        make_trial(tmp_path / name, n_frames=4)
        _set_status(tmp_path / name, status, rms, ["marker RMS 66 cm"] if status == "failed" else [])
    make_trial(tmp_path / "T6", n_frames=4)
    (tmp_path / "T6" / "summary.json").unlink()
    source = open_source(tmp_path)
    assert [e.label for e in source.entries] == [
        "T5 · ok · 6.0 mm", "T4 · ok · 9.0 mm", "T2 · ok · 12.0 mm", "T3 · poor · 8.0 mm", "T1 · failed · 4.0 mm",
        "T6 · unfinished"]  # no status (an older summary) reads as ok
    s = session_of(tmp_path)
    assert s.trial.name == "T5" and s.panels.trial.picker.value == "T5 · ok · 6.0 mm"
    s.panels.trial.picker.value = "T1 · failed · 4.0 mm"
    assert "quality **failed**: marker RMS 66 cm" in s.panels.trial.status.content


SEAT = {"schema": 1, "source": "estimated", "how": "fitted to the seat contact forces of the seated frames.",
        "pan": {"point_m": None, "normal": [0.0, 0.0, 1.0], "length_m": 0.45, "width_m": 0.48, "front_edge_m": None},
        "backrest": {"point_m": None, "normal": [0.97, 0.0, 0.26], "height_m": 0.55, "width_m": 0.45},
        "floor": {"point_m": [0.3, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}, "wheel": None}


def test_seat_json_is_drawn_under_the_pelvis_and_its_absence_draws_nothing(session_of, make_trial, tmp_path: Path) -> None:
    from viewer.seat import seat_meshes, read_seat

    folder = make_trial(tmp_path / "results" / "T1", n_frames=4, subject=SUBJECT)
    make_trial(tmp_path / "results" / "T2", n_frames=4, subject=SUBJECT, seed=1)
    s = session_of(tmp_path / "results")
    hip = s.trial_scene.figure.placed({"h": s.trial_scene.figure.skeleton.joint_centre_frames["mid_hip"]})["h"]
    seat = dict(SEAT, pan=dict(SEAT["pan"], point_m=[hip[0], 0.0, hip[2] - 0.11], front_edge_m=[hip[0] + 0.35, 0.0, hip[2] - 0.11]),
                backrest=dict(SEAT["backrest"], point_m=[hip[0] - 0.15, 0.0, hip[2] + 0.2]))
    (folder / "seat.json").write_text(json.dumps(seat))
    pan = seat_meshes(read_seat(folder))["seat_pan"]
    assert pan.bounds[1, 2] == pytest.approx(hip[2] - 0.11, abs=1e-6)  # top face through point_m
    assert pan.bounds[1, 0] == pytest.approx(hip[0] + 0.35, abs=1e-6) and pan.extents[0] == pytest.approx(0.45)
    s.load_trial(0)
    assert set(s.trial_scene.fixtures) == {"seat_pan", "seat_backrest", "floor"}
    node = s.trial_scene.fixtures["seat_pan"]
    assert node.name == "/trial/seat/seat_pan"
    v = np.asarray(node.vertices)
    # under the pelvis: the pan spans the mid-hip's x and y, its top 11 cm below
    assert v[:, 0].min() < hip[0] < v[:, 0].max() and v[:, 1].min() < hip[1] < v[:, 1].max()
    assert v[:, 2].max() == pytest.approx(hip[2] - 0.11, abs=1e-5)
    assert "Seat (estimated): fitted to the seat contact forces" in s.panels.trial.status.content
    s.load_trial(1)  # no seat.json: no seat, and the line says so
    assert s.trial_scene.fixtures == {} and "No seat.json: no seat is drawn" in s.panels.trial.status.content
    (folder / "seat.json").write_text(json.dumps(dict(seat, pan=dict(seat["pan"], normal=[0, 0, 0]))))
    s.load_trial(0)
    assert "seat.json: pan.normal: the normal is zero" in s.panels.trial.status.content and s.trial_scene.fixtures == {}


@pytest.mark.slow
def test_predicted_posture_shows_its_package_and_points(session_of, tmp_path: Path) -> None:
    import posture
    from skeletons.datafiles import data_path

    sedan = posture.load_package(data_path("packages/sedan.json"))
    prediction = posture.predict_posture(Subject(1.62, 55.0, "female", name="F50"), sedan)
    posture.write_results(posture.prediction_result(prediction), tmp_path / "F50")
    s = session_of(tmp_path / "F50")
    # the seat where the prediction put it (seat.json: pan and backrest), the package's wheel and pedals; a
    # walkthrough found a level seat drawn at the SgRP, 18 cm behind this driver's H-point, and her floating in front
    assert {"seat_pan", "seat_backrest", "steering_wheel", "pedal_l", "pedal_r"} == set(s.trial_scene.fixtures)
    pan = np.asarray(s.trial_scene.fixtures["seat_pan"].vertices)
    h = prediction.h_point_m
    assert pan[:, 0].min() < h[0] < pan[:, 0].max() and h[0] - sedan.sgrp_m[0] > 0.1
    assert "the seat where the prediction put it. Seat (" in s.panels.trial.status.content
    assert "**Seated medians**: L5/S1 moment " in s.panels.trial.status.content  # the loads the CLI prints
    points = s.trial_scene.points.positions()
    np.testing.assert_allclose(points["h_point"], prediction.h_point_m, atol=1e-6)
    np.testing.assert_allclose(points["sgrp"], sedan.sgrp_m)
    # the eye point is the mesh's mid-eye: in the skeleton's head, between C7 and the vertex, near its axis
    eye = points["eye_point"]
    c = prediction.skeleton.frame_positions(prediction.q, prediction.skeleton.joint_centre_frames)
    axis = (c["head_vertex"] - c["c7"]) / np.linalg.norm(c["head_vertex"] - c["c7"])
    along = (eye - c["c7"]) @ axis
    assert 0.4 < along / np.linalg.norm(c["head_vertex"] - c["c7"]) < 0.9
    assert np.linalg.norm(eye - c["c7"] - along * axis) < 0.12
    labels = {name: text.text for name, (_, text) in s.trial_scene.points.nodes.items()}
    assert labels == {"h_point": "H-point", "sgrp": "SgRP", "eye_point": "eye point"}


def test_the_kb_view_seats_the_body_and_draws_its_seat_at_the_answers_h_point(tmp_path: Path) -> None:
    """A walkthrough: the Knowledge-base view drew its seat, and sat the body, at the package's SgRP (a fixed
    design point), so a 1.75 m man's feet hovered behind and above the pedals. A knowledge base of drivers
    seated on the sedan's track answers an H-point for this body; the body sits there and its seat is drawn
    there (the pan's top ``posture.seat.PAN_BELOW_SGRP_M`` under it), with the package's wheel and pedals."""
    import kb
    from posture.angles import angles_at
    from posture.package import bundled_package
    from posture.scale import skeleton_for
    from posture.seat import PAN_BELOW_SGRP_M
    from viewer.app import ViewerApp
    from viewer.session import KB_VIEW, Session

    from _cohort import cohort_bodies, truth, write_trial

    sedan = bundled_package("sedan")
    rng = np.random.default_rng(81)
    for b in cohort_bodies(10, seed=82).itertuples():  # H-point 0.45 m further back per m of stature, +- 2 cm
        sk = skeleton_for(Subject(b.stature_m, b.mass_kg, b.sex, name=b.name))
        q = sk.neutral_q()
        x = -0.75 - 0.45 * (b.stature_m - 1.70) + 0.02 * rng.standard_normal()
        q[:3] = sedan.h_point_at((x - sedan.h_point_front_m[0]) / (sedan.h_point_rear_m[0] - sedan.h_point_front_m[0]))
        values = {**{k: float(v) for k, v in truth(b.stature_m, b.mass_kg, b.sex).items()},
                  **{f"{a}_deg": v for a, v in angles_at(sk, q).items()}}  # the angles of the posture it sits in
        write_trial(tmp_path / "res" / b.name, b.name, b.sex, b.stature_m, b.mass_kg, values, q=q)
    kb.build([tmp_path / "res"], tmp_path / "kb.sqlite", package=sedan)
    app = ViewerApp(tmp_path / "kb.sqlite", port=0, predict=False).start()
    s = Session(app, FakeClient(app.server))
    try:
        s.show_view(KB_VIEW)
        s.show_body(1.75, 75.0, "male")
        answer = app.kb_prediction(1.75, 75.0, "male")["positions_m"]
        h = np.array([answer["h_point_x_m"], 0.0, answer["h_point_z_m"]])
        assert h[0] - sedan.sgrp_m[0] > 0.05  # this body sits well in front of the SgRP
        np.testing.assert_allclose(s.kb_scene.points.positions()["h_point"], h, atol=1e-6)
        assert f"seated at the knowledge base's H-point (x {h[0]:.3f} m, z {h[2]:.3f} m)" in s.panels.kb.info.content
        assert set(s.kb_scene.fixtures) == {"seat_pan", "seat_backrest", "steering_wheel", "pedal_l", "pedal_r"}
        pan = np.asarray(s.kb_scene.fixtures["seat_pan"].vertices, float)
        assert pan[:, 0].min() < h[0] < pan[:, 0].max()
        # the pan's top face: the four corners furthest along its normal (a box: two faces of four)
        centre = pan.mean(axis=0)
        normal = np.linalg.svd(pan - centre)[2][-1]
        normal *= np.sign(normal[2])
        top = pan[np.argsort((pan - centre) @ normal)[-4:]]
        assert float((h - top.mean(axis=0)) @ normal) == pytest.approx(PAN_BELOW_SGRP_M, abs=1e-3)
    finally:
        s.close()
        app.stop()


def test_names_from_files_cannot_inject_html_into_the_page(session_of, make_trial, tmp_path: Path) -> None:
    """viser's markdown renders raw HTML: a trial folder named like a tag must arrive as text."""
    name = "<img src=x onerror=alert(1)>"
    folder = make_trial(tmp_path / name, n_frames=4)
    _set_status(folder, "poor", 0.01, ["<script>alert(2)</script> marker spread"])
    s = session_of(tmp_path)
    status = s.panels.trial.status.content
    assert "&lt;img src=x onerror=alert(1)&gt;" in status and "<img" not in status
    assert "&lt;script&gt;alert(2)&lt;/script&gt; marker spread" in status and "<script" not in status
    assert "<img" not in s.panels.source.content


@pytest.mark.slow
def test_a_captured_trial_sits_on_the_seat_its_loads_estimated(session_of, tmp_path: Path) -> None:
    """Not a seat the test writes: STS1's first second of sitting (real markers) through
    ``posture process``, whose seat.json is estimated with the loads; the viewer draws that pan under
    the pelvis and the buttocks' skin reaches it."""
    from _paths import STATIC1, STS1
    from posture.io import read_capture, write_trc
    from posture.process import process_trial

    write_trc(tmp_path / "sit.trc", read_capture(STS1).frames(0, 100))
    summary = process_trial(tmp_path / "sit.trc", Subject(1.73, 62.6, "male", name="S4"), static=STATIC1,
                            out_dir=tmp_path / "results" / "sit")
    assert summary["seat"]["source"] == "estimated" and summary["seated_frames"] >= 60
    s = session_of(tmp_path / "results")
    s.load_trial(0)
    assert "seat_pan" in s.trial_scene.fixtures and "seat_backrest" not in s.trial_scene.fixtures  # a stool
    v = np.asarray(s.trial_scene.fixtures["seat_pan"].vertices)
    figure = s.trial_scene.figure
    hip = figure.placed({"h": figure.skeleton.joint_centre_frames["mid_hip"]})["h"]
    assert v[:, 0].min() < hip[0] < v[:, 0].max() and v[:, 1].min() < hip[1] < v[:, 1].max()
    top = v[:, 2].max()
    assert 0.06 < hip[2] - top < 0.14, hip[2] - top  # hip centre to seat surface: the buttocks' soft tissue
    skin = shown_surface(figure.body)  # its head and hands held (no markers): the per-segment copy is on screen
    near = skin[np.linalg.norm(skin[:, :2] - hip[:2], axis=1) < 0.08]  # the skin right under the hips
    assert abs(near[:, 2].min() - top) < 0.03, (near[:, 2].min(), top)


def test_batch_rows_that_failed_before_a_folder_are_listed_as_failed(session_of, make_trial, tmp_path: Path) -> None:
    """A walkthrough: a batch row whose capture was missing has no results folder; it was named only in the
    panel's header, a line whose capture path overflowed the panel, and the trial picker did not list it. It is
    now in the picker as failed (after the folders of its status), its reason shown when picked, nothing drawn;
    the header counts it in a short line."""
    from posture.cli import main
    from viewer.source import open_source

    out = tmp_path / "out"
    make_trial(out / "T1", n_frames=4)
    make_trial(out / "T2", n_frames=4, seed=1)
    _set_status(out / "T2", "failed", 0.004, ["marker RMS 66 cm"])
    manifest = tmp_path / "manifest.csv"
    capture = tmp_path / "a" / "long" / "way" / "to" / "the" / "captures" / "nowhere.trc"
    manifest.write_text("trial,capture,subject,stature_m,mass_kg,sex\n"
                        f"GONE,{capture},S9,1.70,70,male\n")
    assert main(["batch", str(manifest), "--out", str(out)]) != 0
    assert not (out / "GONE").exists()
    source = open_source(out)
    assert [e.label for e in source.entries] == ["T1 · ok", "T2 · failed · 4.0 mm", "GONE · failed · no folder"]
    assert source.trials == [out / "T1", out / "T2"] and source.not_run[0][0] == "GONE"
    assert source.describe() == f"{out}: 2 trial(s). 1 batch row(s) failed before writing a folder (listed as failed)."
    s = session_of(out)
    header = s.panels.source.content
    assert header == "**posture** · out: 2 trial(s). 1 batch row(s) failed before writing a folder (listed as failed)."
    assert s.panels.trial.picker.options[-1] == "GONE · failed · no folder"
    s.panels.trial.picker.value = "GONE · failed · no folder"  # what picking it does
    status = s.panels.trial.status.content
    assert status.startswith("**GONE** — quality **failed** before writing a results folder (batch_summary.csv): ")
    assert f"{capture}: capture file not found" in status and "Nothing to draw." in status
    assert s.trial is None and s.trial_scene.figure is None and s.trial_scene.fixtures == {}
    assert not s.panels.trial.slider.visible and s.panels.trial.table.content == ""
    s.panels.trial.picker.value = "T1 · ok"  # and back: the trial is drawn again
    assert s.trial.name == "T1" and s.trial_scene.figure is not None and s.showing == "trial T1 frame 1"


def test_the_docs_give_the_pickers_order() -> None:
    """docs/viewer.md lists the picker's order as the viewer sorts it (status, then folders before the batch rows
    that wrote none)."""
    from _paths import ROOT
    from viewer.source import STATUS_ORDER

    text = (ROOT / "docs" / "viewer.md").read_text(encoding="utf-8")
    order = re.search(r"trial picker \(best first: status ([a-z, ]+);", text)
    assert order is not None and order.group(1).split(", ") == list(STATUS_ORDER)
    assert "the batch rows that failed before writing one (`· no folder`" in text


def _hold(folder: Path, joints: list[str]) -> None:
    """summary.json says the fit held ``joints`` near the neutral posture (what ``posture process`` writes)."""
    path = folder / "summary.json"
    summary = json.loads(path.read_text())
    summary["held_joints"] = joints
    path.write_text(json.dumps(summary))


def test_held_segments_are_drawn_grey_and_see_through(session_of, make_trial, tmp_path: Path) -> None:
    """A walkthrough: Anto's held hips, knees, ankles and neck were drawn, skin and capsules, like measured
    ones. A held joint's segment (the one it moves) is assumed: grey and see-through on the surface and the
    capsules, named 'assumed (held)' in the status and the legend; a trial without held joints is drawn whole."""
    from viewer.scene import HELD_OPACITY, HELD_RGB, SKIN_RGB

    _hold(make_trial(tmp_path / "A_held", n_frames=4, subject=SUBJECT), ["neck", "hip_l", "knee_l", "ankle_l"])
    make_trial(tmp_path / "B_whole", n_frames=4, subject=SUBJECT, seed=1)
    s = session_of(tmp_path)
    if s.trial.name != "A_held":
        s.panels.trial.picker.value = "A_held · ok"
    figure = s.trial_scene.figure
    held = {"head", "thigh_l", "shank_l", "foot_l"}
    assert figure.held == held
    body = figure.body
    assert not body.skin.handle.visible  # the per-segment copy is on screen, one skinned mesh per segment
    for seg, piece in body.comfort.items():
        assert piece.handle.visible
        assert (tuple(piece.handle.color), piece.handle.opacity) == ((HELD_RGB, HELD_OPACITY) if seg in held
                                                                     else (SKIN_RGB, None)), seg
    s.panels.display.skeleton.value = True  # the capsules: the same cue; the see-through surface stays grey
    for seg, node in figure.manikin.mesh_nodes.items():
        assert (tuple(node.color), node.opacity) == ((HELD_RGB, HELD_OPACITY) if seg in held else (SKIN_RGB, None)), seg
    assert body.comfort["thigh_l"].handle.opacity == pytest.approx(0.35) and body.comfort["thigh_r"].handle.opacity == pytest.approx(0.35)
    s.panels.display.comfort.value = True  # comfort colours on: a held segment stays assumed
    assert tuple(body.comfort["shank_l"].handle.color) == HELD_RGB != tuple(body.comfort["shank_r"].handle.color)
    assert tuple(figure.manikin.mesh_nodes["shank_l"].color) == HELD_RGB
    status = s.panels.trial.status.content
    assert "**assumed (held)**: head, thigh_l, shank_l, foot_l — the fit held neck, hip_l, knee_l, ankle_l" in status
    assert "**Assumed (held)**" in s.panels.display.legend.content
    s.panels.display.comfort.value = False
    s.panels.display.skeleton.value = False
    s.panels.trial.picker.value = "B_whole · ok"  # nothing held: the plain skin, opaque capsules, no such line
    figure = s.trial_scene.figure
    assert figure.held == frozenset() and figure.body.skin.handle.visible and figure.body.skin.handle.opacity is None
    assert all(tuple(n.color) == SKIN_RGB and n.opacity is None for n in figure.manikin.mesh_nodes.values())
    assert "assumed (held)" not in s.panels.trial.status.content


@pytest.mark.slow
def test_antos_held_legs_and_neck_are_drawn_as_assumed(session_of, tmp_path: Path) -> None:
    """The walkthrough's trial: BTK's Anto.trc (a wheelchair user, no leg or head markers) through ``posture
    process``; its held hips, knees, ankles and neck put its thighs, shanks, feet and head in grey, see-through."""
    from _paths import ROOT
    from posture.process import process_trial
    from viewer.scene import HELD_OPACITY, HELD_RGB

    summary = process_trial(ROOT / "data/mocap/BTKData/Input/TRCSamples/Anto.trc", Subject(1.75, 70.0, "male", name="Anto"),
                            up_axis="z", out_dir=tmp_path / "results" / "Anto")
    assert set(summary["held_joints"]) == {"neck", "hip_l", "hip_r", "knee_l", "knee_r", "ankle_l", "ankle_r"}
    s = session_of(tmp_path / "results")
    figure = s.trial_scene.figure
    assert figure.held == {"head", "thigh_l", "thigh_r", "shank_l", "shank_r", "foot_l", "foot_r"}
    pieces = figure.body.comfort
    assert (tuple(pieces["shank_r"].handle.color), pieces["shank_r"].handle.opacity) == (HELD_RGB, HELD_OPACITY)
    assert pieces["forearm_r"].handle.opacity is None and tuple(pieces["forearm_r"].handle.color) != HELD_RGB
    assert "**assumed (held)**: head, thigh_l, thigh_r, shank_l, shank_r, foot_l, foot_r" in s.panels.trial.status.content


def test_an_angle_with_a_range_but_no_value_reads_not_measured() -> None:
    """A walkthrough: Anto's held legs read "trunk thigh, left | – | 86–119 | no range", a range beside "no range"."""
    from viewer.panels import angle_table_markdown

    table = angle_table_markdown({"knee_l": math.nan, "knee_r": 95.0, "neck_flexion": math.nan},
                                 {"knee_l": "unknown", "knee_r": "inside", "neck_flexion": "unknown"},
                                 {"knee_l": (90.0, 130.0), "knee_r": (90.0, 130.0)})
    rows = {line.split(" | ")[0].lstrip("| "): line for line in table.splitlines()[2:]}
    knee_l = next(line for label, line in rows.items() if label.startswith("knee") and "left" in label)
    knee_r = next(line for label, line in rows.items() if label.startswith("knee") and "right" in label)
    neck = next(line for label, line in rows.items() if label.startswith("neck"))
    assert "| – | 90–130 |" in knee_l and knee_l.endswith("not measured |") and "no range" not in knee_l
    assert "| 95.0 | 90–130 |" in knee_r and knee_r.endswith("inside |")
    assert neck.endswith("no range |")  # neither a value nor a range: the range is what is missing


def test_the_seats_arrows_arrive_at_their_point_and_the_feets_leave_it() -> None:
    """A walkthrough: the seat pan's 270-330 N, drawn up from its point under the tuberosities, ran inside the
    pelvis and were never seen; the feet's, drawn up from the centre of pressure, were."""
    from viewer.scene import ARROW_M_PER_N, ContactArrows

    class Scene:
        def add_arrows(self, name, points, **kwargs):
            self.points = points
            return self

    scene = Scene()
    seat, foot = np.array([0.0, 0.1, 0.45]), np.array([0.4, 0.1, 0.0])
    arrows = ContactArrows(scene).update({"seat_l": seat, "foot_l": foot},
                                         {"seat_l": np.array([0.0, 0.0, 300.0]), "foot_l": np.array([0.0, 0.0, 90.0])})
    tail, head = arrows[0]
    np.testing.assert_allclose(head, seat, atol=1e-6)  # arrives at the pan's point, from below it
    np.testing.assert_allclose(tail, seat - [0.0, 0.0, 300.0 * ARROW_M_PER_N], atol=1e-6)
    np.testing.assert_allclose(arrows[1], [foot, foot + [0.0, 0.0, 90.0 * ARROW_M_PER_N]], atol=1e-6)


def test_the_trial_panel_gives_the_seated_loads_of_the_summary() -> None:
    """A walkthrough found no torque, contact force or score anywhere in the viewer."""
    from viewer.panels import loads_markdown

    line = loads_markdown({"torques_seated_median_nm": {"torque_l5s1_nm": -8.46},
                           "contact_shares_seated": {"pan": 0.80, "backrest": 0.21, "feet": 0.13, "wheel": None,
                                                     "seat_l": 0.4},
                           "comfort": {"discomfort_index": 0.0912, "rula_grand_score": 3}})
    assert line == ("**Seated medians**: L5/S1 moment -8.5 N m (extensor); of body weight pan 80 %, backrest 21 %, "
                    "feet 13 %; discomfort index 0.091; RULA 3 (torques.csv, contacts.csv, comfort.csv have every frame).")
    assert loads_markdown({"torques_seated_median_nm": {"torque_l5s1_nm": None}, "comfort": {}}) == ""
    assert loads_markdown(None) == ""


def test_the_l5s1_sense_has_one_home() -> None:
    """The viewer's loads line and 'posture predict' (and 'posture process', through it) word the L5/S1 moment's
    sign with one function, not two copies; its module imports nothing, so the command line stays light."""
    import ast

    import posture.moment_sense
    from _paths import ROOT
    from posture.commands import predict
    from viewer import panels

    assert panels.l5s1_sense is predict.l5s1_sense is posture.moment_sense.l5s1_sense
    assert [posture.moment_sense.l5s1_sense(m) for m in (-0.1, 0.0, 12.0)] == ["extensor", "flexor", "flexor"]
    tree = ast.parse((ROOT / "posture" / "moment_sense.py").read_text(encoding="utf-8"))
    imported = [n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))]
    assert [ast.unparse(n) for n in imported] == ["from __future__ import annotations"]
    defined = [ROOT / p for p in ("viewer/panels.py", "posture/commands/predict.py")
               if "'extensor' if" in (ROOT / p).read_text(encoding="utf-8")
               or '"extensor" if' in (ROOT / p).read_text(encoding="utf-8")]
    assert defined == []



def test_a_trial_folder_gone_since_the_viewer_started_is_said_so(session_of, make_trial, tmp_path: Path) -> None:
    """A review: read_results now refuses a folder that does not exist, and the picker lists the folders found at
    start; picking one deleted since (a rerun moving it, a user's clean-up) raised inside the browser's callback
    and left the panel stale. It says so, draws nothing, and the other trials still draw."""
    import shutil

    out = tmp_path / "out"
    make_trial(out / "T1", n_frames=4)
    make_trial(out / "T2", n_frames=4, seed=1)
    s = session_of(out)
    labels = list(s.panels.trial.picker.options)
    gone = next(label for label in labels if label.startswith("T2"))
    shutil.rmtree(out / "T2")
    s.panels.trial.picker.value = gone
    status = s.panels.trial.status.content
    assert status.startswith("**T2** — ") and "no such results folder" in status and "Nothing to draw" in status
    assert s.trial is None and s.trial_scene.figure is None and s.showing == "folder T2"
    s.panels.trial.picker.value = next(label for label in labels if label.startswith("T1"))
    assert s.trial.name == "T1" and s.trial_scene.figure is not None

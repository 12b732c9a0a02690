"""Viewer, server side (no browser): results reading, scene graph, lifecycle, sessions."""
from __future__ import annotations

import json
import socket
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from posture.results import find_results, read_results
from skeletons import Subject
from skeletons.build import build_skeleton
from skeletons.errors import ViewerError
from viewer.figure import Display

from _viewer_support import FakeClient

SUBJECT = Subject(1.80, 72.0, "male", name="S4")
RATE_HZ = 50.0
N_FRAMES = 60
#: knee flexion swings by this much around the neutral seated value over the synthetic trial


@pytest.fixture(scope="module")
def trial_dir(tmp_path_factory: pytest.TempPathFactory, make_trial) -> Path:
    return make_trial(tmp_path_factory.mktemp("results") / "T1", n_frames=N_FRAMES, rate_hz=RATE_HZ, subject=SUBJECT)


@pytest.fixture()
def app_factory():
    from viewer.app import ViewerApp

    apps = []

    def make(source, **kw):
        app = ViewerApp(source, port=0, predict=False, **kw).start()
        apps.append(app)
        return app

    yield make
    for app in apps:
        app.stop()


# -- results reading ---------------------------------------------------------------------------
def test_full_trial_reads_every_file(trial_dir: Path) -> None:
    t = read_results(trial_dir)
    assert t.finished and t.name == "T1"
    assert t.q.shape == (N_FRAMES, build_skeleton(SUBJECT).model.nq)
    assert t.markers.positions_m.shape[0] == N_FRAMES and t.rate_hz == RATE_HZ
    assert t.n_frames == N_FRAMES
    # the result was written without torques, coordinates, comfort and seat: not part of it, not missing
    assert t.missing == () and t.problems() == [] and t.torques is None


def test_half_written_trial_says_what_is_missing(make_trial, tmp_path: Path) -> None:
    from viewer.source import open_source

    folder = make_trial(tmp_path / "batch" / "T2", n_frames=10)
    (folder / "summary.json").unlink()  # written last: the trial did not finish
    (folder / "q.npy").write_bytes(b"\x93NUMPY\x01\x00")  # cut short while writing
    (folder / "angles.csv").write_text("", encoding="utf-8")
    (tmp_path / "batch" / "not_a_trial").mkdir()
    assert find_results(tmp_path / "batch") == [folder]
    t = read_results(folder)
    assert not t.finished and t.q is None and t.angles is None and t.summary is None
    assert "summary.json" in t.missing
    assert set(t.unreadable) == {"q.npy", "angles.csv"}
    lines = t.problems()
    assert any(l.startswith("summary.json is missing") for l in lines)
    assert any(l.startswith("q.npy is unreadable") and "fitted posture" in l for l in lines)
    assert t.n_frames == 10  # residuals, contacts and markers still give the frames
    assert "no trial folders" in open_source(tmp_path / "batch" / "not_a_trial").describe()


def test_missing_source_is_a_one_line_error(tmp_path: Path) -> None:
    from viewer.source import open_source

    with pytest.raises(ViewerError, match=r"nowhere: no such results folder.*posture batch"):
        open_source(tmp_path / "nowhere")


# -- scene graph -------------------------------------------------------------------------------
def test_manikin_nodes_follow_forward_kinematics(app_factory, tmp_path: Path) -> None:
    from viewer import scene as sc

    app = app_factory(tmp_path)
    sk = build_skeleton(SUBJECT)
    m = sc.Manikin(app.server.scene, sk, sc.segment_frames(sk))
    assert set(m.nodes) == set(sk.segments.index)
    assert m.nodes["thigh_l"].name == "/trial/manikin/thigh_l"
    q = sk.neutral_q()
    m.pose(q)
    data = sk.model.createData()
    pin.forwardKinematics(sk.model, data, q)
    knee_jid = sk.model.getJointId("knee_angle_l")
    np.testing.assert_allclose(m.nodes["shank_l"].position, data.oMi[knee_jid].translation, atol=1e-6)
    # a capsule thigh spans the segment length along the limb axis (-z of the hip frame)
    thigh = m.meshes["thigh_l"]
    assert thigh.bounds[0, 2] == pytest.approx(-sk.segments.loc["thigh_l", "length_m"], abs=1e-6)
    before = np.array(m.nodes["foot_l"].position)
    q2 = q.copy()
    q2[sk.model.joints[knee_jid].idx_q] += 0.5
    m.pose(q2)
    assert np.linalg.norm(np.array(m.nodes["foot_l"].position) - before) > 0.1
    np.testing.assert_allclose(m.nodes["thigh_l"].position, data.oMi[sk.model.getJointId("hip_rotation_l")].translation, atol=1e-6)


@pytest.mark.slow
def test_session_shows_trial_and_plays_every_frame_in_order(app_factory, trial_dir: Path) -> None:
    from viewer.session import Session

    app = app_factory(trial_dir.parent)
    s = Session(app, FakeClient(app.server))
    try:
        assert s.trial_scene.figure is not None and s.showing == "trial T1 frame 1"
        assert "Frame 1 / 60" in s.panels.trial.counter.content
        knee = read_results(trial_dir, fields=("angles",)).angles["knee_l_deg"][0]
        assert f"| knee, left | {knee:.1f} | 94–136 |" in s.panels.trial.table.content  # consensus knee range
        s.set_display(Display(skeleton=True))  # markers are drawn with the skeleton
        assert len(s.markers.measured.points) == len(build_skeleton(SUBJECT).marker_frames)
        assert s.contacts.node is not None and s.contacts.node.points.shape == (4, 2, 3)
        # seat force 260 N up -> arrow 0.26 m long
        assert np.linalg.norm(np.diff(s.contacts.node.points[0], axis=0)) == pytest.approx(0.26, abs=1e-3)
        s.panels.trial.step_fwd.value = True  # what a click does
        assert s.playback.frame == 1 and "Frame 2 / 60" in s.panels.trial.counter.content
        assert s.panels.trial.slider.value == 2 and s.panels.trial.slider.max == 60  # counted as the counter counts
        s.panels.trial.slider.value = 30  # the server's own move to the 30th frame
        assert s.playback.frame == 29 and "Frame 30 / 60" in s.panels.trial.counter.content
        # the counter's time is the capture's clock (angles.csv time_s), which a cut capture or a C3D starts late
        s.trial.angles["time_s"] += 5.0
        s.panels.trial.slider.value = 31
        t31 = float(s.trial.angles["time_s"].iloc[30])
        assert t31 > 5.0 and f"t = {t31:.2f} s" in s.panels.trial.counter.content
        # a user's drag while playing: playback pauses and shows the frame dragged to
        from types import SimpleNamespace

        s.playback.play()
        s._scrub(SimpleNamespace(client=object(), target=SimpleNamespace(value=12)))
        assert not s.playback.playing and s.playback.frame == 11 and "Frame 12 / 60" in s.panels.trial.counter.content
        s.playback.seek(0)
        shown, show = [], s.playback.on_frame
        s.playback.on_frame = lambda i: (shown.append(i), show(i))
        s.playback.play()
        deadline = time.monotonic() + 60  # the speed is a benchmark row (viewer_playback_fps), not asserted here
        while s.playback.playing and time.monotonic() < deadline:
            time.sleep(0.02)
        assert not s.playback.playing, "playback did not reach the last frame"
        assert shown and all(a < b for a, b in zip(shown, shown[1:])) and shown[-1] == N_FRAMES - 1
        # the slider counts frames from 1, as the counter does (a walkthrough: slider 0, counter "Frame 1")
        assert s.panels.trial.slider.value == s.playback.frame + 1 == N_FRAMES
        assert f"Frame {N_FRAMES} / {N_FRAMES}" in s.panels.trial.counter.content
    finally:
        s.close()


def test_a_one_frame_trial_hides_its_slider_and_buttons(app_factory, make_trial, tmp_path: Path) -> None:
    """A one-frame trial's disabled slider read 1-2 (a walkthrough): nothing to play, so the slider and
    the playback buttons are hidden and the counter says 1 / 1; a longer trial shows them again."""
    from viewer.session import Session

    make_trial(tmp_path / "res" / "A_one", n_frames=1, rate_hz=RATE_HZ, subject=SUBJECT)
    make_trial(tmp_path / "res" / "B_long", n_frames=5, rate_hz=RATE_HZ, subject=SUBJECT)
    app = app_factory(tmp_path / "res")
    s = Session(app, FakeClient(app.server))
    try:
        panel = s.panels.trial
        if s.showing != "trial A_one frame 1":
            panel.picker.value = "A_one · ok"
        assert s.showing == "trial A_one frame 1" and "Frame 1 / 1" in panel.counter.content
        assert not any(h.visible for h in (panel.slider, panel.play, panel.pause, panel.step_back, panel.step_fwd))
        panel.picker.value = "B_long · ok"
        assert "Frame 1 / 5" in panel.counter.content and panel.slider.max == 5
        assert all(h.visible and not h.disabled for h in (panel.slider, panel.play, panel.step_fwd))
    finally:
        s.close()


def test_empty_results_folder_opens_and_says_so(app_factory, tmp_path: Path) -> None:
    from viewer.session import Session

    app = app_factory(tmp_path)
    s = Session(app, FakeClient(app.server))
    try:
        assert "no trial folders yet" in s.panels.trial.status.content
        assert s.view == "Knowledge base" and s.kb_scene.visible and not s.trial_scene.visible
        figure = s.kb_scene.figure  # the knowledge-base view's body, in the neutral seated posture
        assert figure is not None and "none loaded" in s.panels.kb.info.content
        np.testing.assert_allclose(figure.q[:3], app.package.sgrp_m, atol=1e-9)  # the pelvis at the SgRP
    finally:
        s.close()


def test_stature_slider_rebuilds_the_manikin(app_factory, tmp_path: Path) -> None:
    from viewer.session import Session

    app = app_factory(tmp_path)
    s = Session(app, FakeClient(app.server))
    try:
        s.set_display(Display(body=True, skeleton=True))  # the capsules are drawn (and moved) with the skeleton
        head_before = np.array(s.kb_scene.figure.manikin.nodes["head"].position)
        surface_before = s.kb_scene.figure.body.shape
        s.panels.kb.stature.value = 1.95
        figure = s.kb_scene.figure
        assert figure.skeleton.subject.stature_m == pytest.approx(1.95)
        assert np.array(figure.manikin.nodes["head"].position)[2] > head_before[2] + 0.05
        # a new surface, fitted to the new body
        assert figure.body.shape is not surface_before and figure.body.shape.stature_m == pytest.approx(1.95, abs=0.01)
    finally:
        s.close()


def test_vibration_tab_uses_the_five_dof_model(app_factory, tmp_path: Path) -> None:
    from posture.vibration import FiveDOF
    from viewer.session import Session

    app = app_factory(tmp_path)
    r = app.vibration_response(1.75, 75.0, "male", 4.0, 0.5)
    t = FiveDOF.for_subject(Subject(1.75, 75.0, "male")).transmissibility(np.array([4.0]))[0]
    peak_seat_m = np.sqrt(2) * 0.5 / (2 * np.pi * 4.0) ** 2
    assert abs(r["displacement_m"]["head"]) == pytest.approx(abs(t[0]) * peak_seat_m, rel=1e-9)
    assert max(abs(d) for d in r["displacement_m"].values()) * r["exaggeration"] == pytest.approx(0.04)
    assert "ISO 2631-1" in r["text"] and "uncomfortable" in r["text"]
    s = Session(app, FakeClient(app.server))
    try:
        s.show_vibration()
        s.show_vibration_step(6)  # a quarter cycle
        off = s.figure().manikin.offsets_m
        expected = 0.5 * (off["pelvis"][2] + off["shank_l"][2])  # thigh = half lower torso, half leg
        assert off["thigh_l"][2] == pytest.approx(expected)
        assert abs(off["head"][2]) > 0.01
        # the body surface moves with its segments: each part by its segment's offset
        body = s.figure().body
        assert body.offsets_m[body.shape.model.part("neck_2")] == pytest.approx(off["head"])
    finally:
        s.close()


def test_overlaid_transmissibility_curves_are_told_apart_and_the_body_named(app_factory, trial_dir: Path) -> None:
    """A walkthrough: the plot listed 5 curves but showed 3 (the torso's lies on the lower torso's, the left leg's
    on the right's), and the panel did not say whose body the response was. A curve on another is drawn dashed
    over it, the one under it wide, and the label says which it lies on; the panel names the body."""
    from viewer.session import Session

    app = app_factory(trial_dir.parent)
    s = Session(app, FakeClient(app.server))
    try:
        s.show_view("Vibration")
        plot = s.panels.vibration.plot
        series = plot.series[1:-1]  # between the frequency axis and the chosen-frequency line
        names = [str(x["label"]).split(" (")[0] for x in series]
        assert names == ["head", "torso", "lower_torso", "leg_l", "leg_r"]
        curves = np.array(plot.data[1:-1])  # (5, F)
        on = [(j, k) for k in range(5) for j in range(k)
              if np.max(np.abs(curves[k] - curves[j])) < 0.02 * np.max(curves[j])]
        assert on == [(1, 2), (3, 4)]  # the model's torso and lower torso, its two legs, coincide
        styles = [(x["stroke"], x.get("dash", ()), x["width"]) for x in series]
        for j, k in on:  # the covering curve dashed and narrow on top of a wide one
            assert series[k].get("dash") and not series[j].get("dash") and series[j]["width"] > series[k]["width"]
            assert series[k]["label"] == f"{names[k]} (≈ {names[j]})"
        assert len(set(styles)) == 5 and series[0].get("dash") is None
        info = s.panels.vibration.info.content
        assert info.startswith(f"**Body**: {SUBJECT.stature_m:.2f} m, {SUBJECT.mass_kg:.1f} kg, {SUBJECT.sex} "
                               "(the subject of trial T1) — the 5-DOF model built for this body.")
        s.show_view("Knowledge base")  # the Vibration view then shakes the sliders' body, and says so
        s.panels.kb.stature.value = 1.62
        s.show_view("Vibration")
        assert s.panels.vibration.info.content.startswith("**Body**: 1.62 m, 75.0 kg, male (the Knowledge-base view's body)")
    finally:
        s.close()


def test_mp4_export_says_how_far_its_recording_is(app_factory, trial_dir: Path, monkeypatch) -> None:
    """A walkthrough: a 45 s MP4 recording (software WebGL) showed nothing, the panel still reading 'Sent STS1.glb'.
    The panel says it is recording, frame by frame, then what it sent; the buttons wait meanwhile."""
    from viewer import export
    from viewer.session import Session

    app = app_factory(trial_dir.parent)
    s = Session(app, FakeClient(app.server))
    said, pressable = [], []

    class Info:  # the export panel's line, every message kept
        content = ""

        def __setattr__(self, name, value):
            said.append(value)
            pressable.append(not s.panels.export.mp4.disabled)

    def render(client, *args, **kwargs):  # the browser's frame (no browser here)
        return np.full((*export.RENDER_HW, 3), 200, np.uint8)

    monkeypatch.setattr(export, "render", render)
    monkeypatch.setattr(export, "MP4_MAX_FRAMES", 6)
    try:
        s.panels.export.info = Info()
        s._export("mp4")  # what the button does
        n = 6  # 60 frames, every 10th
        assert said[:2] == ["Recording the MP4 …", f"Recording the MP4: frame 1 / {n} …"]
        assert said[1:n + 1] == [f"Recording the MP4: frame {i} / {n} …" for i in range(1, n + 1)]
        assert said[n + 1] == f"Recorded {n} frames; encoding the MP4 …"
        name, data = s.client.downloads[-1]
        assert name == "T1.mp4" and said[-1] == f"Sent T1.mp4 ({n} frames, {len(data) / 1e3:.0f} kB)."
        assert not any(pressable[:-1]) and pressable[-1] and not s.panels.export.mp4.disabled
        said.clear()
        s._export("glb")  # the others say what they sent, as before
        assert said == [f"Sent T1.glb ({len(s.client.downloads[-1][1]) / 1e3:.0f} kB)."]
    finally:
        s.close()


# -- lifecycle ---------------------------------------------------------------------------------
def test_server_binds_loopback_and_frees_its_port(tmp_path: Path) -> None:
    from viewer.app import ViewerApp

    app = ViewerApp(tmp_path, port=0, predict=False).start()
    try:
        port = app.port
        assert app.url == f"http://127.0.0.1:{port}/"
        with socket.create_connection(("127.0.0.1", port), timeout=2):
            pass
    finally:
        app.stop()
    with socket.socket() as s:  # freed: the port can be bound again
        s.bind(("127.0.0.1", port))


# -- files -------------------------------------------------------------------------------------
def test_seat_mesh_units(tmp_path: Path) -> None:
    import trimesh

    from viewer.scene import load_mesh

    path = tmp_path / "seat.stl"
    trimesh.creation.box(extents=(500.0, 480.0, 80.0)).export(path)
    assert load_mesh(path, "mm").extents == pytest.approx([0.5, 0.48, 0.08])
    with pytest.raises(ViewerError, match=r"seat.stl: the mesh is 500 m across.*\(mm\?\)"):
        load_mesh(path, "m")
    with pytest.raises(ViewerError, match="units 'feet' are unknown"):
        load_mesh(path, "feet")


def test_exports_glb_and_mp4(app_factory, trial_dir: Path, tmp_path: Path) -> None:
    import cv2
    import trimesh

    from viewer import export
    from viewer.session import Session

    app = app_factory(trial_dir.parent)
    s = Session(app, FakeClient(app.server))
    try:
        figure = s.trial_scene.figure
        glb = export.glb_bytes(figure)
        loaded = trimesh.load(trimesh.util.wrap_as_stream(glb), file_type="glb", force="scene")
        # one node per segment, and the skinned surface
        assert set(loaded.graph.nodes_geometry) == set(figure.manikin.meshes) | {"body_surface"}
        # y up: the head capsule's lowest point is the lab's head height, now along y
        head = loaded.geometry["head"].copy()
        head.apply_transform(loaded.graph.get("head")[0])
        head_z = figure.manikin.world_poses(figure.q)["head"].translation[2]
        assert head.bounds[0][1] == pytest.approx(head_z, abs=0.02)
        body = loaded.geometry["body_surface"].copy()
        body.apply_transform(loaded.graph.get("body_surface")[0])
        assert len(body.vertices) == figure.body.shape.model.n_vertices
        assert np.ptp(body.vertices[:, 1]) == pytest.approx(np.ptp(figure.body.vertices()[:, 2]), abs=1e-4)
    finally:
        s.close()
    frames = [np.full((64, 96, 3), 40 * i, np.uint8) for i in range(5)]
    path = export.write_mp4(tmp_path / "t.mp4", frames, 25.0)
    cap = cv2.VideoCapture(str(path))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 5 and cap.get(cv2.CAP_PROP_FPS) == pytest.approx(25.0)
    cap.release()
    img = export.draw_overlay(np.full((400, 300, 3), 255, np.uint8), "T1", {"knee_l": 95.0}, {"knee_l": "inside"})
    assert (img[:, :150] < 250).any()


def test_view_command_parses_and_rejects_bad_path(tmp_path: Path) -> None:
    import argparse

    from viewer import commands

    p = argparse.ArgumentParser()
    commands.add_arguments(p)
    args = p.parse_args([str(tmp_path), "--port", "0", "--seat-units", "mm"])
    assert args.host == "127.0.0.1" and args.port == 0 and args.seat_units == "mm"
    from posture.cli import main

    assert main(["view", str(tmp_path / "missing")]) == 2


def test_a_file_given_alone_that_is_not_a_knowledge_base_is_one_line_and_no_server(tmp_path: Path, capsys) -> None:
    """'posture view angles.csv' used to start the server with the error in its banner; there is nothing
    to show, so it is refused (exit 2, one line naming the file and what to pass)."""
    from posture.cli import main

    table = tmp_path / "angles.csv"
    table.write_text("time_s,knee_l_deg\n0,90\n")
    assert main(["view", str(table), "--port", "0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(table) in err and "not a knowledge base" in err
    assert "angles.new" not in err  # the fix is to pass a knowledge base, not to build one named after the CSV
    summary = tmp_path / "STS1" / "summary.json"  # a results folder's file: the folder is what to pass
    summary.parent.mkdir()
    summary.write_text("{}")
    assert main(["view", str(summary), "--port", "0"]) == 2
    assert f"To look at these results, pass their folder ({summary.parent})." in capsys.readouterr().err


def test_unreadable_kb_file_beside_results_is_reported_not_fatal(app_factory, tmp_path: Path) -> None:
    from viewer.session import Session

    bad = tmp_path / "postures.kb"
    bad.write_bytes(b"not a database")
    app = app_factory(tmp_path, kb=bad)
    assert app.source.kb is None and str(bad) in app.source.kb_problem
    s = Session(app, FakeClient(app.server))
    try:
        assert str(bad) in s.panels.kb.info.content
    finally:
        s.close()


def test_residual_lines_are_coloured_by_size() -> None:
    from viewer.scene import residual_colours

    c = residual_colours(np.array([0.005, 0.03, 0.09]))
    assert c.shape == (3, 2, 3)
    assert c[0, 0].tolist() == [40, 160, 60] and c[1, 1].tolist() == [240, 150, 20] and c[2, 0].tolist() == [220, 30, 30]


@pytest.mark.slow
def test_posture_view_prints_a_loopback_url(trial_dir: Path) -> None:
    import subprocess
    import sys
    import urllib.request

    proc = subprocess.Popen([sys.executable, "-m", "posture", "view", str(trial_dir), "--port", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                            cwd=Path(__file__).resolve().parent.parent)
    try:
        line = ""
        deadline = time.time() + 60
        while "open http" not in line and time.time() < deadline:
            line = proc.stdout.readline()
        assert line.startswith("posture view: open http://127.0.0.1:") and "T1: 1 trial(s)" in line
        url = line.split()[3]
        with urllib.request.urlopen(url, timeout=10) as r:  # the bundled client page
            assert r.status == 200 and b"<html" in r.read(2000).lower()
    finally:
        proc.terminate()
        proc.wait(timeout=20)


@pytest.mark.slow
def test_kb_tab_shows_prediction_uncertainty_and_extrapolation(make_trial, app_factory, tmp_path: Path) -> None:
    import kb

    from viewer.session import Session

    bodies = [(1.58, 55, "female"), (1.65, 62, "female"), (1.70, 80, "female"), (1.72, 70, "male"),
              (1.80, 72, "male"), (1.86, 95, "male"), (1.92, 88, "male")]
    for i, (h, m, sex) in enumerate(bodies):
        make_trial(tmp_path / "results" / f"T{i}", n_frames=10, seed=i, subject=Subject(h, m, sex, name=f"S{i}"))
    kb.build([tmp_path / "results"], tmp_path / "postures.kb")
    app = app_factory(tmp_path / "postures.kb")
    inside = app.kb_markdown(1.75, 72.0, "male")
    assert "Extrapolation" not in inside and "| knee, left |" in inside and "Nearest measured subject" in inside
    far = app.kb_markdown(2.05, 60.0, "male")
    assert "⚠ **Extrapolation**" in far and far.split("\n")[0].endswith("the prediction is a guess.")
    # just outside (a walkthrough's 0.1 sd was called a guess): the words scale with the distance
    near = app.kb_prediction(1.92, 92.0, "male")
    near = dict(near, extrapolated=True, hull_distance=0.1)
    assert app.kb_markdown(1.92, 92.0, "male", prediction=near).split("\n")[0] == (
        "⚠ **Extrapolation**: this body lies 0.1 sd outside the measured subjects; the prediction extrapolates a little.")
    s = Session(app, FakeClient(app.server))
    try:
        s.panels.kb.stature.value = 2.05
        assert "Extrapolation" in s.panels.kb.info.content
        assert s.kb_scene.figure.skeleton.subject.stature_m == pytest.approx(2.05)
        # the manikin takes the knowledge base's predicted posture: its knee is the predicted knee
        from posture.angles import angles_at

        s.panels.kb.stature.value = 1.75
        stature, mass, sex = s.panels.kb.body()
        predicted = app.source.kb.query(stature_m=stature, mass_kg=mass, sex=sex).to_dict()["angles_deg"]
        assert "knowledge-base posture" in s.panels.kb.info.content
        shown = angles_at(s.kb_scene.figure.skeleton, s.kb_scene.figure.q)
        for angle in ("knee_l", "trunk_thigh_r", "elbow_l"):
            assert shown[angle] == pytest.approx(predicted[angle], abs=0.5)
    finally:
        s.close()
    # the trials and the knowledge base in one session: posture view results/ --kb postures.kb
    both = app_factory(tmp_path / "results", kb=tmp_path / "postures.kb")
    assert len(both.source.entries) == len(bodies) and both.source.kb is not None
    assert both.source.describe().endswith(f"{len(bodies)} trial(s). Knowledge base postures.kb.")
    s = Session(both, FakeClient(both.server))
    try:
        assert s.trial is not None and s.view == "Trial"
        s.show_view("Knowledge base")
        assert "knowledge-base posture" in s.panels.kb.info.content
    finally:
        s.close()


@pytest.mark.slow
def test_each_view_owns_its_scene(app_factory, trial_dir: Path) -> None:
    from viewer.session import CAMERA_AT_PELVIS_M, Session

    app = app_factory(trial_dir.parent)
    s = Session(app, FakeClient(app.server))
    try:
        assert s.trial_scene.visible and not s.kb_scene.visible and s.kb_scene.figure is None
        s.show_view("Knowledge base")  # what the view switch does
        assert s.kb_scene.visible and not s.trial_scene.visible  # the trial's figure is not left behind
        assert not s.panels.folders["Trial"].visible and s.panels.folders["Knowledge base"].visible
        s.panels.kb.stature.value = 1.60
        assert s.kb_scene.figure.subject.stature_m == pytest.approx(1.60)
        # the body sits in the package it is predicted in, with its reference points
        wheel = s.kb_scene.fixtures["steering_wheel"]
        assert wheel.name == "/kb/seat/steering_wheel" and set(s.kb_scene.points.positions()) == {"h_point", "sgrp", "eye_point"}
        np.testing.assert_allclose(s.kb_scene.points.positions()["sgrp"], app.package.sgrp_m)
        np.testing.assert_allclose(s.client.camera.look_at, app.package.sgrp_m + CAMERA_AT_PELVIS_M)  # framed once
        s.show_view("Gap")  # the gap view shows the trial it diagnoses
        assert s.trial_scene.visible and not s.kb_scene.visible
        s.panels.trial.step_fwd.value = True
        assert s.trial_scene.figure.subject.stature_m == pytest.approx(SUBJECT.stature_m)
        assert s.showing == "trial T1 frame 2"
    finally:
        s.close()


def test_vehicle_package_is_drawn_where_the_package_says() -> None:
    from posture.package import bundled_package
    from viewer.scene import package_meshes

    pkg = bundled_package("sedan")
    meshes = package_meshes(pkg)
    assert set(meshes) == {"seat_cushion", "seat_back", "steering_wheel", "pedal_l", "pedal_r"}
    wheel = meshes["steering_wheel"]
    np.testing.assert_allclose(wheel.bounds.mean(axis=0), pkg.wheel_centre_m, atol=0.02)
    assert wheel.extents[1] == pytest.approx(pkg.wheel_diameter_m + 0.032, abs=1e-3)  # rim across y
    cushion_top = meshes["seat_cushion"].bounds[1, 2]
    assert cushion_top == pytest.approx(pkg.sgrp_m[2] - 0.10, abs=1e-6)
    for side, foot in pkg.feet.items():
        np.testing.assert_allclose(meshes[f"pedal_{side}"].bounds.mean(axis=0)[1], foot.heel_point_m[1], atol=1e-6)


def test_q_of_another_skeleton_is_reported_and_not_drawn(make_trial, app_factory, tmp_path: Path) -> None:
    from viewer.session import Session

    folder = make_trial(tmp_path / "T3", n_frames=5)
    np.save(folder / "q.npy", np.zeros((5, 10)))
    app = app_factory(tmp_path)
    s = Session(app, FakeClient(app.server))
    try:
        assert "q.npy: 10 coordinates; the subject's skeleton has nq=42" in s.panels.trial.status.content
        assert s.trial.q is None and s.trial_scene.figure is None and s.showing == "nothing"
        assert "Frame 1 / 5" in s.panels.trial.counter.content  # the angle table still plays
    finally:
        s.close()


def test_batch_folder_picker_switches_trials(make_trial, app_factory, tmp_path: Path) -> None:
    from viewer.session import Session

    make_trial(tmp_path / "A", n_frames=8)
    make_trial(tmp_path / "B", n_frames=12, seed=1, subject=Subject(1.62, 55.0, "female", name="S9"))
    app = app_factory(tmp_path)
    s = Session(app, FakeClient(app.server))
    try:
        a, b = s.panels.trial.picker.options  # no status in these summaries: read as ok; no marker error
        assert (a, b) == ("A · ok", "B · ok") and s.trial.name == "A"
        s.panels.trial.picker.value = b
        assert s.trial.name == "B" and "Frame 1 / 12" in s.panels.trial.counter.content
        assert s.trial_scene.figure.skeleton.subject.stature_m == pytest.approx(1.62)
    finally:
        s.close()


def test_gap_tab_shows_the_trials_diagnosis_when_there_is_one(trial_dir: Path) -> None:
    from viewer.panels import gap_markdown

    trial = read_results(trial_dir)
    assert "posture gap kinematics" in gap_markdown(trial)  # no diagnosis yet: how to get one
    from dataclasses import replace

    failed = replace(trial, summary={**(trial.summary or {}), "status": "failed"})
    text = gap_markdown(failed)  # a failed trial: fix its reasons first (gap kinematics may refuse it)
    assert "posture gap kinematics" not in text and "The trial failed (its reasons are on the Trial tab)" in text
    (trial_dir / "gap").mkdir(exist_ok=True)
    (trial_dir / "gap" / "diagnosis.json").write_text(json.dumps({
        "domain": "kinematics",
        "verdict": {"effect": "joint_centre", "closure": 0.41, "identifiable": True, "next_measurement": None},
        "where": [{"marker": "RKNE", "segment": "thigh_r", "share": 0.31}, {"marker": "LASI", "share": 0.12}]}))
    text = gap_markdown(read_results(trial_dir))
    assert "**joint_centre**" in text and "41%" in text
    assert "| RKNE | 31 % |" in text and "| LASI | 12 % |" in text
    (trial_dir / "gap" / "diagnosis.json").unlink()


def test_a_prediction_reads_without_problems_and_its_gap_tab_says_why_it_is_empty(tmp_path: Path) -> None:
    from posture.cli import main
    from viewer.panels import gap_markdown

    assert main(["predict", "--stature", "1.75", "--mass", "75", "--sex", "male", "--package", "sedan",
                 "--out", str(tmp_path / "pred")]) == 0
    trial = read_results(tmp_path / "pred")
    assert trial.problems() == [] and trial.residuals is None  # a prediction has no residuals.csv to miss
    assert gap_markdown(trial).endswith("No measured markers (a predicted posture): no model-versus-measurement gap to show.")
    (tmp_path / "pred" / "angles.csv").unlink()
    assert read_results(tmp_path / "pred").missing == ("angles.csv",)

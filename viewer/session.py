"""One browser of the viewer: its GUI, its two scene views, its playback, its camera.

Every browser gets its own ``Session`` on connect (closed and forgotten on disconnect). The
Trial view (``/trial``) plays a trial's fitted motion on its figure with markers, residual
lines, contact arrows and the trial's seat; the Knowledge-base view (``/kb``) shows the body of
the sliders in its predicted posture in the vehicle package; the Gap view shows the trial; the
Vibration view animates the body last shown. Only the open view's root is visible.

The camera frames the figure once per trial (and once when the Knowledge-base view first
opens) and then stays where the user put it; "Reset view" brings it back.
"""
from __future__ import annotations

import math
import threading
import time
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np
import viser

from posture.quality import reasons_text
from posture.results import TrialResult, read_results
from skeletons import Subject
from skeletons.errors import PostureError, ViewerError

from . import export
from . import scene as sc
from .figure import Display, Figure, held_segments
from .panels import (Panels, Playback, angle_table_markdown, gap_markdown, held_markdown, loads_markdown, plain,
                     problems_markdown)
from .seat import package_fixtures, read_seat, seat_markdown, seat_meshes
from .views import ViewScene

if TYPE_CHECKING:
    from .app import ViewerApp

#: camera relative to the figure's pelvis, m (x forward, y left, z up; the driver faces +x):
#: from the front right, slightly above, looking at a point above the pelvis
CAMERA_FROM_PELVIS_M = np.array([1.4, -1.8, 0.75])
CAMERA_AT_PELVIS_M = np.array([0.1, 0.0, 0.15])
#: pipeline warnings of summary.json shown in the Trial view
MAX_WARNINGS = 6
#: refresh rate of the panel (frame slider, counter, angle table) and verdict colours during playback, Hz
TABLE_HZ = 8.0
#: steps per vibration cycle and the wall-clock time one cycle is shown over
CYCLE_STEPS, CYCLE_SHOWN_S = 24, 1.2
#: views that show the trial's scene
TRIAL_VIEWS = ("Trial", "Gap")
#: seconds after a body was rebound to other meshes when the browser is asked to pose it again (``_touch_later``;
#: the later ones for a slow or loaded browser: a walkthrough's SwiftShader page took 20-50 s to show a new body in
#: the Knowledge-base view, which re-poses nothing per frame, and its body stood at the bind pose after the last
#: touch at 4 s; each touch is one bone message)
TOUCH_DELAYS_S = (0.4, 1.5, 4.0, 8.0, 15.0, 30.0, 60.0)
KB_VIEW = "Knowledge base"


class LatestWorker:
    """Runs ``fn(*args)`` in one background thread, on the latest arguments only.

    Slider moves queue faster than a posture prediction runs; intermediate requests are
    dropped, never computed.
    """

    def __init__(self, fn: Any) -> None:
        self.fn = fn
        self._args: tuple | None = None
        self._wake = threading.Condition()
        self._closed = False
        self.busy = False
        self._thread = threading.Thread(target=self._loop, name="posture-predict", daemon=True)
        self._thread.start()

    def submit(self, *args: Any) -> None:
        with self._wake:
            self._args = args
            self._wake.notify()

    def _loop(self) -> None:
        while True:
            with self._wake:
                while self._args is None and not self._closed:
                    self._wake.wait()
                if self._closed:
                    return
                args, self._args = self._args, None
                self.busy = True
            try:
                self.fn(*args)
            except Exception as exc:  # a worker must not die silently; the callback reports
                print(f"posture view: prediction failed: {type(exc).__name__}: {exc}", flush=True)
            finally:
                self.busy = False

    def close(self) -> None:
        with self._wake:
            self._closed = True
            self._wake.notify()


class Session:
    """One browser: its GUI, its Trial and Knowledge-base scenes, its playback and camera."""

    def __init__(self, app: "ViewerApp", client: viser.ClientHandle) -> None:
        self.app, self.client = app, client
        self.lock = threading.RLock()
        self.display = Display()
        self.trial: TrialResult | None = None
        self.showing = "nothing"
        self.panels = Panels.build(client.gui, [e.label for e in app.source.entries],
                                   app.source.describe(folder_name_only=True))
        self.view = "Trial"
        self.trial_scene = ViewScene(client.scene, "/trial")
        self.kb_scene = ViewScene(client.scene, "/kb", visible=False)
        self.markers = sc.MarkerLayer(client.scene, "/trial/markers")
        self.markers.show(self.display.skeleton)
        self.contacts = sc.ContactArrows(client.scene, "/trial/contacts")
        self.playback = Playback(0, 1.0, self.show_frame)
        self.shaker = Playback(CYCLE_STEPS, CYCLE_STEPS / CYCLE_SHOWN_S, self.show_vibration_step, loop=True)
        self.vibration: dict[str, Any] | None = None
        self.body_view = "Trial"  # whose body the Vibration view shakes
        self.kb_framed = False
        self.cameras: dict[str, tuple[tuple, tuple]] = {}  # scene -> (position, look_at) when last left
        self.build_s = 0.0
        self.closed = False
        self._table_at = 0.0
        self.body_text = ""
        self.seat_text = ""
        self.trial_package: Any = None  # the package a predicted posture was predicted in
        self.predictor = LatestWorker(self._predict) if app.predict else None
        self._wire()
        if app.source.trials:
            self.load_trial(0)  # the best first (a row without a folder only when every folder is unfinished)
        else:
            self.panels.trial.status.content = f"⚠ {plain(app.source.describe(folder_name_only=True))}"
            self.panels.trial.set_length(0)
            self.panels.gap.content = "No trial loaded."
            self.show_view(KB_VIEW)
        # the vibration view is filled after the first view, off the connect path
        self._vibration_thread = threading.Thread(target=self.show_vibration, name="posture-vibration", daemon=True)
        self._vibration_thread.start()

    def _wire(self) -> None:
        t, v, e, d = self.panels.trial, self.panels.vibration, self.panels.export, self.panels.display
        self.panels.view.on_click(lambda ev: self.show_view(ev.target.value))
        t.slider.on_update(self._scrub)
        t.play.on_click(lambda _: self.playback.play())
        t.pause.on_click(lambda _: self.playback.pause())
        t.step_back.on_click(lambda _: self.playback.step(-1))
        t.step_fwd.on_click(lambda _: self.playback.step(+1))
        t.plot_group.on_update(lambda _: t.show_plot(self.trial.angles if self.trial else None))
        if t.picker is not None:
            t.picker.on_update(lambda ev: self.load_trial(t.trial_names.index(ev.target.value)))
        self.panels.kb.on_change(self.show_body)
        for handle in (v.freq, v.amplitude):
            handle.on_update(lambda _: self.show_vibration())
        v.animate.on_update(lambda ev: self.shaker.play() if ev.target.value else self.stop_shaking())
        for box in (d.body, d.skeleton, d.comfort):
            box.on_update(lambda _: self.set_display(Display(bool(d.body.value), bool(d.skeleton.value),
                                                             bool(d.comfort.value))))
        d.reset_view.on_click(lambda _: self.frame_camera())
        e.png.on_click(lambda _: self._export("png"))
        e.glb.on_click(lambda _: self._export("glb"))
        e.mp4.on_click(lambda _: self._export("mp4"))

    # -- views ----------------------------------------------------------------------------------
    def show_view(self, name: str) -> None:
        """Open view ``name``: its panel, its scene root; the other view's objects are hidden."""
        first_kb = name == KB_VIEW and not self.kb_framed
        with self.lock:
            self.view = name
            left = self.body_view
            if name in TRIAL_VIEWS:
                self.body_view = "Trial"
            elif name == KB_VIEW:
                self.body_view = KB_VIEW
            self.panels.show_view(name)
            with self.client.atomic():
                self.trial_scene.show(self.body_view == "Trial")
                self.kb_scene.show(self.body_view == KB_VIEW)
            if left != self.body_view:  # each scene keeps the camera the user left it with
                camera = self.client.camera
                if camera.position is not None:
                    self.cameras[left] = (tuple(camera.position), tuple(camera.look_at))
                if self.body_view in self.cameras:
                    camera.position, camera.look_at = self.cameras[self.body_view]
        if first_kb:
            self.kb_framed = True
            self.show_body(*self.panels.kb.body())
            self.frame_camera()
        if name == "Vibration":  # the body last shown may have changed since (another trial)
            self.show_vibration()

    def scene_of_view(self) -> ViewScene:
        """The scene shown now (the Vibration view shows the one opened before it)."""
        return self.kb_scene if self.body_view == KB_VIEW else self.trial_scene

    def figure(self) -> Figure | None:
        return self.scene_of_view().figure

    def set_display(self, display: Display) -> None:
        """Body surface, skeleton (with markers and residuals) and comfort colours, on both views."""
        with self.lock, self.client.atomic():
            self.display = display
            for view in (self.trial_scene, self.kb_scene):
                if view.figure is not None:
                    view.figure.apply(display)
            self.markers.show(display.skeleton)
        if display.skeleton and self.trial is not None:
            self.show_frame(self.playback.frame)  # the markers of the frame on screen

    def frame_camera(self) -> None:
        """Point the camera at the figure on screen (called once per trial, and by "Reset view")."""
        figure = self.figure()
        if figure is None or figure.q is None:
            return
        pelvis = np.asarray(figure.q[:3], float)
        self.client.camera.position = tuple(pelvis + CAMERA_FROM_PELVIS_M)
        self.client.camera.look_at = tuple(pelvis + CAMERA_AT_PELVIS_M)

    def _scrub(self, event: Any) -> None:
        """The frame slider: a user's drag pauses playback; the server's own moves do not."""
        frame = int(event.target.value) - 1  # the slider counts frames from 1; read before the pause, whose
        if event.client is not None:         # playback thread may move the slider on its way out
            self.playback.pause()
        self.playback.seek(frame)

    # -- trial ----------------------------------------------------------------------------------
    def load_trial(self, index: int) -> None:
        self.playback.close()  # outside the lock: its thread may be waiting for it
        with self.lock:
            t = self.panels.trial
            entry = self.app.source.entries[index]
            if entry.folder is None:
                self._show_not_run(entry)
                return
            try:
                trial = read_results(entry.folder)
            except PostureError as exc:  # the folder went away after the viewer listed it (a rerun, a deletion)
                self._show_nothing(f"folder {entry.folder.name}", f"**{plain(entry.folder.name)}** — {plain(str(exc))}\n\n"
                                   "Nothing to draw: the folder is gone since the viewer started; restart "
                                   "'posture view' to list the folders as they are now.",
                                   f"{plain(entry.folder.name)}: no results folder, so no gap to show.")
                return
            problems = trial.problems()
            body_note, held_line = "", ""
            if trial.q is not None:
                try:
                    skeleton = self.app.skeleton_of_trial(trial)
                    if trial.q.shape[1] != skeleton.model.nq:
                        raise ViewerError(f"{trial.folder / 'q.npy'}: {trial.q.shape[1]} coordinates; the subject's "
                                          f"skeleton has nq={skeleton.model.nq}. Re-run 'posture process'.")
                    shape, body_note = self.app.body_shape(skeleton.subject)
                    figure = self.trial_scene.set_figure(skeleton, shape, self.display)
                    held_joints = [str(j) for j in (trial.summary or {}).get("held_joints") or []]
                    held = held_segments(skeleton, held_joints)
                    figure.set_held(held)
                    held_line = held_markdown(held_joints, [seg for seg in skeleton.segments.index if seg in held])
                except PostureError as exc:
                    problems.append(f"{exc} The manikin is not shown.")
                    trial = replace(trial, q=None)
                    self.trial_scene.clear_figure()
            else:
                self.trial_scene.clear_figure()
            self.trial = trial
            problems += self._show_fixtures(trial)
            self.panels.display.note.content = plain(body_note)
            state = "finished" if trial.finished else "not finished (no summary.json)"
            quality = f", quality **{plain(entry.status)}**" + (f": {plain(reasons_text(entry.reasons))}" if entry.reasons else "")
            warnings = [f"pipeline: {w}" for w in (trial.summary or {}).get("warnings", [])[:MAX_WARNINGS]]
            frames = f"{trial.n_frames} frame{'' if trial.n_frames == 1 else 's'}"  # before the reasons, which end in '.'
            t.status.content = (f"**{plain(trial.name)}** — {state}, {frames}{quality}\n\n"
                                + (f"{held_line}\n\n" if held_line else "")
                                + problems_markdown(problems + warnings) + f"\n\n{plain(self.seat_text)}"
                                + (f"\n\n{loads}" if (loads := loads_markdown(trial.summary)) else ""))
            self.playback = Playback(trial.n_frames, trial.rate_hz or 1.0, self.show_frame)
            t.set_length(trial.n_frames)
            t.show_plot(trial.angles)
            self.panels.gap.content = gap_markdown(trial)
            if trial.n_frames:
                self.show_frame(0)
            if self.view not in TRIAL_VIEWS:
                self.show_view("Trial")
            self.frame_camera()  # once per trial
            self._touch_later(self.trial_scene)

    def _show_not_run(self, entry: Any) -> None:
        """A batch row that failed before writing a results folder: its reason, and nothing to draw."""
        reason = "; ".join(entry.reasons)
        self._show_nothing(f"failed row {entry.name}",
                           f"**{plain(entry.name)}** — quality **failed** before writing a results folder "
                           f"(batch_summary.csv): {plain(reason)}\n\nNothing to draw. Correct what the reason "
                           "names in the manifest and run the batch again ('--resume' keeps the trials done).",
                           f"{plain(entry.name)}: no results folder, so no gap to show.")

    def _show_nothing(self, showing: str, status: str, gap: str) -> None:
        """A picker entry with nothing to draw: ``status`` in the trial's status line, ``gap`` in the Gap tab."""
        t = self.panels.trial
        self.trial, self.trial_package, self.showing = None, None, showing
        with self.client.atomic():
            self.trial_scene.clear_figure()
            self.trial_scene.set_fixtures(None, {})
            self.trial_scene.mark({})
            self.contacts.update({}, {})
            self.markers.update(np.zeros((0, 3)), np.zeros((0, 3)))
        self.panels.display.note.content = ""
        t.status.content = status
        self.playback = Playback(0, 1.0, self.show_frame)
        t.set_length(0)
        t.counter.content = "Frame –"
        t.table.content = ""
        t.show_plot(None)
        self.panels.gap.content = gap
        if self.view not in TRIAL_VIEWS:
            self.show_view("Trial")

    def _touch_later(self, view: Any) -> None:
        """A rebound body is posed again in the browser once it has rendered the new meshes
        (``SkinnedBody.touch``), at each of ``TOUCH_DELAYS_S``."""
        figure = view.figure
        body = figure.body if figure is not None else None
        if body is None or not body.rebound:
            return
        body.rebound = False

        def touch() -> None:
            with self.lock:
                if not self.closed and view.figure is figure:
                    body.touch()
        for delay in TOUCH_DELAYS_S:
            timer = threading.Timer(delay, touch)
            timer.daemon = True
            timer.start()

    def _show_fixtures(self, trial: TrialResult) -> list[str]:
        """The package a predicted posture was predicted in (seat, wheel, pedals and its points),
        else the trial's seat (seat.json)."""
        problems: list[str] = []
        predicted = (trial.summary or {}).get("prediction") or {}
        self.trial_package = None
        package = self.app.package_named(predicted.get("package"), predicted.get("package_file")) if predicted else None
        try:
            seat = read_seat(trial.folder)
        except ViewerError as exc:
            seat, problems = None, [f"{exc} The seat is not drawn."]
        if package is not None:  # the seat where the prediction put it on its track (seat.json), not at the SgRP
            self.trial_scene.set_fixtures(("package", package.name, None if seat is None else str(seat.path)),
                                          package_fixtures(package, seat))
            self.seat_text = (f"Predicted in package {package.name}: its wheel and pedals are drawn, and "
                              + ("the seat where the prediction put it. " + seat_markdown(seat) if seat is not None
                                 else "its seat at the SgRP (no seat.json)."))
            self.trial_package = package
            return problems
        if seat is not None:
            self.trial_scene.set_fixtures(str(seat.path), seat_meshes(seat))
            self.seat_text = seat_markdown(seat)
            if predicted:
                self.seat_text += f" Predicted in package {predicted.get('package')!r}, which is not at hand: its wheel and pedals are not drawn."
            self.trial_scene.mark({})
        elif predicted:
            self.trial_scene.set_fixtures(None, {})
            self.seat_text = f"Predicted in package {predicted.get('package')!r}, which is not at hand: no seat is drawn."
        else:
            self.trial_scene.set_fixtures(None, {})
            self.trial_scene.mark({})
            self.seat_text = seat_markdown(None)
        return problems

    def show_frame(self, frame: int) -> None:
        """Everything of one frame, applied at once in the browser (the camera stays)."""
        trial = self.trial
        if trial is None or not trial.n_frames:
            return
        with self.lock, self.client.atomic():
            t = self.panels.trial
            self.playback.frame = frame
            # the panel (slider, counter, table) and the colours follow at TABLE_HZ while playing
            # (reading speed; each update re-renders the panel in the browser), the body every frame
            now = time.perf_counter()
            refresh = not self.playback.playing or now - self._table_at >= 1.0 / TABLE_HZ or frame == trial.n_frames - 1
            if refresh:
                self._table_at = now
                t.slider.value = frame + 1
                clock = trial.angles["time_s"] if trial.angles is not None and "time_s" in trial.angles else None
                t.show_counter(frame, trial.n_frames, trial.rate_hz,
                               float(clock.iloc[frame]) if clock is not None and frame < len(clock) else None)
                angles = self.app.angles_at(trial, frame)
                verdicts, ranges = self.app.verdicts(angles)
                t.table.content = angle_table_markdown(angles, verdicts, ranges)
            figure = self.trial_scene.figure
            if figure is None or trial.q is None or frame >= len(trial.q):
                return
            q = trial.q[frame]
            figure.pose(q)
            if refresh:
                figure.set_verdicts(verdicts)
            self.showing = f"trial {trial.name} frame {frame + 1}"
            if self.markers.visible:  # drawn with the skeleton only
                self._show_markers(trial, figure, frame)
            if trial.contacts is not None and frame < len(trial.contacts):
                forces, points = sc.contact_forces(trial.contacts, frame)
                if len(points) < len(forces):  # no application points in the table: the skeleton's
                    points = {**figure.placed(sc.contact_frames(figure.skeleton)), **points}
                self.contacts.update(points, forces)
            if self.trial_package is not None:
                self.trial_scene.mark(self._points_of(figure, self.trial_package))

    def _show_markers(self, trial: TrialResult, figure: Figure, frame: int) -> None:
        model_pos = figure.placed(figure.skeleton.marker_frames)  # posed just before (show_frame)
        if trial.markers is None or frame >= trial.markers.positions_m.shape[0]:
            labels, measured = list(model_pos), np.full((len(model_pos), 3), np.nan)
        else:
            labels, measured = list(trial.markers.labels), trial.markers.positions_m[frame]
        model = np.array([model_pos.get(label, np.full(3, np.nan)) for label in labels], float).reshape(-1, 3)
        self.markers.update(measured, model)

    # -- knowledge base -----------------------------------------------------------------------
    def show_body(self, stature_m: float, mass_kg: float, sex: str) -> None:
        """The sliders' body: at once in the neutral posture, then in the predicted one."""
        with self.lock:
            try:
                skeleton = self.app.skeleton_of_body(Subject(stature_m, mass_kg, sex, name=f"{stature_m:.2f} m {mass_kg:.1f} kg"))
                prediction = self.app.kb_prediction(stature_m, mass_kg, sex)  # one query for text and pose
                kb_text = self.app.kb_markdown(stature_m, mass_kg, sex, prediction=prediction)
                kb_pose = self.app.kb_posture(skeleton, stature_m, mass_kg, sex, prediction=prediction)
            except PostureError as exc:
                self.panels.kb.info.content = f"⚠ {plain(exc)}"
                return
            self.body_text = kb_text
            if kb_pose is not None:  # the knowledge base's predicted posture (0.1-0.2 s)
                q, what, verdicts = kb_pose
                self._pose_body(skeleton, q, what, verdicts)
            else:
                q = self.app.seated_q(skeleton)
                self._pose_body(skeleton, q, "neutral seated posture" + (" (predicting ...)" if self.predictor else ""))
        if self.predictor is not None and kb_pose is None:
            self.predictor.submit(skeleton)
        self.show_vibration()

    def _pose_body(self, skeleton: Any, q: np.ndarray, what: str, verdicts: dict[str, str] | None = None) -> None:
        with self.lock, self.client.atomic():
            shape, note = self.app.body_shape(skeleton.subject)
            figure = self.kb_scene.set_figure(skeleton, shape, self.display)
            figure.pose(q)
            figure.set_verdicts(verdicts or {})
            try:
                seat = self.app.seat_in_package(skeleton, q)  # where this body sits, not at the SgRP
            except PostureError as exc:
                seat, note = None, f"{note}⚠ The seat is drawn at the SgRP: {exc}\n\n"
            where = () if seat is None else tuple(np.round(np.r_[seat.pan.point_m, seat.pan.normal], 4))
            self.kb_scene.set_fixtures(("package", self.app.package.name, where), package_fixtures(self.app.package, seat))
            self.kb_scene.mark(self._points_of(figure, self.app.package))
            self.panels.kb.info.content = f"**Manikin**: {plain(what)}\n\n{plain(note)}{self.body_text}"
            self.showing = f"body {skeleton.subject.name}: {what}"
        self._touch_later(self.kb_scene)

    def _points_of(self, figure: Figure, package: Any) -> dict[str, np.ndarray]:
        """H-point (the figure's mid hip joint centre), the package's SgRP, the body's mid-eye point."""
        points = {"h_point": figure.placed({"h": figure.skeleton.joint_centre_frames["mid_hip"]})["h"]}
        if package is not None:
            points["sgrp"] = np.asarray(package.sgrp_m, float)
        if figure.body is not None and figure.q is not None:
            points["eye_point"] = figure.body.poser.landmarks(figure.q)["eye_mid"]
        return points

    def _predict(self, skeleton: Any) -> None:
        """posture.predict in the package; shown only if the sliders still ask for this body."""
        q, what, verdicts = self.app.package_posture(skeleton)
        figure = self.kb_scene.figure
        if figure is not None and figure.skeleton is skeleton and not self.closed:
            self._pose_body(skeleton, q, what, verdicts)

    # -- vibration -----------------------------------------------------------------------------
    def body(self) -> tuple[float, float, str]:
        """The body shown: the figure on screen, else the Knowledge-base sliders."""
        figure = self.figure()
        if figure is not None:
            s = figure.subject
            return s.stature_m, s.mass_kg, s.sex
        return self.panels.kb.body()

    def whose_body(self) -> str:
        """Where ``body()`` comes from, in words (the Vibration panel names it)."""
        if self.figure() is None:
            return "the Knowledge-base sliders"
        if self.body_view == KB_VIEW:
            return "the Knowledge-base view's body"
        return f"the subject of trial {self.trial.name}" if self.trial is not None else "the trial's subject"

    def show_vibration(self) -> None:
        v = self.panels.vibration
        try:
            self.vibration = self.app.vibration_response(*self.body(), float(v.freq.value), float(v.amplitude.value),
                                                         whose=self.whose_body())
        except PostureError as exc:
            self.vibration = None
            v.info.content = f"⚠ {plain(exc)}"
            return
        with self.lock:
            if self.closed:
                return
            r = self.vibration
            v.show_transmissibility(self.app.vibration_freq_hz, np.abs(r["curves"]), list(r["names"]), float(v.freq.value))
            v.info.content = r["text"]

    def show_vibration_step(self, step: int) -> None:
        """One phase of the exaggerated vibration cycle: segments offset vertically."""
        figure = self.figure()
        if self.vibration is None or figure is None:
            return
        phase = np.exp(2j * math.pi * step / CYCLE_STEPS)
        z_m = {n: float(np.real(d * phase)) * self.vibration["exaggeration"]
               for n, d in self.vibration["displacement_m"].items()}
        with self.lock, self.client.atomic():
            figure.set_offsets(sc.vibration_offsets(z_m, self.vibration["mass_map"]))

    def stop_shaking(self) -> None:
        self.shaker.pause()
        for view in (self.trial_scene, self.kb_scene):
            if view.figure is not None:
                view.figure.set_offsets({})

    # -- export --------------------------------------------------------------------------------
    def _export(self, kind: str) -> None:
        """An export sent to the browser as a download; an MP4 says how far its recording is, frame by frame (a
        walkthrough: 45 s of software WebGL with nothing shown, the panel still reading the last export's line)."""
        e = self.panels.export
        buttons = (e.png, e.glb, e.mp4)
        counted = [0]

        def progress(done: int, total: int) -> None:
            counted[0] = total
            e.info.content = (f"Recording the MP4: frame {done + 1} / {total} …" if done < total else
                              f"Recorded {total} frames; encoding the MP4 …")

        for button in buttons:  # one export at a time
            button.disabled = True
        if kind == "mp4":
            e.info.content = "Recording the MP4 …"
        try:
            name, data = export.for_session(self, kind, progress=progress if kind == "mp4" else None)
        except PostureError as exc:
            e.info.content = f"⚠ {plain(exc)}"
            return
        finally:
            for button in buttons:
                button.disabled = False
        self.client.send_file_download(name, data)
        frames = f"{counted[0]} frames, " if kind == "mp4" else ""
        e.info.content = f"Sent {plain(name)} ({frames}{len(data) / 1e3:.0f} kB)."

    def close(self) -> None:
        self.closed = True
        if self._vibration_thread is not threading.current_thread():
            self._vibration_thread.join(timeout=10.0)  # it may still be drawing into this browser's GUI
        self.playback.close()
        self.shaker.close()
        if self.predictor is not None:
            self.predictor.close()

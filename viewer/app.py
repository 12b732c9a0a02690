"""The viser web viewer of seated postures: one server, one session per browser.

Features

- a trial's fitted motion on a skinned human of the subject's stature, mass and sex (the
  MakeHuman surface of ``skeletons.body_mesh``), with the capsule skeleton, markers and
  residual lines on demand: play, pause, scrub, step at the capture rate; contact force
  arrows; the seat of ``seat.json``; the 20 angles as a live table with comfort verdicts
  (also as colours on the body) and as a plot over time;
- the trials listed best first with their quality status;
- the knowledge base's (or the package optimiser's) predicted posture for a stature, mass and
  sex, in the vehicle package with its H-point, SgRP and eye point;
- the 5-DOF vibration response with its transmissibility and ISO 2631-1 comfort label;
- export of the view (PNG), the posed manikin with its surface (GLB, y up) and the trial (MP4).

Every browser gets its own ``viewer.session.Session`` on connect; it is closed and forgotten on
disconnect. The server binds 127.0.0.1 unless told otherwise and talks only to its own page
(``viewer.access``). The viewer computes nothing the pipeline does not: skeletons, body
surfaces, comfort verdicts, kb predictions and the vibration response all come from
``skeletons``, ``posture`` and ``kb`` calls.
"""
from __future__ import annotations

import functools
import math
import threading
import time
from pathlib import Path
from typing import Any, Iterable

import numpy as np
import viser

from posture import comfort, predict
from posture.angle_names import ANGLE_COLUMNS, ANGLE_NAMES
from posture.package import bundled_package, load_package
from posture.results import TrialResult, read_results
from posture.scale import skeleton_for
from posture.seat import seat_from_package
from posture.vibration import FiveDOF, iso2631
from posture.vibration.fivedof import MASS_MAP
from skeletons import Subject
from skeletons.body_mesh import BodyModel, BodyShape, fit_body, load_body_model
from skeletons.errors import PostureError, ViewerError

from . import access
from . import scene as sc
from .panels import DEFAULT_BODY, angle_label, plain
from .seat import Seat, seat_of_document
from .session import CAMERA_AT_PELVIS_M, CAMERA_FROM_PELVIS_M, Session
from .source import Source, open_source

#: frequencies of the transmissibility plot, Hz
VIBRATION_FREQ_HZ = np.geomspace(0.5, 20.0, 200)
#: largest displacement drawn in the vibration animation, m (the exaggeration follows from it)
VIBRATION_SHOWN_M = 0.04


class ViewerApp:
    """The viewer server. ``start()`` binds ``host:port`` (port 0: any free port); ``stop()`` frees it.

    Parameters
    ----------
    source : results folder (one trial or a batch), kb file, a ``Source`` or None
    kb : a knowledge base to show beside the results folder (``posture view results/ --kb kb.sqlite``)
    package : a posture.package.Package to draw (seat, wheel, pedals) and predict postures in;
        the bundled sedan when omitted
    predict : run posture.predict for the Knowledge-base view's bodies (a few seconds each, in the background)
    environment_map : image-based lighting (off: faster first draw in software WebGL)
    seat_mesh, seat_units : a seat or cabin mesh file and its length unit, optional
    allow_origins : web origins besides the viewer's own whose pages may connect
    body_surface : draw the skinned body (the capsule skeleton only when False)
    """

    vibration_freq_hz = VIBRATION_FREQ_HZ

    def __init__(self, source: str | Path | Source | None, *, host: str = "127.0.0.1", port: int = 8080,
                 kb: str | Path | None = None, package: Any = None, seat_mesh: str | Path | None = None,
                 seat_units: str = "m", predict: bool = True, environment_map: bool = True,
                 allow_origins: Iterable[str] = (), body_surface: bool = True) -> None:
        self.source = source if isinstance(source, Source) else open_source(source, kb)
        self.predict, self.environment_map, self.body_surface = predict, environment_map, body_surface
        self.host, self.requested_port = host, access.valid_port(port)
        self.allow_origins = tuple(allow_origins)
        self.package = package if package is not None else bundled_package("sedan")
        self.seat = sc.load_mesh(seat_mesh, seat_units) if seat_mesh is not None else None
        self.server: viser.ViserServer | None = None
        self.guard: access.OriginGuard | None = None
        self.sessions: dict[int, Session] = {}
        self.first_view_s: float | None = None
        self._skeletons: dict[Subject, Any] = {}
        self._shapes: dict[Subject, tuple[BodyShape | None, str]] = {}
        self._body_model: BodyModel | None = None
        self._body_model_problem: str | None = None
        self._packages: dict[tuple, Any] = {}
        self._comfort_ranges: Any = None
        self._fit_lock = threading.Lock()
        self._started_at = 0.0
        self._lock = threading.Lock()

    # -- lifecycle ---------------------------------------------------------------------------
    def start(self) -> "ViewerApp":
        access.check_port_free(self.host, self.requested_port)
        access.quiet_broken_handshakes()
        self._started_at = time.perf_counter()
        try:
            self.server = viser.ViserServer(host=self.host, port=self.requested_port, verbose=False)
        except OSError as exc:
            raise ViewerError(f"{self.host}:{self.requested_port}: cannot listen ({exc}). "
                              "Pick another --port or --host.") from None
        s = self.server
        if self.requested_port and s.get_port() != self.requested_port:  # taken in the meantime: viser moved on
            s.stop()
            self.server = None
            raise ViewerError(f"{self.host}:{self.requested_port}: the port was taken as the viewer started. "
                              "Pass --port 0 for any free port, or pick another.")
        self.guard = access.OriginGuard(s, self.host, self.allow_origins)
        s.gui.configure_theme(control_width="large", dark_mode=False, show_logo=False)
        s.scene.set_up_direction("+z")
        # no shadow maps: they dominate the first draw in software WebGL and add little here
        s.scene.configure_default_lights(enabled=True, cast_shadow=False)
        if not self.environment_map:
            s.scene.configure_environment_map(None)
        s.initial_camera.position = tuple(CAMERA_FROM_PELVIS_M + [0.0, 0.0, 0.5])
        s.initial_camera.look_at = tuple(CAMERA_AT_PELVIS_M + [0.0, 0.0, 0.5])
        sc.add_floor(s.scene)
        if self.seat is not None:
            sc.add_cabin_mesh(s.scene, self.seat, "cabin")
        s.on_client_connect(self._connect)
        s.on_client_disconnect(self._disconnect)
        threading.Thread(target=self._warm, name="posture-warm", daemon=True).start()
        return self

    def stop(self) -> None:
        for session in list(self.sessions.values()):
            session.close()
        self.sessions.clear()
        if self.server is not None:
            self.server.stop()
            self.server = None

    def __enter__(self) -> "ViewerApp":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def port(self) -> int:
        if self.server is None:
            raise ViewerError("viewer: not started. Call start() first.")
        return self.server.get_port()

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}/"

    def _connect(self, client: viser.ClientHandle) -> None:
        t0 = time.perf_counter()
        session = Session(self, client)
        session.build_s = time.perf_counter() - t0
        self.sessions[client.client_id] = session
        if self.first_view_s is None:
            self.first_view_s = time.perf_counter() - self._started_at

    def _disconnect(self, client: viser.ClientHandle) -> None:
        session = self.sessions.pop(client.client_id, None)
        if session is not None:
            session.close()

    # -- what sessions ask of the pipeline -------------------------------------------------------
    def skeleton_of_body(self, subject: Subject) -> Any:
        """``posture.scale.skeleton_for(subject)``, built once per subject (the sliders repeat bodies)."""
        with self._lock:
            if subject not in self._skeletons:
                self._skeletons[subject] = skeleton_for(subject)
            return self._skeletons[subject]

    def skeleton_of_trial(self, trial: TrialResult) -> Any:
        """The skeleton a trial's q.npy was fitted with (``posture.results.read_results`` rebuilds it)."""
        if trial.skeleton is None:
            raise ViewerError(f"{trial.folder}: summary.json is missing or names no subject, so the skeleton "
                              "of q.npy is unknown. Re-run 'posture process' to finish the trial.")
        return trial.skeleton

    def body_model(self) -> BodyModel | None:
        """The tabulated MakeHuman body (``skeletons.body_mesh``), read once; None if unusable."""
        with self._lock:
            if self._body_model is None and self._body_model_problem is None:
                try:
                    self._body_model = load_body_model()
                except PostureError as exc:
                    self._body_model_problem = str(exc)
            return self._body_model

    def body_shape(self, subject: Subject) -> tuple[BodyShape | None, str]:
        """(the subject's fitted body surface or None, a note saying why there is none), once per subject."""
        if not self.body_surface:
            return None, ""
        model = self.body_model()
        if model is None:
            return None, f"⚠ Body surface not shown: {self._body_model_problem}\n\n"
        key = Subject(subject.stature_m, subject.mass_kg, subject.sex)  # the name does not shape the body
        with self._fit_lock:  # one fit at a time: a second asker of the same body waits for the first
            cached = self._shapes.get(key)
            if cached is None:
                try:
                    cached = fit_body(model, key), ""
                except PostureError as exc:
                    cached = None, f"⚠ Body surface not shown: {exc} The skeleton is drawn instead.\n\n"
                self._shapes[key] = cached
        return cached

    def _warm(self) -> None:
        """Fit the body the first page will show before a browser asks (the surface takes 0.2-0.7 s)."""
        try:
            if self.source.trials:
                subject = read_results(self.source.trials[0], fields=("summary",)).subject
            else:
                subject = Subject(*DEFAULT_BODY)
            if subject is not None:
                self.body_shape(subject)
        except PostureError:
            pass  # the session will say what is wrong

    def package_named(self, name: str | None, file: str | None) -> Any:
        """The package a predicted posture names: its file when it still exists, else a bundled one."""
        key = (name, file)
        if key not in self._packages:
            package = None
            try:
                if file and Path(file).is_file():
                    package = load_package(file)
                elif name:
                    package = bundled_package(str(name))
            except PostureError:
                package = None
            self._packages[key] = package
        return self._packages[key]

    def angles_at(self, trial: TrialResult, frame: int) -> dict[str, float]:
        """{angle: deg} of one frame of angles.csv (empty when the table is missing)."""
        if trial.angles is None or frame >= len(trial.angles):
            return {}
        row = trial.angles.iloc[frame]
        return {n: float(row[c]) for n, c in zip(ANGLE_NAMES, ANGLE_COLUMNS) if c in row.index}

    def verdicts(self, angles_deg: dict[str, float]) -> tuple[dict[str, str], dict[str, tuple[float, float]]]:
        """posture.comfort verdict and range of each angle."""
        if not angles_deg:
            return {}, {}
        if self._comfort_ranges is None:
            self._comfort_ranges = comfort.load_ranges()  # read once: playback asks 8 times a second
        table = comfort.comfort_table(angles_deg, ranges=self._comfort_ranges)
        verdicts = dict(zip(table["angle"], table["verdict"]))
        ranges = {a: (lo, hi) for a, lo, hi in zip(table["angle"], table["low_deg"], table["high_deg"])}
        return verdicts, ranges

    def seated_q(self, skeleton: Any, h_point_m: np.ndarray | None = None) -> np.ndarray:
        """The skeleton's neutral seated q with the pelvis (mid hip joint centres) at ``h_point_m``, else at the SgRP."""
        q = skeleton.neutral_q()
        q[:3] = self.package.sgrp_m if h_point_m is None else h_point_m
        return q

    def seat_in_package(self, skeleton: Any, q: np.ndarray) -> Seat:
        """The package's seat where the body of posture ``q`` sits on the track (``posture.seat.seat_from_package``
        at its H-point, the mid hip joint centre), in seat.json's form; not at the SgRP, a fixed design point (a
        walkthrough: a 1.75 m man's feet hovered behind the pedals, his hands off the rim)."""
        h = skeleton.frame_positions(q, {"h": skeleton.joint_centre_frames["mid_hip"]})["h"]
        seat = seat_from_package(self.package, skeleton=skeleton, q=np.asarray(q, float)[None, :], h_point_m=h)
        return seat_of_document(seat.to_dict(), f"package {self.package.name}")

    def kb_h_point(self, prediction: dict) -> tuple[np.ndarray | None, str]:
        """(H-point, m, or None; where the body is seated, in words) of a knowledge-base answer: its
        ``positions_m`` H-point when the knowledge base holds seat positions in the package shown."""
        pos = prediction.get("positions_m") or {}
        x, z = pos.get("h_point_x_m"), pos.get("h_point_z_m")
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in (x, z)):
            return None, "at the package's SgRP: the knowledge base holds no seat position"
        frame = (self.source.kb.metadata.get("package") or {}).get("name")  # the package the positions are in
        if frame != self.package.name:
            return None, (f"at the package's SgRP: the knowledge base's H-point is in package {frame!r}, "
                          f"not in {self.package.name!r} shown")
        return (np.array([x, float(self.package.sgrp_m[1]), z]),
                f"at the knowledge base's H-point (x {x:.3f} m, z {z:.3f} m)")

    def package_posture(self, skeleton: Any) -> tuple[np.ndarray, str, dict[str, str]]:
        """(q, description, comfort verdicts) of posture.predict.predict_posture in the package.

        The skeleton's neutral seated q (no verdicts) when the prediction fails.
        """
        try:
            p = predict.predict_posture(skeleton, self.package)
        except PostureError as exc:
            return self.seated_q(skeleton), f"neutral seated posture (prediction failed: {exc})", {}
        verdicts = dict(zip(p.comfort["angle"], p.comfort["verdict"]))
        outside = [a for a, v in verdicts.items() if v in ("below", "above")]
        unmet = f"; unmet: {', '.join(p.unmet)}" if p.unmet else ""
        index = p.comfort_summary.get("discomfort_index")
        index_text = f", discomfort index {index:.2f}" if isinstance(index, float) else ""
        out = f"; outside comfort range: {', '.join(outside)}" if outside else "; every ranged angle inside its comfort range"
        return p.q, (f"predicted in package {self.package.name} (seat travel {p.seat_travel_fraction:.2f}"
                     f"{index_text}{unmet}{out})"), verdicts

    def kb_prediction(self, stature_m: float, mass_kg: float, sex: str) -> dict | None:
        """The knowledge base's ``query(...).to_dict()`` for this body; None without a knowledge base."""
        kb = self.source.kb
        return None if kb is None else kb.query(stature_m=stature_m, mass_kg=mass_kg, sex=sex).to_dict()

    def kb_posture(self, skeleton: Any, stature_m: float, mass_kg: float, sex: str, *,
                   prediction: dict | None = None) -> tuple[np.ndarray, str, dict[str, str]] | None:
        """(q, description, verdicts) of the knowledge base's predicted angles for this body, posed
        on the skeleton by ``posture.predict.pose_from_angles``; None without a knowledge base."""
        d = prediction if prediction is not None else self.kb_prediction(stature_m, mass_kg, sex)
        if d is None:
            return None
        h_point, seated = self.kb_h_point(d)
        q, worst = predict.pose_from_angles(skeleton, d["angles_deg"], q_start=self.seated_q(skeleton, h_point))
        flag = " — extrapolated" if d["extrapolated"] else ""
        return q, (f"knowledge-base posture{flag} ({len(d['angles_deg'])} predicted angles matched "
                   f"to within {worst:.1f} deg), seated {seated}"), dict(d["comfort"].get("verdicts", {}))

    #: beyond this many sd outside the measured subjects the Knowledge-base panel calls its prediction a guess
    #: (a project choice; under it, "extrapolates a little")
    EXTRAPOLATION_FAR_SD = 0.5

    def kb_markdown(self, stature_m: float, mass_kg: float, sex: str, *, prediction: dict | None = None) -> str:
        """The knowledge base's prediction for this body: angles ± sd, extrapolation warning."""
        d = prediction if prediction is not None else self.kb_prediction(stature_m, mass_kg, sex)
        if d is None:
            return "Knowledge base: " + plain(self.source.kb_problem or "none loaded; start with 'posture view RESULTS --kb KB_FILE'.")
        lines = []
        if d["extrapolated"]:
            far = d["hull_distance"]  # the words scale with it (a walkthrough: "0.1 sd outside ... a guess")
            lines.append(f"⚠ **Extrapolation**: this body lies {far:.1f} sd outside the measured subjects; "
                         + ("the prediction extrapolates a little." if far < self.EXTRAPOLATION_FAR_SD else
                            "the prediction is a guess."))
        lines += ["**Knowledge base prediction** (± sd of a new individual)", "",
                  "| angle | value (deg) | ± (deg) | verdict |", "|:---|---:|---:|:---|"]
        verdicts = d["comfort"].get("verdicts", {})
        for a, m in d["angles_deg"].items():
            lines.append(f"| {angle_label(a)} | {m:.1f} | {d['angles_sd_deg'].get(a, float('nan')):.1f} | "
                         f"{verdicts.get(a, '')} |")
        near = d["nearest_subjects"][:1]
        if near:
            n = near[0]
            lines.append(f"\nNearest measured subject: {plain(n['name'])} ({n['stature_m']:.2f} m, {n['mass_kg']:.0f} kg).")
        return "\n".join(lines)

    def vibration_response(self, stature_m: float, mass_kg: float, sex: str, freq_hz: float,
                           seat_rms_ms2: float, *, whose: str = "") -> dict[str, Any]:
        """The 5-DOF model of this body at ``freq_hz``: curves, displacements, ISO 2631-1 label; the text names
        the body (``whose``: where it comes from, e.g. "the trial's subject S4")."""
        model = FiveDOF.for_subject(Subject(stature_m, mass_kg, sex))
        names = tuple(model.mass_names)
        curves = np.asarray(model.transmissibility(VIBRATION_FREQ_HZ))
        t_f = np.asarray(model.transmissibility(np.array([freq_hz])))[0]
        omega = 2 * math.pi * freq_hz
        seat_peak_m = math.sqrt(2.0) * seat_rms_ms2 / omega**2  # sinusoid: x = a / omega^2
        displacement = {n: complex(t_f[k]) * seat_peak_m for k, n in enumerate(names)}
        largest = max(max(abs(d) for d in displacement.values()), 1e-12)
        exaggeration = VIBRATION_SHOWN_M / largest
        rows = "\n".join(f"| {n} | {abs(t_f[k]):.2f} | {1e3 * abs(displacement[n]):.2f} |" for k, n in enumerate(names))
        body = f"**Body**: {stature_m:.2f} m, {mass_kg:.1f} kg, {sex}" + (f" ({plain(whose)})" if whose else "")
        text = (f"{body} — the 5-DOF model built for this body.\n\n"
                f"**{freq_hz:.1f} Hz, seat {seat_rms_ms2:.2f} m/s² r.m.s.** — body parts drawn ×{exaggeration:.0f}\n\n"
                f"| mass | \\|T\\| | peak (mm) |\n|:---|---:|---:|\n{rows}\n\n{_iso_label(freq_hz, seat_rms_ms2)}")
        return {"names": names, "curves": curves, "displacement_m": displacement, "exaggeration": exaggeration,
                "mass_map": MASS_MAP, "text": text}


@functools.lru_cache(maxsize=256)  # depends on the seat signal only, not on the body: sliders repeat it
def _iso_label(freq_hz: float, seat_rms_ms2: float) -> str:
    """ISO 2631-1 comfort label of a vertical sinusoid at the seat, from posture.vibration.iso2631."""
    rate = max(50.0 * freq_hz, 200.0)
    t = np.arange(int(8 * rate)) / rate
    accel = math.sqrt(2.0) * seat_rms_ms2 * np.sin(2 * math.pi * freq_hz * t)
    result = iso2631.evaluate(accel, rate, "Wk")  # vertical seat vibration: Wk
    return f"ISO 2631-1 (Wk): weighted a_w = {result.aw_ms2:.2f} m/s² → **{result.comfort}**"


def main(source: str | Path | None, host: str = "127.0.0.1", port: int = 8080, **options: Any) -> None:
    """Serve the viewer until Ctrl-C; prints the URL to open."""
    app = ViewerApp(source, host=host, port=port, **options).start()
    print(f"posture view: open {app.url}  ({app.source.describe()})", flush=True)
    if host not in access.LOOPBACK:
        print("posture view: listening beyond this machine; anyone who reaches the port sees the data.", flush=True)
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass
    finally:
        app.stop()

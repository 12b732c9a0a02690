"""Viewer: time to the first rendered frame in headless Chromium, and frames shown per second in playback.

Peer: a bare viser server holding the same number of meshes, updated with raw transforms —
what any viser app pays at least. Ratios say how much the project's viewer adds to that.
"""
from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--disable-gpu",
        "--no-first-run", "--disable-background-networking", "--disable-component-update", "--disable-sync"]
VIEWPORT = {"width": 1280, "height": 800}


def _foreground(png: bytes) -> float:
    """Share of the central window's pixels that differ from the bottom band (background)."""
    import cv2

    img = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR).astype(int)
    h, w = img.shape[:2]
    bg = np.median(img[h - 40:, w // 4: w // 2].reshape(-1, 3), axis=0)
    patch = img[h // 2 - 80: h // 2 + 80, w // 2 - 80: w // 2 + 80]
    return float((np.abs(patch - bg).max(axis=2) > 12).mean())


def _first_frame_s(ctx, url: str, timeout_s: float = 60.0) -> float:
    """Seconds from navigation until the 3-D view shows something in its centre."""
    page = ctx.new_page()
    try:
        t0 = time.perf_counter()
        page.goto(url)
        while time.perf_counter() - t0 < timeout_s:
            if _foreground(page.screenshot()) > 0.2:
                return time.perf_counter() - t0
            time.sleep(0.05)
        raise RuntimeError(f"{url}: nothing rendered within {timeout_s:.0f} s")
    finally:
        page.close()


def _bare_server(n_meshes: int):
    import trimesh
    import viser

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    server.scene.set_up_direction("+z")
    server.scene.configure_environment_map(None)
    server.initial_camera.position = (2.0, -2.0, 1.2)
    server.initial_camera.look_at = (0.0, 0.0, 0.6)
    mesh = trimesh.creation.capsule(height=0.3, radius=0.06)
    handles = [server.scene.add_mesh_trimesh(f"/m/{i}", mesh, position=(0.0, 0.05 * i - 0.4, 0.6))
               for i in range(n_meshes)]
    return server, handles


def run(cohort, workdir: Path) -> dict:
    from playwright.sync_api import sync_playwright

    from posture.batch import read_manifest, run_batch
    from viewer.app import ViewerApp

    trials = read_manifest(cohort.manifest)[:1]
    run_batch(trials, workdir / "results", workers=1, progress=False)
    app = ViewerApp(workdir / "results", port=0, predict=False, environment_map=False).start()
    peer, handles = _bare_server(16)
    try:
        with tempfile.TemporaryDirectory() as profile, sync_playwright() as p:
            ctx = p.chromium.launch_persistent_context(profile, executable_path=CHROMIUM, headless=True,
                                                       args=ARGS, viewport=VIEWPORT)
            try:
                _first_frame_s(ctx, f"http://127.0.0.1:{peer.get_port()}/")  # warm the browser once
                peer_first = _first_frame_s(ctx, f"http://127.0.0.1:{peer.get_port()}/")
                ours_first = _first_frame_s(ctx, app.url)
                before = set(app.sessions)
                page = ctx.new_page()
                page.goto(app.url)
                deadline = time.perf_counter() + 30
                session = None
                while session is None and time.perf_counter() < deadline:
                    fresh = [s for cid, s in list(app.sessions.items()) if cid not in before]
                    session = next((s for s in fresh if s.trial is not None), None)
                    time.sleep(0.05)
                if session is None:
                    raise RuntimeError(f"{app.url}: no viewer session with the trial within 30 s")
                # playback as a user presses play: frames shown per second of wall time
                session.playback.play()
                time.sleep(min(5.0, 0.9 * session.trial.n_frames / session.trial.rate_hz))
                session.playback.pause()
                playback_fps = session.playback.updates_per_s
                # the most frames/s the server can push: the same playback asked for 1000 Hz
                from viewer.panels import Playback

                fast = Playback(session.trial.n_frames, 1000.0, session.show_frame, loop=True)
                session.playback = fast
                fast.play()
                time.sleep(3.0)
                fast.pause()
                ours_ups = fast.updates_per_s
                rng = np.random.default_rng(0)
                t0 = time.perf_counter()
                for _ in range(200):
                    with peer.atomic():
                        for h in handles:
                            h.position = tuple(rng.normal(0, 0.01, 3) + (0.0, 0.0, 0.6))
                            h.wxyz = (1.0, 0.0, 0.0, 0.0)
                peer_ups = 200 / (time.perf_counter() - t0)
                page.close()
            finally:
                ctx.close()
    finally:
        app.stop()
        peer.stop()
    return {"ours_first_frame_s": ours_first, "peer_first_frame_s": peer_first,
            "ours_updates_per_s": ours_ups, "peer_updates_per_s": peer_ups, "playback_fps": playback_fps,
            "capture_rate_hz": session.trial.rate_hz}

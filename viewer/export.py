"""Exports for reports: PNG of the current view, GLB of the posed manikin, MP4 of a trial.

PNG and MP4 frames are rendered by the browser (``client.get_render``), so they show exactly
what the user sees (the skinned body, the skeleton, the seat); the MP4 adds the 20 angles as an
overlay (OpenCV ``VideoWriter``, mp4v). The GLB holds the figure on screen in glTF's frame (y
up, x forward, metres): one node per body segment (named as the skeleton's segments, carrying
its capsule) and the posed body surface as node ``body_surface``, both in the colours shown.
"""
from __future__ import annotations

import math
import tempfile
from pathlib import Path
from typing import Any, Callable, Mapping

import cv2
import numpy as np
import trimesh

from posture.angle_names import ANGLE_NAMES
from posture.atomic import atomic_path
from skeletons.errors import ViewerError

#: rendered size of exports, pixels (height, width)
RENDER_HW = (540, 960)
#: an MP4 has at most this many frames (the trial is sub-sampled evenly beyond it)
MP4_MAX_FRAMES = 240
#: overlay colour of each verdict, BGR
_VERDICT_BGR = {"inside": (60, 150, 40), "below": (200, 110, 40), "above": (40, 40, 210), "unknown": (90, 90, 90)}


def render(client: Any, height: int = RENDER_HW[0], width: int = RENDER_HW[1], timeout_s: float = 30.0) -> np.ndarray:
    """(H, W, 3) uint8 RGB render of the client's current view."""
    try:
        img = client.get_render(height, width, transport_format="png", timeout=timeout_s)
    except Exception as exc:  # a closed tab or a browser without WebGL
        raise ViewerError(f"render: the browser did not return a frame ({type(exc).__name__}: {exc}). "
                          "Keep the viewer tab open and visible, then retry.") from None
    img = np.asarray(img)
    if img.shape[-1] == 4:  # transparent background -> white, as on screen
        alpha = img[..., 3:4].astype(np.float32) / 255.0
        img = (img[..., :3] * alpha + 255.0 * (1.0 - alpha)).astype(np.uint8)
    return img


def png_bytes(rgb: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    if not ok:
        raise ViewerError("png: OpenCV could not encode the image. Check the opencv-python-headless install.")
    return buf.tobytes()


#: lab frame (x forward, y left, z up) -> glTF frame (y up): (x, y, z) -> (x, z, -y)
LAB_TO_GLTF = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])


def glb_scene(figure: Any) -> trimesh.Scene:
    """The figure as posed: one node per segment (capsule, verdict colour), the body surface; y up."""
    manikin = figure.manikin
    if manikin.q is None:
        raise ViewerError("glb: no posture shown yet. Load a trial or pick a body in the Knowledge-base view first.")
    scene = trimesh.Scene()
    poses = manikin.world_poses(manikin.q)
    for seg, mesh in manikin.meshes.items():
        segment = mesh.copy()
        segment.visual.face_colors = np.array([*manikin.colour_of(seg), 255], np.uint8)
        T = poses[seg].homogeneous.copy()
        T[:3, 3] += manikin.offsets_m.get(seg, np.zeros(3))
        scene.add_geometry(segment, node_name=seg, geom_name=seg, transform=LAB_TO_GLTF @ T)
    if figure.body is not None and figure.body.poses is not None:
        scene.add_geometry(figure.body.posed_mesh(), node_name="body_surface", geom_name="body_surface",
                           transform=LAB_TO_GLTF)
    return scene


def glb_bytes(figure: Any) -> bytes:
    """The posed figure as binary glTF (``glb_scene``)."""
    return glb_scene(figure).export(file_type="glb")


def draw_overlay(bgr: np.ndarray, title: str, angles_deg: Mapping[str, float], verdicts: Mapping[str, str]) -> np.ndarray:
    """Title and the 20 angles (deg), each in its verdict colour, drawn on a BGR frame in place."""
    font, scale = cv2.FONT_HERSHEY_SIMPLEX, 0.42
    cv2.putText(bgr, title, (10, 22), font, 0.6, (20, 20, 20), 1, cv2.LINE_AA)
    for i, name in enumerate(ANGLE_NAMES):
        v = angles_deg.get(name, math.nan)
        text = f"{name:<22}{v:6.1f}" if math.isfinite(v) else f"{name:<22}   -"
        cv2.putText(bgr, text, (10, 44 + 17 * i), font, scale, _VERDICT_BGR.get(verdicts.get(name, "unknown")), 1, cv2.LINE_AA)
    return bgr


def write_mp4(path: str | Path, frames: list[np.ndarray], fps: float) -> Path:
    """Write RGB frames (all the same size) as an mp4v MP4, atomically."""
    if not frames:
        raise ViewerError(f"{path}: no frames to write. Load a trial with q.npy first.")
    h, w = frames[0].shape[:2]
    with atomic_path(path) as tmp:
        writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), float(fps), (w, h))
        if not writer.isOpened():
            raise ViewerError(f"{path}: OpenCV cannot open an mp4v writer. Check the opencv-python-headless install.")
        try:
            for rgb in frames:
                writer.write(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        finally:
            writer.release()
    return Path(path)


#: ``progress(done, total)``: called before each frame is rendered (done = 0 .. total - 1) and once after the last
Progress = Callable[[int, int], None]


def trial_frames(session: Any, max_frames: int | None = None, progress: Progress | None = None
                 ) -> tuple[list[np.ndarray], float]:
    """Rendered frames of the session's trial with the angle overlay (at most ``max_frames``, default
    ``MP4_MAX_FRAMES``), and their frame rate; ``progress`` hears how far it is (a browser with software WebGL
    takes 45 s for 240 frames)."""
    trial = session.trial
    if trial is None or trial.q is None or session.trial_scene.figure is None:
        raise ViewerError("mp4: no trial posture to film (q.npy or summary.json missing). Load a finished trial.")
    n = trial.n_frames
    stride = max(1, math.ceil(n / (max_frames or MP4_MAX_FRAMES)))
    rate = (trial.rate_hz or 1.0) / stride
    shown = range(0, n, stride)
    session.playback.pause()
    frames = []
    for i in shown:
        if progress is not None:
            progress(len(frames), len(shown))
        session.show_frame(i)
        session.client.flush()
        rgb = render(session.client)
        angles = session.app.angles_at(trial, i)
        verdicts, _ = session.app.verdicts(angles)
        bgr = draw_overlay(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), f"{trial.name}  frame {i + 1}/{n}", angles, verdicts)
        frames.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    if progress is not None:
        progress(len(frames), len(shown))
    return frames, rate


def for_session(session: Any, kind: str, out_dir: str | Path | None = None, progress: Progress | None = None
                ) -> tuple[str, bytes]:
    """(file name, bytes) of an export of this browser's view: ``png``, ``glb`` or ``mp4`` (``progress``: its
    frames, ``trial_frames``)."""
    figure = session.figure()
    on_trial = session.scene_of_view() is session.trial_scene
    stem = session.trial.name if on_trial and session.trial is not None else \
        (figure.subject.name.replace(" ", "_") if figure is not None else "manikin")
    if kind == "png":
        return f"{stem}.png", png_bytes(render(session.client))
    if kind == "glb":
        if figure is None:
            raise ViewerError("glb: no manikin shown. Load a trial or pick a body in the Knowledge-base view first.")
        return f"{stem}.glb", glb_bytes(figure)
    if kind == "mp4":
        if not on_trial:
            raise ViewerError("mp4: films a trial. Open the Trial view first.")
        frames, fps = trial_frames(session, progress=progress)
        with tempfile.TemporaryDirectory(prefix="posture-mp4-") as tmp:  # the results folder stays as written
            path = write_mp4(Path(out_dir or tmp) / f"{stem}.mp4", frames, fps)
            return path.name, path.read_bytes()
    raise ViewerError(f"export: unknown kind {kind!r}. Use png, glb or mp4.")

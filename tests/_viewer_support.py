"""Helpers of the viewer tests: a stand-in for a viser ClientHandle (sessions without a browser),
and what three.js draws for a viser skinned mesh (read from the scene graph)."""
from __future__ import annotations

import numpy as np
import pinocchio as pin


class FakeClient:
    """What a Session needs of a viser ClientHandle, backed by the server's shared scene and GUI."""

    def __init__(self, server, client_id: int = 0) -> None:
        self.scene, self.gui, self.client_id, self._server = server.scene, server.gui, client_id, server
        self.camera = type("Camera", (), {"position": None, "look_at": None})()
        self.downloads: list[tuple[str, bytes]] = []

    def atomic(self):
        return self._server.atomic()

    def flush(self) -> None:
        self._server.flush()

    def send_file_download(self, name: str, data: bytes) -> None:
        self.downloads.append((name, data))


def skinned_vertices(handle) -> np.ndarray:
    """(V, 3) what three.js draws for a viser skinned mesh: sum_i w_i T_i B_i^-1 v over the four
    bones of each vertex, T_i the bone's pose now and B_i its pose when the mesh was added."""
    def matrix(wxyz, position):
        T = np.eye(4)
        T[:3, :3] = pin.Quaternion(float(wxyz[0]), *map(float, wxyz[1:])).toRotationMatrix()
        T[:3, 3] = position
        return T

    bind = [matrix(w, p) for w, p in zip(handle.bone_wxyzs, handle.bone_positions)]
    now = [matrix(b.wxyz, b.position) for b in handle.bones]
    skinning = np.array([n @ np.linalg.inv(b) for n, b in zip(now, bind)])  # (B, 4, 4)
    v = np.c_[np.asarray(handle.vertices, float), np.ones(len(handle.vertices))]
    out = np.zeros((len(v), 3))
    for k in range(4):
        M = skinning[handle.skin_indices[:, k]]  # (V, 4, 4)
        out += handle.skin_weights[:, k, None] * np.einsum("vij,vj->vi", M, v)[:, :3]
    return out


def shown_surface(body) -> np.ndarray:
    """(V, 3) what three.js draws of a ``viewer.body.SkinnedBody``: its skin, or the per-segment copy on screen
    (comfort colours, or a trial with held segments), each mesh by ``skinned_vertices``."""
    handles = [p.handle for p in (body.skin, *(body.comfort or {}).values()) if p.handle.visible]
    return np.vstack([skinned_vertices(h) for h in handles])

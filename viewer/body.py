"""The skinned body on a viser scene: the subject's MakeHuman surface, skinned in the browser.

``skeletons.body_mesh`` shapes the surface to the subject and turns each configuration q into
a world rotation and pivot per body part; here the surface goes to the browser once as a viser
skinned mesh (``add_mesh_skinned``: three.js skinning, the four largest weights of each vertex)
and each frame sends only the parts' poses. The comfort colours need one colour per segment, and a
segment the fit held is drawn grey and see-through, so these use a second copy cut into one skinned
mesh per segment (made on first use); only the copy on screen is posed.

Scene paths: ``<root>/body/skin`` and ``<root>/body/comfort/<segment>``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
import trimesh

from skeletons.body_mesh import PART_SEGMENT, BodyModel, BodyPoser, BodyShape, PartPoses, skin

from .scene import HELD_OPACITY, SKIN_RGB, wxyz_of

#: opacity of the surface while the skeleton, markers and residuals are shown inside it
SEE_THROUGH_OPACITY = 0.35


def segment_faces(model: BodyModel) -> dict[str, np.ndarray]:
    """Face ids of each skeleton segment: the segment holding most of the skin weight of the face's corners."""
    segments = sorted(set(PART_SEGMENT.values()))
    to_segment = np.zeros((len(model.part_names), len(segments)))
    for k, part in enumerate(model.part_names):
        to_segment[k, segments.index(PART_SEGMENT[part])] = 1.0
    per_face = (model.weights @ to_segment)[model.faces].sum(axis=1)  # (F, S)
    owner = per_face.argmax(axis=1)
    return {seg: np.flatnonzero(owner == i) for i, seg in enumerate(segments) if (owner == i).any()}


#: influences per vertex that three.js skins with
BROWSER_INFLUENCES = 4


def browser_weights(weights: np.ndarray) -> np.ndarray:
    """Skin weights (V, P) reduced to the four largest per vertex and summed to 1 again.

    three.js blends exactly four weights and does not rescale them: dropped weight would pull
    a vertex towards the origin, so what is kept is renormalised.
    """
    keep = np.argsort(weights, axis=1)[:, -BROWSER_INFLUENCES:]
    out = np.zeros_like(weights)
    rows = np.arange(len(weights))[:, None]
    out[rows, keep] = weights[rows, keep]
    return out / out.sum(axis=1, keepdims=True)


@dataclass(frozen=True, eq=False)
class _Piece:
    """One skinned mesh in the browser and the body parts that are its bones."""

    handle: Any
    parts: np.ndarray

    def pose(self, poses: PartPoses) -> None:
        for bone, k in zip(self.handle.bones, self.parts):
            bone.wxyz = wxyz_of(poses.rotations[k])
            bone.position = poses.pivots_m[k]


def _piece_arrays(poser: BodyPoser, faces: np.ndarray) -> dict[str, np.ndarray]:
    """A skinned mesh's arrays for ``faces`` of the subject's surface as bound to the skeleton (its
    standing reference), one bone per body part at the part's bind pivot; ``parts`` the parts used."""
    used = np.unique(faces)
    weights = browser_weights(poser.model.weights[used])
    parts = np.flatnonzero(weights.max(axis=0) > 0.0)
    remap = np.full(poser.model.n_vertices, -1, np.int64)
    remap[used] = np.arange(len(used))
    return {"vertices": poser.bind_vertices_m[used].astype(np.float32), "faces": remap[faces].astype(np.uint32),
            "bone_wxyzs": np.tile([1.0, 0.0, 0.0, 0.0], (len(parts), 1)), "bone_positions": poser.bind_pivots_m[parts],
            "skin_weights": weights[:, parts], "parts": parts}


def _add_piece(scene: Any, name: str, poser: BodyPoser, faces: np.ndarray, colour: tuple[int, int, int],
               opacity: float | None) -> _Piece:
    arrays = _piece_arrays(poser, faces)
    parts = arrays.pop("parts")
    handle = scene.add_mesh_skinned(name, **arrays, color=colour, opacity=opacity, cast_shadow=False,
                                    receive_shadow=False)
    return _Piece(handle, parts)


def _rebind_piece(piece: _Piece, poser: BodyPoser, faces: np.ndarray) -> _Piece | None:
    """The same browser mesh with another subject's surface (its arrays updated in place), or None when the
    new surface needs another number of bones."""
    arrays = _piece_arrays(poser, faces)
    parts = arrays.pop("parts")
    if len(parts) != len(piece.parts):
        return None
    weights = arrays.pop("skin_weights")
    # the props as viser's add_mesh_skinned stores them: the four largest weights of each vertex and their bones
    top = np.argsort(weights, axis=1)[:, -min(4, weights.shape[1]):]
    top_w = np.take_along_axis(weights, top, axis=1)
    pad = 4 - top.shape[1]
    h = piece.handle
    h.vertices, h.faces = arrays["vertices"], arrays["faces"]
    h.bone_wxyzs = arrays["bone_wxyzs"].astype(np.float32)
    h.bone_positions = np.asarray(arrays["bone_positions"], np.float32)
    h.skin_indices = np.pad(top, ((0, 0), (0, pad))).astype(np.uint16)
    h.skin_weights = np.pad(top_w, ((0, 0), (0, pad))).astype(np.float32)
    return _Piece(h, parts)


class SkinnedBody:
    """A subject's surface posed from the skeleton's q, on one browser's scene.

    Parameters
    ----------
    scene : viser SceneApi of the browser
    shape : skeletons.body_mesh.BodyShape of the subject (``fit_body``)
    skeleton : the skeleton its configurations belong to
    root : scene path of the figure (``/trial``, ``/kb``)
    """

    def __init__(self, scene: Any, shape: BodyShape, skeleton: Any, root: str) -> None:
        self.scene, self.shape, self.skeleton, self.root = scene, shape, skeleton, root
        self.poser = BodyPoser(shape, skeleton)
        self.skin = _add_piece(scene, f"{root}/body/skin", self.poser, shape.model.faces, SKIN_RGB, None)
        self.comfort: dict[str, _Piece] | None = None
        self.colours: dict[str, tuple[int, int, int]] | None = None
        self.opacity: float | None = None
        #: segments the fit held, drawn see-through on the per-segment copy (``piece_opacity``)
        self.held: frozenset[str] = frozenset()
        self.visible = True
        self.q: np.ndarray | None = None
        self.poses: PartPoses | None = None
        #: the meshes were rebound to this body (``rebind``): the browser needs ``touch`` once it has rendered them
        self.rebound = False
        self.offsets_m = np.zeros((len(shape.model.part_names), 3))
        self._segment_faces: dict[str, np.ndarray] | None = None

    @property
    def subject(self) -> Any:
        return self.shape.subject

    def _pieces(self) -> list[_Piece]:
        return list(self.comfort.values()) if self.colours is not None and self.comfort is not None else [self.skin]

    def pose(self, q: np.ndarray) -> PartPoses:
        """Pose the copy on screen for configuration q (nq,)."""
        self.q = np.asarray(q, float).copy()
        poses = self.poser.bind_poses(self.q)
        self.poses = PartPoses(poses.rotations, poses.pivots_m + self.offsets_m)
        if self.visible:
            for piece in self._pieces():
                piece.pose(self.poses)
        return self.poses

    def set_offsets(self, offsets_m: Mapping[str, np.ndarray]) -> None:
        """World offsets of skeleton segments (the vibration response): each part moves with its segment."""
        names = self.shape.model.part_names
        self.offsets_m = np.array([np.asarray(offsets_m.get(PART_SEGMENT[p], np.zeros(3)), float) for p in names])
        if self.q is not None:
            self.pose(self.q)

    def segment_faces(self) -> dict[str, np.ndarray]:
        if self._segment_faces is None:
            self._segment_faces = segment_faces(self.shape.model)
        return self._segment_faces

    def show(self, visible: bool) -> None:
        self.visible = visible
        self._refresh()

    def set_opacity(self, opacity: float | None) -> None:
        self.opacity = opacity
        self._apply_opacity()

    def set_held(self, segments: frozenset[str]) -> None:
        """Segments the fit held: see-through on the per-segment copy (``set_colours`` shows it)."""
        self.held = frozenset(segments)
        self._apply_opacity()

    def piece_opacity(self, segment: str | None) -> float | None:
        """The surface's opacity (None: opaque), and at most ``HELD_OPACITY`` on a held segment."""
        if segment not in self.held:
            return self.opacity
        return HELD_OPACITY if self.opacity is None else min(self.opacity, HELD_OPACITY)

    def _apply_opacity(self) -> None:
        for seg, piece in [(None, self.skin), *(self.comfort or {}).items()]:
            if piece.handle.opacity != self.piece_opacity(seg):
                piece.handle.opacity = self.piece_opacity(seg)

    def set_colours(self, rgb: Mapping[str, tuple[int, int, int]] | None) -> None:
        """Segment colours (comfort verdicts, held segments) on the surface; None: the plain skin."""
        if rgb is not None and self.comfort is None:
            faces = self.shape.model.faces
            self.comfort = {seg: _add_piece(self.scene, f"{self.root}/body/comfort/{seg}", self.poser, faces[ids],
                                            SKIN_RGB, self.piece_opacity(seg))
                            for seg, ids in self.segment_faces().items()}
            for piece in self.comfort.values():
                piece.handle.visible = False
        self.colours = None if rgb is None else dict(rgb)
        if self.comfort is not None:
            for seg, piece in self.comfort.items():
                colour = tuple(self.colours.get(seg, SKIN_RGB)) if self.colours is not None else SKIN_RGB
                if tuple(piece.handle.color) != colour:
                    piece.handle.color = colour
        self._refresh()

    def _refresh(self) -> None:
        """Show the pieces on screen, hide the others; a piece that comes back is posed first
        (hidden pieces are not moved)."""
        on_screen = self._pieces()
        for piece in [self.skin, *(self.comfort or {}).values()]:
            show = self.visible and piece in on_screen
            if show == piece.handle.visible:
                continue
            if show and self.poses is not None:
                piece.pose(self.poses)
            piece.handle.visible = show

    def vertices(self) -> np.ndarray:
        """(V, 3) the surface as shown (server-side skinning with every weight), m."""
        if self.poses is None:
            raise ValueError("body: not posed yet")
        return skin(self.poser.bind_vertices_m, self.shape.model.weights, self.poser.bind_pivots_m, self.poses)

    def posed_mesh(self) -> trimesh.Trimesh:
        """The posed surface as a trimesh (GLB export), coloured like the screen."""
        mesh = trimesh.Trimesh(self.vertices(), self.shape.model.faces, process=False)
        rgb = np.tile(np.array([*SKIN_RGB, 255], np.uint8), (len(mesh.faces), 1))
        if self.colours:
            for seg, faces in self.segment_faces().items():
                rgb[faces, :3] = self.colours.get(seg, SKIN_RGB)
        mesh.visual.face_colors = rgb
        return mesh

    def rebind(self, shape: BodyShape, skeleton: Any) -> bool:
        """Show another subject's surface in these browser meshes, updated in place; False (nothing changed)
        when it needs another number of bones. Removing a skinned mesh blanks viser 1.1.1's page (its
        unmount cleanup calls ``remove`` on a detached, null node ref), so a view keeps its meshes and
        rebinds them for the next trial or body."""
        poser = BodyPoser(shape, skeleton)
        skin = _rebind_piece(self.skin, poser, shape.model.faces)
        if skin is None:
            return False
        self.shape, self.skeleton, self.poser, self.skin = shape, skeleton, poser, skin
        self._segment_faces = None
        if self.comfort is not None:
            pieces = {seg: _rebind_piece(self.comfort[seg], poser, shape.model.faces[ids]) if seg in self.comfort else None
                      for seg, ids in self.segment_faces().items()}
            if all(p is not None for p in pieces.values()):
                self.comfort = pieces
            else:  # made again on the next use; the old ones stay hidden (removing them would blank the page)
                for piece in self.comfort.values():
                    piece.handle.visible = False
                self.comfort = None
        self.q, self.poses = None, None
        self.offsets_m = np.zeros((len(shape.model.part_names), 3))
        self.set_held(frozenset())  # another body: nothing of it is held until its figure says so
        self.rebound = True
        return True

    def touch(self) -> None:
        """Have the browser apply the current pose again. After ``rebind`` viser 1.1.1's client makes new bones
        at the bind pose when it renders the new props, and applies bone poses only when a bone message
        arrives after that (its ``dirty`` flag); a pose sent with the new props is spent on the old bones, so
        the body stood unposed until the next frame (a walkthrough). One bone moved by a micrometre and back
        sends that message; the pose itself does not change."""
        if not self.visible or self.poses is None:
            return
        for piece in self._pieces():
            bone = piece.handle.bones[0]
            at = np.array(bone.position, float)
            bone.position = at + np.array([1e-6, 0.0, 0.0])
            bone.position = at

    def remove(self) -> None:
        for piece in [self.skin, *(self.comfort or {}).values()]:
            piece.handle.remove()
        self.comfort = None

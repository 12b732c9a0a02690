"""The 3-D scene: the seated manikin, markers, residuals, contact forces and the vehicle.

Scene paths (one browser each, on its ``client.scene``, under the root of the view that owns
them, ``/trial`` or ``/kb``; the floor grid and a cabin mesh on the shared scene):

- ``<root>/manikin/<segment>`` — one frame per segment of ``Skeleton.segments``, placed by
  Pinocchio forward kinematics of q; its child ``mesh`` is a capsule (limbs) or an ellipsoid
  (trunk and head) sized from the segment table (the "skeleton" display).
- ``/trial/markers/measured``, ``/trial/markers/model``, ``/trial/markers/residuals``.
- ``/trial/contacts`` — one arrow per contact of contacts.csv.
- ``/kb/vehicle/<part>`` — the package's seat, wheel and pedals; ``/kb/points/<point>`` the
  H-point, SgRP and eye point with their labels.
- ``/vehicle/floor``, ``/vehicle/cabin``.

Segment sizes: a limb is a solid cylinder with capsule ends whose radius gives the segment's
longitudinal radius of gyration (``r = sqrt(2) * rg_longitudinal_m``); a trunk segment or the
head is the solid ellipsoid with the segment's three radii of gyration (``I = m/5 (b² + c²)``
...), its long semi-axis half the segment length.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import pandas as pd
import pinocchio as pin
import trimesh

from skeletons.errors import ViewerError

#: segments drawn as ellipsoids; every other segment is a capsule
ELLIPSOID_SEGMENTS = frozenset({"pelvis", "lumbar", "thorax", "head"})
#: units a seat or cabin mesh may be given in -> metres per unit (STL and OBJ carry none)
MESH_UNITS_M = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}
#: contact force arrows: metres of arrow per newton
ARROW_M_PER_N = 1.0e-3
SKIN_RGB = (222, 196, 170)
#: a segment whose joint the fit held near the neutral posture for lack of markers (``held_joints`` of
#: summary.json): assumed, not measured, so drawn grey and see-through (on the capsules and the surface)
HELD_RGB, HELD_OPACITY = (128, 132, 140), 0.6


def capsule_mesh(length_m: float, radius_m: float) -> trimesh.Trimesh:
    """Capsule from z=0 to z=length_m (ends included), radius_m."""
    radius_m = min(radius_m, 0.5 * length_m)
    mesh = trimesh.creation.capsule(height=max(length_m - 2 * radius_m, 1e-6), radius=radius_m, count=[12, 12])
    mesh.apply_translation([0.0, 0.0, 0.5 * length_m])
    return mesh


def ellipsoid_semi_axes(row: Mapping[str, float]) -> tuple[float, float, float]:
    """Semi-axes (x, y, z) of the solid ellipsoid with the segment's radii of gyration, m.

    z (along the segment) is half the segment length; x and y solve ``rg_y² = (a² + c²)/5``,
    ``rg_x² = (b² + c²)/5`` and fall back to a sphere-like 0.3 c where the table gives less.
    """
    c = 0.5 * float(row["length_m"])
    rg_x, rg_y = float(row["rg_sagittal_m"]), float(row["rg_transverse_m"])
    a2 = 5.0 * rg_y**2 - c**2
    b2 = 5.0 * rg_x**2 - c**2
    floor = (0.3 * c) ** 2
    return math.sqrt(max(a2, floor)), math.sqrt(max(b2, floor)), c


def ellipsoid_mesh(semi_axes: tuple[float, float, float]) -> trimesh.Trimesh:
    """Ellipsoid from z=0 to z=2c."""
    mesh = trimesh.creation.icosphere(subdivisions=3)
    mesh.apply_scale(semi_axes)
    mesh.apply_translation([0.0, 0.0, semi_axes[2]])
    return mesh


def segment_mesh(segment: str, row: Mapping[str, float], axis: np.ndarray) -> trimesh.Trimesh:
    """Mesh of one segment in its proximal joint frame: from the origin along unit ``axis``."""
    if segment in ELLIPSOID_SEGMENTS:
        mesh = ellipsoid_mesh(ellipsoid_semi_axes(row))
    else:
        mesh = capsule_mesh(float(row["length_m"]), math.sqrt(2.0) * float(row["rg_longitudinal_m"]))
    mesh.apply_transform(trimesh.geometry.align_vectors([0.0, 0.0, 1.0], axis))
    return mesh


def wxyz_of(rotation: np.ndarray) -> np.ndarray:
    """viser quaternion (w, x, y, z) of a 3x3 rotation (pin coeffs() are x, y, z, w)."""
    return pin.Quaternion(np.asarray(rotation, float)).coeffs()[[3, 0, 1, 2]]


@dataclass(frozen=True)
class SegmentFrame:
    """Where a segment hangs in the model: its joint, placement in that joint, long axis."""

    joint_id: int
    placement: pin.SE3
    axis: np.ndarray


def load_mesh(path: str | Path, units: str = "m") -> trimesh.Trimesh:
    """A seat or cabin mesh (STL, OBJ, GLB...) in metres; ``units`` is the file's length unit."""
    path = Path(path)
    if units not in MESH_UNITS_M:
        raise ViewerError(f"{path}: mesh units {units!r} are unknown. Use one of {', '.join(MESH_UNITS_M)}.")
    if not path.is_file():
        raise ViewerError(f"{path}: seat/cabin mesh not found. Check the path.")
    try:
        mesh = trimesh.load(path, force="mesh")
    except Exception as exc:
        raise ViewerError(f"{path}: cannot read the mesh ({type(exc).__name__}: {exc}). "
                          "Export it as STL, OBJ or GLB.") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ViewerError(f"{path}: the file holds no triangles. Export the seat surface as STL, OBJ or GLB.")
    mesh.apply_scale(MESH_UNITS_M[units])
    extent = float(np.max(mesh.extents))
    if not 0.05 <= extent <= 20.0:
        raise ViewerError(f"{path}: the mesh is {extent:.3g} m across with units={units!r}; "
                          "a seat or cabin is 0.05-20 m. Pass the right units (mm?).")
    return mesh


class Manikin:
    """Segment meshes of a skeleton on a viser scene, posed from q by forward kinematics.

    Parameters
    ----------
    scene : viser SceneApi (``server.scene`` or ``client.scene``)
    skeleton : skeletons.Skeleton (model, segments)
    frames : segment -> SegmentFrame (``segment_frames(skeleton)``)
    root : scene path of the manikin
    """

    def __init__(self, scene: Any, skeleton: Any, frames: Mapping[str, SegmentFrame], root: str = "/trial/manikin",
                 *, visible: bool = True) -> None:
        self.scene, self.skeleton, self.frames, self.root = scene, skeleton, dict(frames), root
        self.model = skeleton.model
        self.data = self.model.createData()  # one Data per manikin (never shared)
        self._meshes: dict[str, trimesh.Trimesh] | None = None
        self.nodes: dict[str, Any] = {}
        self.mesh_nodes: dict[str, Any] = {}
        self.colours: dict[str, tuple[int, int, int]] = {}
        self.held: frozenset[str] = frozenset()  # segments drawn see-through (``HELD_OPACITY``)
        self.q: np.ndarray | None = None
        self.offsets_m: dict[str, np.ndarray] = {}
        self.visible = False
        self.show(visible)

    @property
    def meshes(self) -> dict[str, trimesh.Trimesh]:
        """Each segment's capsule or ellipsoid in its proximal joint frame (made on first use)."""
        if self._meshes is None:
            self._meshes = {s: segment_mesh(s, self.skeleton.segments.loc[s], f.axis) for s, f in self.frames.items()}
        return self._meshes

    def _add_nodes(self) -> None:
        """The scene nodes, sent to the browser the first time the capsules are shown."""
        for s, mesh in self.meshes.items():
            self.nodes[s] = self.scene.add_frame(f"{self.root}/{s}", show_axes=False)
            self.mesh_nodes[s] = self.scene.add_mesh_simple(
                f"{self.root}/{s}/mesh", vertices=mesh.vertices.astype(np.float32), faces=mesh.faces.astype(np.uint32),
                color=self.colour_of(s), opacity=self.opacity_of(s), flat_shading=False, cast_shadow=False,
                receive_shadow=False)

    def colour_of(self, segment: str) -> tuple[int, int, int]:
        return tuple(self.colours.get(segment, SKIN_RGB))

    def opacity_of(self, segment: str) -> float | None:
        """``HELD_OPACITY`` for a held segment, None (opaque) for the others."""
        return HELD_OPACITY if segment in self.held else None

    def set_held(self, segments: frozenset[str]) -> None:
        """The segments the fit held (drawn see-through; their colour is the caller's, ``set_colors``)."""
        self.held = frozenset(segments)
        for s, node in self.mesh_nodes.items():
            if node.opacity != self.opacity_of(s):
                node.opacity = self.opacity_of(s)

    def show(self, visible: bool) -> None:
        """Show or hide the segments; hidden ones are not moved (re-posed when shown)."""
        if visible == self.visible:
            return
        self.visible = visible
        if visible and not self.nodes:
            self._add_nodes()
        for node in self.nodes.values():
            node.visible = visible
        if visible and self.q is not None:
            self.pose(self.q)

    def world_poses(self, q: np.ndarray) -> dict[str, pin.SE3]:
        """World placement of each segment frame for configuration q (size model.nq)."""
        q = np.asarray(q, float)
        if q.shape != (self.model.nq,):
            raise ViewerError(f"manikin: q has shape {q.shape}; the skeleton needs ({self.model.nq},). "
                              "The results were fitted with another skeleton; re-run 'posture process'.")
        # frames too: the markers and contact points of this posture are then read, not recomputed
        pin.framesForwardKinematics(self.model, self.data, q)
        return {s: self.data.oMi[f.joint_id] * f.placement for s, f in self.frames.items()}

    def placed(self, frames: Mapping[str, int]) -> dict[str, np.ndarray]:
        """World positions (m) of named model frames in the posture last computed (``world_poses``)."""
        return {name: self.data.oMf[fid].translation.copy() for name, fid in frames.items()}

    def pose(self, q: np.ndarray) -> dict[str, pin.SE3]:
        """Move every segment node to its pose for q (plus any vibration offsets)."""
        poses = self.world_poses(q)
        self.q = np.asarray(q, float).copy()
        if not self.visible:
            return poses
        for s, M in poses.items():
            node = self.nodes[s]
            node.position = M.translation + self.offsets_m.get(s, 0.0)
            node.wxyz = wxyz_of(M.rotation)
        return poses

    def set_offsets(self, offsets_m: Mapping[str, np.ndarray]) -> None:
        """World translations added to segments (the vibration response), then re-pose."""
        self.offsets_m = {s: np.asarray(v, float) for s, v in offsets_m.items()}
        if self.q is not None:
            self.pose(self.q)

    def set_colors(self, rgb: Mapping[str, tuple[int, int, int]]) -> None:
        self.colours = {s: tuple(c) for s, c in rgb.items()}
        for s, node in self.mesh_nodes.items():
            colour = self.colour_of(s)
            if tuple(node.color) != colour:
                node.color = colour

    def remove(self) -> None:
        for node in self.nodes.values():
            node.remove()
        self.nodes.clear()
        self.mesh_nodes.clear()


def _replace(node: Any, points: np.ndarray, add: Any) -> Any:
    """Update a (N, 2, 3) line/arrow node in place when N is unchanged, else re-create it."""
    if node is not None and len(points) and node.points.shape == points.shape:
        node.points = points
        return node
    if node is not None:
        node.remove()
    return add() if len(points) else None


#: residual colour bands, m: OpenSim's marker-error acceptance (2 cm RMS, 4 cm max)
RESIDUAL_BANDS_M = (0.02, 0.04)
RESIDUAL_RGB = ((40, 160, 60), (240, 150, 20), (220, 30, 30))
_RESIDUAL_RGB = np.array(RESIDUAL_RGB, np.uint8)
#: colours of the measured and model markers, the contact arrows, the seat and package
MEASURED_RGB, MODEL_RGB, CONTACT_RGB, FIXTURE_RGB = (30, 30, 30), (230, 120, 20), (40, 90, 220), (120, 125, 135)


def residual_colours(distance_m: np.ndarray) -> np.ndarray:
    """(N, 2, 3) uint8 colour of each residual segment: green below 2 cm, orange to 4 cm, red above."""
    band = np.searchsorted(RESIDUAL_BANDS_M, np.asarray(distance_m, float))
    return np.repeat(_RESIDUAL_RGB[band][:, None, :], 2, axis=1)


class MarkerLayer:
    """Measured markers, model markers and the residual segments between them."""

    def __init__(self, scene: Any, root: str = "/trial/markers") -> None:
        self.scene, self.root = scene, root
        empty = np.zeros((0, 3), np.float32)
        self.measured = scene.add_point_cloud(f"{root}/measured", points=empty, colors=MEASURED_RGB,
                                              point_size=0.015, point_shape="circle")
        self.model = scene.add_point_cloud(f"{root}/model", points=empty, colors=MODEL_RGB,
                                           point_size=0.012, point_shape="circle")
        self.residuals = None
        self.visible = True
        self._last: tuple[np.ndarray, np.ndarray] | None = None

    def show(self, visible: bool) -> None:
        """Show or hide; hidden markers are not updated (the latest positions are drawn when shown)."""
        self.visible = visible
        for node in (self.measured, self.model, self.residuals):
            if node is not None and node.visible != visible:
                node.visible = visible
        if visible and self._last is not None:
            self.update(*self._last)

    def update(self, measured_m: np.ndarray, model_m: np.ndarray) -> None:
        """measured_m, model_m (M, 3), rows paired by marker; NaN rows are not drawn."""
        measured_m, model_m = np.asarray(measured_m, float), np.asarray(model_m, float)
        self._last = (measured_m, model_m)
        if not self.visible:
            return
        ok_meas = np.isfinite(measured_m).all(axis=1)
        ok_model = np.isfinite(model_m).all(axis=1)
        self.measured.points = measured_m[ok_meas].astype(np.float32)
        self.model.points = model_m[ok_model].astype(np.float32)
        both = ok_meas & ok_model
        pairs = np.stack([measured_m[both], model_m[both]], axis=1).astype(np.float32)
        colours = residual_colours(np.linalg.norm(pairs[:, 0] - pairs[:, 1], axis=1))
        self.residuals = _replace(self.residuals, pairs, lambda: self.scene.add_line_segments(
            f"{self.root}/residuals", points=pairs, colors=colours, thickness=3.0, thickness_units="screen",
            visible=self.visible))
        if self.residuals is not None:
            self.residuals.colors = colours

    def remove(self) -> None:
        for node in (self.measured, self.model, self.residuals):
            if node is not None:
                node.remove()


def contact_names(contacts: pd.DataFrame) -> list[str]:
    """Contact names of a contacts.csv table (``<contact>_fx_n`` columns), in column order."""
    return [c[: -len("_fx_n")] for c in contacts.columns if c.endswith("_fx_n")]


def contact_forces(contacts: pd.DataFrame, frame: int) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """({contact: force (3,) N}, {contact: point (3,) m}) at one frame of contacts.csv.

    Points come from the ``<contact>_p{x,y,z}_m`` columns where the table has them.
    """
    row = contacts.iloc[min(frame, len(contacts) - 1)]
    names = contact_names(contacts)
    forces = {c: np.array([row[f"{c}_f{a}_n"] for a in "xyz"], float) for c in names}
    points = {c: np.array([row[f"{c}_p{a}_m"] for a in "xyz"], float) for c in names
              if all(f"{c}_p{a}_m" in row.index for a in "xyz")}
    return forces, points


#: contacts whose arrow arrives at its point instead of leaving it: the seat pan's and backrest's push runs into
#: the body from their point (a walkthrough: the seat's 270-330 N, 27-33 cm long, were drawn inside the pelvis and
#: never seen); drawn arriving, they stand out of the seat. The feet's and the wheel's leave their point, as
#: ground reaction forces are drawn from the centre of pressure
ARRIVING_CONTACTS = ("seat_", "thigh_", "backrest")


class ContactArrows:
    """Contact force arrows, ``ARROW_M_PER_N`` metres per newton: from each contact point along its force, or, for
    the seat pan and backrest (``ARRIVING_CONTACTS``), arriving at it."""

    def __init__(self, scene: Any, root: str = "/trial/contacts") -> None:
        self.scene, self.root, self.node = scene, root, None

    def update(self, points_m: Mapping[str, np.ndarray], forces_n: Mapping[str, np.ndarray]) -> np.ndarray:
        """Draw an arrow per contact present in both; returns the (N, 2, 3) arrows drawn."""
        names = [c for c in forces_n if c in points_m and np.isfinite(forces_n[c]).all()]
        arrows = np.array([[points_m[c] - ARROW_M_PER_N * forces_n[c], points_m[c]] if c.startswith(ARRIVING_CONTACTS)
                           else [points_m[c], points_m[c] + ARROW_M_PER_N * forces_n[c]] for c in names],
                          np.float32).reshape(-1, 2, 3)
        self.node = _replace(self.node, arrows, lambda: self.scene.add_arrows(
            self.root, points=arrows, colors=CONTACT_RGB, shaft_radius=0.008, head_radius=0.02, head_length=0.04))
        return arrows

    def remove(self) -> None:
        if self.node is not None:
            self.node.remove()


#: drawing of a package's seat (illustrative sizes, m): cushion top below the H-point as on the
#: SAE J826 manikin, back surface behind it, both 0.5 m wide
CUSHION_BELOW_H_M, BACK_BEHIND_H_M, SEAT_WIDTH_M = 0.10, 0.135, 0.50


def _box(extents: tuple[float, float, float], centre: np.ndarray, pitch_rad: float = 0.0) -> trimesh.Trimesh:
    """Box of ``extents`` (x, y, z), pitched about y by ``pitch_rad``, centred at ``centre``."""
    box = trimesh.creation.box(extents=extents)
    box.apply_transform(trimesh.transformations.rotation_matrix(pitch_rad, [0.0, 1.0, 0.0]))
    box.apply_translation(centre)
    return box


def package_meshes(package: Any) -> dict[str, trimesh.Trimesh]:
    """Seat cushion and back, steering wheel and one pedal per foot of a posture.package.Package."""
    h = np.asarray(package.sgrp_m, float)
    meshes = {"seat_cushion": _box((0.50, SEAT_WIDTH_M, 0.08), h + [0.15, 0.0, -CUSHION_BELOW_H_M - 0.04])}
    back = math.radians(package.seat_back_angle_deg)
    up = np.array([-math.sin(back), 0.0, math.cos(back)])
    back_centre = h + [-BACK_BEHIND_H_M - 0.04, 0.0, 0.0] + 0.32 * up
    meshes["seat_back"] = _box((0.08, SEAT_WIDTH_M, 0.62), back_centre, -back)
    wheel = trimesh.creation.torus(major_radius=0.5 * package.wheel_diameter_m, minor_radius=0.016)
    # the rim plane leans wheel_angle_deg from vertical: its axis points rearwards and up
    tilt = math.radians(90.0 - package.wheel_angle_deg)
    wheel.apply_transform(trimesh.transformations.rotation_matrix(-tilt, [0.0, 1.0, 0.0]))
    wheel.apply_translation(package.wheel_centre_m)
    meshes["steering_wheel"] = wheel
    for side, foot in package.feet.items():
        along = foot.ball_of_foot_m - foot.heel_point_m
        length = float(np.linalg.norm(along)) + 0.08
        pitch = -math.atan2(along[2], along[0])
        centre = 0.5 * (foot.heel_point_m + foot.ball_of_foot_m) - 0.01 * foot.plane_normal
        meshes[f"pedal_{side}"] = _box((length, 0.09, 0.012), centre, pitch)
    return meshes


def add_package(scene: Any, package: Any, root: str = "/vehicle") -> dict[str, Any]:
    """The package's seat, wheel and pedals under ``root``."""
    return {name: add_cabin_mesh(scene, mesh, name, root) for name, mesh in package_meshes(package).items()}


#: marked points of a package view: name -> (label, RGB)
POINT_STYLE = {"h_point": ("H-point", (200, 30, 30)), "sgrp": ("SgRP", (30, 30, 200)),
               "eye_point": ("eye point", (20, 140, 60))}
#: where each label sits from its point (the H-point and SgRP are often a centimetre apart)
_LABEL_PLACE = {"h_point": ((0.0, 0.0, -0.03), "top-center"), "sgrp": ((0.0, 0.0, 0.03), "bottom-center"),
                "eye_point": ((0.0, 0.0, 0.03), "bottom-center")}


class PointMarks:
    """Small labelled spheres at named points (H-point, SgRP, eye point) under ``root``."""

    def __init__(self, scene: Any, root: str) -> None:
        self.scene, self.root = scene, root
        self.nodes: dict[str, tuple[Any, Any]] = {}

    def update(self, points_m: Mapping[str, np.ndarray]) -> None:
        """Place a mark at each point given; marks of points not given are hidden."""
        for name, (label, rgb) in POINT_STYLE.items():
            p = points_m.get(name)
            if name not in self.nodes:
                if p is None:
                    continue
                sphere = self.scene.add_icosphere(f"{self.root}/{name}", radius=0.015, color=rgb, cast_shadow=False,
                                                  receive_shadow=False)
                offset, anchor = _LABEL_PLACE[name]
                text = self.scene.add_label(f"{self.root}/{name}/label", label, position=offset, anchor=anchor,
                                            font_screen_scale=0.9)
                self.nodes[name] = (sphere, text)
            sphere, _ = self.nodes[name]
            if p is not None:
                sphere.position = np.asarray(p, float)
            sphere.visible = p is not None

    def positions(self) -> dict[str, np.ndarray]:
        return {n: np.array(s.position) for n, (s, _) in self.nodes.items() if s.visible}

    def remove(self) -> None:
        for sphere, text in self.nodes.values():
            text.remove()
            sphere.remove()
        self.nodes.clear()


def add_floor(scene: Any, *, z_m: float = 0.0) -> Any:
    return scene.add_grid("/vehicle/floor", width=4.0, height=4.0, plane="xy", cell_size=0.25,
                          shadow_opacity=0.0, position=(0.5, 0.0, z_m))


def add_cabin_mesh(scene: Any, mesh: trimesh.Trimesh, name: str = "seat", root: str = "/vehicle") -> Any:
    """A loaded seat/cabin mesh (already in metres) at ``<root>/<name>``."""
    return scene.add_mesh_simple(f"{root}/{name}", vertices=mesh.vertices.astype(np.float32),
                                 faces=mesh.faces.astype(np.uint32), color=FIXTURE_RGB, opacity=0.6,
                                 cast_shadow=False, receive_shadow=False)


def _snap_to_axis(v: np.ndarray) -> np.ndarray:
    """The signed coordinate axis closest to v (segment axes are coordinate axes at q = 0)."""
    axis = np.zeros(3)
    k = int(np.argmax(np.abs(v)))
    axis[k] = math.copysign(1.0, v[k])
    return axis


def segment_frames(skeleton: Any) -> dict[str, SegmentFrame]:
    """Each segment's joint, the placement of its proximal end and its long axis.

    The long axis is the coordinate axis along the segment's COM lever (the builder lays every
    segment along a coordinate axis of the standing reference posture); the proximal end lies
    ``com_m`` behind the COM along that axis (so the foot starts at the heel, the lumbar
    segment at the omphalion).
    """
    model, table = skeleton.model, skeleton.segments
    out = {}
    for seg in table.index:
        if not model.existFrame(seg):
            continue
        frame = model.frames[model.getFrameId(seg)]
        jid = frame.parentJoint
        lever = frame.placement.act(model.inertias[jid].lever)
        axis = _snap_to_axis(lever if np.linalg.norm(lever) > 1e-9 else np.array([0.0, 0.0, 1.0]))
        start = lever - float(table.loc[seg, "com_m"]) * axis
        out[seg] = SegmentFrame(jid, frame.placement * pin.SE3(np.eye(3), start), axis)
    return out


#: contact of contacts.csv -> joint-centre frame it acts at (the seat under the hip joint
#: centres, the feet at the heels, the backrest at L5/S1)
CONTACT_FRAMES = {"seat_l": "hip_l", "seat_r": "hip_r", "foot_l": "heel_l", "foot_r": "heel_r", "backrest": "l5s1"}


def contact_frames(skeleton: Any) -> dict[str, int]:
    """Frame id of every contact of ``CONTACT_FRAMES`` the skeleton has a frame for."""
    return {c: skeleton.joint_centre_frames[f] for c, f in CONTACT_FRAMES.items() if f in skeleton.joint_centre_frames}


def vibration_offsets(z_m: Mapping[str, float], mass_map: Mapping[str, Mapping[str, float]]) -> dict[str, np.ndarray]:
    """World offsets of segments from vertical displacements of the vibration model's masses.

    ``mass_map`` is posture.vibration.fivedof.MASS_MAP (mass -> {segment: fraction}); a
    segment shared by two masses (the thigh) moves by their fraction-weighted mean.
    """
    total: dict[str, float] = {}
    weight: dict[str, float] = {}
    for mass, parts in mass_map.items():
        for seg, frac in parts.items():
            total[seg] = total.get(seg, 0.0) + frac * z_m.get(mass, 0.0)
            weight[seg] = weight.get(seg, 0.0) + frac
    return {seg: np.array([0.0, 0.0, total[seg] / weight[seg]]) for seg in total if weight[seg] > 0}

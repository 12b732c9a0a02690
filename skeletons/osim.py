"""Export a Skeleton as an OpenSim 4 model (``.osim``): bodies, joints, coordinates, markers.

OpenSim's ground is y up (its GUI shows models standing that way; x forward, y up, z right):
the pelvis joint's parent frame on the ground turns the project's frame (x forward, y left,
z up) by -90 deg about x, so the model stands upright in the GUI, gravity is OpenSim's
(0, -9.80665, 0), and marker files for it are written in OpenSim's axes
(``posture export trc``, ``posture.io.write_trc(..., opensim_axes=True)``).

Coordinates carry OpenSim's names and signs (docs/CONTRACTS.md): the pelvis as in OpenSim's gait
and Rajagopal models - ``pelvis_tilt`` (+ = posterior tilt, about the rightward axis),
``pelvis_list`` (about the forward axis), ``pelvis_rotation`` (about the vertical), applied
body-fixed in that order, then ``pelvis_tx/ty/tz`` along OpenSim's ground x (forward), y (up),
z (right); the joints are the Pinocchio joints (``hip_adduction_l``, ``knee_angle_r``, ...),
whose names and signs ``skeletons.build.JOINT_TABLE`` already takes from OpenSim.

Mapping
-------
- each segment -> a ``Body`` (mass, COM, inertia about the COM in the segment frame);
- the free-flyer pelvis -> a ``CustomJoint`` from ground with the three rotations and three
  translations above;
- each joint group of the skeleton (``hip_l`` = flexion, adduction, rotation revolutes in series,
  with massless links between them) -> one ``CustomJoint`` whose ``rotation1..3`` carry the same
  axes in the same order (OpenSim applies them body-fixed, as Pinocchio's series of revolutes
  does); unused rotation slots get a constant-zero function about an orthogonal axis;
- coordinate names are the Pinocchio joint names, ranges the model's limits;
- each marker frame -> a ``Marker`` on its segment at the same location, named as the capture
  names it when ``marker_names`` is given (so OpenSim's IK finds the user's own TRC labels);
- each body gets a display ellipsoid of its segment's length and mass (density 1050 kg/m^3).

The writer needs no OpenSim installation; the tests and benchmarks load the file with the
``opensim`` package and run its InverseKinematicsTool on it.
"""
from __future__ import annotations

from typing import Mapping
from xml.sax.saxutils import escape

import numpy as np
import pinocchio as pin

from .skeleton import Skeleton

GRAVITY = (0.0, -9.80665, 0.0)
#: orientation (body-fixed x-y-z, rad) of the pelvis joint's frame on the ground: project z up -> OpenSim y up
GROUND_ORIENTATION = (-np.pi / 2, 0.0, 0.0)
#: OpenSim's ground axes in the project frame (columns x forward, y up, z right): project = AXES @ opensim
OPENSIM_AXES_IN_PROJECT = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
#: the pelvis coordinates in OpenSim's order: rotations applied body-fixed about OpenSim's z, x, y
#: (tilt, list, rotation), then translations along its x, y, z; axes in the project frame
PELVIS_ROTATIONS = (("pelvis_tilt", (0.0, -1.0, 0.0)), ("pelvis_list", (1.0, 0.0, 0.0)),
                    ("pelvis_rotation", (0.0, 0.0, 1.0)))
PELVIS_TRANSLATIONS = (("pelvis_tx", (1.0, 0.0, 0.0)), ("pelvis_ty", (0.0, 0.0, 1.0)), ("pelvis_tz", (0.0, -1.0, 0.0)))
PELVIS_COORDINATES = tuple(n for n, _ in PELVIS_ROTATIONS + PELVIS_TRANSLATIONS)


def _vec(v, digits: int = 9) -> str:
    return " ".join(f"{float(x):.{digits}g}" for x in v)


def _segment_of_joint(model: pin.Model) -> dict[int, str]:
    """Joint id -> the segment (BODY frame) attached to it."""
    return {f.parentJoint: f.name for f in model.frames if f.type == pin.FrameType.BODY and f.parentJoint > 0}


def _complete_axes(axes: list[np.ndarray]) -> list[tuple[np.ndarray, bool]]:
    """Three rotation axes: the joint's own (used) and orthogonal fillers (unused)."""
    out = [(a / np.linalg.norm(a), True) for a in axes]
    basis = [np.array(e, float) for e in ((1, 0, 0), (0, 1, 0), (0, 0, 1))]
    for e in basis:
        if len(out) == 3:
            break
        if all(abs(float(np.dot(e, a))) < 1e-9 for a, _ in out):
            out.append((e, False))
    for e in basis:  # axes not aligned with the basis: Gram-Schmidt a filler
        if len(out) == 3:
            break
        v = e - sum(np.dot(e, a) * a for a, _ in out)
        if np.linalg.norm(v) > 1e-6:
            out.append((v / np.linalg.norm(v), False))
    return out


def _transform_axis(name: str, axis: np.ndarray, coordinate: str | None) -> str:
    if coordinate is None:
        fn = '<Constant name="function"><value>0</value></Constant>'
        coords = "<coordinates></coordinates>"
    else:
        fn = '<LinearFunction name="function"><coefficients> 1 0</coefficients></LinearFunction>'
        coords = f"<coordinates>{coordinate}</coordinates>"
    return f'<TransformAxis name="{name}">{coords}<axis>{_vec(axis)}</axis>{fn}</TransformAxis>'


def _coordinate(name: str, lo: float, hi: float, default: float, rotational: bool) -> str:
    return (
        f'<Coordinate name="{name}"><default_value>{default:.9g}</default_value>'
        f"<default_speed_value>0</default_speed_value><range>{lo:.9g} {hi:.9g}</range>"
        f"<clamped>{'true' if rotational else 'false'}</clamped><locked>false</locked></Coordinate>"
    )


def _custom_joint(name: str, parent_path: str, child: str, offset: np.ndarray, coords: list[str],
                  rotations: list[tuple[np.ndarray, str | None]], translations: list[tuple[np.ndarray, str | None]],
                  orientation=(0.0, 0.0, 0.0)) -> str:
    axes = "".join(_transform_axis(f"rotation{i + 1}", a, c) for i, (a, c) in enumerate(rotations))
    axes += "".join(_transform_axis(f"translation{i + 1}", a, c) for i, (a, c) in enumerate(translations))
    return (
        f'<CustomJoint name="{name}">'
        f"<socket_parent_frame>{name}_parent</socket_parent_frame>"
        f"<socket_child_frame>{name}_child</socket_child_frame>"
        f"<coordinates>{''.join(coords)}</coordinates>"
        "<frames>"
        f'<PhysicalOffsetFrame name="{name}_parent"><socket_parent>{parent_path}</socket_parent>'
        f"<translation>{_vec(offset)}</translation><orientation>{_vec(orientation, 17)}</orientation></PhysicalOffsetFrame>"
        f'<PhysicalOffsetFrame name="{name}_child"><socket_parent>/bodyset/{child}</socket_parent>'
        "<translation>0 0 0</translation><orientation>0 0 0</orientation></PhysicalOffsetFrame>"
        "</frames>"
        f"<SpatialTransform>{axes}</SpatialTransform>"
        "</CustomJoint>"
    )


#: body density for the display ellipsoids, kg/m^3
DISPLAY_DENSITY = 1050.0


def _display(name: str, inertia: pin.Inertia, length_m: float) -> str:
    """An ellipsoid of the segment's length and mass, centred on the segment, for the GUI."""
    axis = int(np.argmax(np.abs(inertia.lever)))
    direction = np.sign(inertia.lever[axis]) or 1.0
    half = 0.5 * length_m
    radius = float(np.sqrt(3 * inertia.mass / (4 * np.pi * DISPLAY_DENSITY * half)))
    radii = np.full(3, radius)
    radii[axis] = half
    centre = np.zeros(3)
    centre[axis] = direction * half
    return (
        f'<components><PhysicalOffsetFrame name="{name}_display"><socket_parent>..</socket_parent>'
        f"<translation>{_vec(centre)}</translation><orientation>0 0 0</orientation>"
        f'<attached_geometry><Ellipsoid name="{name}_shape"><socket_frame>..</socket_frame>'
        "<appearance><color>0.75 0.72 0.68</color></appearance>"
        f"<radii>{_vec(radii)}</radii></Ellipsoid></attached_geometry></PhysicalOffsetFrame></components>"
    )


def _body(name: str, inertia: pin.Inertia, length_m: float) -> str:
    I = inertia.inertia
    return (
        f'<Body name="{name}"><mass>{inertia.mass:.9g}</mass><mass_center>{_vec(inertia.lever)}</mass_center>'
        f"<inertia>{_vec([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])}</inertia>"
        f"{_display(name, inertia, length_m)}</Body>"
    )


def model_marker_names(skeleton: Skeleton, marker_names: Mapping[str, str] | None = None) -> dict[str, str]:
    """The name each skeleton marker gets in the exported model: ``marker_names[m]`` (the
    capture's own label) where given, else the canonical name. Names stay unique (two markers of
    one name would confuse OpenSim's IK): a capture label given twice goes to the first marker, and
    a canonical marker whose name another marker already took is left out."""
    renames = dict(marker_names or {})
    out: dict[str, str] = {}
    used: set[str] = set()
    for m in skeleton.marker_frames:  # the capture's labels first: a canonical name never takes one
        if m in renames and renames[m] not in used:
            out[m] = renames[m]
            used.add(renames[m])
    for m in skeleton.marker_frames:
        if m not in out and m not in used:
            out[m] = m
            used.add(m)
    return {m: out[m] for m in skeleton.marker_frames if m in out}


def _length(model: pin.Model, lengths, segment: str, jid: int) -> float:
    """A segment's length for its display: the table's, or (a girdle's scapula, not in the table) the
    distance to the joint it carries."""
    if segment in lengths:
        return float(lengths[segment])
    child = next(j for j in range(jid + 1, model.njoints) if model.parents[j] == jid)
    return float(np.linalg.norm(model.jointPlacements[child].translation))


def to_osim(skeleton: Skeleton, *, marker_names: Mapping[str, str] | None = None) -> str:
    """The skeleton as OpenSim 4 model XML (a string; the caller writes it atomically).

    Parameters
    ----------
    skeleton : the (personalised) skeleton.
    marker_names : canonical marker -> the name to give it in the model, e.g. the labels of the
        capture the skeleton was personalised from (``Capture.original_names()``); markers not in
        it keep their canonical names (``model_marker_names``).
    """
    model = skeleton.model
    segment_of = _segment_of_joint(model)
    lower, upper, q0 = model.lowerPositionLimit, model.upperPositionLimit, skeleton.neutral
    lengths = skeleton.segments["length_m"]  # already personalised (scaled) lengths
    bodies = [_body(seg, model.inertias[jid], _length(model, lengths, seg, jid)) for jid, seg in sorted(segment_of.items())]

    # the pelvis: free flyer -> 3 rotations + 3 translations from ground, OpenSim's order and axes
    e = np.eye(3)
    neutral = osim_coordinates(skeleton, q0)
    pelvis_coords = [_coordinate(n, -np.pi, np.pi, float(neutral[n][0]), False) for n, _ in PELVIS_ROTATIONS]
    pelvis_coords += [_coordinate(n, -10.0, 10.0, float(neutral[n][0]), False) for n, _ in PELVIS_TRANSLATIONS]
    joints = [_custom_joint(
        "pelvis", "/ground", segment_of[1], np.zeros(3), pelvis_coords,
        [(np.array(axis), n) for n, axis in PELVIS_ROTATIONS],
        [(np.array(axis), n) for n, axis in PELVIS_TRANSLATIONS], orientation=GROUND_ORIENTATION,
    )]

    # joint groups: a chain of revolutes ending at the joint that carries a segment
    for group in skeleton.joints:
        jids = skeleton.joint_ids(group)
        first, last = jids[0], jids[-1]
        parent_segment = segment_of[model.parents[first]]
        coords, rotations = [], []
        for j in jids:
            iq = model.joints[j].idx_q
            name = model.names[j]
            coords.append(_coordinate(name, lower[iq], upper[iq], float(q0[iq]), True))
            rotations.append(np.asarray(model.joints[j].extract().axis, float))
        names = [model.names[j] for j in jids]
        full = _complete_axes(rotations)
        rot = [(a, names[i] if used else None) for i, (a, used) in enumerate(full)]
        joints.append(_custom_joint(
            group, f"/bodyset/{parent_segment}", segment_of[last],
            model.jointPlacements[first].translation, coords, rot,
            [(e[0], None), (e[1], None), (e[2], None)],
        ))

    markers = []
    for marker, name in model_marker_names(skeleton, marker_names).items():
        frame = model.frames[skeleton.marker_frames[marker]]
        markers.append(
            f'<Marker name="{escape(name)}"><socket_parent_frame>/bodyset/{segment_of[frame.parentJoint]}'
            f"</socket_parent_frame><location>{_vec(frame.placement.translation)}</location>"
            "<fixed>false</fixed></Marker>"
        )
    return (
        '<?xml version="1.0" encoding="UTF-8" ?>\n'
        '<OpenSimDocument Version="40000">\n'
        f'<Model name="{escape(skeleton.name)}">\n'
        f"<credits>posture: {escape(skeleton.subject.sex)} {skeleton.subject.stature_m:.3f} m "
        f"{skeleton.subject.mass_kg:.1f} kg; segment parameters {escape(skeleton.subject.population)}</credits>\n"
        f"<gravity>{_vec(GRAVITY)}</gravity>\n"
        '<Ground name="ground"></Ground>\n'
        f'<BodySet name="bodyset"><objects>{"".join(bodies)}</objects></BodySet>\n'
        f'<JointSet name="jointset"><objects>{"".join(joints)}</objects></JointSet>\n'
        f'<MarkerSet name="markerset"><objects>{"".join(markers)}</objects></MarkerSet>\n'
        "</Model>\n</OpenSimDocument>\n"
    )


def _rotation_matrices(quaternions_xyzw: np.ndarray) -> np.ndarray:
    """(T, 3, 3) rotation matrices of (T, 4) quaternions x, y, z, w (normalised here)."""
    x, y, z, w = (quaternions_xyzw / np.linalg.norm(quaternions_xyzw, axis=1, keepdims=True)).T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], 1)


def osim_coordinates(skeleton: Skeleton, q: np.ndarray) -> dict[str, np.ndarray]:
    """OpenSim coordinate values (rad, m) of Pinocchio configurations ``q`` (T, nq) or (nq,).

    Joint-group coordinates are the revolute angles themselves. The pelvis: its rotation in
    OpenSim's ground axes is decomposed as ``Rz(pelvis_tilt) Rx(pelvis_list) Ry(pelvis_rotation)``
    (body-fixed, OpenSim's gait/Rajagopal order), its origin gives ``pelvis_tx`` (forward),
    ``pelvis_ty`` (up) and ``pelvis_tz`` (right) - the coordinates of ``to_osim``'s model and of
    ``posture process``'s coordinates.mot.
    """
    q = np.atleast_2d(skeleton.check_q(q))
    model = skeleton.model
    out: dict[str, np.ndarray] = {}
    A = OPENSIM_AXES_IN_PROJECT
    S = A.T @ _rotation_matrices(q[:, 3:7]) @ A  # the pelvis's rotation seen in OpenSim's axes
    out["pelvis_tilt"] = np.arctan2(-S[:, 0, 1], S[:, 1, 1])
    out["pelvis_list"] = np.arcsin(np.clip(S[:, 2, 1], -1.0, 1.0))
    out["pelvis_rotation"] = np.arctan2(-S[:, 2, 0], S[:, 2, 2])
    position = q[:, :3] @ A  # OpenSim's x, y, z
    for i, name in enumerate(("pelvis_tx", "pelvis_ty", "pelvis_tz")):
        out[name] = position[:, i]
    for j in range(2, model.njoints):
        out[model.names[j]] = q[:, model.joints[j].idx_q]
    return out

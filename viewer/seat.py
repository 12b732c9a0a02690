"""The seat a captured trial sat on: ``seat.json`` in its results folder, drawn as boxes.

The file is written by ``posture process`` when it estimates the seat (its format is shared
with the pipeline: ``schema``, ``source``, ``how``, ``pan``, ``backrest``, ``floor``, ``wheel``;
lab frame, metres). A trial without it shows no seat: nothing is guessed here. A damaged file
is reported in the Trial tab and not drawn.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import trimesh

from posture.results import SEAT
from skeletons.errors import ViewerError

from .scene import package_meshes

#: thickness of the drawn pan and backrest, m (the file gives their surfaces only)
THICKNESS_M = 0.06
#: drawn size of the floor plate, m
FLOOR_SIZE_M = 1.6


@dataclass(frozen=True, eq=False)
class Plane:
    """A rectangle of a seat part: a point on its surface, its unit normal, its size (m)."""

    point_m: np.ndarray
    normal: np.ndarray
    length_m: float
    width_m: float
    front_edge_m: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class Seat:
    """``seat.json``: where the seat pan, backrest, floor and steering wheel were."""

    source: str
    how: str
    pan: Plane
    backrest: Plane | None
    floor: Plane | None
    wheel: tuple[np.ndarray, float, np.ndarray] | None  # centre, radius, normal
    path: Path


def _vector(d: Mapping, key: str, where: str) -> np.ndarray:
    v = np.asarray(d.get(key) if isinstance(d, Mapping) else None, dtype=object)
    try:
        out = np.asarray(v, float).reshape(3)
    except (TypeError, ValueError):
        raise ViewerError(f"{where}.{key}: {d.get(key) if isinstance(d, Mapping) else d!r} is not three numbers. "
                          "Re-run 'posture process' to rewrite seat.json.") from None
    if not np.isfinite(out).all():
        raise ViewerError(f"{where}.{key}: {out.tolist()} is not finite. Re-run 'posture process' to rewrite seat.json.")
    return out


def _size(d: Mapping, key: str, where: str) -> float:
    x = d.get(key)
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not 0.0 < float(x) < 5.0:
        raise ViewerError(f"{where}.{key}: {x!r} is not a size in metres (0-5 m). Re-run 'posture process'.")
    return float(x)


def _unit(v: np.ndarray, where: str) -> np.ndarray:
    n = float(np.linalg.norm(v))
    if n < 1e-9:
        raise ViewerError(f"{where}: the normal is zero. Re-run 'posture process' to rewrite seat.json.")
    return v / n


def _plane(d: Any, where: str, length_key: str) -> Plane:
    if not isinstance(d, Mapping):
        raise ViewerError(f"{where}: {d!r} is not an object. Re-run 'posture process' to rewrite seat.json.")
    front = _vector(d, "front_edge_m", where) if d.get("front_edge_m") is not None else None
    return Plane(_vector(d, "point_m", where), _unit(_vector(d, "normal", where), f"{where}.normal"),
                 _size(d, length_key, where), _size(d, "width_m", where), front)


def read_seat(folder: str | Path) -> Seat | None:
    """The trial's seat, None when the folder has no ``seat.json``; ViewerError when it is damaged."""
    path = Path(folder) / SEAT
    if not path.is_file():
        return None
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ViewerError(f"{path}: unreadable ({type(exc).__name__}: {exc}). Re-run 'posture process'.") from None
    return seat_of_document(d, path)


def seat_of_document(d: Any, path: str | Path) -> Seat:
    """A ``Seat`` from a seat.json document (``posture.seat.SeatGeometry.to_dict()``); ``path`` names it in errors."""
    if not isinstance(d, Mapping) or d.get("schema") != 1:
        raise ViewerError(f"{path}: schema {d.get('schema') if isinstance(d, Mapping) else None!r}, expected 1. "
                          "Re-run 'posture process' with this version.")
    where = str(path)
    pan = _plane(d.get("pan"), f"{where}: pan", "length_m")
    backrest = _plane(d["backrest"], f"{where}: backrest", "height_m") if d.get("backrest") is not None else None
    floor = None
    if d.get("floor") is not None:
        f = d["floor"]
        if not isinstance(f, Mapping):
            raise ViewerError(f"{where}: floor: {f!r} is not an object. Re-run 'posture process'.")
        floor = Plane(_vector(f, "point_m", f"{where}: floor"), _unit(_vector(f, "normal", f"{where}: floor"),
                      f"{where}: floor.normal"), FLOOR_SIZE_M, FLOOR_SIZE_M)
    wheel = None
    if d.get("wheel") is not None:
        w = d["wheel"]
        if not isinstance(w, Mapping):
            raise ViewerError(f"{where}: wheel: {w!r} is not an object. Re-run 'posture process'.")
        wheel = (_vector(w, "centre_m", f"{where}: wheel"), _size(w, "radius_m", f"{where}: wheel"),
                 _unit(_vector(w, "normal", f"{where}: wheel"), f"{where}: wheel.normal"))
    return Seat(str(d.get("source", "")), str(d.get("how", "")), pan, backrest, floor, wheel, Path(path))


def _frame(normal: np.ndarray, along: np.ndarray) -> np.ndarray:
    """Rotation whose z is ``normal`` and whose x is ``along`` projected onto the plane."""
    x = along - (along @ normal) * normal
    if np.linalg.norm(x) < 1e-6:
        x = np.cross([0.0, 1.0, 0.0], normal)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(normal, x), normal])


def _slab(plane: Plane, along: np.ndarray) -> trimesh.Trimesh:
    """A box of the plane's length (along ``along``) and width whose top face is the plane.

    The box is centred on the plane's point, or, when the plane has a front edge, reaches
    back ``length_m`` from it (the pan of a seat: its front edge is where the thighs leave it).
    """
    R = _frame(plane.normal, along)
    centre = plane.point_m - 0.5 * THICKNESS_M * plane.normal
    if plane.front_edge_m is not None:
        forward = R[:, 0]
        shift = float((plane.front_edge_m - plane.point_m) @ forward) - 0.5 * plane.length_m
        centre = centre + shift * forward
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, centre
    return trimesh.creation.box(extents=(plane.length_m, plane.width_m, THICKNESS_M), transform=T)


def seat_meshes(seat: Seat) -> dict[str, trimesh.Trimesh]:
    """Pan, backrest, floor and wheel of a ``Seat`` as meshes in the lab frame."""
    out = {"seat_pan": _slab(seat.pan, np.array([1.0, 0.0, 0.0]))}
    if seat.backrest is not None:
        # the backrest's "length" is its height: along the lab's up axis, projected onto its plane
        out["seat_backrest"] = _slab(seat.backrest, np.array([0.0, 0.0, 1.0]))
    if seat.floor is not None:
        out["floor"] = _slab(seat.floor, np.array([1.0, 0.0, 0.0]))
    if seat.wheel is not None:
        centre, radius, normal = seat.wheel
        rim = trimesh.creation.torus(major_radius=radius, minor_radius=0.016)
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = _frame(normal, np.array([0.0, 0.0, 1.0])), centre
        rim.apply_transform(T)
        out["steering_wheel"] = rim
    return out


def package_fixtures(package: Any, seat: Seat | None) -> dict[str, trimesh.Trimesh]:
    """A vehicle package's wheel and pedals (``scene.package_meshes``) with ``seat``'s pan and backrest where the
    body sits on the track; the package's own seat at its SgRP when ``seat`` is None. A walkthrough's 1.62 m
    driver sat 19 cm in front of a level seat drawn at the rearmost position (the SgRP)."""
    meshes = package_meshes(package)
    if seat is None:
        return meshes
    return {**{k: v for k, v in meshes.items() if not k.startswith("seat_")},
            **{k: v for k, v in seat_meshes(seat).items() if k.startswith("seat_")}}


def seat_markdown(seat: Seat | None) -> str:
    """One line for the Trial tab: where the drawn seat comes from."""
    if seat is None:
        return "No seat.json: no seat is drawn for this trial."
    tilt = math.degrees(math.acos(min(1.0, abs(float(seat.pan.normal[2])))))
    how = seat.how.rstrip()
    return f"Seat ({seat.source}): {how}{'' if how.endswith('.') else '.'} Pan tilted {tilt:.0f}° from horizontal."

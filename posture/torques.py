"""Joint torques of a seated body by inverse dynamics (Pinocchio RNEA) with seat contacts.

Route, per frame of the low-pass-filtered motion (``posture.filters``, default 6 Hz):

1. ``h = rnea(q, v, a, fext)``, ``fext`` the measured forces when a GRF file is given
   (force plates under the feet: force, centre of pressure, free moment; ``posture.io.grf``);
2. the remaining support by the contact programme of ``posture.contacts`` on the trial's seat
   (``posture.seat``: the package's, else estimated from the capture): seat pan under the buttocks
   and thighs, a backrest only where there is one, the feet on the floor when not measured,
   optionally the steering wheel; pelvis equilibrium exact, unilateral forces inside friction
   pyramids, each surface's load spread by its soft-tissue shape, the totals from equilibrium;
3. ``tau = h[6:] - sum_c J_c[:, 6:]^T f_c``, one value per revolute degree of freedom.

The seat and backrest act only on the frames flagged ``seated`` (all frames when no mask is
given); the floor always can. ``torque_l5s1_nm`` is the L5/S1 flexion moment: the moment about
the pelvis's medio-lateral axis at L5/S1, positive in the flexion sense, i.e. minus the torque of
the ``lumbar_extension`` coordinate (whose + is extension, as in OpenSim); a forward-leaning
trunk held by the back extensors gives a negative value.

The torques of a joint the fit held near the neutral posture (``Motion.held_joints``: too few
markers), and of every joint beyond it, are NaN: they would only give the load of the assumed
posture. The contacts are still computed on that posture.
"""
from __future__ import annotations

import os

import numpy as np
import pandas as pd
import pinocchio as pin

from skeletons.errors import PostureError

from .contacts import MU, SupportSolver, external_forces, group_forces
from .filters import DEFAULT_CUTOFF_HZ, smooth_motion
from .io.grf import read_grf
from .seat import SeatGeometry, estimate_seat
from .types import Motion

__all__ = ["joint_torques", "torque_columns", "plates_at", "heading", "contact_shares", "SUPPORT_GROUPS"]

#: a force plate reading below this vertical force (N) is treated as unloaded
PLATE_THRESHOLD_N = 20.0


def torque_columns(model: pin.Model) -> list[str]:
    """``torque_<coordinate>_nm`` per actuated degree of freedom (``torque_hip_flexion_l_nm``), in v order."""
    cols = []
    for jid in range(2, model.njoints):
        nv = model.joints[jid].nv
        cols += [f"torque_{model.names[jid]}_nm"] if nv == 1 else [f"torque_{model.names[jid]}_{k}_nm" for k in range(nv)]
    return cols


def _assumed_columns(skeleton, held_joints: tuple[str, ...]) -> list[int]:
    """Torque columns (v index - 6) that rest on an assumed posture: every degree of freedom of a held joint
    and of the joints beyond it (a held hip's leg: the knee's torque carries the leg's weight at the held
    hip's angle). Reported NaN, as ``angles.csv`` reports their angles."""
    model = skeleton.model
    columns: set[int] = set()
    for joint in held_joints:
        for jid in skeleton.joint_ids(joint):
            for sub in model.subtrees[jid]:
                columns.update(range(model.joints[sub].idx_v - 6, model.joints[sub].idx_v - 6 + model.joints[sub].nv))
    return sorted(columns)


def _rate(motion: Motion) -> float:
    dt = np.diff(motion.time_s)
    if dt.size == 0:
        return 100.0  # one frame: no derivative is taken, the rate only sets the filter
    rate = 1.0 / float(np.median(dt))
    if not np.isfinite(rate) or rate <= 0:
        raise PostureError(f"motion: time_s is not increasing (median step {np.median(dt)} s). Check the capture's rate.")
    return rate


def heading(model: pin.Model, q: np.ndarray) -> np.ndarray:
    """(3,) median horizontal forward direction of the pelvis over the frames (unit)."""
    quat = q[:, 3:7]  # xyzw
    x, y, z, w = quat.T
    fwd = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), np.zeros_like(x)], axis=1)
    d = np.median(fwd, axis=0)
    n = np.linalg.norm(d)
    return np.array([1.0, 0.0, 0.0]) if n < 1e-9 else d / n


def plates_at(time_grf: np.ndarray, plates: list[dict], time_s: np.ndarray) -> list[dict]:
    """Plates resampled (linear) at the motion's times; zero outside the GRF recording.

    ``time_s`` is the capture's clock (``Capture.time_s``: a slice or a cut trial starts where it starts
    in the recording), so ``time_grf`` must be the GRF's own time column, not one shifted to 0."""
    out = []
    for p in plates:
        out.append({k: (np.stack([np.interp(time_s, time_grf, p[k][:, i], left=0.0, right=0.0) for i in range(3)], axis=1)
                        if k != "name" else p[k]) for k in p})
    return out


def _l5s1_flexion(skeleton, tau: np.ndarray) -> np.ndarray:
    """(T,) L5/S1 flexion moment: the first lumbar degree of freedom's torque turned onto the
    pelvis's +y axis (``lumbar_extension`` turns about -y, so this is minus its torque)."""
    model = skeleton.model
    jid = skeleton.joint_ids("lumbar")[0]
    axis = np.asarray(model.joints[jid].extract().axis, float)
    return tau[:, model.joints[jid].idx_v - 6] * axis[1]


def _foot_joints(skeleton) -> dict[str, int]:
    model = skeleton.model
    return {side: model.frames[model.getFrameId(f"foot_{side}")].parentJoint for side in ("l", "r")}


def joint_torques(skeleton, motion: Motion, *, grf: str | os.PathLike | pd.DataFrame | tuple | None = None,
                  cutoff_hz: float | None = DEFAULT_CUTOFF_HZ, seated: np.ndarray | None = None,
                  wheel: bool = False, mu: float = MU, grf_rotation: np.ndarray | None = None,
                  seat: SeatGeometry | None = None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Joint torques and contact forces of a fitted motion.

    Parameters
    ----------
    skeleton : skeletons.Skeleton the motion was fitted with.
    motion : Motion, q (T, nq).
    grf : measured ground reaction forces (path of an OpenSim GRF .mot or C3D, its table, or the
        ``(time, plates)`` pair ``posture.io.read_grf`` returned), sampled at ``motion.time_s`` (the
        capture's clock); each plate is given to the nearer foot, frame by frame. The feet are then not
        estimated (the seat is).
    cutoff_hz : low-pass cut-off of the coordinates (None: no filter).
    seated : (T,) bool, frames where seat pan and backrest can push (default: all).
    wheel : add bilateral hand contacts on a steering wheel.
    mu : friction coefficient of the pyramids.
    grf_rotation : (3, 3) file axes -> lab axes of the GRF (default ``OPENSIM_TO_LAB``). The GRF
        must be in the axes of the capture file it belongs to; pass the rotation the capture
        reader applied (``capture.metadata["rotation"]``), as ``posture.process`` does.
    seat : the supports (``posture.seat``); default: estimated from this motion (``estimate_seat``,
        no backrest unless the trunk reclines).

    Returns
    -------
    torques : DataFrame ``time_s``, ``torque_<coordinate>_nm`` per degree of freedom, ``torque_l5s1_nm``.
    contacts : DataFrame ``time_s``, ``<contact>_fx_n/_fy_n/_fz_n`` (lab frame) and ``<contact>_px_m/_py_m/_pz_m``
        (point of application) per contact (``seat_l``/``seat_r`` buttocks and ``thigh_l``/``thigh_r`` on the
        pan, ``backrest`` when there is one, ``foot_l``/``foot_r``, ``wheel_l``/``wheel_r``), ``residual_n``
        (unbalanced base force+moment norm, 0 = exact).
    """
    model = skeleton.model
    rate = _rate(motion)
    q, v, a = smooth_motion(model, motion.q, rate, cutoff_hz)
    n = q.shape[0]
    seated = np.ones(n, bool) if seated is None else np.asarray(seated, bool)
    if seated.shape != (n,):
        raise PostureError(f"seated mask has shape {seated.shape}; expected ({n},) like the motion.")
    if seat is None:
        seat = estimate_seat(skeleton, q, seated, held_joints=motion.held_joints, wheel=wheel)
    plates = None
    if grf is not None:
        plates = plates_at(*(grf if isinstance(grf, tuple) else read_grf(grf, rotation=grf_rotation)), motion.time_s)
    feet = _foot_joints(skeleton)
    solver = SupportSolver(skeleton, seat, wheel=wheel, mu=mu, floor_measured=plates is not None)
    names = solver.names
    data = model.createData()
    tau = np.empty((n, model.nv - 6))
    rows = []
    loads: dict[str, float] = {}
    for t in range(n):
        measured = {}
        if plates is not None:
            pin.forwardKinematics(model, data, q[t])
            measured = _assign_plates(plates, t, data, feet)
        if measured:
            joints = [feet[s] for s in measured]
            wrench = (np.array([m[k] for m in measured.values()]) for k in ("force", "point", "moment"))
            fext = external_forces(model, data, joints, *wrench)
            h = pin.rnea(model, data, q[t], v[t], a[t], fext)
        else:
            h = pin.rnea(model, data, q[t], v[t], a[t])
        sol = solver.solve(model, data, q[t], h, surfaces={"pan": bool(seated[t]), "backrest": bool(seated[t])},
                           loads=loads)
        loads = dict(sol.loads)
        tau[t] = sol.tau
        grouped = group_forces(names, sol.forces, sol.points)
        if plates is not None:  # measured feet: the plates' force and centre of pressure (0 when unloaded)
            for s in ("l", "r"):
                m = measured.get(s)
                grouped[f"foot_{s}"] = (m["force"], m["point"]) if m else (np.zeros(3), data.oMi[feet[s]].translation.copy())
        rows.append(_contact_row(motion.time_s[t], grouped, sol.residual_n))
    tau[:, _assumed_columns(skeleton, motion.held_joints)] = np.nan
    torques = pd.DataFrame(tau, columns=torque_columns(model))
    torques.insert(0, "time_s", motion.time_s)
    torques["torque_l5s1_nm"] = _l5s1_flexion(skeleton, tau)
    contacts = pd.DataFrame(rows)
    return torques, contacts


#: contacts summed into one support in ``contact_shares``
SUPPORT_GROUPS = {"pan": ("seat_l", "seat_r", "thigh_l", "thigh_r"), "feet": ("foot_l", "foot_r"),
                  "wheel": ("wheel_l", "wheel_r")}


def contact_shares(contacts: pd.DataFrame, mask: np.ndarray, weight_n: float) -> dict[str, float | None]:
    """Median share of body weight carried by each contact over the frames of ``mask``.

    The share of a frame is the magnitude of the contact's force over body weight; ``pan``
    (buttocks and thighs), ``feet`` and ``wheel`` sum their contacts frame by frame first. None
    where no frame is selected.
    """
    mask = np.asarray(mask, bool)
    names = [c[: -len("_fx_n")] for c in contacts.columns if c.endswith("_fx_n")]
    force = {n: np.linalg.norm(contacts[[f"{n}_f{a}_n" for a in "xyz"]].to_numpy(float), axis=1) for n in names}
    vectors = {n: contacts[[f"{n}_f{a}_n" for a in "xyz"]].to_numpy(float) for n in names}
    for group, members in SUPPORT_GROUPS.items():
        present = [m for m in members if m in vectors]
        if present:
            force[group] = np.linalg.norm(sum(vectors[m] for m in present), axis=1)
    out: dict[str, float | None] = {}
    for n, f in force.items():
        x = f[mask]
        x = x[np.isfinite(x)]
        out[n] = round(float(np.median(x)) / weight_n, 4) if x.size else None
    return out


def _contact_row(time_s: float, grouped: dict[str, tuple[np.ndarray, np.ndarray]], residual_n: float) -> dict[str, float]:
    """One contacts.csv row: force (N) and point (m) of each contact, lab frame."""
    row = {"time_s": time_s}
    for name, (f, p) in grouped.items():
        row.update({f"{name}_f{ax}_n": f[i] for i, ax in enumerate("xyz")})
        row.update({f"{name}_p{ax}_m": p[i] for i, ax in enumerate("xyz")})
    row["residual_n"] = residual_n
    return row


def _assign_plates(plates: list[dict], t: int, data: pin.Data, feet: dict[str, int]) -> dict[str, dict[str, np.ndarray]]:
    """Loaded plates of frame t, summed per foot (nearest ankle to the centre of pressure)."""
    out: dict[str, dict[str, np.ndarray]] = {}
    for p in plates:
        f, c, m = p["force"][t], p["point"][t], p["moment"][t]
        if f[2] < PLATE_THRESHOLD_N:
            continue
        side = min(feet, key=lambda s: np.linalg.norm((data.oMi[feet[s]].translation - c)[:2]))
        if side in out:  # two plates under one foot: one wrench about the first point
            prev = out[side]
            moment = prev["moment"] + m + np.cross(c - prev["point"], f)
            out[side] = {"force": prev["force"] + f, "point": prev["point"], "moment": moment}
        else:
            out[side] = {"force": f.copy(), "point": c.copy(), "moment": m.copy()}
    return out

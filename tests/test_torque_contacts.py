"""Joint torques with seat contacts: equilibrium exact, cones respected, independent routes agree."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd
import pinocchio as pin
import pytest

from _paths import MOCAP
from posture.contacts import SupportSolver, external_forces
from posture.io import read_grf, write_mot
from posture.io.grf import OPENSIM_TO_LAB
from posture.seat import Backrest, SeatGeometry, estimate_seat
from posture.torques import heading, joint_torques
from posture.types import Motion
from skeletons import Subject, build_skeleton
from skeletons.errors import CaptureError

STS1_GRF = MOCAP / "nimblephysics/data/grf/Subject4/ID/STS1_grf.mot"


@pytest.fixture(scope="module")
def skeleton():
    return build_skeleton(Subject(1.75, 75.0, "male"))


def posture_q(skeleton, **deg) -> np.ndarray:
    """Neutral seated q with some degrees of freedom set (degrees), pelvis pitch via ``pelvis_pitch``."""
    model = skeleton.model
    q = skeleton.neutral_q()
    pitch = np.radians(deg.pop("pelvis_pitch", 0.0))
    q[3:7] = pin.Quaternion(pin.utils.rpyToMatrix(0.0, pitch, 0.0)).coeffs()
    for name, value in deg.items():
        q[model.joints[model.getJointId(name)].idx_q] = np.radians(value)
    return q


POSTURES = {
    "neutral": {},
    "reclined": {"pelvis_pitch": -15.0, "lumbar_extension": 5.0, "hip_flexion_l": 75.0, "hip_flexion_r": 75.0},
    "reaching": {"lumbar_extension": -15.0, "thorax_extension": -10.0, "arm_flex_r": 90.0,
                 "elbow_flex_r": 10.0, "arm_flex_l": 45.0},
}


def static_motion(q: np.ndarray, frames: int = 12) -> Motion:
    return Motion(time_s=np.arange(frames) / 100.0, q=np.tile(q, (frames, 1)), marker_labels=(),
                  residuals_m=np.zeros((frames, 0)))


def with_backrest(skeleton, q: np.ndarray, seat: SeatGeometry) -> SeatGeometry:
    """``seat`` with an upright backrest at the rearmost back point of posture ``q``."""
    model, data = skeleton.model, skeleton.model.createData()
    pin.framesForwardKinematics(model, data, q)
    back = min((data.oMf[skeleton.marker_frames[m]].translation for m in ("SACR", "T10", "T8")), key=lambda p: p[0])
    return replace(seat, backrest=Backrest(back.copy(), np.array([1.0, 0.0, 0.0]), 0.6, 0.45))


def weight_n(skeleton) -> float:
    return sum(I.mass for I in skeleton.model.inertias) * 9.81


@pytest.mark.parametrize("name", list(POSTURES))
def test_static_contacts_balance_body_weight(skeleton, name):
    torques, contacts = joint_torques(skeleton, static_motion(posture_q(skeleton, **POSTURES[name])))
    fz = contacts[[c for c in contacts if c.endswith("_fz_n")]].sum(axis=1)
    fx = contacts[[c for c in contacts if c.endswith("_fx_n")]].sum(axis=1)
    assert np.allclose(fz / weight_n(skeleton), 1.0, rtol=0, atol=1e-6)
    assert np.abs(fx).max() < 1e-6 * weight_n(skeleton)
    assert contacts["residual_n"].max() < 1e-6
    assert (contacts["seat_l_fz_n"] > 100).all() and (contacts["seat_r_fz_n"] > 100).all()
    assert list(torques.columns[:2]) == ["time_s", "torque_lumbar_extension_nm"]
    assert torques.shape == (12, 1 + 35 + 1)
    assert np.allclose(torques["torque_l5s1_nm"], -torques["torque_lumbar_extension_nm"])  # flexion moment


def test_reaching_arm_loads_the_shoulder_and_the_back(skeleton):
    torques, _ = joint_torques(skeleton, static_motion(posture_q(skeleton, **POSTURES["reaching"]), 3))
    neutral, _ = joint_torques(skeleton, static_motion(posture_q(skeleton), 3))
    # a horizontal arm of a 75 kg man: m_arm g * reach ~ 3.9 kg * 9.81 * 0.3 m ~ 11 N.m at least
    assert abs(torques["torque_arm_flex_r_nm"].iloc[0]) > 10.0
    assert abs(torques["torque_l5s1_nm"].iloc[0]) > abs(neutral["torque_l5s1_nm"].iloc[0])


@pytest.mark.parametrize("name", list(POSTURES))
def test_solver_torques_equal_static_torque_with_contact_forces(skeleton, name):
    """Independent routes: tau = g - J^T f (solver) == computeStaticTorque(q, fext(f)); g == rnea(q, 0, 0)."""
    model, data = skeleton.model, skeleton.model.createData()
    q = posture_q(skeleton, **POSTURES[name])
    seat = estimate_seat(skeleton, np.tile(q, (12, 1)), np.ones(12, bool))
    solver = SupportSolver(skeleton, seat)
    g = pin.computeGeneralizedGravity(model, data, q).copy()
    assert np.allclose(g, pin.rnea(model, data, q, np.zeros(model.nv), np.zeros(model.nv)), atol=1e-12)
    sol = solver.solve(model, data, q, g)
    pin.forwardKinematics(model, data, q)
    fext = external_forces(model, data, [n.joint for n in solver.nodes], sol.forces, sol.points)
    tau = pin.computeStaticTorque(model, data, q, fext)
    assert np.abs(tau[:6]).max() < 1e-8  # the base needs nothing more: equilibrium
    assert np.allclose(tau[6:], sol.tau, atol=1e-8)
    for n, f in zip(solver.normals, sol.forces):  # unilateral and inside the friction pyramid
        fn = f @ n
        ft = f - fn * n
        assert fn >= -1e-9
        assert np.abs(ft).max() <= solver.mu * fn + 1e-9


def test_unseated_frames_get_no_seat_force_and_report_the_imbalance(skeleton):
    q = posture_q(skeleton)
    seated = np.array([True] * 6 + [False] * 6)
    _, contacts = joint_torques(skeleton, static_motion(q), seated=seated)
    assert (contacts.loc[6:, ["seat_l_fz_n", "seat_r_fz_n", "thigh_l_fz_n", "thigh_r_fz_n"]].abs().to_numpy() < 1e-12).all()
    assert contacts.loc[:5, "residual_n"].max() < 1e-6
    # sitting without a seat: the feet cannot hold the body, the imbalance is reported, not hidden
    assert contacts.loc[6:, "residual_n"].min() > 10.0


def test_heading_follows_the_pelvis_yaw(skeleton):
    q = posture_q(skeleton)
    q[3:7] = pin.Quaternion(pin.utils.rpyToMatrix(0.0, 0.0, np.pi / 2)).coeffs()
    assert np.allclose(heading(skeleton.model, q[None]), [0.0, 1.0, 0.0], atol=1e-12)


def test_sts1_grf_plates_read_in_lab_axes():
    time, plates = read_grf(STS1_GRF)
    assert time.shape == (1399,) and len(plates) == 3
    assert [p["name"] for p in plates] == ["ground_force_1", "ground_force_2", "ground_force_3"]
    # first row of the file: vy (up) = 45.9002 N, vz (right) = -0.573302 N; lab z up, y left
    assert plates[0]["force"][0] == pytest.approx([-3.48047, 0.573302, 45.9002])
    assert plates[0]["point"][0] == pytest.approx([-0.264605, 0.501483, 0.006])


def test_measured_foot_forces_are_used_and_the_seat_takes_the_rest(skeleton, tmp_path):
    q = posture_q(skeleton)
    motion = static_motion(q, 10)
    model, data = skeleton.model, skeleton.model.createData()
    pin.framesForwardKinematics(model, data, q)
    cols = {"time": np.arange(20) / 200.0}  # 200 Hz plates, resampled onto the 100 Hz motion
    for k, side in enumerate("lr", start=1):
        cop = data.oMf[skeleton.joint_centre_frames[f"mtp_{side}"]].translation.copy()
        force_osim, cop_osim = OPENSIM_TO_LAB.T @ np.array([0.0, 0.0, 120.0]), OPENSIM_TO_LAB.T @ cop
        for i, ax in enumerate("xyz"):
            cols[f"ground_force_{k}_v{ax}"] = np.full(20, force_osim[i])
            cols[f"ground_force_{k}_p{ax}"] = np.full(20, cop_osim[i])
            cols[f"ground_force_{k}_m{ax}"] = np.zeros(20)
    path = write_mot(tmp_path / "grf.mot", pd.DataFrame(cols), in_degrees=False)
    # the plates push the feet at the balls: the upright body needs a backrest to stay put
    seat = with_backrest(skeleton, q, estimate_seat(skeleton, motion.q, np.ones(10, bool)))
    _, contacts = joint_torques(skeleton, motion, grf=path, seat=seat)
    assert np.allclose(contacts["foot_l_fz_n"], 120.0) and np.allclose(contacts["foot_r_fz_n"], 120.0)
    assert np.allclose(contacts["foot_l_px_m"], cols["ground_force_1_px"][0])
    assert (contacts["backrest_fx_n"] > 10.0).all()
    support = contacts[["seat_l_fz_n", "seat_r_fz_n", "thigh_l_fz_n", "thigh_r_fz_n", "backrest_fz_n"]].sum(axis=1) + 240.0
    assert np.allclose(support / weight_n(skeleton), 1.0, atol=1e-6)
    assert contacts["residual_n"].max() < 1e-6


def test_c3d_force_platforms_read_in_metres_with_cop_on_the_plate():
    path = MOCAP / "BTKData/Input/C3DSamples/PiG/PiG_Motion-FlatFoot-Full.c3d"
    time, plates = read_grf(path)
    assert [p["name"] for p in plates] == ["platform_1", "platform_2"]
    assert time.shape == (3150,) and time[1] - time[0] == pytest.approx(1e-3)  # 1000 Hz analogs
    assert time[0] == pytest.approx(1.47)  # the C3D's clock: first frame 148 at 100 Hz, as read_capture gives its markers
    import ezc3d

    corners = [np.asarray(p["corners"]) * 1e-3 for p in ezc3d.c3d(str(path), extract_forceplat_data=True)["data"]["platform"]]
    for p, c in zip(plates, corners):
        loaded = p["force"][:, 2] > 100.0
        assert 400.0 < p["force"][:, 2].max() < 900.0 and loaded.sum() > 300  # one stance of an adult
        cop = p["point"][p["force"][:, 2] > 200.0]
        tol_m = 0.02  # CoP noise near the plate's edge at heel strike and toe off
        assert (cop[:, 0] >= c[0].min() - tol_m).all() and (cop[:, 0] <= c[0].max() + tol_m).all()
        assert (cop[:, 1] >= c[1].min() - tol_m).all() and (cop[:, 1] <= c[1].max() + tol_m).all()
        assert np.abs(p["moment"][loaded, :2]).max() < 1e-9 * np.abs(p["moment"][loaded, 2]).max()  # vertical


def test_c3d_without_platforms_is_a_clear_error():
    with pytest.raises(CaptureError, match="kinematics_racing_static.c3d: the C3D has no force platform data"):
        read_grf(MOCAP / "kineticstoolkit/data/kinematics_racing_static.c3d")


def test_steering_wheel_grip_relieves_the_reaching_shoulder(skeleton):
    motion = static_motion(posture_q(skeleton, **POSTURES["reaching"]), 3)
    free, _ = joint_torques(skeleton, motion)
    held, contacts = joint_torques(skeleton, motion, wheel=True)
    assert {"wheel_l_fz_n", "wheel_r_fx_n"} <= set(contacts.columns)
    assert contacts["residual_n"].max() < 1e-6
    assert abs(held["torque_arm_flex_r_nm"].iloc[0]) < 0.5 * abs(free["torque_arm_flex_r_nm"].iloc[0])


def test_the_torques_of_held_joints_and_of_the_joints_beyond_them_are_not_reported(skeleton):
    """A walkthrough's wheelchair trial had its legs held at the neutral posture (no leg markers), and torques.csv
    gave the held hips 13.8 N.m as if measured; angles.csv leaves those angles NaN, so the torques are too."""
    q = posture_q(skeleton, **POSTURES["reaching"])
    held = replace(static_motion(q), held_joints=("hip_l", "shoulder_r"))
    torques, contacts = joint_torques(skeleton, held)
    free, _ = joint_torques(skeleton, static_motion(q))
    assumed = {f"torque_{c}_nm" for c in ("hip_flexion_l", "hip_adduction_l", "hip_rotation_l", "knee_angle_l",
                                         "ankle_angle_l", "subtalar_angle_l", "arm_flex_r", "arm_add_r", "arm_rot_r",
                                         "elbow_flex_r", "pro_sup_r", "wrist_flex_r", "wrist_dev_r")}
    columns = [c for c in torques.columns if c.startswith("torque_") and c != "torque_l5s1_nm"]
    assert assumed <= set(columns)
    assert torques[sorted(assumed)].isna().all().all()
    measured = [c for c in columns if c not in assumed]
    assert torques[measured].notna().all().all()  # the other leg, the trunk, the left arm stay
    np.testing.assert_allclose(torques[measured].to_numpy(), free[measured].to_numpy())
    assert abs(free["torque_hip_flexion_l_nm"]).max() > 1.0  # there was a number to hide
    np.testing.assert_allclose(torques["torque_l5s1_nm"], free["torque_l5s1_nm"])
    assert np.isfinite(contacts["foot_l_fz_n"]).all()  # the contacts are still computed on the assumed posture

"""Identification recovers known parameters from noisy synthetic transmissibility."""
import numpy as np
import pandas as pd
import pytest

from posture.vibration import FiveDOF, identify
from posture.vibration.identify import RESIDUAL_COLUMNS
from skeletons.errors import VibrationError


def synthetic(model, freq_hz, rng, mag_noise=0.01, phase_noise_deg=0.5, outputs=None):
    T = model.transmissibility(freq_hz)
    rows = []
    for i, m in enumerate(model.mass_names):
        if outputs and f"{m}_z" not in outputs:
            continue
        rows.append(pd.DataFrame({
            "frequency_hz": freq_hz,
            "magnitude": np.abs(T[:, i]) * (1 + mag_noise * rng.standard_normal(freq_hz.size)),
            "phase_deg": np.rad2deg(np.angle(T[:, i])) + phase_noise_deg * rng.standard_normal(freq_hz.size),
            "output": f"{m}_z"}))
    return pd.concat(rows, ignore_index=True)


@pytest.fixture(scope="module")
def truth():
    base = FiveDOF.default()
    rng = np.random.default_rng(7)
    changed = {p: v * f for (p, v), f in zip(base.params.items(), rng.uniform(0.7, 1.4, 12))}
    changed.update(k2=200_000.0, k3=20_000.0, c3=300.0)  # inside the bounds, hips clearly coupled
    return base.with_params(**changed)


def test_joint_fit_recovers_known_parameters(truth):
    rng = np.random.default_rng(11)
    measured = synthetic(truth, np.geomspace(0.5, 20, 30), rng)
    fit = identify(FiveDOF.default(), measured, n_starts=3, seed=0)
    assert fit.success and not fit.at_bound
    rel_err = {p: fit.params[p] / truth.params[p] - 1 for p in truth.params}
    # 1 % magnitude and 0.5 deg phase noise: all but the neck within 3 %, the neck (k1, c1) within 3 sigma
    for p, e in rel_err.items():
        if p not in ("k1", "c1"):
            assert abs(e) < 0.03, (p, e)
        assert abs(fit.params[p] - truth.params[p]) < 3 * fit.std[p], p
    assert fit.std["c1"] / fit.params["c1"] > 5 * fit.std["c6"] / fit.params["c6"]  # the neck is the least identified
    assert fit.rms_residual == pytest.approx(0.01, rel=0.5)  # at the noise level


def test_residual_by_band_and_output(truth):
    rng = np.random.default_rng(3)
    measured = synthetic(truth, np.geomspace(0.5, 20, 24), rng, outputs=("head_z", "leg_l_z"))
    fit = identify(truth, measured, n_starts=1, free=["k6", "c6"])
    r = fit.residuals
    assert tuple(r.columns) == RESIDUAL_COLUMNS
    assert set(r["output"]) == {"head_z", "leg_l_z"}
    assert r["n"].sum() == len(measured)
    assert (r["rms_relative_magnitude_error"] < 0.04).all()
    assert set(fit.params) == {"k6", "c6"} and fit.model.params["k2"] == truth.params["k2"]


def test_magnitude_only_fit_of_the_head(truth):
    measured = synthetic(truth, np.geomspace(0.5, 20, 30), np.random.default_rng(5), mag_noise=0.0)
    measured = measured[measured["output"] == "head_z"].drop(columns=["phase_deg", "output"])
    start = truth.with_params(k6=1.5 * truth.params["k6"], c6=0.6 * truth.params["c6"])
    fit = identify(start, measured, free=["k6", "c6"], n_starts=2)
    assert fit.params["k6"] == pytest.approx(truth.params["k6"], rel=1e-3)
    assert fit.params["c6"] == pytest.approx(truth.params["c6"], rel=1e-3)
    assert fit.rms_residual < 1e-4
    assert fit.residuals["rms_phase_error_deg"].isna().all()


def test_bad_measurements_name_the_fix():
    model = FiveDOF.default()
    with pytest.raises(VibrationError, match="missing column.*magnitude"):
        identify(model, pd.DataFrame({"frequency_hz": [1.0, 2.0]}))
    with pytest.raises(VibrationError, match="unknown output.*neck_z"):
        identify(model, pd.DataFrame({"frequency_hz": [1.0, 2.0], "magnitude": [1, 1], "output": ["neck_z"] * 2}))
    with pytest.raises(VibrationError, match="row.*frequency_hz <= 0"):
        identify(model, pd.DataFrame({"frequency_hz": [0.0, 2.0], "magnitude": [1, 1]}))


def test_tied_legs_share_one_value(truth):
    from posture.vibration.fivedof import SYMMETRIC_LEGS

    sym = truth.with_params(k5=truth.params["k4"], c5=truth.params["c4"])
    measured = synthetic(sym, np.geomspace(0.5, 20, 30), np.random.default_rng(2), outputs=("head_z", "leg_l_z"))
    fit = identify(FiveDOF.default(), measured, n_starts=2, tie=SYMMETRIC_LEGS)
    assert fit.params["k5"] == fit.params["k4"] and fit.std["c5"] == fit.std["c4"]
    assert fit.params["k4"] == pytest.approx(sym.params["k4"], rel=0.03)
    assert fit.model.params["c5"] == fit.params["c4"]
    with pytest.raises(VibrationError, match="tied to a parameter of the other kind"):
        identify(FiveDOF.default(), measured, tie={"k5": "c4"})


def test_seat_apparent_mass_alone_identifies_the_seat(truth):
    f = np.geomspace(0.5, 20, 30)
    apm = truth.apparent_mass(f, through=["seat"])
    measured = pd.DataFrame({"frequency_hz": f, "magnitude": np.abs(apm), "phase_deg": np.angle(apm, deg=True),
                             "output": "apparent_mass_seat"})
    start = truth.with_params(k6=0.5 * truth.params["k6"], c6=2.0 * truth.params["c6"])
    fit = identify(start, measured, free=["k6", "c6"], n_starts=1)
    assert fit.params["k6"] == pytest.approx(truth.params["k6"], rel=1e-4)
    assert fit.params["c6"] == pytest.approx(truth.params["c6"], rel=1e-4)
    assert fit.curves["model_magnitude"].to_numpy() == pytest.approx(np.abs(apm), rel=1e-4)

"""Vibration indices of one body for a trial's summary.json (the ``"vibration"`` block).

The reference seat signal (``data/vibration/reference_seat_z.csv``) is synthetic and
deterministic (``road_seat_accel``): an ISO 8608 class-B road profile (G_d(n0) = 64e-6 m^3,
n0 = 0.1 cycle/m, waviness 2) driven at 15 m/s, through a quarter-car (400 kg body on a
20 kN/m, 1.5 kN s/m suspension; 40 kg wheel on a 160 kN/m tyre) built with ``LumpedModel``;
the body's vertical acceleration is the seat's (rigid seat). Users pass their own
``time_s, z_ms2`` CSV as ``reference_signal``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from skeletons.datafiles import data_path
from skeletons.errors import VibrationError
from skeletons.types import Subject

from . import iso2631
from .fivedof import FiveDOF
from .model import BASE, Link, LumpedModel

REFERENCE_SIGNAL_FILE = ("vibration", "reference_seat_z.csv")
ROAD_CLASS_B_GD_M3 = 64e-6
ROAD_N0_CYCLES_PER_M = 0.1


def quarter_car() -> LumpedModel:
    """A passenger-car quarter model: base = road, body (seat) on the suspension."""
    return LumpedModel(
        {"body": 400.0, "wheel": 40.0},
        (Link("body", "wheel", "k_suspension", "c_suspension"), Link("wheel", BASE, "k_tyre", "c_tyre")),
        {"k_suspension": 20e3, "c_suspension": 1.5e3, "k_tyre": 160e3, "c_tyre": 50.0},
        name="quarter car",
    )


def road_seat_accel(duration_s: float = 30.0, fs_hz: float = 200.0, speed_ms: float = 15.0,
                    seed: int = 2631) -> tuple[np.ndarray, np.ndarray]:
    """Deterministic road-like seat acceleration: ``(time_s (T,), z_ms2 (T,))``.

    Road displacement from the ISO 8608 PSD G_d(n) = G_d(n0) (n/n0)^-2 with random phases
    (seeded), as temporal acceleration; the car body's response to it is the seat signal.
    """
    n = int(round(duration_s * fs_hz))
    t = np.arange(n) / fs_hz
    f = np.fft.rfftfreq(n, 1.0 / fs_hz)
    spatial = np.where(f > 0, f / speed_ms, np.inf)                       # cycles/m
    psd_t = ROAD_CLASS_B_GD_M3 * (spatial / ROAD_N0_CYCLES_PER_M) ** -2 / speed_ms  # m^2/Hz
    amp = np.sqrt(psd_t * fs_hz * n / 2.0)                                # one-sided -> rfft scale
    phase = np.random.default_rng(seed).uniform(0, 2 * np.pi, f.size)
    spec = amp * np.exp(1j * phase) * (2j * np.pi * f) ** 2               # displacement -> accel
    spec[0] = 0.0
    road_accel = np.fft.irfft(spec, n=n)
    seat = quarter_car().time_response(t, road_accel)[:, 0]
    return t, seat


def write_reference_signal(path: Path) -> Path:
    """Write the bundled reference signal (how ``data/vibration/reference_seat_z.csv`` was made)."""
    from posture.atomic import write_csv

    t, z = road_seat_accel()
    return write_csv(path, pd.DataFrame({"time_s": np.round(t, 6), "z_ms2": np.round(z, 6)}))


def _reference(reference_signal) -> tuple[str, np.ndarray, float]:
    """(name, seat z acceleration, fs) from None (bundled), a CSV path, or (time_s, z_ms2)."""
    if reference_signal is None or isinstance(reference_signal, (str, Path)):
        path = data_path(*REFERENCE_SIGNAL_FILE) if reference_signal is None else Path(reference_signal)
        signals, fs = iso2631.read_accel_csv(path)
        if "z" not in signals:
            raise VibrationError(f"{path}: the reference seat signal needs a z_ms2 column. Add it.")
        name = "bundled synthetic road (ISO 8608 class B, 15 m/s, quarter car)" if reference_signal is None else str(path)
        return name, signals["z"], fs
    t, z = (np.asarray(v, dtype=float) for v in reference_signal)
    dt = np.diff(t)
    if t.shape != z.shape or t.size < 2 or np.any(dt <= 0):
        raise VibrationError("reference_signal: give (time_s, z_ms2) arrays of the same length, time increasing.")
    return "user signal", z, float(1.0 / dt.mean())


def trial_indices(subject: Subject, reference_signal=None) -> dict:
    """The summary.json ``"vibration"`` block for ``subject``.

    Keys: ``resonance_hz`` and ``peak_transmissibility`` per body part (0.5-30 Hz),
    ``reference_signal`` (its name), ``reference_aw_ms2`` (Wk-weighted r.m.s. of the seat z),
    ``head_aw_ms2`` (the model head's response, Wk-weighted for comparison: ISO 2631-1 has no
    head z weighting), ``seat_to_head_aw_ratio``, ``reference_vdv_ms175``, ``comfort`` (label
    of the seat value), ``params`` (the model's k and c).
    """
    model = FiveDOF.for_subject(subject)
    res = model.resonances()
    name, seat, fs = _reference(reference_signal)
    t = np.arange(seat.size) / fs
    head = model.time_response(t, seat)[:, model.mass_names.index("head")]
    seat_r = iso2631.evaluate(seat, fs, "Wk", where=name)
    head_aw = iso2631.rms(iso2631.weight_signal(head, fs, "Wk"))
    return {
        "model": model.name,
        "resonance_hz": {k: round(r.frequency_hz, 4) for k, r in res.items()},
        "peak_transmissibility": {k: round(r.magnitude, 4) for k, r in res.items()},
        "reference_signal": name,
        "reference_aw_ms2": seat_r.aw_ms2,
        "reference_vdv_ms175": seat_r.vdv_ms175,
        "head_aw_ms2": head_aw,
        "seat_to_head_aw_ratio": head_aw / seat_r.aw_ms2 if seat_r.aw_ms2 > 0 else None,
        "comfort": seat_r.comfort,
        "params": dict(model.params),
    }

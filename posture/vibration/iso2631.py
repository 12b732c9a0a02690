"""ISO 2631-1:1997 whole-body vibration evaluation, realised to ISO 8041-1:2017 accuracy.

Weightings Wk Wd Wf Wc We Wj (and ISO 2631-4 Wb) are the analogue cascades of ISO 2631-1
Annex A with the parameters of ``data/reference/iso2631_weighting_params.csv``. A signal is
weighted by multiplying its spectrum by the *exact* analogue response at each FFT bin, so the
result is the causal analogue filter's response with no bilinear warping at any sampling
rate: at 200 Hz the 80 Hz band is exact, where a plain bilinear transform is 88 % low.
Long signals are cut into overlapping blocks (overlap-save): each block carries
``PAD_TIME_CONSTANTS`` slowest time constants of history before the samples it outputs (the
causal memory, e^-20) and as many samples after them. Sampled at the FFT bins, the analogue
response is not real at the Nyquist frequency; that jump gives the discrete filter a small,
slowly decaying two-sided tail (~|Im W(fs/2)| / (pi m)) which one FFT of the whole signal keeps
and a block cuts at its margins. The difference, nearly all of it within 10 % of the Nyquist
frequency, stays below 3e-4 of the weighted r.m.s. sample by sample for white noise (Wk at
200 Hz; 6e-5 at 1 kHz) and changes the r.m.s. by less than 1e-6. Blocks cost a fraction of
one FFT of an hour of data.

Band of an evaluation: a weighting is defined between its band-limiting frequencies f1 and f2
(Table A parameters; Wk 0.4-100 Hz). ``evaluate`` refuses a signal sampled below 2 f2 (its
band would be cut at the Nyquist frequency) or shorter than one period of f1 (and than the
1 s running r.m.s. of MTVV), and says the minimum (``band_requirements``).

Metrics (definitions and constants from ``data/reference/iso2631_evaluation_constants.csv``):
weighted r.m.s. a_w, running r.m.s. (tau = 1 s, linear Eq. 2 by default, exponential Eq. 3
on request) and MTVV, VDV (not divided by T), crest factor on the weighted signal, vibration
total value a_v with the k factors, daily exposure A(8).

Comfort label (ISO 2631-1 Annex C.2.3). The published bands overlap (0.315-0.63, 0.5-1,
0.8-1.6, 1.25-2.5, > 2). Rule used here: a value in an overlap takes the *milder* label, so
the cut-offs are the upper edges of the bands, 0.315 / 0.63 / 1.0 / 1.6 / 2.5 m/s^2 (as the
two public implementations we found); a value equal to a cut-off takes the harsher label.
"""
from __future__ import annotations

import re
from typing import Literal, Mapping, NamedTuple

import numpy as np
import pandas as pd
from scipy import fft, signal

from skeletons.datafiles import read_reference
from skeletons.errors import VibrationError

from posture.io.separators import reading_error, separator_hint

WEIGHTINGS: tuple[str, ...] = ("Wk", "Wd", "Wf", "Wc", "We", "Wj", "Wb")
#: weighting per basicentric seat axis (ISO 2631-1 Table 1, seat surface)
AXIS_WEIGHTING: dict[str, str] = {"x": "Wd", "y": "Wd", "z": "Wk"}
#: memory kept by the weighting (zero padding, block overlap), in time constants of the slowest pole
PAD_TIME_CONSTANTS = 20.0
#: overlap-save block length: a power of two, at least this many samples and BLOCK_OVER_PAD times the margin
BLOCK_MIN_SAMPLES = 1 << 17
BLOCK_OVER_PAD = 8
EIGHT_HOURS_S = 8 * 3600.0

RunningMethod = Literal["linear", "exponential"]
Context = Literal["health", "comfort"]


class Iso2631Result(NamedTuple):
    """ISO 2631-1 basic and additional values of one weighted signal (or axis combination).

    ``aw_ms2`` is the weighted r.m.s. a_w; ``rms_ms2`` is the same value under the key of
    ``posture vibration evaluate --json`` (docs/json.md).
    """

    aw_ms2: float
    vdv_ms175: float
    mtvv_ms2: float
    crest_factor: float
    comfort: str | None  # None where ISO 2631-1 Annex C's comfort scale does not apply (``comfort_applies``)

    @property
    def rms_ms2(self) -> float:
        """``aw_ms2``, named as in the evaluate command's JSON."""
        return self.aw_ms2


# --- reference tables ---------------------------------------------------------------------
def weighting_params(name: str) -> dict[str, float]:
    """ISO 2631-1 Table A parameters of one weighting (Hz, Q, K); ``inf`` = stage absent."""
    table = read_reference("iso2631_weighting_params.csv").set_index("weighting")
    if name not in table.index:
        raise VibrationError(f"weighting {name!r} is unknown. Use one of {', '.join(table.index)}.")
    row = table.loc[name]
    return {k: float(row[k]) for k in ("f1_Hz", "Q1", "f2_Hz", "Q2", "f3_Hz", "f4_Hz", "Q4",
                                      "f5_Hz", "Q5", "f6_Hz", "Q6", "K")}


def weighting_use(name: str) -> str:
    """What the weighting is for, as data/reference/iso2631_weighting_params.csv's 'use' column says."""
    table = read_reference("iso2631_weighting_params.csv").set_index("weighting")
    return str(table.loc[name, "use"]) if name in table.index else ""


def _constant(quantity: str, context: str | None = None) -> str:
    table = read_reference("iso2631_evaluation_constants.csv")
    rows = table[table["quantity"].str.strip() == quantity]
    if context is not None:
        rows = rows[rows["context"].str.strip() == context]
    if rows.empty:
        raise VibrationError(
            f"iso2631_evaluation_constants.csv: no row '{quantity}'. Restore data/reference from the repository."
        )
    return str(rows.iloc[0]["value"])


def tau_s() -> float:
    """Running r.m.s. integration time for MTVV (s)."""
    return float(_constant("tau (integration time for MTVV)"))


def k_factors(context: Context = "comfort") -> dict[str, float]:
    """Axis multiplying factors of the seat surface: health 1.4/1.4/1, comfort 1/1/1."""
    quantity = {"health": "k health seat surface", "comfort": "k comfort seat surface translational"}
    if context not in quantity:
        raise VibrationError(f"context={context!r} is unknown. Use 'health' or 'comfort'.")
    return {axis: float(v) for axis, v in re.findall(r"k([xyz])=([\d.]+)", _constant(quantity[context]))}


def comfort_bands() -> list[tuple[float, float, str]]:
    """The Annex C comfort bands as published (overlapping): (low, high, label), m/s^2."""
    text = _constant("comfort scale").split("(")[0]
    bands = []
    for part in text.split(";"):
        m = re.match(r"\s*(<|>)?\s*([\d.]+)(?:-([\d.]+))?\s+(.+?)\s*$", part)
        if not m:
            raise VibrationError(f"iso2631_evaluation_constants.csv: comfort scale entry {part!r} is unreadable.")
        op, a, b, label = m.groups()
        lo, hi = {"<": (0.0, float(a)), ">": (float(a), np.inf)}.get(op, (float(a), float(b or "nan")))
        bands.append((lo, hi, label))
    return bands


def comfort_cutoffs() -> tuple[tuple[float, ...], tuple[str, ...]]:
    """Cut-offs (upper edge of every band but the last) and labels, the module's rule."""
    bands = comfort_bands()
    return tuple(b[1] for b in bands[:-1]), tuple(b[2] for b in bands)


def comfort_label(av_ms2: float) -> str:
    """Comfort label of a (total) weighted r.m.s. value; an overlap takes the milder label."""
    if not np.isfinite(av_ms2) or av_ms2 < 0:
        raise VibrationError(f"comfort_label: a_v = {av_ms2} m/s^2; give a finite value >= 0.")
    cuts, labels = comfort_cutoffs()
    return labels[int(np.searchsorted(cuts, av_ms2, side="right"))]


#: weightings whose values this module reads on ISO 2631-1 Annex C's comfort scale: the principal Wk (z) and Wd
#: (x, y) of the seat surface (data/reference/iso2631_weighting_params.csv 'use'), at k = 1 for comfort (the
#: evaluation constants' row, marked unverified). The additional Wc, We, Wj would need their own k factors (the
#: seat-back's 0.8 and the rotational ones are unverified rows, Wj has none), Wf is motion sickness and Wb ISO
#: 2631-4's rail comfort: they get no label here
COMFORT_WEIGHTINGS = ("Wk", "Wd")


def comfort_applies(weighting: str, context: str = "comfort") -> bool:
    """Whether a comfort label means anything for this weighting and context (a walkthrough read comfort
    labels on a motion-sickness Wf value and under --context health)."""
    return context == "comfort" and weighting in COMFORT_WEIGHTINGS


def exposure_limits() -> dict[str, float]:
    """Directive 2002/44/EC action and limit values: A(8) m/s^2 and VDV m/s^1.75."""
    out = {}
    for key, quantity in (("eav", "EU WBV exposure action value"), ("elv", "EU WBV exposure limit value")):
        a8, vdv = re.findall(r"=([\d.]+)", _constant(quantity))
        out[f"{key}_a8_ms2"], out[f"{key}_vdv_ms175"] = float(a8), float(vdv)
    return out


def iso8041_tolerance(freq_hz: np.ndarray, weighting: str = "Wk") -> tuple[np.ndarray, np.ndarray]:
    """ISO 8041-1 Table 5 magnitude tolerance as factors (low, high) on |W(f)|, each (F,)."""
    kind = "Wf" if weighting == "Wf" else "whole-body (Wb Wc Wd We Wj Wk)"
    text = _constant(f"tolerance transition freqs {kind}")
    ft = [10 ** float(m["e"]) if m["e"] else float(m["v"])
          for m in re.finditer(r"ft\d=(?:10\^(?P<e>-?[\d.]+)|(?P<v>[\d.]+))", text)]
    tol = [(1 + int(p) / 100, 1 - int(m) / 100)
           for p, m in re.findall(r"\+(\d+)%/-(\d+)%", _constant("weighting magnitude tolerance"))]
    f = np.asarray(freq_hz, dtype=float)
    inner = (f >= ft[1]) & (f <= ft[2])
    middle = ((f > ft[0]) & (f < ft[1])) | ((f > ft[2]) & (f < ft[3]))
    hi = np.select([inner, middle], [tol[0][0], tol[1][0]], tol[2][0])
    lo = np.select([inner, middle], [tol[0][1], tol[1][1]], tol[2][1])
    return lo, hi


# --- weighting ----------------------------------------------------------------------------
def weighting_response(name: str | Mapping[str, float], freq_hz: np.ndarray) -> np.ndarray:
    """Complex analogue response W(j 2 pi f) of one weighting (name or its params), (F,)."""
    p = weighting_params(name) if isinstance(name, str) else name
    s = 2j * np.pi * np.asarray(freq_hz, dtype=float)
    w = {k: 2 * np.pi * p[f"f{k}_Hz"] for k in range(1, 7)}
    with np.errstate(divide="ignore", invalid="ignore"):
        h = 1.0 / (1.0 + w[1] / (p["Q1"] * s) + (w[1] / s) ** 2)
    h = np.where(s == 0, 0.0, h)  # the band-limiting high-pass blocks DC
    h = h / (1.0 + s / (p["Q2"] * w[2]) + (s / w[2]) ** 2)
    if np.isfinite(w[4]):
        numerator = 1.0 + s / w[3] if np.isfinite(w[3]) else 1.0
        h = h * p["K"] * numerator / (1.0 + s / (p["Q4"] * w[4]) + (s / w[4]) ** 2)
    else:
        h = h * p["K"]
    if np.isfinite(w[5]):
        h = h * (1.0 + s / (p["Q5"] * w[5]) + (s / w[5]) ** 2) / (1.0 + s / (p["Q6"] * w[6]) + (s / w[6]) ** 2)
        h = h * (w[5] / w[6]) ** 2
    return h


def slowest_time_constant_s(p: Mapping[str, float]) -> float:
    """Largest pole time constant 1/(zeta w) = 2Q/w of a weighting's denominators (s)."""
    pairs = [(p["f1_Hz"], p["Q1"]), (p["f2_Hz"], p["Q2"]), (p["f4_Hz"], p["Q4"]), (p["f6_Hz"], p["Q6"])]
    return max(2 * q / (2 * np.pi * f) for f, q in pairs if np.isfinite(f))


def _check_signal(accel: np.ndarray, fs_hz: float, where: str) -> np.ndarray:
    a = np.asarray(accel, dtype=float)
    if not (np.isscalar(fs_hz) and np.isfinite(fs_hz) and fs_hz > 0):
        raise VibrationError(f"{where}: sampling rate {fs_hz!r} Hz; give a positive number.")
    if a.ndim not in (1, 2) or a.shape[0] < 2:
        raise VibrationError(f"{where}: signal of shape {a.shape}; give (T,) or (T, axes) with T >= 2.")
    if not np.all(np.isfinite(a)):
        n = int((~np.isfinite(a)).sum())
        raise VibrationError(f"{where}: {n} non-finite sample(s). Fill or cut the gaps before evaluating.")
    return a


def weight_signal(accel_ms2: np.ndarray, fs_hz: float, weighting: str | Mapping[str, float] = "Wk") -> np.ndarray:
    """Frequency-weighted acceleration, same shape as ``accel_ms2`` ((T,) or (T, axes)), m/s^2.

    ``weighting``: a name of ``WEIGHTINGS`` or its ``weighting_params`` (saves re-reading the table).
    The signal is taken as zero before its first sample (the filter starts at rest).
    """
    a = _check_signal(accel_ms2, fs_hz, "weight_signal")
    p = weighting_params(weighting) if isinstance(weighting, str) else weighting
    n = a.shape[0]
    pad = int(np.ceil(PAD_TIME_CONSTANTS * slowest_time_constant_s(p) * fs_hz))
    block = max(BLOCK_MIN_SAMPLES, 1 << int(np.ceil(np.log2(BLOCK_OVER_PAD * max(pad, 1)))))
    x = a.T if a.ndim == 2 else a[None]  # (axes, T): the FFTs run along contiguous rows
    if n + 2 * pad <= block:  # short: one FFT of the zero-padded signal
        length = fft.next_fast_len(n + pad, real=True)
        y = fft.irfft(fft.rfft(x, n=length, axis=-1) * _bins(p, length, fs_hz), n=length, axis=-1)[:, :n]
    else:
        y = _overlap_save(x, _bins(p, block, fs_hz), block, pad)[:, :n]
    return y.T if a.ndim == 2 else y[0]


def _bins(p: Mapping[str, float], length: int, fs_hz: float) -> np.ndarray:
    """The weighting's exact analogue response at the rfft bins of ``length`` samples."""
    h = weighting_response(p, fft.rfftfreq(length, 1.0 / fs_hz))
    if length % 2 == 0:
        h[-1] = h[-1].real  # the Nyquist bin of a real signal is real
    return h


def _overlap_save(x: np.ndarray, h: np.ndarray, block: int, pad: int) -> np.ndarray:
    """Rows of ``x`` (axes, T) filtered block by block, ``pad`` samples of margin on each side.

    Samples ``pad .. block - pad`` of a circular convolution of ``block`` samples equal the
    linear one where the impulse response has decayed within ``pad`` samples either way.
    """
    step = block - 2 * pad
    n = x.shape[1]
    n_blocks = -(-n // step)
    padded = np.zeros((x.shape[0], n_blocks * step + 2 * pad))
    padded[:, pad:pad + n] = x
    windows = np.lib.stride_tricks.sliding_window_view(padded, block, axis=-1)[:, ::step][:, :n_blocks]
    spec = fft.rfft(windows, axis=-1)
    spec *= h
    return fft.irfft(spec, n=block, axis=-1)[..., pad:pad + step].reshape(x.shape[0], -1)


def band_requirements(weighting: str | Mapping[str, float] = "Wk", *, with_mtvv: bool = True) -> dict[str, float]:
    """What a signal needs for the weighting's band: ``min_rate_hz`` (2 f2) and ``min_duration_s``.

    ``min_duration_s`` is one period of the band's lower limit f1 (and at least the running
    r.m.s. time ``tau`` of MTVV when ``with_mtvv``); ``band_lo_hz``, ``band_hi_hz`` are f1, f2.
    """
    p = weighting_params(weighting) if isinstance(weighting, str) else weighting
    lo, hi = p["f1_Hz"], p["f2_Hz"]
    return {"band_lo_hz": lo, "band_hi_hz": hi, "min_rate_hz": 2.0 * hi,
            "min_duration_s": max(1.0 / lo, tau_s() if with_mtvv else 0.0)}


def check_band(n_samples: int, fs_hz: float, weighting: str = "Wk", *, where: str = "signal") -> None:
    """Refuse a signal too coarsely sampled or too short for the band the weighting reports.

    Raises
    ------
    VibrationError
        Below ``band_requirements(weighting)`` (the message gives the minimum and the fix).
    """
    need = band_requirements(weighting)
    band = f"the {weighting} weighting (band {need['band_lo_hz']:g}-{need['band_hi_hz']:g} Hz)"
    if fs_hz < need["min_rate_hz"] * (1 - 1e-6):
        # only when a recording timed in ms would make sense: its rate and its length (a walkthrough got the hint
        # for 30 s at 50 Hz, which in ms would be 30 ms long)
        hint = (f" If the time column is in milliseconds the rate is {1000 * fs_hz:g} Hz: give time_s in seconds."
                if 1000 * fs_hz >= need["min_rate_hz"] and n_samples / (1000 * fs_hz) >= need["min_duration_s"] else "")
        raise VibrationError(f"{where}: sampled at {fs_hz:g} Hz; {band} needs at least {need['min_rate_hz']:g} Hz "
                             f"(twice its {need['band_hi_hz']:g} Hz band limit). Record at {need['min_rate_hz']:g} Hz "
                             f"or more.{hint}")
    duration = n_samples / fs_hz
    if duration < need["min_duration_s"] * (1 - 1e-6):
        raise VibrationError(f"{where}: {duration:g} s of data ({n_samples} samples at {fs_hz:g} Hz); {band} needs at "
                             f"least {need['min_duration_s']:g} s (one period of its {need['band_lo_hz']:g} Hz band "
                             "limit, and the 1 s running r.m.s. of MTVV). Give a longer recording.")


# --- metrics on weighted signals ----------------------------------------------------------
def rms(aw: np.ndarray) -> float:
    """r.m.s. over the whole signal (ISO 2631-1 Eq. 1)."""
    return float(np.sqrt(np.mean(np.square(aw))))


def running_rms(aw: np.ndarray, fs_hz: float, tau: float | None = None,
                method: RunningMethod = "linear") -> np.ndarray:
    """Running r.m.s. a_w(t0), (T,): linear window of tau (Eq. 2) or exponential (Eq. 3).

    Before the signal starts the acceleration is taken as zero.
    """
    tau = tau_s() if tau is None else tau
    a2 = np.square(np.asarray(aw, dtype=float))
    if method == "linear":
        n = max(int(round(tau * fs_hz)), 1)
        c = np.concatenate([[0.0], np.cumsum(a2)])
        ms = (c[1:] - c[np.maximum(np.arange(1, a2.size + 1) - n, 0)]) / n
    elif method == "exponential":
        alpha = np.exp(-1.0 / (tau * fs_hz))
        ms = signal.lfilter([1.0 - alpha], [1.0, -alpha], a2)
    else:
        raise VibrationError(f"running_rms: method={method!r}; use 'linear' or 'exponential'.")
    return np.sqrt(np.maximum(ms, 0.0))


def mtvv(aw: np.ndarray, fs_hz: float, tau: float | None = None, method: RunningMethod = "linear") -> float:
    """Maximum transient vibration value, max of the running r.m.s. (Eq. 4), m/s^2."""
    return float(np.max(running_rms(aw, fs_hz, tau, method)))


def vdv(aw: np.ndarray, fs_hz: float) -> float:
    """Vibration dose value [integral a_w^4 dt]^(1/4), m/s^1.75 (not divided by T)."""
    return float(np.sum(np.asarray(aw, dtype=float) ** 4) / fs_hz) ** 0.25


def crest_factor(aw: np.ndarray) -> float:
    """Peak |a_w| over its r.m.s., on the weighted signal."""
    r = rms(aw)
    return float(np.max(np.abs(aw)) / r) if r > 0 else float("nan")


def vibration_total_value(aw_by_axis: Mapping[str, float], k: Mapping[str, float]) -> float:
    """a_v = sqrt(sum k_i^2 a_wi^2) over the axes given (Eq. 10)."""
    return float(np.sqrt(sum((k[axis] * v) ** 2 for axis, v in aw_by_axis.items())))


def daily_exposure(aw_by_axis: Mapping[str, float], exposure_s: float, *,
                   vdv_by_axis: Mapping[str, float] | None = None, measured_s: float | None = None) -> dict:
    """A(8) = max_i(k_i a_wi) sqrt(T/8 h) with the health k factors, and the Directive checks.

    With ``vdv_by_axis`` and ``measured_s`` the exposure VDV, VDV (T_exp/T_meas)^(1/4), is added.
    """
    if not np.isfinite(exposure_s) or exposure_s <= 0:
        raise VibrationError(f"daily_exposure: exposure {exposure_s} s; give the daily exposure time in s (> 0).")
    k = k_factors("health")
    weighted = {axis: k[axis] * v for axis, v in aw_by_axis.items()}
    axis = max(weighted, key=weighted.get)
    a8 = weighted[axis] * np.sqrt(exposure_s / EIGHT_HOURS_S)
    lim = exposure_limits()
    out = {"a8_ms2": float(a8), "governing_axis": axis,
           "above_action_value": bool(a8 > lim["eav_a8_ms2"]), "above_limit_value": bool(a8 > lim["elv_a8_ms2"])}
    if vdv_by_axis is not None and measured_s:
        scaled = {ax: k[ax] * v * (exposure_s / measured_s) ** 0.25 for ax, v in vdv_by_axis.items()}
        out["vdv_exposure_ms175"] = float(max(scaled.values()))
    return out


# --- evaluation ---------------------------------------------------------------------------
def evaluate(accel_ms2: np.ndarray, fs_hz: float, weighting: str = "Wk", *,
             method: RunningMethod = "linear", where: str = "signal") -> Iso2631Result:
    """Weight one axis and compute a_w, VDV, MTVV, crest factor and the comfort label.

    Refuses (``VibrationError``) a signal too short or too coarsely sampled for the band (``check_band``).
    """
    a = _check_signal(accel_ms2, fs_hz, where)
    check_band(a.shape[0], fs_hz, weighting, where=where)
    aw = weight_signal(a, fs_hz, weighting)
    if aw.ndim != 1:
        raise VibrationError(f"evaluate: one axis expected, got shape {aw.shape}. Use evaluate_axes for several.")
    a = rms(aw)
    return Iso2631Result(a, vdv(aw, fs_hz), mtvv(aw, fs_hz, method=method), crest_factor(aw),
                         comfort_label(a) if comfort_applies(weighting) else None)


def evaluate_axes(signals: Mapping[str, np.ndarray], fs_hz: float, *,
                  weightings: Mapping[str, str] | None = None, context: Context = "comfort",
                  method: RunningMethod = "linear", where: str = "signal") -> dict[str, Iso2631Result]:
    """Per-axis results and ``"combined"`` (k-weighted vector of the axes).

    Combined: a_w = a_v (Eq. 10); VDV = (sum (k_i VDV_i)^4)^(1/4); MTVV and crest factor from
    the k-weighted vector magnitude sqrt(sum k_i^2 a_wi(t)^2). Per-axis labels use k_i a_wi.
    """
    if not signals:
        raise VibrationError("evaluate_axes: no axis given. Give at least one of x, y, z.")
    k = k_factors(context)
    weightings = {**AXIS_WEIGHTING, **dict(weightings or {})}
    unknown = sorted(set(signals) - set(weightings))
    if unknown:
        raise VibrationError(f"evaluate_axes: axis {', '.join(unknown)} has no weighting. Use x, y, z or pass weightings.")
    out: dict[str, Iso2631Result] = {}
    vector2 = 0.0
    for axis, acc in signals.items():
        a = _check_signal(acc, fs_hz, f"{where} ({axis})")
        check_band(a.shape[0], fs_hz, weightings[axis], where=where)
        aw = weight_signal(a, fs_hz, weightings[axis])
        kk = k.get(axis, 1.0)
        a = rms(aw)
        out[axis] = Iso2631Result(a, vdv(aw, fs_hz), mtvv(aw, fs_hz, method=method), crest_factor(aw),
                                  comfort_label(kk * a) if comfort_applies(weightings[axis], context) else None)
        vector2 = vector2 + (kk * aw) ** 2
    av = vibration_total_value({ax: r.aw_ms2 for ax, r in out.items()}, {ax: k.get(ax, 1.0) for ax in out})
    per = {ax: r for ax, r in out.items()}
    out["combined"] = Iso2631Result(
        av,
        float(sum((k.get(ax, 1.0) * r.vdv_ms175) ** 4 for ax, r in per.items()) ** 0.25),
        mtvv(np.sqrt(vector2), fs_hz, method=method),
        float(np.sqrt(np.max(vector2)) / av) if av > 0 else float("nan"),
        comfort_label(av) if all(r.comfort is not None for r in per.values()) else None,
    )
    return out


def _other_kind(columns) -> str:
    """' It is a ...' for a file of another kind given where a time signal is read (a walkthrough: an ISO 5982
    table and an OpenSim .mot were told to 'rename the columns'), else ''."""
    names = [str(c).strip() for c in columns]
    if "frequency_hz" in names:
        return (" It is a frequency response, not a time signal: fit a body to it with 'posture vibration fit FILE', "
                "or diagnose it with 'posture gap vibration FILE'.")
    if names and names[0].startswith("PathFileType"):
        return " It is a marker capture (TRC), not an acceleration signal: process it with 'posture process'."
    if any(n.startswith(("nColumns", "nRows", "version=", "endheader")) for n in names):
        return " It is an OpenSim table (.mot or .sto), not an acceleration signal."
    return ""


def read_accel_csv(path) -> tuple[dict[str, np.ndarray], float]:
    """Read ``time_s`` and ``x_ms2``/``y_ms2``/``z_ms2`` columns: (signals by axis, fs_hz)."""
    try:
        table = pd.read_csv(path, comment="#")
    except (OSError, ValueError) as exc:
        raise VibrationError(f"{path}: cannot read as CSV ({reading_error(exc)}). Give a CSV with time_s and z_ms2 "
                             "columns.") from exc
    axes = [a for a in "xyz" if f"{a}_ms2" in table.columns]
    if "time_s" not in table.columns or not axes:
        raise VibrationError(
            f"{path}: needs time_s and at least one of x_ms2, y_ms2, z_ms2 (has {', '.join(map(str, table.columns))})."
            + (_other_kind(table.columns) or separator_hint(table.columns) or " Rename the columns.")
        )
    t = pd.to_numeric(table["time_s"], errors="coerce").to_numpy()
    dt = np.diff(t)
    if t.size < 2:
        raise VibrationError(f"{path}: {t.size} data row(s) under the header; an evaluation needs a recording "
                             "(rows of time_s and the accelerations at a constant rate).")
    if not np.all(np.isfinite(t)) or np.any(dt <= 0) or np.ptp(dt) > 1e-3 * np.mean(dt):
        raise VibrationError(f"{path}: time_s is not uniformly increasing. Resample to a constant rate first.")
    signals = {}
    for a in axes:
        v = pd.to_numeric(table[f"{a}_ms2"], errors="coerce").to_numpy()
        if not np.all(np.isfinite(v)):
            raise VibrationError(f"{path}: {a}_ms2 has {int((~np.isfinite(v)).sum())} empty or non-numeric value(s). Fill them.")
        signals[a] = v
    return signals, float(1.0 / np.mean(dt))

"""The vibration domain of the gap diagnosis: the 5-DOF seated model against measured transfer functions.

Measurement: a long-form CSV, one row per frequency and output (``MEASUREMENT_COLUMNS``). The base
model is ``posture.vibration.FiveDOF`` (head, torso, lower torso, two legs; Kelvin-Voigt links neck,
spine, hips, feet and seat) and each candidate effect is that ``LumpedModel`` augmented
(``LumpedModel.augmented``: other masses, links and couplings), evaluated for many parameter sets at
once by ``LumpedModel.responses``, the project's one lumped-model solver:

- ``softening``: spine, hip and seat stiffness fall with excitation magnitude, ``(a / a_ref)^-alpha``,
  their damping as ``(a / a_ref)^-beta``;
- ``backrest``: a torso-backrest link to the vibrating seat frame;
- ``viscera``: an abdominal mass taken from the lower torso on its own spring (a second resonance);
- ``cushion``: a compliant cushion with its own mass between seat pan and lower torso;
- ``head_pitch``: a rotational head degree of freedom coupled to the neck through an eccentricity;
- ``hands_wheel``: arm mass taken from the torso and held by the steering wheel.

Rows of the diagnosis are log magnitudes (and phases when measured), averaged over repeats.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping

import numpy as np
import pandas as pd

from skeletons.errors import GapError, PostureError, VibrationError
from skeletons.types import Subject

from posture.io.separators import reading_error, separator_hint
from posture.vibration import FiveDOF, Link, LumpedModel
from posture.vibration.fivedof import DEFAULT_SUBJECT, FIVEDOF_LINKS, MASS_NAMES, SYMMETRIC_LEGS
from posture.vibration.measurement import with_magnitude_conditions
from posture.vibration.model import BASE as SEAT, GROUND

from .engine import BASE, Candidate, Problem

#: outputs of a measurement (seat-to-body transmissibilities and the seat apparent mass)
OUTPUTS = ("head_z", "torso_z", "lower_torso_z", "leg_l_z", "leg_r_z", "head_x", "apparent_mass")
MEASUREMENT_COLUMNS = ("frequency_hz", "magnitude", "phase_deg", "output", "condition", "accel_rms_ms2",
                       "stature_m", "mass_kg", "sex")
BODY = MASS_NAMES
#: the element (one stiffness and damping, shared by symmetric links) of each FiveDOF stiffness
#: parameter; k5/c5 follow k4/c4 (``SYMMETRIC_LEGS``)
ELEMENT_OF_STIFFNESS = {"k1": "neck", "k2": "spine", "k3": "hip", "k4": "foot", "k6": "seat"}
#: each element of the base model and its (stiffness, damping) parameters in ``posture.vibration.FiveDOF``
ELEMENT_PARAMS = {e: (k, "c" + k[1:]) for k, e in ELEMENT_OF_STIFFNESS.items()}
#: stature_m, mass_kg, sex when the measurement does not say
DEFAULT_BODY = (DEFAULT_SUBJECT.stature_m, DEFAULT_SUBJECT.mass_kg, DEFAULT_SUBJECT.sex)
SOFTENING_LINKS = ("spine", "hip", "seat")
#: the effects whose model changes with the excitation magnitude (judged also by rule 3c of the verdict)
VARIES_WITH_MAGNITUDE = ("softening",)
REFIT_FACTOR = 4.0  # the refit may scale each k and c by 1/4 ... 4
REFIT_PRIOR_SD = 0.5  # prior sd of the refit's log multipliers (a body differs from the default by ~x1.6)
HEAD_GYRATION_M = 0.08  # head radius of gyration about the neck pivot (pitch candidate)
HEAD_X_ARM_M = 0.10  # height of the head accelerometer above the pitch pivot
SHOULDER_HZ, SHOULDER_ZETA = 6.0, 0.3  # arms on the shoulders (hands_wheel candidate)
TINY = 1e-3  # floor added to magnitudes before the log (a model may predict exactly 0 cross-axis)
#: smallest transmissibility a next measurement could resolve (judging unmeasured outputs)
DETECTION_FLOOR = 0.05
#: with one condition, the frequency range is held out in this many contiguous bands
N_FREQUENCY_BLOCKS = 4
#: with several conditions, the lowest and highest share of the log-frequency range is also held out
EDGE_FRACTION = 0.2
DISCREPANCY_CENTRES = 12
DISCREPANCY_SCALE = 0.3  # prior sd of the discrepancy weights (log magnitude)


@dataclass(frozen=True)
class BaseBody:
    """The project's 5-DOF model of one body: masses (kg) and element (k N/m, c N s/m) values."""

    masses: Mapping[str, float]
    elements: Mapping[str, tuple[float, float]]


def base_model(stature_m: float, mass_kg: float, sex: str = "male") -> LumpedModel:
    """``posture.vibration.FiveDOF`` of the body: masses from its segments, the default k and c."""
    return FiveDOF.for_subject(Subject(stature_m, mass_kg, sex))


def base_body(stature_m: float, mass_kg: float, sex: str = "male") -> BaseBody:
    """Masses and element values of :func:`base_model`."""
    model = base_model(stature_m, mass_kg, sex)
    return BaseBody(dict(model.masses), {e: (model.params[k], model.params[c]) for e, (k, c) in ELEMENT_PARAMS.items()})


ELEMENTS = tuple(ELEMENT_PARAMS)
#: the base model's parameters k1..k6, c1..c6 and the element each follows (k5/c5 tie to k4/c4)
_ELEMENT_OF_PARAM = {p: ELEMENT_OF_STIFFNESS[SYMMETRIC_LEGS.get(k, k)]
                     for k in (lk.k for lk in FIVEDOF_LINKS) for p in (k, "c" + k[1:])}
_HEAD, _TORSO, _LOWER = BODY.index("head"), BODY.index("torso"), BODY.index("lower_torso")
#: stiffness parameters that soften with the excitation magnitude
_SOFT = tuple(p for p, e in _ELEMENT_OF_PARAM.items() if e in SOFTENING_LINKS and p.startswith("k"))
_SOFT_DAMPING = tuple("c" + p[1:] for p in _SOFT)


def _kelvin(m: np.ndarray, f_hz: np.ndarray, zeta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    k = m * (2 * np.pi * f_hz) ** 2
    return k, 2 * zeta * np.sqrt(k * m)


# --- candidate augmentations of the base LumpedModel -----------------------------------------------
# Each effect: the augmented topology (built once per body, its new parameters at placeholder values)
# and a function of the base model's parameter values (B, 12) and masses (B, 5), the effect's own
# parameters p (B, q) and the excitation ratio, giving the augmented model's new parameter values
# {name: (B,)} and masses {name: (B,)} (masses taken from a base mass are given again, reduced).

_NEW = 1.0  # placeholder value of a new parameter in the topology (every set is given when evaluated)


def _softening_topology(base: LumpedModel) -> LumpedModel:
    return base


def _softening(params, masses, p, ratio):
    return ({q: params[q] * ratio ** -p[:, 0] for q in _SOFT} | {q: params[q] * ratio ** -p[:, 1] for q in _SOFT_DAMPING},
            {})


def _backrest_topology(base: LumpedModel) -> LumpedModel:
    return base.augmented(links=[Link("torso", SEAT, "k_backrest", "c_backrest", "backrest")],
                          params={"k_backrest": _NEW, "c_backrest": _NEW})


def _backrest(params, masses, p, ratio):
    return {"k_backrest": 10 ** p[:, 0], "c_backrest": 10 ** p[:, 1]}, {}


def _viscera_topology(base: LumpedModel) -> LumpedModel:
    return base.augmented(masses={"viscera": _NEW}, links=[Link("viscera", "lower_torso", "k_viscera", "c_viscera", "viscera")],
                          params={"k_viscera": _NEW, "c_viscera": _NEW})


def _viscera(params, masses, p, ratio):
    mv = p[:, 0] * masses["lower_torso"]
    kv, cv = _kelvin(mv, p[:, 1], p[:, 2])
    return {"k_viscera": kv, "c_viscera": cv}, {"lower_torso": masses["lower_torso"] - mv, "viscera": mv}


def _cushion_topology(base: LumpedModel) -> LumpedModel:
    # the seat link now holds the lower torso on the cushion; the cushion sits on the seat pan
    return base.augmented(masses={"cushion": _NEW},
                          replace_links={"seat": Link("lower_torso", "cushion", "k6", "c6", "cushion_top")},
                          links=[Link("cushion", SEAT, "k_cushion", "c_cushion", "seat")],
                          params={"k_cushion": _NEW, "c_cushion": _NEW})


def _cushion(params, masses, p, ratio):
    return {"k_cushion": 10 ** p[:, 1], "c_cushion": 10 ** p[:, 2]}, {"cushion": p[:, 0]}


def _head_pitch_topology(base: LumpedModel) -> LumpedModel:
    # neck stretch = z_head - z_torso - e * theta; the pitch spring holds theta against the vehicle
    neck = next(lk for lk in base.links if lk.label == "neck")
    return base.augmented(masses={"head_pitch": _NEW}, rotations=("head_pitch",),
                          replace_links={"neck": Link(neck.a, neck.b, neck.k, neck.c, "neck",
                                                      coupling=(("head_pitch", "pitch_eccentricity_m"),))},
                          links=[Link("head_pitch", GROUND, "k_pitch", "c_pitch", "pitch")],
                          params={"k_pitch": _NEW, "c_pitch": _NEW, "pitch_eccentricity_m": 0.0})


def _head_pitch(params, masses, p, ratio):
    j = masses["head"] * HEAD_GYRATION_M ** 2
    kp, cp = _kelvin(j, p[:, 0], p[:, 2])
    return {"k_pitch": kp, "c_pitch": cp, "pitch_eccentricity_m": p[:, 1]}, {"head_pitch": j}


def _hands_wheel_topology(base: LumpedModel) -> LumpedModel:
    return base.augmented(masses={"arms": _NEW},
                          links=[Link("arms", "torso", "k_shoulder", "c_shoulder", "shoulder"),
                                 Link("arms", SEAT, "k_wheel", "c_wheel", "wheel")],
                          params={"k_shoulder": _NEW, "c_shoulder": _NEW, "k_wheel": _NEW, "c_wheel": _NEW})


def _hands_wheel(params, masses, p, ratio):
    ma = p[:, 0] * masses["torso"]
    ks, cs = _kelvin(ma, np.full(len(p), SHOULDER_HZ), np.full(len(p), SHOULDER_ZETA))
    return ({"k_shoulder": ks, "c_shoulder": cs, "k_wheel": 10 ** p[:, 1], "c_wheel": 10 ** p[:, 2]},
            {"torso": masses["torso"] - ma, "arms": ma})


#: effect -> (topology from the base model, parameter values and masses of a parameter set)
AUGMENTATIONS: dict[str, tuple[Callable, Callable]] = {
    "softening": (_softening_topology, _softening),
    "backrest": (_backrest_topology, _backrest),
    "viscera": (_viscera_topology, _viscera),
    "cushion": (_cushion_topology, _cushion),
    "head_pitch": (_head_pitch_topology, _head_pitch),
    "hands_wheel": (_hands_wheel_topology, _hands_wheel),
}


#: name -> (parameter names, x0, lower, upper, further starts)
EFFECTS: dict[str, tuple[tuple[str, ...], list, list, list, list]] = {
    "softening": (("softening_exponent", "damping_exponent"), [0.0, 0.0], [0.0, -0.5], [1.0, 1.0], []),
    "backrest": (("log10_k_backrest_n_per_m", "log10_c_backrest_ns_per_m"),
                 [2.5, 1.5], [1.0, 0.5], [5.5, 4.0], [[4.3, 2.8]]),
    "viscera": (("viscera_fraction", "viscera_hz", "viscera_zeta"),
                [0.03, 9.0, 0.3], [0.01, 4.0, 0.05], [0.4, 18.0, 0.5], [[0.25, 6.5, 0.3], [0.25, 12.0, 0.3]]),
    "cushion": (("cushion_kg", "log10_k_cushion_n_per_m", "log10_c_cushion_ns_per_m"),
                [0.3, 6.3, 2.5], [0.05, 4.0, 1.5], [12.0, 6.5, 4.0], [[4.0, 5.0, 3.0]]),
    "head_pitch": (("pitch_hz", "pitch_eccentricity_m", "pitch_zeta"),
                   [3.0, 0.002, 0.3], [0.8, 0.0, 0.05], [12.0, 0.12, 0.9], [[2.5, 0.04, 0.3], [6.0, 0.04, 0.3]]),
    "hands_wheel": (("arm_fraction", "log10_k_wheel_n_per_m", "log10_c_wheel_ns_per_m"),
                    [0.03, 2.5, 1.5], [0.01, 1.0, 0.5], [0.35, 5.5, 4.0], [[0.15, 4.0, 2.5]]),
}
BASE_PARAMS = tuple(f"log_{q}_{n}" for q in ("k", "c") for n in ELEMENTS)


# --- measurement --------------------------------------------------------------------------------

def read_measurement(path: str | Path) -> pd.DataFrame:
    """Read and check a long-form transmissibility CSV; fill the optional columns.

    Raises
    ------
    GapError
        The file is missing or unreadable, a required column is absent, or a value is invalid.
    """
    path = Path(path)
    if not path.is_file():
        raise GapError(f"{path}: no such file. Give the measured transmissibility CSV.")
    try:
        table = pd.read_csv(path, comment="#", dtype=str)  # cells as the file wrote them, for the messages
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise GapError(f"{path}: not a readable CSV ({reading_error(exc)}). Export the measurement as comma-separated "
                       "text.") from exc
    return check_measurement(table, where=str(path))


def check_measurement(table: pd.DataFrame, *, where: str = "measurement") -> pd.DataFrame:
    """Validate a measurement table and fill the optional columns with their defaults."""
    missing = [c for c in ("frequency_hz", "magnitude") if c not in table.columns]
    if missing:
        raise GapError(f"{where}: missing column(s) {', '.join(missing)}; found {', '.join(map(str, table.columns))}."
                       + (separator_hint(table.columns) or " The CSV needs frequency_hz and magnitude (long form, one "
                          "row per frequency and output)."))
    if table.empty:
        raise GapError(f"{where}: no measurement rows (only the header). Give one row per frequency and output.")
    t = table.copy()
    if "output" not in t:
        t["output"] = "head_z"
    t["output"] = t["output"].astype(str).str.strip()
    unknown = sorted(set(t["output"]) - set(OUTPUTS))
    if unknown:
        raise GapError(f"{where}: unknown output(s) {', '.join(unknown)}. Use one of {', '.join(OUTPUTS)}.")
    for col in ("frequency_hz", "magnitude"):
        v = pd.to_numeric(t[col], errors="coerce")
        bad = ~np.isfinite(v) | (v <= 0)
        if bad.any():
            row = int(np.flatnonzero(bad.to_numpy())[0])
            cell = t[col].iloc[row]
            shown = "is empty" if pd.isna(cell) else f"={str(cell)!r} is not a positive number"
            raise GapError(f"{where} row {row + 2}: {col}{' ' if pd.isna(cell) else ''}{shown}. "
                           f"Remove the row or fix the value.")
        t[col] = v.astype(float)
    if t["frequency_hz"].nunique() < 2:
        raise GapError(f"{where}: one frequency only ({t['frequency_hz'].iloc[0]:g} Hz); the diagnosis compares the "
                       "models across frequencies. Measure a sweep (at least two frequencies, better a dozen).")
    if "phase_deg" in t:
        t["phase_deg"] = pd.to_numeric(t["phase_deg"], errors="coerce")
    n_values = len(t) + (int(t["phase_deg"].notna().sum()) if "phase_deg" in t else 0)
    if n_values <= len(BASE_PARAMS):  # as 'vibration fit' refuses (a walkthrough: 0.5 and 0.75 Hz gave "no gap")
        raise GapError(f"{where}: {n_values} measured values (magnitudes and phases at {t['frequency_hz'].nunique()} "
                       f"frequencies) cannot determine the base body's {len(BASE_PARAMS)} stiffnesses and dampings, so no "
                       "gap can be judged. Measure a sweep (a dozen frequencies or more, 0.5-20 Hz).")
    try:
        t = with_magnitude_conditions(t, where)
    except VibrationError as exc:
        raise GapError(str(exc)) from None
    for col, default in (("condition", "all"), ("accel_rms_ms2", np.nan)):
        if col not in t:
            t[col] = default
    t["condition"] = t["condition"].astype(str)  # accel_rms_ms2 is numeric already (with_magnitude_conditions)
    for col in ("stature_m", "mass_kg"):
        if col in t:
            values = pd.to_numeric(t[col], errors="coerce").dropna().unique()
            if len(values) > 1:
                raise GapError(f"{where}: several {col} values ({', '.join(map(str, values))}); "
                               "the diagnosis is per subject. Split the file by subject.")
    for col, what in (("stature_m", "stature in metres"), ("mass_kg", "mass in kilograms")):
        if col in t and t[col].notna().any() and _first_number(t, col) is None:
            raise GapError(f"{where}: {col}={str(t[col].dropna().iloc[0])!r} is not a number. Give the subject's "
                           f"{what}, or leave the column out.")
    if "mass_kg" in t and t["mass_kg"].notna().any() and not 30 <= _first_number(t, "mass_kg") <= 250:
        raise GapError(f"{where}: mass_kg={t['mass_kg'].dropna().iloc[0]} is outside 30-250 kg. Mass is in kilograms.")
    if "stature_m" in t and t["stature_m"].notna().any():
        from skeletons.types import check_body

        h, m = _first_number(t, "stature_m"), _first_number(t, "mass_kg")
        try:
            check_body(float("nan") if h is None else h, DEFAULT_BODY[1] if m is None else m, where=where)
        except PostureError as exc:
            raise GapError(str(exc)) from None
    return t


def _noise_sd(values: pd.Series, keys: list[str], t: pd.DataFrame) -> tuple[np.ndarray, str]:
    """Per-group mean and its sd: pooled repeat spread, else the roughness of each curve."""
    groups = t.groupby(keys, sort=True)[values.name]
    n = groups.count()
    if (n >= 2).any():
        var = groups.var(ddof=1)[n >= 2]
        pooled = math.sqrt(float(np.average(var, weights=n[n >= 2] - 1)))
        return np.maximum(pooled, 1e-4) / np.sqrt(n.to_numpy()), "repeats"
    mean = groups.mean().reset_index()
    d2 = mean.groupby(keys[:-1], sort=True)[values.name].transform(lambda s: s.diff().diff())
    # white noise of sd s gives second differences of sd s*sqrt(6); the median resists resonance curvature
    rough = float(np.nanmedian(np.abs(d2))) / (0.6745 * math.sqrt(6)) if np.isfinite(d2).any() else 0.02
    return np.full(len(mean), max(rough, 1e-4)), "curve roughness (no repeats)"


def summarise(table: pd.DataFrame) -> tuple[pd.DataFrame, str]:
    """Average repeats: one row per condition, output and frequency with ``log_mag``, ``log_mag_sd``
    and, when phase was measured, ``phase_rad``, ``phase_sd``; and where the noise came from."""
    t = table.copy()
    t["log_mag"] = np.log(t["magnitude"] + TINY)
    keys = ["condition", "output", "frequency_hz"]
    out = t.groupby(keys, sort=True).agg(log_mag=("log_mag", "mean"), accel_rms_ms2=("accel_rms_ms2", "first"))
    out = out.reset_index()
    out["log_mag_sd"], noise = _noise_sd(t["log_mag"], keys, t)
    if "phase_deg" in t and t["phase_deg"].notna().any():
        t["phase_rad"] = np.deg2rad(t["phase_deg"])
        ph = t.dropna(subset=["phase_rad"])
        # circular mean, so repeats near +-180 deg do not cancel
        mean = ph.groupby(keys, sort=True)["phase_rad"].apply(lambda s: float(np.angle(np.exp(1j * s).mean())))
        sd, _ = _noise_sd(ph["phase_rad"], keys, ph)
        phase = pd.DataFrame({"phase_rad": mean.to_numpy(), "phase_sd": sd}, index=mean.index)
        out = out.merge(phase.reset_index(), on=keys, how="left")
    return out, noise


# --- the domain -----------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class VibrationCase:
    """A measurement made ready for the engine, with the models it compares."""

    rows: pd.DataFrame  # summarise() output, one row per condition/output/frequency
    freq_hz: np.ndarray  # (F,) union grid
    conditions: tuple[str, ...]
    accel_ratio: np.ndarray  # (C,) a_rms / geometric mean, 1 when unknown
    body: BaseBody
    problem: Problem
    notes: tuple[str, ...]
    models: Mapping[str, LumpedModel]  # ``base_refit`` and each effect: the augmented topology
    body_notes: tuple[str, ...] = ()  # of ``notes``, the body assumed or taken (said on screen too)

    def responses(self, name: str, xs: np.ndarray, condition: int = 0,
                  freq_hz: np.ndarray | None = None) -> np.ndarray:
        """Responses (B, outputs, F) of model ``name`` (``base_refit`` or an effect), parameter rows xs (B, P).

        A row holds the log multipliers of each element's k and c (``BASE_PARAMS``), then the
        effect's own parameters; the augmented ``LumpedModel`` of ``models[name]`` is solved for
        all rows at once (``LumpedModel.responses``).
        """
        xs = np.atleast_2d(xs)
        nb = len(ELEMENTS)
        model = self.models[name]
        values = {q: self.body.elements[e][0 if q.startswith("k") else 1]
                  * np.exp(xs[:, ELEMENTS.index(e) + (0 if q.startswith("k") else nb)])
                  for q, e in _ELEMENT_OF_PARAM.items()}
        masses = {d: np.full(len(xs), self.body.masses[d]) for d in BODY}
        if name != BASE:
            new_values, new_masses = AUGMENTATIONS[name][1](values, masses, xs[:, 2 * nb:], self.accel_ratio[condition])
            values, masses = {**values, **new_values}, {**masses, **new_masses}
        t, am = model.responses(self.freq_hz if freq_hz is None else freq_hz,
                                np.column_stack([values[q] for q in model.param_names]),
                                np.column_stack([masses[m] for m in model.mass_names]), through=["seat"])
        out = np.zeros((len(xs), len(OUTPUTS), t.shape[1]), complex)
        for d in BODY:
            out[:, OUTPUTS.index(f"{d}_z")] = t[:, :, model.mass_names.index(d)]
        if "head_pitch" in model.mass_names:
            out[:, OUTPUTS.index("head_x")] = HEAD_X_ARM_M * t[:, :, model.mass_names.index("head_pitch")]
        out[:, OUTPUTS.index("apparent_mass")] = am
        return out

    def curves(self, name: str, x: np.ndarray, condition: int = 0,
               freq_hz: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Complex response of every output, on ``freq_hz`` (default: the measured grid)."""
        r = self.responses(name, x, condition, freq_hz)[0]
        return {o: r[i] for i, o in enumerate(OUTPUTS)}

    def response_array(self, name: str, xs: np.ndarray) -> np.ndarray:
        """Responses (B, conditions, outputs, F) of model ``name`` for parameter rows ``xs`` (B, P)."""
        if name == "softening":
            return np.stack([self.responses(name, xs, c) for c in range(len(self.conditions))], axis=1)
        return np.repeat(self.responses(name, xs)[:, None], len(self.conditions), axis=1)


def _single(batched: Callable[[np.ndarray], np.ndarray]) -> Callable[[np.ndarray], np.ndarray]:
    return lambda x: batched(np.asarray(x)[None])[0]


def _rows_index(rows: pd.DataFrame, freq: np.ndarray, conditions: tuple[str, ...]) -> tuple[np.ndarray, ...]:
    ci = np.array([conditions.index(c) for c in rows["condition"]])
    oi = np.array([OUTPUTS.index(o) for o in rows["output"]])
    fi = np.searchsorted(freq, rows["frequency_hz"].to_numpy())
    return ci, oi, fi


def _measured_body(table: pd.DataFrame) -> tuple[tuple[float, float, str], list[str]]:
    """(stature_m, mass_kg, sex) of the measured subject, defaults where the table does not say; notes."""
    body, notes = [], []
    for col, default, unit in zip(("stature_m", "mass_kg"), DEFAULT_BODY, ("m", "kg")):
        v = _first_number(table, col)
        body.append(default if v is None else v)
        if v is None:
            notes.append(f"no {col} column: assumed {default:g} {unit}")
    sex = str(table["sex"].iloc[0]) if "sex" in table else DEFAULT_BODY[2]
    if "sex" not in table:
        notes.append(f"no sex column: assumed {sex}")
    notes.append(f"base model: posture.vibration.FiveDOF for {body[0]:g} m, {body[1]:g} kg, {sex}")
    return (body[0], body[1], sex), notes


def _first_number(table: pd.DataFrame, col: str) -> float | None:
    """The first numeric cell of ``col`` (the subject's stature or mass), or None (no column, no number)."""
    v = pd.to_numeric(table[col], errors="coerce").dropna() if col in table else ()
    return float(v.iloc[0]) if len(v) else None


def _places(rows: pd.DataFrame, freq: np.ndarray) -> tuple[list[dict], np.ndarray]:
    """Where a gap can lie: (octave band, output) places, and the place of each row."""
    edges = 2.0 ** np.arange(math.floor(math.log2(freq[0])), math.ceil(math.log2(freq[-1])) + 1)
    if len(edges) < 2:
        edges = np.array([freq[0], freq[-1] * 1.0001])
    band = np.clip(np.searchsorted(edges, rows["frequency_hz"].to_numpy(), side="right") - 1, 0, len(edges) - 2)
    places, place_of = [], {}
    place_rows = []
    for b, o in zip(band, rows["output"]):
        key = (int(b), o)
        if key not in place_of:
            place_of[key] = len(places)
            # the octave's part that was measured: a 16-32 Hz octave of data ending at 20 Hz reads 16-20 Hz
            places.append({"band_hz": [float(max(edges[b], freq[0])), float(min(edges[b + 1], freq[-1]))], "output": o})
        place_rows.append(place_of[key])
    return places, np.array(place_rows)


def _discrepancy_basis(rows: pd.DataFrame, freq: np.ndarray, channel: np.ndarray, phase_rows: np.ndarray,
                       log_ratio: np.ndarray) -> np.ndarray:
    """Smooth bumps in log frequency per output channel, for the magnitude rows then the phase rows;
    with several excitation magnitudes the same bumps again times log(a / a_mean), so the free term
    can also follow a gap that grows with the magnitude."""
    centres = np.linspace(math.log(freq[0]), math.log(freq[-1]), DISCREPANCY_CENTRES)
    width = (centres[1] - centres[0]) if DISCREPANCY_CENTRES > 1 else 1.0
    bump = np.exp(-0.5 * ((np.log(rows["frequency_hz"].to_numpy())[:, None] - centres) / width) ** 2)
    n_ch, k = len(OUTPUTS), DISCREPANCY_CENTRES
    terms = [np.ones(len(rows))] + ([log_ratio] if np.ptp(log_ratio) > 0 else [])
    blocks = []
    for t, factor in enumerate(terms):
        mag = np.zeros((len(rows), 2 * n_ch * k))
        for j in range(len(rows)):
            mag[j, channel[j] * k:(channel[j] + 1) * k] = bump[j] * factor[j]
        ph = np.zeros((len(phase_rows), mag.shape[1]))
        for r, j in enumerate(phase_rows):
            s = (n_ch + channel[j]) * k
            ph[r, s:s + k] = bump[j] * factor[j]
        blocks.append(np.vstack([mag, ph]))
    basis = np.hstack(blocks)
    return basis[:, np.abs(basis).sum(axis=0) > 0]


def _folds(rows: pd.DataFrame, freq: np.ndarray, conditions: tuple[str, ...],
           ci: np.ndarray) -> tuple[list[tuple[str, np.ndarray]], np.ndarray, str]:
    """Held-out folds of the magnitude rows: every whole condition (magnitude) and the two edge bands
    (extrapolation, not interpolation between neighbours); with one condition, contiguous bands.
    Also the default part of each row and a note."""
    logf = np.log(rows["frequency_hz"].to_numpy())
    lo, hi = math.log(freq[0]), math.log(freq[-1])
    if len(conditions) >= 2:
        folds = [(f"condition {c}", ci == i) for i, c in enumerate(conditions)]
        cut_lo, cut_hi = lo + EDGE_FRACTION * (hi - lo), hi - EDGE_FRACTION * (hi - lo)
        for name, test in ((f"band below {math.exp(cut_lo):.3g} Hz", logf <= cut_lo + 1e-9),
                           (f"band above {math.exp(cut_hi):.3g} Hz", logf >= cut_hi - 1e-9)):
            if test.any() and not test.all():
                folds.append((name, test))
        return folds, ci, (f"held out: each of {len(conditions)} conditions, and the lowest and highest "
                           f"{100 * EDGE_FRACTION:.0f} % of the log-frequency range (extrapolation)")
    band = np.minimum(((logf - lo) / max(hi - lo, 1e-12) * N_FREQUENCY_BLOCKS).astype(int), N_FREQUENCY_BLOCKS - 1)
    folds = []
    for b in range(N_FREQUENCY_BLOCKS):
        test = band == b
        if test.any() and not test.all():
            f_lo, f_hi = math.exp(lo + b * (hi - lo) / N_FREQUENCY_BLOCKS), math.exp(lo + (b + 1) * (hi - lo) / N_FREQUENCY_BLOCKS)
            folds.append((f"band {f_lo:.3g}-{f_hi:.3g} Hz", test))
    return folds, band, (f"held out: {len(folds)} contiguous frequency bands, one at a time (the outer two are "
                         "extrapolation)")


def vibration_case(table: pd.DataFrame, *, effects: tuple[str, ...] | None = None) -> VibrationCase:
    """Build the engine problem for a checked measurement table (see :func:`check_measurement`)."""
    rows, noise = summarise(table)
    notes = [f"noise floor from {noise}"]
    freq = np.unique(rows["frequency_hz"].to_numpy())
    conditions = tuple(sorted(rows["condition"].unique()))
    accel = rows.groupby("condition")["accel_rms_ms2"].first().reindex(list(conditions)).to_numpy(float)
    if np.all(np.isfinite(accel)) and len(np.unique(accel)) > 1:
        ratio = accel / math.exp(float(np.mean(np.log(accel))))
    else:
        ratio = np.ones(len(conditions))
    (stature_m, mass_kg, sex), body_notes = _measured_body(table)
    notes += body_notes
    ci, oi, fi = _rows_index(rows, freq, conditions)
    has_phase = "phase_rad" in rows and rows["phase_rad"].notna().any()
    phase_rows = np.flatnonzero(rows["phase_rad"].notna().to_numpy()) if has_phase else np.array([], int)

    if effects is None:
        effects = tuple(e for e in EFFECTS if e != "softening" or len(np.unique(ratio)) > 1)
        if "softening" not in effects:
            notes.append("one excitation magnitude: softening is not testable and was left out")
    measured = tuple(o for o in OUTPUTS if o in set(rows["output"]))

    folds, part_rows, fold_note = _folds(rows, freq, conditions, ci)
    notes.append(fold_note)
    places, place_rows = _places(rows, freq)

    # rows of the problem: log magnitudes, then phases
    log_mag = rows["log_mag"].to_numpy()
    sigma = rows["log_mag_sd"].to_numpy()
    phase = rows["phase_rad"].to_numpy()[phase_rows] if has_phase else np.array([])
    sigma_all = np.concatenate([sigma, rows["phase_sd"].to_numpy()[phase_rows] if has_phase else []])

    basis = _discrepancy_basis(rows, freq, oi, phase_rows, np.log(ratio)[ci])
    # the same bumps without the magnitude terms: a gap every magnitude shares (rule 3c, posture.gap.verdict)
    condition_free = (_discrepancy_basis(rows, freq, oi, phase_rows, np.zeros(len(rows)))
                      if np.ptp(np.log(ratio)) > 0 else None)

    case_box: dict[str, VibrationCase] = {}

    def residuals_for(name: str) -> Callable[[np.ndarray], np.ndarray]:
        def residuals(xs: np.ndarray) -> np.ndarray:
            t = case_box["case"].response_array(name, np.atleast_2d(xs))[:, ci, oi, fi]
            r_mag = np.log(np.abs(t) + TINY) - log_mag
            if not has_phase:
                return r_mag
            r_ph = np.angle(t[:, phase_rows] * np.exp(-1j * phase))
            return np.concatenate([r_mag, r_ph], axis=1)
        return residuals

    unmeasured = tuple(o for o in OUTPUTS if o not in measured)

    def predict_for(name: str) -> Callable[[np.ndarray], dict[str, np.ndarray]]:
        def predict(x: np.ndarray) -> dict[str, np.ndarray]:
            out = case_box["case"].curves(name, x, 0)
            return {o: np.log(np.abs(out[o]) + DETECTION_FLOOR) for o in unmeasured}
        return predict

    nb = 2 * len(ELEMENTS)
    lim = math.log(REFIT_FACTOR)
    prior = np.full(nb, REFIT_PRIOR_SD)
    base = Candidate(BASE, BASE_PARAMS, np.zeros(nb), np.full(nb, -lim), np.full(nb, lim),
                     _single(residuals_for(BASE)), predict_for(BASE), residuals=residuals_for(BASE), prior_sd=prior)
    cands = []
    for e in effects:
        names, x0, lo, hi, starts = EFFECTS[e]
        cands.append(Candidate(e, BASE_PARAMS + names, np.concatenate([base.x0, x0]),
                               np.concatenate([base.lower, lo]), np.concatenate([base.upper, hi]),
                               _single(residuals_for(e)), predict_for(e), tuple(np.array(s, float) for s in starts),
                               residuals=residuals_for(e), prior_sd=np.r_[prior, np.full(len(x0), np.inf)],
                               varies_with_condition=e in VARIES_WITH_MAGNITUDE))
    part = np.concatenate([part_rows, part_rows[phase_rows]])
    place = np.concatenate([place_rows, place_rows[phase_rows]])
    folds = tuple((name, np.concatenate([test, test[phase_rows]])) for name, test in folds)
    problem = Problem(
        domain="vibration", metric="rms_log_magnitude" + ("_and_phase_rad" if has_phase else ""),
        sigma=sigma_all, part=part, place=place, places=tuple(places), base=base, candidates=tuple(cands),
        discrepancy_basis=basis, discrepancy_scale=DISCREPANCY_SCALE,
        unmeasured_sigma=float(np.sqrt(np.mean(sigma ** 2))) if unmeasured else 0.0,
        labels={"measured": measured, "unmeasured": unmeasured}, folds=folds, condition_free_basis=condition_free,
        condition_folds=tuple(f"condition {c}" for c in conditions) if condition_free is not None else (),
    )
    base_lumped = base_model(stature_m, mass_kg, sex)
    models = {BASE: base_lumped} | {e: AUGMENTATIONS[e][0](base_lumped) for e in effects}
    case = VibrationCase(rows, freq, conditions, ratio, base_body(stature_m, mass_kg, sex), problem, tuple(notes), models,
                         tuple(body_notes))
    case_box["case"] = case
    return case

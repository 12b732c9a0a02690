"""The project's 5-DOF seated-human model, with masses from the subject's segment table.

Topology (``FIVEDOF_LINKS``; base = seat pan and floor, both moving with z0; the derivation
from the source study's statements and the readings rejected: docs/vibration_model.md)::

    head -(k1,c1 neck)- torso -(k2,c2 spine)- lower_torso -(k6,c6 seat)- base
                                     |-(k3,c3 hip)- leg_l -(k4,c4 floor)- base
                                     |-(k3,c3 hip)- leg_r -(k5,c5 floor)- base

Bounds of the source study (``BOUNDS``, N/m and N s/m): 50 <= c_i <= 100 000, k1, k4, k5, k6 >= 0
(``K_MAX_NM`` is only the optimiser's ceiling), 50 000 <= k2, k3 <= 300 000.

Masses (``masses_for``): from the subject's segment table, de Leva 1996 for the general
population (``MASS_MAP``, skeleton segments), GB/T 17245-2004 Table 6 for
``population="chinese"`` (``GBT_MASS_MAP``, the standard's segments, ``data/reference/gbt17245_segments.csv``):

- head        <- head and neck (de Leva "Head 2", C7 to vertex; GB/T head-neck, vertex to cervicale)
- torso       <- thorax + both arms (the arms hang on the shoulders; hands on the lap or wheel
  move with the upper body); GB/T upper trunk (cervicale-substernale) + arms
- lower_torso <- lumbar + pelvis (GB/T lower trunk, substernale-perineum) + the proximal half of
  each thigh (the part resting on the cushion moves with the pelvis)
- leg_l/leg_r <- the distal half of that thigh + shank + foot (carried by the knee and the floor)

The half-thigh split is a modelling assumption, not a measured fraction. The masses add up
to the subject's mass, so the apparent mass at low frequency is the whole body.

Stiffness and damping scale with body mass (``default_params``): ``data/vibration/fivedof_default.csv``
stores them per kg, identified by ``posture.vibration.calibration.fit_default_params`` on the
ISO 5982 mean seat-to-head transmissibility, which the standard gives as one curve for 56-90 kg,
and on Fairley & Griffin's normalised apparent mass ("remarkably similar when normalized with
respect to sitting weight"). Outside 56-90 kg a body keeps the values of the nearest edge of
that range (``parameter_mass_kg``), so the study's bounds hold for every body.
Excitation magnitude: ``posture.vibration.magnitude.at_magnitude``.
"""
from __future__ import annotations

from types import MappingProxyType
from typing import Mapping

import numpy as np
import pandas as pd

from skeletons.anthropometry import segment_table
from skeletons.datafiles import data_path, read_reference
from skeletons.errors import VibrationError
from skeletons.types import Subject

from .biodynamics import ISO5982_MASS_KG
from .model import BASE, Link, LumpedModel

MASS_NAMES: tuple[str, ...] = ("head", "torso", "lower_torso", "leg_l", "leg_r")

#: fraction of the proximal thigh carried by the seat cushion (with the lower torso)
THIGH_ON_SEAT = 0.5

#: model mass <- {de Leva skeleton segment: fraction of that segment's mass}
MASS_MAP: dict[str, dict[str, float]] = {
    "head": {"head": 1.0},
    "torso": {"thorax": 1.0, "upper_arm_l": 1.0, "upper_arm_r": 1.0, "forearm_l": 1.0,
              "forearm_r": 1.0, "hand_l": 1.0, "hand_r": 1.0},
    "lower_torso": {"lumbar": 1.0, "pelvis": 1.0, "thigh_l": THIGH_ON_SEAT, "thigh_r": THIGH_ON_SEAT},
    **{f"leg_{s}": {f"thigh_{s}": 1.0 - THIGH_ON_SEAT, f"shank_{s}": 1.0, f"foot_{s}": 1.0} for s in "lr"},
}

#: model mass <- {GB/T 17245-2004 segment: how many of that segment (one side of a bilateral one)}
GBT_MASS_MAP: dict[str, dict[str, float]] = {
    "head": {"head_neck": 1.0},
    "torso": {"trunk_upper": 1.0, "upperarm": 2.0, "forearm": 2.0, "hand": 2.0},
    "lower_torso": {"trunk_lower": 1.0, "thigh": 2.0 * THIGH_ON_SEAT},
    **{f"leg_{s}": {"thigh": 1.0 - THIGH_ON_SEAT, "shank": 1.0, "foot": 1.0} for s in "lr"},
}

FIVEDOF_LINKS: tuple[Link, ...] = (
    Link("head", "torso", "k1", "c1", "neck"),
    Link("torso", "lower_torso", "k2", "c2", "spine"),
    *(Link("lower_torso", f"leg_{s}", "k3", "c3", f"hip_{s}") for s in "lr"),
    Link("leg_l", BASE, "k4", "c4", "floor_l"),
    Link("leg_r", BASE, "k5", "c5", "floor_r"),
    Link("lower_torso", BASE, "k6", "c6", "seat"),
)

PARAM_NAMES: tuple[str, ...] = tuple(f"k{i}" for i in range(1, 7)) + tuple(f"c{i}" for i in range(1, 7))
#: unit of each parameter
UNITS: Mapping[str, str] = MappingProxyType({p: "N/m" if p[0] == "k" else "N s/m" for p in PARAM_NAMES})

#: the optimiser's ceiling for the stiffnesses the study bounds only from below (k >= 0), N/m
K_MAX_NM = 2.0e6
#: identification bounds of the source study, exactly: 50 <= c_i <= 1e5 N s/m, k1, k4, k5, k6 >= 0,
#: 50 000 <= k2, k3 <= 300 000 N/m (the study writes 50-300 kN/m)
BOUNDS: Mapping[str, tuple[float, float]] = MappingProxyType({
    **{f"k{i}": (0.0, K_MAX_NM) for i in (1, 4, 5, 6)},
    **{f"k{i}": (5.0e4, 3.0e5) for i in (2, 3)},
    **{f"c{i}": (50.0, 1.0e5) for i in range(1, 7)},
})

#: identify(tie=...) for a symmetric body: the right leg follows the left
SYMMETRIC_LEGS: Mapping[str, str] = MappingProxyType({"k5": "k4", "c5": "c4"})

DEFAULT_SUBJECT = Subject(1.75, 75.0, "male", name="default adult")
DEFAULT_PARAMS_FILE = ("vibration", "fivedof_default.csv")
GBT_TABLE = "gbt17245_segments.csv"


def gbt_masses(subject: Subject) -> dict[str, float]:
    """The five masses (kg) from GB/T 17245-2004 Table 6 (relative masses, % of body mass, one side)."""
    table = read_reference(GBT_TABLE)
    code = {"male": "M", "female": "F"}[subject.sex]
    pct = table[table["sex"] == code].set_index("segment")["rel_mass_pct"]
    missing = sorted({s for parts in GBT_MASS_MAP.values() for s in parts} - set(pct.index))
    if missing:
        raise VibrationError(f"{GBT_TABLE}: no {code} rows for {', '.join(missing)}. Restore data/reference from the repository.")
    raw = {m: sum(n * pct[s] for s, n in parts.items()) for m, parts in GBT_MASS_MAP.items()}
    total = sum(raw.values())  # 99.99 (men) / 100.01 (women): rounding of the table, renormalised
    return {m: float(subject.mass_kg * v / total) for m, v in raw.items()}


def masses_for(subject: Subject) -> dict[str, float]:
    """The five masses (kg) of ``subject``: de Leva (``MASS_MAP``), or GB/T 17245-2004 for ``population="chinese"``."""
    if subject.population == "chinese":
        return gbt_masses(subject)
    seg = segment_table(subject)["mass_kg"]
    return {name: float(sum(frac * seg[s] for s, frac in parts.items())) for name, parts in MASS_MAP.items()}


def parameter_mass_kg(mass_kg: float) -> float:
    """Body mass the stiffness and damping are scaled to: the mass, held within ISO 5982's 56-90 kg."""
    return float(np.clip(mass_kg, *ISO5982_MASS_KG))


def default_table() -> pd.DataFrame:
    """``data/vibration/fivedof_default.csv``: per-kg values, identification report per parameter."""
    path = data_path(*DEFAULT_PARAMS_FILE)
    table = pd.read_csv(path, comment="#")
    missing = sorted(set(PARAM_NAMES) - set(table["param"]))
    if missing:
        raise VibrationError(f"{path}: no row for {', '.join(missing)}. Restore the file from the repository.")
    return table.set_index("param").loc[list(PARAM_NAMES)]


def default_params(mass_kg: float = DEFAULT_SUBJECT.mass_kg) -> dict[str, float]:
    """k1..k6 (N/m), c1..c6 (N s/m) of a body of ``mass_kg``: per-kg values times ``parameter_mass_kg``."""
    per_kg = default_table()["value_per_kg"]
    return {p: float(per_kg[p] * parameter_mass_kg(mass_kg)) for p in PARAM_NAMES}


class FiveDOF:
    """Builders of the 5-DOF model; the model itself is a plain ``LumpedModel``."""

    mass_names = MASS_NAMES
    links = FIVEDOF_LINKS
    bounds = BOUNDS

    @staticmethod
    def build(masses: dict[str, float], params: dict[str, float] | None = None, name: str = "5-DOF") -> LumpedModel:
        """The 5-DOF topology with these masses and parameters (default k/c for their total when omitted)."""
        return LumpedModel(masses, FIVEDOF_LINKS, params or default_params(sum(masses.values())), BOUNDS, name)

    @staticmethod
    def for_subject(subject: Subject, *, params: dict[str, float] | None = None,
                    accel_rms_ms2: float | None = None) -> LumpedModel:
        """The model of one body: masses from its segment table (its population's), default (or given) k and c.

        ``accel_rms_ms2``: the r.m.s. seat magnitude (m/s^2) the body responds at (it softens as
        the magnitude rises; ``magnitude.at_magnitude``); None = the ISO 5982 condition.

        Examples
        --------
        >>> from skeletons import Subject
        >>> model = FiveDOF.for_subject(Subject(1.62, 55.0, "female"))
        >>> model.name
        '5-DOF 1.62 m 55 kg female'
        >>> round(model.resonances()["head"].frequency_hz, 1)
        4.7
        """
        population = "" if subject.population == "deleva" else f" {subject.population}"
        model = FiveDOF.build(masses_for(subject), params,
                              name=f"5-DOF {subject.stature_m:g} m {subject.mass_kg:g} kg {subject.sex}{population}")
        if accel_rms_ms2 is None:
            return model
        from .magnitude import at_magnitude

        return at_magnitude(model, accel_rms_ms2)

    @staticmethod
    def default() -> LumpedModel:
        """The default adult (1.75 m, 75 kg, male) with the default k and c."""
        return FiveDOF.for_subject(DEFAULT_SUBJECT)

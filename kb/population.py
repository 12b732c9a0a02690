"""Accommodation: the share of a population whose predicted posture is comfortable, per angle.

The population is ANSUR II (data/anthropometry, 4082 men and 1986 women) unless another table
is given. Every body is queried in one call; its predicted angles are compared with the comfort
ranges of ``posture.comfort`` (consensus of data/reference/comfort_ranges.csv by default).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from scipy.special import ndtr  # standard normal CDF (scipy.stats costs seconds to import)

from posture.comfort import comfort_table
from skeletons.datafiles import data_path
from skeletons.errors import KnowledgeBaseError, PostureError
from skeletons.types import MASS_RANGE_KG, STATURE_RANGE_M, check_sex

from .query import KnowledgeBase

ANSUR_FILES = ("ANSUR_II_FEMALE_Public.csv", "ANSUR_II_MALE_Public.csv")
#: columns of the ``accommodation`` table
ACCOMMODATION_COLUMNS = ("angle", "low_deg", "high_deg", "share_inside", "share_below", "share_above",
                         "expected_share_inside", "n_bodies", "share_extrapolated")


def read_anthropometry(path: str | Path | None = None, *, sex: str | None = None) -> pd.DataFrame:
    """Bodies of a population: columns ``stature_m, mass_kg, sex``.

    Parameters
    ----------
    path : None for ANSUR II (both files); or a CSV with ``stature_m, mass_kg[, sex]`` or in
        ANSUR II form (``stature`` in mm, ``weightkg`` in tenths of a kg, ``Gender``)
    sex : keep only this sex

    Raises
    ------
    KnowledgeBaseError
        The file cannot be read or has neither column set.
    """
    paths = [data_path("anthropometry", f) for f in ANSUR_FILES] if path is None else [Path(path)]
    tables = []
    for p in paths:
        try:
            t = pd.read_csv(p, encoding="latin-1")  # ANSUR II male file is cp1252 (SOURCES.md)
        except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
            raise KnowledgeBaseError(f"{p}: cannot read the population table ({exc}). "
                                     "Give a CSV with stature_m, mass_kg and sex columns.") from None
        if {"stature_m", "mass_kg"} <= set(t.columns):
            body = t[["stature_m", "mass_kg"]].astype(float)
            body["sex"] = t["sex"] if "sex" in t.columns else ""
        elif {"stature", "weightkg"} <= set(t.columns):
            # ANSUR II units: stature in mm, weightkg in tenths of a kg (data/anthropometry/SOURCES.md)
            body = pd.DataFrame({"stature_m": t["stature"] / 1000.0, "mass_kg": t["weightkg"] / 10.0,
                                 "sex": t["Gender"] if "Gender" in t.columns else ""})
        else:
            raise KnowledgeBaseError(f"{p}: no stature_m and mass_kg columns (nor ANSUR II stature, weightkg). "
                                     "Give a CSV with stature_m, mass_kg and sex columns.")
        tables.append(body)
    out = pd.concat(tables, ignore_index=True)
    try:
        out["sex"] = [check_sex(s, where=str(paths[0])) if isinstance(s, str) and s else "" for s in out["sex"]]
        keep = None if sex is None else check_sex(sex, where="population")
    except PostureError as exc:
        raise KnowledgeBaseError(str(exc)) from None
    return out if keep is None else out[out["sex"] == keep].reset_index(drop=True)


def accommodation(kb: KnowledgeBase, bodies: pd.DataFrame | None = None, *, source: str = "consensus"
                  ) -> tuple[pd.DataFrame, dict[str, int]]:
    """Share of ``bodies`` (default ANSUR II) whose predicted angle lies inside its comfort range.

    Returns
    -------
    table : one row per angle with a comfort range, then ``all`` (every such angle inside):
        columns ``ACCOMMODATION_COLUMNS``; ``share_*`` use the predicted mean, and
        ``expected_share_inside`` averages the probability inside under the predictive sd
    counts : ``n_bodies`` queried and ``n_excluded`` (impossible bodies, outside 1.2-2.3 m, 30-250 kg)

    Raises
    ------
    KnowledgeBaseError
        The population has a sex the knowledge base has no subjects of.
    """
    bodies = read_anthropometry() if bodies is None else bodies
    h, m = bodies["stature_m"].to_numpy(float), bodies["mass_kg"].to_numpy(float)
    ok = np.isfinite(h) & np.isfinite(m) & (h >= STATURE_RANGE_M[0]) & (h <= STATURE_RANGE_M[1]) \
        & (m >= MASS_RANGE_KG[0]) & (m <= MASS_RANGE_KG[1])
    sex = bodies["sex"].to_numpy(object)[ok]
    missing = sorted({s for s in sex if s} - set(kb.interpolant.sexes))
    if missing:
        raise KnowledgeBaseError(f"population: it has {', '.join(missing)} bodies but the knowledge base has only "
                                 f"{', '.join(kb.interpolant.sexes)} subjects. Pass --sex {kb.interpolant.sexes[0]}.")
    pred = kb.query(stature_m=h[ok], mass_kg=m[ok], sex=sex)
    ranges = comfort_table({}, source=source).dropna(subset=["low_deg", "high_deg"])
    ranges = ranges[[f"{a}_deg" in pred.quantities for a in ranges["angle"]]]
    rows, all_inside = [], np.ones(len(pred), bool)
    for r in ranges.itertuples():
        mean, sd = pred.value(f"{r.angle}_deg")
        sd = np.maximum(sd, 1e-12)  # a constant angle: probability 0 or 1
        inside = (mean >= r.low_deg) & (mean <= r.high_deg)
        all_inside &= inside
        p = ndtr((r.high_deg - mean) / sd) - ndtr((r.low_deg - mean) / sd)
        rows.append({"angle": r.angle, "low_deg": r.low_deg, "high_deg": r.high_deg,
                     "share_inside": inside.mean(), "share_below": (mean < r.low_deg).mean(),
                     "share_above": (mean > r.high_deg).mean(), "expected_share_inside": p.mean()})
    rows.append({"angle": "all", "share_inside": all_inside.mean()})
    table = pd.DataFrame(rows, columns=list(ACCOMMODATION_COLUMNS))
    table["n_bodies"] = len(pred)
    table["share_extrapolated"] = pred.extrapolated.mean()
    return table, {"n_bodies": len(pred), "n_excluded": int((~ok).sum())}

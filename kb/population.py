"""Accommodation: the share of a population expected to sit comfortably, per angle.

The population is ANSUR II (data/anthropometry, 4082 men and 1986 women) unless another table
is given. Every body is queried in one call. Comfort is a probability: for each body the
predictive distribution of a new individual of that size (``kb.query``) gives the chance that
its angle lies inside the comfort range of ``posture.comfort`` (consensus of
data/reference/comfort_ranges.csv by default); the population's share is the mean of these
chances. The row ``all`` is the share with every ranged angle inside at once, sampled with the
knowledge base's between-subject correlations (one seeded draw of ``N_DRAWS`` drivers per body).

Bodies outside the measured subjects (extrapolated) are counted apart: the headline shares are
over the bodies inside, and ``share_extrapolated`` and ``share_inside_extrapolated`` are given
beside every row; ``include_extrapolated`` counts them in the headline too.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from skeletons.datafiles import data_path
from skeletons.errors import KnowledgeBaseError, PostureError
from skeletons.types import check_sex

from .query import KnowledgeBase, opened

ANSUR_FILES = ("ANSUR_II_FEMALE_Public.csv", "ANSUR_II_MALE_Public.csv")
#: columns of the ``accommodation`` table
ACCOMMODATION_COLUMNS = ("angle", "low_deg", "high_deg", "share_inside", "share_below", "share_above",
                         "share_inside_at_mean", "n_bodies", "share_extrapolated", "share_inside_extrapolated")
#: drivers drawn per body for the share with every angle inside (row ``all``)
N_DRAWS = 64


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
            body = t[["stature_m", "mass_kg"]].apply(pd.to_numeric, errors="coerce")  # a bad cell: an implausible body
            body["sex"] = t["sex"] if "sex" in t.columns else ""
        elif {"stature", "weightkg"} <= set(t.columns):
            # ANSUR II units: stature in mm, weightkg in tenths of a kg (data/anthropometry/SOURCES.md)
            body = pd.DataFrame({"stature_m": pd.to_numeric(t["stature"], errors="coerce") / 1000.0,
                                 "mass_kg": pd.to_numeric(t["weightkg"], errors="coerce") / 10.0,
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
    found = sorted({s for s in out["sex"] if s})
    where = "ANSUR II" if path is None else str(path)
    notes = [] if path is None else _notes(out, where, sex_given=bool(found))  # the file's rows, before --sex
    out = out if keep is None else out[out["sex"] == keep].reset_index(drop=True)
    if keep is not None and out.empty:
        raise KnowledgeBaseError(f"{where}: no {keep} bodies ("
                                 + (f"its sex column has {', '.join(found)}" if found else "it gives no sex")
                                 + f"). Drop --sex or give a table with {keep} rows.")
    out.attrs["source"] = where
    out.attrs["notes"] = notes
    return out


#: above this share of a table's bodies whose mass reads as pounds (``skeletons.types.body_note``), the table's
#: masses probably are (project choice: such bodies exist, 11 of ANSUR II's 6068)
POUNDS_NOTE_SHARE = 0.5


def _notes(bodies: pd.DataFrame, where: str, *, sex_given: bool) -> list[str]:
    """What a user's population table (one file's rows, in file order) may have wrong without being refused:
    masses that read as pounds for most bodies, no sex column (each body then queried by the pooled model)."""
    from skeletons.types import body_note

    out = []
    pounds = [i for i, (h, m) in enumerate(zip(bodies["stature_m"], bodies["mass_kg"])) if body_note(h, m)]
    if len(pounds) > POUNDS_NOTE_SHARE * len(bodies):  # a few such bodies exist (ANSUR II: 11 of 6068)
        first = pounds[0]
        out.append(f"{where}: {len(pounds)} of {len(bodies)} bodies have a body-mass index of 40 or more that would be "
                   f"18.5-30 with mass_kg read as pounds (first: row {first + 2}, {bodies['mass_kg'].iloc[first]:g} kg at "
                   f"{bodies['stature_m'].iloc[first]:g} m): mass_kg is in kilograms.")
    if not sex_given:
        out.append(f"{where}: no sex column: each body is queried without a sex (the knowledge base's pooled model).")
    return out


def accommodation(kb: KnowledgeBase | str | os.PathLike, bodies: pd.DataFrame | str | os.PathLike | None = None, *,
                  source: str = "consensus", include_extrapolated: bool = False, seed: int = 0
                  ) -> tuple[pd.DataFrame, dict[str, Any]]:
    """Expected share of ``bodies`` (default ANSUR II) inside each comfort range (module docstring).

    Parameters
    ----------
    kb : an opened knowledge base (``kb.open``), or the path of its file
    bodies : the population: a table with ``stature_m, mass_kg, sex`` (``read_anthropometry``), the path
        of a CSV ``read_anthropometry`` reads, or None for ANSUR II

    Returns
    -------
    table : one row per angle with a comfort range, then ``all`` (every such angle inside):
        columns ``ACCOMMODATION_COLUMNS``. ``share_inside``/``below``/``above``: expected shares over
        the counted bodies; ``share_inside_at_mean``: the share whose *mean* prediction is inside
        (what a verdict at the mean would say, for comparison); ``n_bodies``: bodies counted;
        ``share_extrapolated``: of the plausible bodies, the share outside the measured subjects;
        ``share_inside_extrapolated``: the expected share inside among those.
    counts : ``n_bodies`` (plausible bodies queried), ``n_excluded`` (implausible, with
        ``excluded_reasons``, up to 5), ``n_extrapolated``, ``n_counted``, ``include_extrapolated``

    Raises
    ------
    KnowledgeBaseError
        The population has a sex the knowledge base has no subjects of, or no body that can be queried.
    TypeError
        ``kb`` is neither a KnowledgeBase nor a path, or ``bodies`` neither a DataFrame nor a path.
    """
    kb = opened(kb, "accommodation")
    if bodies is None or isinstance(bodies, (str, os.PathLike)):
        bodies = read_anthropometry(bodies)
    elif not isinstance(bodies, pd.DataFrame):
        raise TypeError(f"accommodation: bodies is a {type(bodies).__name__}; expected a DataFrame (stature_m, mass_kg, "
                        "sex; kb.read_anthropometry), the path of such a CSV, or None for ANSUR II.")
    h, m = bodies["stature_m"].to_numpy(float), bodies["mass_kg"].to_numpy(float)
    sex = bodies["sex"].to_numpy(object)
    missing = sorted({s for s in sex if s} - set(kb.interpolant.sexes))
    if missing:
        raise KnowledgeBaseError(f"population: it has {', '.join(missing)} bodies but the knowledge base has only "
                                 f"{', '.join(kb.interpolant.sexes)} subjects. Pass --sex {kb.interpolant.sexes[0]}.")
    pred = kb.query(stature_m=h, mass_kg=m, sex=sex, n_nearest=0)
    ok = pred.valid
    if not ok.any():  # a table of NaN would say nothing (a walkthrough: exit 0)
        where = bodies.attrs.get("source", "population")
        reasons = sorted(set(pred.problems[~ok]))[:3]
        raise KnowledgeBaseError(f"{where}: none of its {len(bodies)} bodies can be queried"
                                 + (f" ({'; '.join(reasons)})" if reasons else " (no rows)")
                                 + ". Give stature_m in m, mass_kg in kg and sex per row.")
    counted = ok & (include_extrapolated | ~pred.extrapolated)
    extrapolated = ok & pred.extrapolated
    probs = pred.comfort_probabilities(source)
    names, cols, low, high = pred.ranged(source)
    rows = []
    for a, j, lo, hi in zip(names, cols, low, high):
        mean = pred.mean[:, j]
        p_in, p_lo, p_hi = (probs[k][a].to_numpy() for k in ("inside", "below", "above"))
        with np.errstate(invalid="ignore"):
            at_mean = ((mean >= lo) & (mean <= hi)).astype(float)
        rows.append({"angle": a, "low_deg": lo, "high_deg": hi, "share_inside": _mean(p_in, counted),
                     "share_below": _mean(p_lo, counted), "share_above": _mean(p_hi, counted),
                     "share_inside_at_mean": _mean(at_mean, counted), "share_inside_extrapolated": _mean(p_in, extrapolated)})
    every = _all_inside(pred, cols, low, high, ok, seed)
    rows.append({"angle": "all", "share_inside": _mean(every, counted), "share_inside_extrapolated": _mean(every, extrapolated)})
    table = pd.DataFrame(rows, columns=list(ACCOMMODATION_COLUMNS))
    table["n_bodies"] = int(counted.sum())
    table["share_extrapolated"] = float(extrapolated.sum() / max(ok.sum(), 1))
    reasons = pred.problems[~ok]
    return table, {"n_bodies": int(ok.sum()), "n_excluded": int((~ok).sum()), "excluded_reasons": sorted(set(reasons))[:5],
                   "n_extrapolated": int(extrapolated.sum()), "n_counted": int(counted.sum()),
                   "include_extrapolated": include_extrapolated}


def _mean(x: np.ndarray, rows: np.ndarray) -> float:
    return float(x[rows].mean()) if rows.any() else float("nan")


def _all_inside(pred, cols: np.ndarray, low: np.ndarray, high: np.ndarray, ok: np.ndarray, seed: int) -> np.ndarray:
    """(N,) chance that every ranged angle is inside, from ``N_DRAWS`` correlated drivers per body."""
    out = np.full(len(pred), np.nan)
    if not len(cols):
        return out
    rng = np.random.default_rng(seed)
    rows = np.flatnonzero(ok)
    for start in range(0, len(rows), 2000):  # chunks keep the draws small
        r = rows[start:start + 2000]
        x = pred.draws(r, cols, N_DRAWS, rng)
        out[r] = ((x >= low) & (x <= high)).all(2).mean(1)
    return out

"""Nested leave-one-subject-out validation of the knowledge base: prediction error and interval coverage.

Each subject in turn is held out. On the others alone the whole build is repeated - the input
scaling, the choice of method, sex handling and hyperparameters (``kb.interpolate.select``, its
own inner leave-one-subject-out) - and the held-out subject is predicted as ``kb query`` would
predict a new body: mean, predictive sd of a new individual, widened outside the hull of the
others. So the error is not flattered by a choice made on the subject itself (nested
cross-validation), and the coverage says whether the stated sd is honest: the share of held-out
subjects whose measured value (the mean of its trials) lies inside its 90 % interval
(mean +- 1.645 sd) should be near 0.90.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.special import ndtri  # inverse standard normal CDF

from skeletons.errors import KnowledgeBaseError

from . import interpolate
from .query import KnowledgeBase, StatureMassHull, opened

#: columns of the ``validate`` table
VALIDATION_COLUMNS = ("quantity", "kind", "method", "sex_mode", "n_subjects", "rmse", "mae", "max_abs", "bias",
                      "coverage_90", "interval_width_90", "same_choice")
LEVEL = 0.90


def nested_loso(kb: KnowledgeBase) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """Held-out predictions of every subject by a knowledge base built from the others.

    Returns
    -------
    mean, sd : DataFrames (subjects x quantities), NaN where the others could not model the quantity
    choice : DataFrame (subjects x quantities) of the "method/sex_mode" chosen without the subject
    """
    return nested_loso_values(kb.subjects, kb.values[list(kb.quantities)])


def nested_loso_values(subjects: pd.DataFrame, values: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """``nested_loso`` on tables: ``subjects`` (stature_m, mass_kg, sex) and ``values`` (subjects x
    quantities), row for row; so a table of measured people that no trial gave can be checked too."""
    subjects, values = subjects.reset_index(drop=True), values.reset_index(drop=True)
    sex = subjects["sex"].to_numpy().astype(str)
    h, m = subjects["stature_m"].to_numpy(float), subjects["mass_kg"].to_numpy(float)
    mean = pd.DataFrame(np.nan, index=values.index, columns=values.columns)
    sd = mean.copy()
    choice = pd.DataFrame("", index=values.index, columns=values.columns)
    for i in range(len(subjects)):
        train = np.arange(len(subjects)) != i
        same_sex = train & (sex == sex[i])
        if not same_sex.any():
            continue
        scaling = interpolate.Scaling.of(h[train], m[train])
        vt = values[train].reset_index(drop=True)
        choices = interpolate.select(scaling(h[train], m[train]), vt, sex[train])
        if not choices:
            continue
        fit = interpolate.Interpolant(h[train], m[train], sex[train], vt, choices, scaling)
        z_i = scaling(h[i:i + 1], m[i:i + 1])
        mu, s = fit.at(z_i, sex[i:i + 1])
        widen = 1.0 + StatureMassHull(scaling(h[same_sex], m[same_sex])).distance(z_i)[0]
        cols = list(fit.quantities)
        mean.loc[i, cols], sd.loc[i, cols] = mu[0], s[0] * widen
        choice.loc[i, cols] = [f"{choices[q].method}/{choices[q].sex_mode}" for q in cols]
    return mean, sd, choice


def read_truth(path: str | os.PathLike) -> pd.DataFrame:
    """The truth table of ``validate`` from a CSV (``name``, then one column per quantity)."""
    try:
        return pd.read_csv(path)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise KnowledgeBaseError(f"{path}: cannot read the truth table ({exc}). "
                                 "Give a CSV with a name column and one column per quantity.") from None


def validate(kb: KnowledgeBase | str | os.PathLike, *, truth: pd.DataFrame | str | os.PathLike | None = None
             ) -> pd.DataFrame:
    """Nested leave-one-subject-out error and 90 % interval coverage per quantity (``VALIDATION_COLUMNS``).

    Errors are in the quantity's unit, against the subjects' measured values or, when given,
    ``truth``; the coverage is always of the measured values (the intervals are for individuals).
    ``method``/``sex_mode`` are the knowledge base's own choice on all subjects; ``same_choice`` is
    the share of folds whose choice, made without the held-out subject, is the same.

    Parameters
    ----------
    kb : an opened knowledge base (``kb.open``), or the path of its file
    truth : optional table (a DataFrame, or the path of a CSV) with a ``name`` column (the subjects'
        names) and one column per quantity: the ground truth to compare with instead of the measured values

    Raises
    ------
    KnowledgeBaseError
        ``truth`` lacks a ``name`` column or a subject of the knowledge base, or has a column that is
        not one of its quantities; too few subjects to
        hold one out and still fit a model (``interpolate.MIN_SUBJECTS`` + 2).
    TypeError
        ``kb`` is neither a KnowledgeBase nor a path, or ``truth`` neither a DataFrame nor a path.
    """
    kb = opened(kb, "validate")
    if isinstance(truth, (str, os.PathLike)):
        truth = read_truth(Path(truth))
    elif truth is not None and not isinstance(truth, pd.DataFrame):
        raise TypeError(f"validate: truth is a {type(truth).__name__}; expected a DataFrame (name, then one column "
                        "per quantity) or the path of such a CSV.")
    n = len(kb.subjects)
    if n < interpolate.MIN_SUBJECTS + 2:
        raise KnowledgeBaseError(
            f"{kb.path}: nested leave-one-subject-out needs at least {interpolate.MIN_SUBJECTS + 2} subjects (each one "
            f"held out leaves the {interpolate.MIN_SUBJECTS + 1} a model needs); this knowledge base has {n}. "
            "Build it from trials of more subjects.")
    reference = kb.values
    if truth is not None:
        if "name" not in truth.columns:
            raise KnowledgeBaseError("validate: the truth table has no 'name' column. "
                                     "Give one row per subject: name, then one column per quantity.")
        missing = sorted(set(kb.subjects["name"]) - set(truth["name"]))
        if missing:
            raise KnowledgeBaseError(f"validate: the truth table lacks subject(s) {', '.join(missing[:5])}. "
                                     "Give a row for every subject of the knowledge base.")
        unknown = [str(c) for c in truth.columns if c != "name" and c not in kb.quantities]
        if unknown or len(truth.columns) < 2:
            raise KnowledgeBaseError(
                f"validate: the truth table's column(s) {', '.join(unknown) or '(none besides name)'} are not quantities "
                f"of this knowledge base. Name each column as the knowledge base does (e.g. "
                f"{', '.join(list(kb.quantities)[:3])}; 'posture kb validate --kb FILE' lists them all).")
        reference = truth.set_index("name").reindex(kb.subjects["name"]).reset_index(drop=True)
    mean, sd, choice = nested_loso(kb)
    half = float(ndtri(0.5 + LEVEL / 2))
    rows = []
    for q in kb.quantities:
        if q not in reference.columns:
            continue
        err = (mean[q] - reference[q].astype(float)).dropna().to_numpy()
        if not err.size:
            continue
        measured = kb.values[q].astype(float)
        ok = measured.notna() & mean[q].notna()
        inside = (measured[ok] - mean[q][ok]).abs() <= half * sd[q][ok]
        c = kb.choices[q]
        rows.append({"quantity": q, "kind": kb.kinds[q], "method": c.method, "sex_mode": c.sex_mode,
                     "n_subjects": len(err), "rmse": float(np.sqrt(np.mean(err**2))),
                     "mae": float(np.mean(np.abs(err))), "max_abs": float(np.max(np.abs(err))),
                     "bias": float(np.mean(err)), "coverage_90": float(inside.mean()),
                     "interval_width_90": float(2 * half * sd[q][ok].mean()),
                     "same_choice": float((choice[q][ok] == f"{c.method}/{c.sex_mode}").mean())})
    return pd.DataFrame(rows, columns=list(VALIDATION_COLUMNS))

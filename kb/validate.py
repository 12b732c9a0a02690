"""Leave-one-subject-out validation of the knowledge base: prediction error per quantity.

Each subject is predicted by its quantity's chosen model (method, sex handling, parameters as
stored) fitted to all the other subjects, and compared with the subject's measured value (the
mean of its trials) or, for a synthetic cohort, with the known ground truth.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from skeletons.errors import KnowledgeBaseError

from .interpolate import loso_predictions, shared_fits
from .query import KnowledgeBase

#: columns of the ``validate`` table
VALIDATION_COLUMNS = ("quantity", "kind", "method", "sex_mode", "n_subjects", "rmse", "mae", "max_abs", "bias")


def loso_table(kb: KnowledgeBase) -> pd.DataFrame:
    """(subjects x quantities) leave-one-subject-out predictions, NaN where a subject has no value."""
    sex = kb.subjects["sex"].to_numpy().astype(str)
    z = kb.scaling(kb.subjects["stature_m"], kb.subjects["mass_kg"])
    out = pd.DataFrame(np.nan, index=kb.values.index, columns=list(kb.quantities))
    for names, rows, (method, mode, params) in shared_fits(kb.values, kb.choices):
        y = kb.values.loc[rows, names].to_numpy(float)
        out.loc[rows, names] = loso_predictions(method, mode, params, z[rows], y, sex[rows])
    return out


def validate(kb: KnowledgeBase, *, truth: pd.DataFrame | None = None) -> pd.DataFrame:
    """Leave-one-subject-out error per quantity (columns ``VALIDATION_COLUMNS``, errors in the quantity's unit).

    Parameters
    ----------
    kb : an opened knowledge base
    truth : optional table with a ``name`` column (the subjects' names) and one column per
        quantity: the ground truth to compare with instead of the measured values

    Raises
    ------
    KnowledgeBaseError
        ``truth`` lacks a ``name`` column or a subject of the knowledge base.
    """
    pred = loso_table(kb)
    reference = kb.values
    if truth is not None:
        if "name" not in truth.columns:
            raise KnowledgeBaseError("validate: the truth table has no 'name' column. "
                                     "Give one row per subject: name, then one column per quantity.")
        missing = sorted(set(kb.subjects["name"]) - set(truth["name"]))
        if missing:
            raise KnowledgeBaseError(f"validate: the truth table lacks subject(s) {', '.join(missing[:5])}. "
                                     "Give a row for every subject of the knowledge base.")
        reference = truth.set_index("name").reindex(kb.subjects["name"]).reset_index(drop=True)
    rows = []
    for q in kb.quantities:
        if q not in reference.columns:
            continue
        err = (pred[q] - reference[q].astype(float)).dropna().to_numpy()
        c = kb.choices[q]
        rows.append({"quantity": q, "kind": kb.kinds[q], "method": c.method, "sex_mode": c.sex_mode,
                     "n_subjects": len(err), "rmse": float(np.sqrt(np.mean(err**2))),
                     "mae": float(np.mean(np.abs(err))), "max_abs": float(np.max(np.abs(err))),
                     "bias": float(np.mean(err))})
    return pd.DataFrame(rows, columns=list(VALIDATION_COLUMNS))

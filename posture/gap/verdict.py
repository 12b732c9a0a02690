"""The rules of the verdict: shares of the gap, which effect is named, what stays unexplained.

Every number is a held-out error ``E`` (RMS over every fold's held-out rows) and its bootstrap
replicas (:class:`posture.gap.problem.HeldOut`). The closable gap is the refitted base model's
*excess* above the noise, ``ex(E) = sqrt(E^2 - floor^2)``:

- ``explained_share`` of a model: ``(ex(E_base) - ex(E_model)) / ex(E_base)``, the part of the
  closable gap it removes (the discrepancy's is ``discrepancy_share``);
- ``local_share`` of an effect: the same ratio against the discrepancy, where the effect acts
  (rows weighted by the square of its correction of the refitted base): how much of what a free
  smooth term explains there the effect explains.

An effect is named when

1. there are ``MIN_ROWS_PER_PARAM`` rows per parameter;
2. it beats the refitted base: held-out mean squared z-score lower by ``MARGIN_Z2`` and chi-square
   by ``MIN_CHI2_GAIN``, in at least ``BEATS_BASE`` of the bootstrap replicas, with a lower AICc
   (effective degrees of freedom) and at least ``MIN_EXPLAINED_SHARE`` of the closable gap;
3. its own parameters lie inside their ranges (``_at_bound``): an effect fitted onto a bound is
   being used as something else (a "cushion" as stiff as its stiffest bound is a rigid mass under
   the body, not a compliant cushion), so it is not the cause;
3b. it explains the gap where it acts: ``local_share >= LOCAL_SHARE_MIN``, or its held-out error
   there is within the noise of the discrepancy's (mean z^2 within ``MARGIN_Z2``). An effect that
   removes part of a gap of another kind (a cushion absorbing a misspecified body) fails here;
3c. or, for an effect that varies with the condition (``softening``, with several excitation
   magnitudes), the trend rule (``_trend``): beside a free discrepancy that is the same in every
   condition, the effect still lowers the held-out mean squared z-score by ``MARGIN_Z2`` (chi-square by
   ``MIN_CHI2_GAIN``, in ``BEATS_BASE`` of the replicas), and explains ``TREND_SHARE_MIN`` of what the
   free discrepancy's condition terms add to it. A gap the conditions share (another body family, a
   missing mass) is the condition-free term's to follow, whatever its size, so a change across the
   conditions is judged on its own: a magnitude-free gap cannot mimic it, and in a linear world the
   effect gains nothing there;
4. no other effect passing 1-3 fits the held-out data as well (``TIE_Z2``, or it wins in
   ``TIE_FRACTION`` of the replicas); otherwise the measurement that separates them is named.
5. noise unknown (a real capture): when no effect passes 3b, or the best effect passing 1-3 is
   clearly outranked (``_outranked``) by one that passes 1-2 only, the best effect passing 1-2 is
   named with ``"low"`` confidence. A real capture's own misfit lies on every marker: an effect on
   many markers (a hip centre carries a whole leg) rarely passes 3b, while a single marker's offset
   passes it almost anywhere by absorbing that marker's own misfit; without the second clause a
   2 cm hip shift on STS1 was named as an offset of a marker of the other arm (stop 28).

``confidence`` is ``"complete"`` when the named effect also explains, over all rows, what the
discrepancy explains (the same test without weights), else ``"partial"``: the rest of the gap is
``unexplained``, with the places where it lies.
"""
from __future__ import annotations

import math
import re
from typing import Any, Mapping

import numpy as np

from .problem import BASE, CONDITION_FREE, DISCREPANCY, Fitted, HeldOut, Problem, localise, next_measurement

#: a candidate must lower the held-out mean squared z-score by this much (noise variance = 1)
MARGIN_Z2 = 0.15
#: ... and its held-out chi-square by at least this much in total (small measurements)
MIN_CHI2_GAIN = 10.0
#: fewer measured rows per parameter than this and no effect is named (too little data to judge it)
MIN_ROWS_PER_PARAM = 3
#: share of bootstrap replicas in which an effect must beat the refitted base
BEATS_BASE = 0.95
#: smallest share of the closable gap a named effect removes
MIN_EXPLAINED_SHARE = 0.02
#: where an effect acts, the share of what the discrepancy explains that it must explain
LOCAL_SHARE_MIN = 0.75
#: two models whose held-out mean squared z-scores differ by less than this are not separated
TIE_Z2 = 0.05
#: ... nor when the second beats the first in this share of the bootstrap replicas
TIE_FRACTION = 0.25
#: an effect's own parameter within this share of its range from a bound is "at the bound"
AT_BOUND = 0.005
#: places listed for the unexplained part
UNEXPLAINED_PLACES = 5
#: an unexplained share below this is not given places in words (they would be the noise's)
MIN_UNEXPLAINED_LISTED = 0.05
#: a 95 % interval of the explained share this wide is said to be poorly determined
WIDE_SHARE_INTERVAL = 0.5
#: the share of what the discrepancy's condition terms explain that an effect varying with the condition
#: must explain beside the condition-free discrepancy (rule 3c): more than it leaves. A project choice,
#: made after seeing ws1995's softening worlds explain 58-63 % (seeds 11, 12; br1998 83 %, fg1989 100 %)
TREND_SHARE_MIN = 0.5


def excess(e2: np.ndarray | float, floor2: float) -> np.ndarray:
    return np.sqrt(np.maximum(np.asarray(e2, float) - floor2, 0.0))


def _share(base: np.ndarray, model: np.ndarray) -> np.ndarray:
    """(ex_base - ex_model) / ex_base, 0 where there is no excess."""
    base = np.asarray(base, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(base > 0, (base - np.asarray(model, float)) / np.where(base > 0, base, 1.0), 0.0)


def local_share(base: np.ndarray, effect: np.ndarray, disc: np.ndarray) -> np.ndarray:
    """Share of what the discrepancy explains (over the base) that the effect explains, in [0, 1];
    1 where the effect does better than the discrepancy."""
    gain, free = np.asarray(base - effect, float), np.asarray(base - disc, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(free > gain, gain / np.where(free > 0, free, 1.0), 1.0)
    return np.clip(np.where(gain > 0, out, 0.0), 0.0, 1.0)


def _ci(values: np.ndarray, estimate: float) -> tuple[float, float]:
    """95 % interval of ``estimate`` from its bootstrap replicas: their 2.5-97.5 % spread about their
    median, placed about the estimate. The replicas are drawn about the best held-out model's fit, so
    their centre is that model's world, not the data's; the spread is what carries over."""
    lo, mid, hi = np.quantile(values, [0.025, 0.5, 0.975])
    return float(estimate - (mid - lo)), float(estimate + (hi - mid))


def _interpolation(problem: Problem, ho: HeldOut, w: np.ndarray, names: tuple[str, ...]) -> dict[str, tuple[float, float]]:
    """(mean z^2, excess) of the leave-one-row-out residuals of ``names``, rows weighted by ``w``."""
    w = w / w.sum()
    f2 = float(np.sum(w * problem.sigma ** 2))
    return {k: (float(np.sum(w * (ho.loo[k] / problem.sigma) ** 2)), float(excess(np.sum(w * ho.loo[k] ** 2), f2)))
            for k in names}


def _explains(problem: Problem, ho: HeldOut, w: np.ndarray, effect: str) -> tuple[bool, float]:
    """Whether ``effect`` explains, over the rows weighted by ``w``, what the free discrepancy explains
    there (interpolation, leave one row out): ``LOCAL_SHARE_MIN`` of the discrepancy's share, or (noise
    known) its mean z^2 within the noise of the discrepancy's; and that share."""
    st = _interpolation(problem, ho, w, (BASE, effect, DISCREPANCY))
    share = float(local_share(st[BASE][1], st[effect][1], st[DISCREPANCY][1]))
    if problem.noise_known:
        # the reference is the better of the discrepancy and the noise itself (z^2 = 1): a free term
        # too stiff to follow the gap must not excuse structure the effect leaves behind
        wn = w / w.sum()
        margin = MARGIN_Z2 + 2.0 * math.sqrt(2.0 * float(np.sum(wn ** 2)))
        within = st[effect][0] - min(st[DISCREPANCY][0], 1.0) <= margin
        return within or share >= LOCAL_SHARE_MIN, share
    return share >= LOCAL_SHARE_MIN, share


def judge(problem: Problem, ho: HeldOut, params: Mapping[str, dict[str, float]], crit: Mapping[str, float],
          edf: Mapping[str, float], places: Mapping[str, str], fits: Mapping[str, np.ndarray],
          full: Mapping[str, np.ndarray]) -> tuple[list[Fitted], dict[str, Any], dict[str, Any]]:
    """Ranking (best held-out error first), the gap summary and the verdict of a diagnosis."""
    sig = problem.sigma[ho.rows]
    ranked = [k for k in ho.residual if k not in ho.trend.values() and k != CONDITION_FREE]  # rule 3c's models are not
    h = len(ho.rows)
    e2 = {k: float(np.mean(r ** 2)) for k, r in ho.residual.items()}
    z2 = {k: float(np.mean((r / sig) ** 2)) for k, r in ho.residual.items()}
    e2_boot = {k: s / h for k, s in ho.sse_boot.items()}
    # the floor of a held-out error: the noise, and (known noise) the variance of predicting a held-out
    # row from the training rows, which a correct model also pays (the best model's, linearised)
    floor2 = float(np.mean(sig ** 2))
    if problem.noise_known:
        floor2 += float(np.mean(ho.pred_var[min(ranked, key=e2.get)]))
    ex = {k: float(excess(v, floor2)) for k, v in e2.items()}
    ex_boot = {k: excess(v, floor2) for k, v in e2_boot.items()}
    local = {e: _explains(problem, ho, ho.footprint[:, j], e) for j, e in enumerate(ho.effects)}
    trend = {e: _trend(problem, ho, ranked, name) for e, name in ho.trend.items()}
    salience = {e: _salience(full, ho.footprint[:, j], e) for j, e in enumerate(ho.effects)}
    everywhere = np.ones(len(problem.sigma))
    overall = {e: _explains(problem, ho, everywhere, e) for e in ho.effects}

    ranking = []
    for k in ranked:
        cl_boot = 1.0 - np.sqrt(e2_boot[k] / e2_boot[BASE])
        sh_boot = _share(ex_boot[BASE], ex_boot[k])
        closure = float(1.0 - np.sqrt(e2[k] / e2[BASE])) if e2[BASE] > 0 else 0.0
        share = float(_share(ex[BASE], ex[k]))
        ranking.append(Fitted(
            effect=k, heldout_error=float(np.sqrt(e2[k])), heldout_z2=z2[k],
            closure=closure, closure_ci=_ci(cl_boot, closure),
            criterion=crit[k], params=params[k], place=places.get(k, ""),
            explained_share=share, explained_share_ci=_ci(sh_boot, share),
            local_share=local[k][1] if k in local else None, edf=float(edf[k]),
            salience=salience.get(k),
            beats_base=(_centred_wins(e2[k] - e2[BASE], e2_boot[k] - e2_boot[BASE]) if k in ho.trend
                        else float(np.mean(e2_boot[k] < e2_boot[BASE])) if k != BASE else 0.0),
        ))
    ranking.sort(key=lambda f: f.heldout_error)
    interp = _interpolation(problem, ho, everywhere, (BASE, DISCREPANCY))
    disc_share = float(_share(interp[BASE][1], interp[DISCREPANCY][1]))

    gap = {"metric": problem.metric,
           "base_train": float(np.sqrt(np.mean(full[BASE] ** 2))),
           "base_heldout": float(np.sqrt(e2[BASE])),
           "discrepancy_heldout": float(np.sqrt(e2[DISCREPANCY])),
           "noise_floor": float(np.sqrt(np.mean(problem.sigma ** 2))),
           "heldout_floor": float(np.sqrt(floor2)),
           "closable": ex[BASE],
           "held_out": list(ho.folds)}
    verdict = _verdict(problem, ranking, fits, full, z2, e2_boot, local, overall, disc_share, h, salience, trend)
    return ranking, gap, verdict


def _centred_wins(observed: float, replicas: np.ndarray) -> float:
    """Share of the bootstrap replicas of a difference of held-out errors (model minus reference) below 0,
    their spread placed about the observed difference (as ``_ci`` places it). Used for the effects that
    vary with the condition: the replicas are drawn about the best ranked model's fit, which may have no
    trend across the conditions (fg1989 seed 11: a cushion fitted onto its bound), and there such an
    effect could never beat anything."""
    return float(np.mean(observed + replicas - np.median(replicas) < 0.0))


def _trend(problem: Problem, ho: HeldOut, ranked: list[str], name: str) -> tuple[bool, float]:
    """Rule 3c for the model ``name`` (an effect beside the condition-free discrepancy), judged on the
    folds that hold out whole conditions (``Problem.condition_folds``; the edge bands test extrapolation
    in frequency, where neither free term can say anything): whether it beats the condition-free
    discrepancy alone there (as rule 2 asks an effect to beat the base) and explains ``TREND_SHARE_MIN``
    of what the full discrepancy's condition terms add to it; and that share."""
    folds = [i for i, f in enumerate(ho.folds) if f in problem.condition_folds]
    if not folds or ho.fold is None:
        return False, 0.0
    rows = np.isin(ho.fold, folds)
    sig = problem.sigma[ho.rows][rows]
    h = int(rows.sum())
    models = (CONDITION_FREE, name, DISCREPANCY)
    z2 = {k: float(np.mean((ho.residual[k][rows] / sig) ** 2)) for k in models}
    e2 = {k: float(np.mean(ho.residual[k][rows] ** 2)) for k in ranked}
    floor2 = float(np.mean(sig ** 2))
    if problem.noise_known:
        floor2 += float(np.mean(ho.pred_var[min(e2, key=e2.get)][rows]))
    ex = {k: float(excess(np.mean(ho.residual[k][rows] ** 2), floor2)) for k in models}
    diff = ho.sse_boot_folds[name][folds].sum(axis=0) - ho.sse_boot_folds[CONDITION_FREE][folds].sum(axis=0)
    observed = float(np.sum(ho.residual[name][rows] ** 2) - np.sum(ho.residual[CONDITION_FREE][rows] ** 2))
    gain = z2[CONDITION_FREE] - z2[name]
    beats = _centred_wins(observed, diff)
    share = float(local_share(ex[CONDITION_FREE], ex[name], ex[DISCREPANCY]))
    return (gain > MARGIN_Z2 and gain * h > MIN_CHI2_GAIN and beats >= BEATS_BASE and share >= TREND_SHARE_MIN), share


def _salience(full: Mapping[str, np.ndarray], w: np.ndarray, effect: str) -> float:
    """RMS of the effect's correction of the refitted base where it acts (rows weighted by ``w``) over
    the RMS residual of the refitted base everywhere: how far the effect's signature stands out of the
    background gap (a 2.5 cm marker offset: several times it; a millimetre of a real capture's own
    misfit that one marker's offset happens to absorb: about 1)."""
    corr2 = (full[BASE] - full[effect]) ** 2
    base = float(np.sqrt(np.mean(full[BASE] ** 2)))
    return float(np.sqrt(np.sum(w / w.sum() * corr2)) / base) if base > 0 and w.sum() > 0 else 0.0


def _verdict(problem: Problem, ranking: list[Fitted], fits, full, z2, e2_boot, local, overall, disc_share: float,
             h: int, salience: Mapping[str, float], trend: Mapping[str, tuple[bool, float]]) -> dict[str, Any]:
    by = {f.effect: f for f in ranking}
    named = [f for f in ranking if f.effect not in (BASE, DISCREPANCY)]
    base = by[BASE]

    def beats(f: Fitted) -> bool:
        gain = z2[BASE] - z2[f.effect]
        return (h >= MIN_ROWS_PER_PARAM * len(f.params) and gain > MARGIN_Z2 and gain * h > MIN_CHI2_GAIN
                and f.beats_base >= BEATS_BASE and f.criterion < base.criterion
                and f.explained_share >= MIN_EXPLAINED_SHARE)

    bounded = {f.effect: _at_bound(problem, f) for f in named}
    strong = [f for f in named if beats(f) and not bounded[f.effect]]
    by_trend = {f.effect for f in strong if not local[f.effect][0] and trend.get(f.effect, (False, 0.0))[0]}
    eligible = [f for f in strong if local[f.effect][0] or f.effect in by_trend]
    pure = eligible[0] if eligible and _outranked(strong[0], eligible[0], z2, e2_boot) else None
    low = not problem.noise_known and bool(strong) and (not eligible or pure is not None)
    if low:
        # noise unknown (a filtered capture): what an effect leaves where it acts may be background no
        # candidate models; the best effect that beats the base is named, with low confidence
        eligible = strong
    leader = named[0] if named else None
    out: dict[str, Any] = {
        "effect": None, "place": None, "confidence": None, "closure": 0.0, "explained_share": 0.0,
        "explained_share_ci": [0.0, 0.0], "discrepancy_share": disc_share,
        "unexplained": {"share": 1.0, "where": _where(full[BASE], problem)},
        "leader": None if leader is None else {**_leader(leader, overall, local), "salience": salience[leader.effect]},
        "identifiable": True, "next_measurement": None, "reason": "",
        "named_by": None, "trend_share": None,
    }
    if not named:
        out["reason"] = "no candidate effect to judge"
        return out
    if not eligible:
        # models the held-out data cannot tell from the refitted base
        rivals = [f.effect for f in named if z2[f.effect] < z2[BASE] + MARGIN_Z2]
        measurement = next_measurement(problem, fits, BASE, rivals) if rivals else None
        out.update(identifiable=measurement is None, next_measurement=measurement,
                   reason=_why_not(leader, beats(leader), overall, local, bounded[leader.effect])
                   + (f"; {', '.join(rivals)} fit no worse than the refitted base and '{measurement}' would "
                      "separate them" if measurement else ""))
        return out
    top = eligible[0]
    rivals = [f.effect for f in eligible[1:] if _alike(z2, e2_boot, top.effect, f.effect)]
    if rivals:
        measurement = next_measurement(problem, fits, top.effect, rivals)
        out.update(identifiable=False, next_measurement=measurement,
                   reason=f"{top.effect} and {', '.join(rivals)} explain the held-out data alike"
                   + (f"; '{measurement}' would separate them" if measurement else
                      "; no modelled measurement separates them"))
        return out
    share = float(np.clip(top.explained_share, 0.0, 1.0))
    named_by = "best_fit" if low else "trend" if top.effect in by_trend else "where_it_acts"
    trend_words = ""
    if named_by == "trend":
        trend_words = (f"; beside a free discrepancy the same in every condition, what changes from one condition to "
                       f"another it explains: {100 * trend[top.effect][1]:.0f} % of what the discrepancy's condition "
                       "terms explain")
    out.update(effect=top.effect, place=top.place or None,
               confidence="low" if low else "complete" if overall[top.effect][0] else "partial",
               closure=top.closure, explained_share=share,
               explained_share_ci=[float(np.clip(v, 0.0, 1.0)) for v in top.explained_share_ci],
               unexplained={"share": 1.0 - share, "where": _where(full[top.effect], problem)},
               named_by=named_by, trend_share=trend[top.effect][1] if top.effect in trend else None,
               reason=(f"{top.effect}{' at ' + top.place if top.place else ''} explains {100 * share:.0f} % of "
                       f"the closable gap on held-out data; where it acts, {100 * local[top.effect][1]:.0f} % of "
                       "what the free discrepancy explains there" + trend_words
                       + (_low_reason(pure) if low else "")))
    return out


def _low_reason(pure: Fitted | None) -> str:
    if pure is None:
        return "; no effect explains the gap where it acts, so this is the best of those that beat the refitted base, not the cause"
    return (f"; it fits the held-out data clearly better than {pure.effect}{' at ' + pure.place if pure.place else ''}, "
            "which explains the gap where it acts, but it does not itself: the best fit, not proven the cause")


def _alike(z2, e2_boot, top: str, other: str) -> bool:
    """Whether the held-out data do not separate ``other`` from ``top``: its mean z^2 within ``TIE_Z2``
    of top's, or it does better in ``TIE_FRACTION`` of the replicas (the rivals of rule 4)."""
    return z2[other] < z2[top] + TIE_Z2 or float(np.mean(e2_boot[other] < e2_boot[top])) >= TIE_FRACTION


def _outranked(best: Fitted, pure: Fitted, z2, e2_boot) -> bool:
    """Whether ``best``, an effect that beats the base but not the discrepancy where it acts, fits the
    held-out data clearly better than ``pure``, the best effect that does: not ``_alike`` (so a pair is
    never both "alike" and "clearly outranked"). A real capture's own misfit lies on every marker;
    an effect acting on many markers (a joint centre carries a whole leg) then rarely explains all
    the discrepancy explains there, while one marker's offset soaks up that marker's own misfit
    anywhere in the body. Naming the pure one would name a misfit the better effect does not need."""
    return not _alike(z2, e2_boot, best.effect, pure.effect)  # an effect is always alike itself


def _leader(f: Fitted, overall, local) -> dict[str, Any]:
    """The best-ranked effect, named or not: its share of the gap, of what the discrepancy explains
    (over all rows) and of what it explains where the effect acts."""
    return {"effect": f.effect, "place": f.place or None, "explained_share": float(f.explained_share),
            "of_discrepancy": overall[f.effect][1], "local_share": local[f.effect][1]}


def _at_bound(problem: Problem, f: Fitted) -> list[str]:
    """The effect's own parameters (not the base's) that its fit left on a bound of their range."""
    cand = next((c for c in problem.candidates if c.name == f.effect and c.place == f.place), None)
    if cand is None:
        return []
    own = len(problem.base.param_names)
    out = []
    for name, lo, hi in zip(cand.param_names[own:], cand.lower[own:], cand.upper[own:]):
        value = f.params.get(name)
        if value is None or not np.isscalar(value) or not np.isfinite(hi - lo):
            continue
        if min(value - lo, hi - value) <= AT_BOUND * (hi - lo):
            out.append(name)
    return out


def _why_not(f: Fitted, beats: bool, overall, local, bounded: list[str] | None = None) -> str:
    if beats and bounded:
        return (f"{f.effect} fits the gap only with {', '.join(bounded)} on the bound of its range: the data ask "
                "for something other than this effect, so it is not named")
    if not beats:
        return "no effect beats the refitted base model on held-out data beyond the noise"
    return (f"{f.effect} explains {100 * f.explained_share:.0f} % of the closable gap ({100 * overall[f.effect][1]:.0f} % "
            f"of what the free discrepancy explains) but, where it acts, only {100 * local[f.effect][1]:.0f} % of "
            "what the discrepancy explains there: the gap is of another kind")


def _where(residual: np.ndarray, problem: Problem) -> list[dict[str, Any]]:
    return localise(residual, problem)[:UNEXPLAINED_PLACES]


def place_text(place: Mapping[str, Any]) -> str:
    """A place of the gap in words: ``head_z 4-8 Hz`` or ``RKNE (thigh_r)``."""
    if "band_hz" in place:
        lo, hi = place["band_hz"]
        return f"{place['output']} {lo:g}-{hi:g} Hz"
    if "marker" in place:
        return f"{place['marker']} ({place['segment']})"
    return ", ".join(f"{k} {v}" for k, v in place.items() if k != "share")


def sentences(verdict: Mapping[str, Any], closable: float | None = None) -> list[str]:
    """The three parts of a verdict in words: the effect, what stays unexplained, identifiability.

    ``closable`` is the diagnosis' closable gap (``gap["closable"]``): at 0 the refitted base is within
    the held-out floor and there is nothing to explain, which the sentences then say instead of shares
    of nothing (a walkthrough read "explains 100 %" and "Unexplained: 100 %" of a gap of 0)."""
    v = verdict
    nothing = closable is not None and not closable > 0
    ci = v.get("explained_share_ci") or [0.0, 0.0]
    at = f" at {v['place']}" if v.get("place") else ""
    lead = v.get("leader") or {}
    # a wide interval: the share is poorly determined (a small closable gap), though the effect was named
    vague = ("; the share itself is poorly determined (the effect is named by the held-out tests, not by its share)"
             if ci[1] - ci[0] >= WIDE_SHARE_INTERVAL else "")
    if v["effect"] and v["confidence"] == "complete":
        # 'complete' compares held-out errors: the effect's is within the noise of the free discrepancy's on the
        # same held-out rows. The share alone may be small (the rest no model here closes on held-out data), which
        # a walkthrough read as a contradiction of "explains the gap"; discrepancy_share is another measure (the
        # discrepancy interpolating between rows) and is not compared here (a review)
        first = (f"{v['effect']}{at} explains the gap as far as these data let a model close it: "
                 f"{100 * v['explained_share']:.0f} % of the closable gap on held-out data (95 % interval "
                 f"{100 * ci[0]:.0f}-{100 * ci[1]:.0f} %{vague}), as much as the free discrepancy explains on the same "
                 "held-out data, within the noise.")
    elif v["effect"] and v["confidence"] == "partial" and v.get("named_by") == "trend":
        first = (f"{v['effect']}{at} explains {100 * v['explained_share']:.0f} % of the closable gap on held-out data "
                 f"(95 % interval {100 * ci[0]:.0f}-{100 * ci[1]:.0f} %{vague}); it explains how the gap changes from one "
                 f"condition to another ({100 * (v.get('trend_share') or 0.0):.0f} % of what the free discrepancy's "
                 "condition terms explain, beside a free term the same in every condition), the rest of the gap is "
                 "the same in every condition and of another kind.")
    elif v["effect"] and v["confidence"] == "partial":
        first = (f"{v['effect']}{at} explains {100 * v['explained_share']:.0f} % of the closable gap on held-out data "
                 f"(95 % interval {100 * ci[0]:.0f}-{100 * ci[1]:.0f} %{vague}); where it acts it explains what the free "
                 "discrepancy explains there, the rest of the gap is of another kind.")
    elif v["effect"]:
        first = (f"{v['effect']}{at} (low confidence) is the best of the effects that beat the refitted base, "
                 f"{100 * v['explained_share']:.0f} % of the closable gap, but it does not explain the gap where it "
                 "acts: it may be absorbing a residual of another kind.")
    elif nothing:
        first = ("No effect is named: the refitted base fits the held-out data within their floor (their noise "
                 "and what the base cannot carry from one part to another), so there is no gap for an effect to close.")
    else:
        first = f"No effect is named: {v.get('reason') or 'nothing to judge'}."
        said = re.match(rf"{re.escape(lead['effect'])}( at \S+)? explains \d+ % of the closable gap",
                        v.get("reason") or "") if lead else None
        if lead and not said:  # the reason may already give the leader's share (``_why_not``)
            first += (f" The best candidate, {lead['effect']}{' at ' + lead['place'] if lead.get('place') else ''}, "
                      f"explains {100 * lead['explained_share']:.0f} % of the closable gap, "
                      f"{100 * lead['of_discrepancy']:.0f} % of what the free discrepancy explains.")
    un = v.get("unexplained") or {"share": 1.0, "where": []}
    places = ", ".join(f"{place_text(w)} ({100 * w['share']:.0f} %)" for w in un["where"][:3])
    # the places of what stays unexplained only when something does
    if nothing:
        second = "Unexplained: nothing beyond the held-out floor."
    elif not v["effect"]:
        second = ("Unexplained: all of the closable gap, as no effect is named"
                  + (f"; the free discrepancy puts its largest parts at {places}." if places else "."))
    else:
        second = (f"Unexplained: {100 * un['share']:.0f} % of the closable gap"
                  + (f", its largest parts at {places}." if places and un["share"] >= MIN_UNEXPLAINED_LISTED else "."))
    if nothing:
        third = "Identifiability: nothing to identify, as there is no gap."
    elif v["identifiable"] and not v["effect"]:
        third = ("Identifiability: no effect is named, and no modelled measurement would tell the candidates apart "
                 "better than these.")
    elif v["identifiable"]:
        third = "Identifiable: the held-out data tell the named model from the others."
    elif v.get("next_measurement"):
        third = f"Not identifiable from these measurements: measure {v['next_measurement']} next to separate the candidates."
    else:
        third = "Not identifiable: candidates fit alike and no modelled measurement separates them."
    return [first, second, third]

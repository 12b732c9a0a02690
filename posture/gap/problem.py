"""The data of a gap diagnosis: a domain's :class:`Problem` of :class:`Candidate` models, what the
engine measures on held-out data (:class:`HeldOut`), each model's judgement (:class:`Fitted`) and the
:class:`Diagnosis`; with the two place helpers both the engine and the verdict use (``localise``,
``next_measurement``). The fitting is :mod:`posture.gap.engine`'s, the rules :mod:`posture.gap.verdict`'s.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np

from skeletons.errors import GapError

BASE = "base_refit"
DISCREPANCY = "discrepancy"
#: the free discrepancy with only its columns that are the same in every condition
CONDITION_FREE = "discrepancy_condition_free"


@dataclass(frozen=True, eq=False)
class Candidate:
    """A model of the measurement: the base model or the base plus one effect.

    Attributes
    ----------
    name : str
        Effect name (``"base_refit"`` for the base model).
    param_names : tuple of str
        Names of the parameters; a candidate's first ``len(base.x0)`` parameters are the base's.
    x0, lower, upper : ndarray of shape (P,)
        Start and bounds.
    residual : callable
        ``residual(x) -> (N,)`` model minus measurement, in the problem's metric units.
    predict : callable or None
        ``predict(x) -> {measurement name: (K,) array}`` of measurements not taken, in the metric's
        units, used to say which measurement would separate two plausible models.
    starts : tuple of ndarray
        Further starting values of the effect's own parameters (local minima).
    residuals : callable or None
        ``(B, P) -> (B, N)``, the residuals of several parameter vectors at once.
    prior_sd : ndarray of shape (P,) or None
        Gaussian prior about ``x0`` (inf: none); it shrinks a parameter, so it counts below one
        degree of freedom in the criterion.
    place : str
        Where the effect sits when the domain searched several places (a marker, a joint).
    varies_with_condition : bool
        The effect changes the model from one measured condition to another (``softening``: stiffness
        falls with the excitation magnitude): it is also judged beside a free discrepancy that does not
        (``Problem.condition_free_basis``), which can follow any gap shared by the conditions but no trend
        across them.
    """

    name: str
    param_names: tuple[str, ...]
    x0: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    residual: Callable[[np.ndarray], np.ndarray]
    predict: Callable[[np.ndarray], Mapping[str, np.ndarray]] | None = None
    starts: tuple[np.ndarray, ...] = ()
    residuals: Callable[[np.ndarray], np.ndarray] | None = None
    prior_sd: np.ndarray | None = None
    place: str = ""
    varies_with_condition: bool = False

    def batch(self, xs: np.ndarray) -> np.ndarray:
        """Residuals of several parameter vectors, (B, N)."""
        if self.residuals is not None:
            return self.residuals(xs)
        return np.stack([self.residual(x) for x in xs])

    def precision(self) -> np.ndarray:
        """(P,) prior precision of each parameter (0: no prior)."""
        if self.prior_sd is None:
            return np.zeros(len(self.x0))
        sd = np.asarray(self.prior_sd, float)
        return np.where(np.isfinite(sd), 1.0 / np.where(np.isfinite(sd), sd, 1.0) ** 2, 0.0)


@dataclass(frozen=True, eq=False)
class Problem:
    """A model-vs-measurement pair, row by row (N rows).

    ``part`` (N,) gives the default held-out folds (leave one part out); ``folds``, when given,
    replaces them with named test masks ((name, (N,) bool), a row may be held out by several
    folds or by none). ``boot_block`` (N,) groups rows whose residuals the bootstrap keeps
    together (neighbouring frames of one marker); default: every row alone. ``noise_known``: the
    sigma is the measurement noise (from repeats), so "within the noise" is judged in z-scores;
    when False (the white noise of a filtered capture, a lower bound) shares judge instead.
    """

    domain: str
    metric: str
    sigma: np.ndarray  # (N,) noise standard deviation of each row, metric units
    part: np.ndarray  # (N,) int, held-out part of each row
    place: np.ndarray  # (N,) int, index into ``places``
    places: tuple[Mapping[str, Any], ...]
    base: Candidate
    candidates: tuple[Candidate, ...]
    discrepancy_basis: np.ndarray  # (N, B) smooth basis of the free discrepancy term
    discrepancy_scale: float  # prior standard deviation of the discrepancy weights, metric units
    unmeasured_sigma: float = 0.0  # noise expected on measurements not taken
    labels: Mapping[str, Any] = field(default_factory=dict)
    folds: tuple[tuple[str, np.ndarray], ...] = ()
    boot_block: np.ndarray | None = None
    noise_known: bool = True  # sigma is the measurement's noise (repeats); False: a lower bound only
    #: (N, B') the columns of the discrepancy basis that are the same in every condition (None: the
    #: discrepancy has no part that changes with the condition); see ``Candidate.varies_with_condition``
    condition_free_basis: np.ndarray | None = None
    #: the folds (of ``folds``) that hold out whole conditions: where a trend across conditions is judged
    condition_folds: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        n = len(self.sigma)
        if n == 0:
            raise GapError(f"{self.domain}: the measurement has no rows. Give at least one measured curve.")
        for name in ("part", "place"):
            if len(getattr(self, name)) != n:
                raise GapError(f"{self.domain}: {name} has {len(getattr(self, name))} rows; sigma has {n}.")
        if not np.all(np.isfinite(self.sigma)) or np.any(self.sigma <= 0):
            raise GapError(f"{self.domain}: the noise sigma must be positive and finite in every row.")
        if not self.folds and len(np.unique(self.part)) < 2:
            raise GapError(f"{self.domain}: only one held-out part; the diagnosis needs at least two to judge "
                           "on data not used to fit. Measure more conditions or frequencies.")
        for name, test in self.folds:
            if len(test) != n or not test.any() or test.all():
                raise GapError(f"{self.domain}: held-out fold '{name}' must hold out some rows, not all; "
                               f"it holds out {int(np.sum(test))} of {n}.")
        if self.boot_block is not None and len(self.boot_block) != n:
            raise GapError(f"{self.domain}: boot_block has {len(self.boot_block)} rows; sigma has {n}.")

    def test_folds(self) -> tuple[tuple[str, np.ndarray], ...]:
        """The held-out folds: ``folds``, or leave one ``part`` out."""
        if self.folds:
            return tuple((name, np.asarray(test, bool)) for name, test in self.folds)
        return tuple((f"part {int(k)}", self.part == k) for k in np.unique(self.part))


@dataclass(frozen=True)
class Fitted:
    """One model judged: held-out error, closure, shares, criterion and its full-data parameters."""

    effect: str
    heldout_error: float
    heldout_z2: float
    closure: float
    closure_ci: tuple[float, float]
    criterion: float
    params: dict[str, float]
    place: str = ""
    explained_share: float = 0.0
    explained_share_ci: tuple[float, float] = (0.0, 0.0)
    local_share: float | None = None
    edf: float = 0.0
    beats_base: float = 0.0  # bootstrap share of replicas where it beats the refitted base
    salience: float | None = None  # its correction where it acts over the base's typical residual

    def to_dict(self) -> dict[str, Any]:
        return {"effect": self.effect, "place": self.place, "heldout_error": self.heldout_error,
                "closure": self.closure, "closure_ci": list(self.closure_ci),
                "explained_share": self.explained_share, "explained_share_ci": list(self.explained_share_ci),
                "local_share": self.local_share, "salience": self.salience, "criterion": self.criterion, "edf": self.edf,
                "params": self.params}


@dataclass(frozen=True)
class Diagnosis:
    """The answer: gap, where, ranking (best first) and verdict."""

    domain: str
    gap: dict[str, Any]
    where: list[dict[str, Any]]
    ranking: list[Fitted]
    verdict: dict[str, Any]
    base_residual: np.ndarray  # (N,) residual of the base refitted on all data
    fits: dict[str, np.ndarray]  # full-data parameters of every model
    residuals: dict[str, np.ndarray] = field(default_factory=dict)  # full-data residual of every model

    def to_dict(self) -> dict[str, Any]:
        """The diagnosis as plain data, the ``posture gap ... --json`` document and ``diagnosis.json``:
        ``domain, gap, where, ranking, verdict`` (readers key on these names; do not rename them)."""
        return {
            "domain": self.domain,
            "gap": dict(self.gap),
            "where": [dict(w) for w in self.where],
            "ranking": [f.to_dict() for f in self.ranking],
            "verdict": dict(self.verdict),
        }


@dataclass(frozen=True)
class HeldOut:
    """What the verdict judges, for every model.

    ``rows`` (H,) is the problem row of each (fold, held-out row) pair and ``residual[name]`` (H,)
    its held-out residual; ``sse_boot[name]`` (n_boot,) the bootstrap sums of their squares.
    ``loo[name]`` (N,) is the leave-one-row-out residual of the full-data fit (interpolation: what
    a model, the free discrepancy above all, can explain of each measured value), and
    ``footprint`` (N, E) where each effect acts (columns in ``effects`` order). ``pred_var[name]``
    (H,) is the variance of each held-out prediction from its fold's training rows (linearised).
    ``trend`` names, for each effect that varies with the condition, the model of that effect beside
    the condition-free discrepancy (``CONDITION_FREE``, itself among the models); these models are
    judged for the trend rule only, not ranked. ``fold`` (H,) is the fold (index into ``folds``) of
    each held-out pair and ``sse_boot_folds[name]`` (n_folds, n_boot) the bootstrap sums per fold.
    """

    folds: tuple[str, ...]
    rows: np.ndarray
    residual: dict[str, np.ndarray]
    sse_boot: dict[str, np.ndarray]
    pred_var: dict[str, np.ndarray]
    loo: dict[str, np.ndarray]
    effects: tuple[str, ...]
    footprint: np.ndarray
    trend: dict[str, str] = field(default_factory=dict)
    fold: np.ndarray | None = None
    sse_boot_folds: dict[str, np.ndarray] = field(default_factory=dict)


def localise(residual: np.ndarray, problem: Problem) -> list[dict[str, Any]]:
    """Share of the excess error (residual^2 above sigma^2) in each place, largest first."""
    excess = np.maximum(residual ** 2 - problem.sigma ** 2, 0.0)
    per_place = np.bincount(problem.place, excess, minlength=len(problem.places))
    total = per_place.sum()
    if total <= 0:
        return []
    order = np.argsort(per_place)[::-1]
    return [{**problem.places[i], "share": float(per_place[i] / total)} for i in order if per_place[i] > 0]


def _separations(problem: Problem, fits: Mapping[str, np.ndarray], a: str, b: str) -> dict[str, float]:
    """How many noise sigmas (RMS) models ``a`` and ``b`` differ by on each measurement not taken."""
    by_name = {m.name: m for m in (problem.base, *problem.candidates)}
    ma, mb = by_name[a], by_name[b]
    if ma.predict is None or mb.predict is None or problem.unmeasured_sigma <= 0:
        return {}
    pa, pb = ma.predict(fits[a]), mb.predict(fits[b])
    return {key: float(np.sqrt(np.mean((pa[key] - pb[key]) ** 2)) / problem.unmeasured_sigma) for key in pa}


#: a measurement separates two models when their predictions differ by this many noise sigmas (RMS)
SEPARATION_SIGMA = 2.0


def next_measurement(problem: Problem, fits: Mapping[str, np.ndarray], leader: str,
                     rivals: list[str]) -> str | None:
    """The measurement not taken that separates the leader from the most rivals (then by most sigmas)."""
    count: dict[str, int] = {}
    total: dict[str, float] = {}
    for r in rivals:
        for key, d in _separations(problem, fits, leader, r).items():
            count[key] = count.get(key, 0) + (d >= SEPARATION_SIGMA)
            total[key] = total.get(key, 0.0) + min(d, 10 * SEPARATION_SIGMA)
    useful = [k for k in count if count[k] > 0]
    return max(useful, key=lambda k: (count[k], total[k])) if useful else None

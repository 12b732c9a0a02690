"""Domain-agnostic sim-to-real gap diagnosis.

A domain (vibration, kinematics) describes its measurement as a :class:`Problem`: one row per
measured value, each with its noise ``sigma`` and the ``place`` (band and output, marker ...) it
lies in, the held-out ``folds`` (whole conditions, edge bands, time blocks, other trials), the
base model and the candidate effects as :class:`Candidate` residual functions, and a free
discrepancy basis. :func:`diagnose` then does the same for every domain:

1. noise floor (RMS of ``sigma``) and the closable gap above it;
2. where: the share of the refitted base model's excess error (above the noise) in each place;
3. which: every model fitted on each fold's training rows and judged on its held-out rows: the
   refitted base model, each candidate and the free discrepancy term, which competes like the
   others; an information criterion (AICc) counts the effective degrees of freedom of shrunk
   terms (the ridge-shrunk discrepancy, the base's prior-bound refit);
4. how far: closure ``1 - E_aug / E_base`` and the explained share of the closable gap, with a
   bootstrap that refits (resampled residuals, one Gauss-Newton step from each fold's fit, exact
   for the linear kinematics models);
5. the verdict in three parts (:mod:`posture.gap.verdict`): the effect that explains the gap,
   only when, where it acts, it explains what the free discrepancy explains there; the share that
   stays unexplained and where it lies; identifiability (the measurement that would separate
   effects the data cannot tell apart).

Errors ``E`` are held-out RMS residuals over every (fold, held-out row) pair; the *excess* of an
error is what lies above the noise, ``sqrt(E^2 - floor^2)``, and shares are ratios of excesses.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np
from scipy.optimize import least_squares
from threadpoolctl import threadpool_limits

from .problem import BASE, CONDITION_FREE, DISCREPANCY, Candidate, Diagnosis, HeldOut, Problem, localise
from .verdict import judge

__all__ = ["BASE", "DISCREPANCY", "Candidate", "Problem", "Diagnosis", "diagnose", "discrepancy_scale", "N_BOOT"]

#: bootstrap replicas of the refit (resampled residuals)
N_BOOT = 200
#: leverage above which a row's leave-one-out residual is not inflated further
MAX_LEVERAGE = 0.95


# --- fitting ------------------------------------------------------------------------------------

def _fd_jacobian(cand: Candidate, x: np.ndarray) -> np.ndarray:
    """(N, P) forward-difference Jacobian of ``cand``'s residual at ``x`` from one batched evaluation."""
    lower, upper = cand.lower, cand.upper
    step = 1e-6 * (upper - lower)
    h = np.where(x + step > upper, -step, step)
    rows = cand.batch(np.vstack([x, x + np.diag(h)]))
    return ((rows[1:] - rows[0]) / h[:, None]).T


def _least_squares(cand: Candidate, objective: Callable[[np.ndarray], np.ndarray],
                   starts: list[np.ndarray]) -> np.ndarray:
    """Bounded least squares of ``objective(residuals (B, N)) -> (B, K)`` plus the prior, forward-difference
    Jacobian from one batched evaluation; the best of ``starts``."""
    lower, upper = cand.lower, cand.upper
    step = 1e-6 * (upper - lower)
    prior = np.full(len(lower), np.inf) if cand.prior_sd is None else cand.prior_sd
    has_prior = np.isfinite(prior)

    def penalised(xs: np.ndarray) -> np.ndarray:
        pen = (xs[:, has_prior] - cand.x0[has_prior]) / prior[has_prior]
        return np.concatenate([objective(cand.batch(xs)), pen], axis=1)

    def fun(x: np.ndarray) -> np.ndarray:
        return penalised(x[None])[0]

    def jac(x: np.ndarray) -> np.ndarray:
        h = np.where(x + step > upper, -step, step)
        rows = penalised(np.vstack([x, x + np.diag(h)]))
        return ((rows[1:] - rows[0]) / h[:, None]).T

    best, best_cost = None, np.inf
    for x0 in starts:
        x0 = np.clip(x0, lower + 1e-9 * (upper - lower), upper - 1e-9 * (upper - lower))
        sol = least_squares(fun, x0, jac=jac, bounds=(lower, upper), method="trf", x_scale=upper - lower,
                            max_nfev=10 * (len(x0) + 1), xtol=1e-4, ftol=1e-4)
        if sol.cost < best_cost:
            best, best_cost = sol.x, sol.cost
    return best


def _fit(cand: Candidate, sigma: np.ndarray, train: np.ndarray, base_x: np.ndarray | None) -> np.ndarray:
    """Fit a candidate on the training rows, starting from the base fit when given."""
    nb = 0 if base_x is None else len(base_x)
    head = cand.x0[:nb] if base_x is None else base_x
    starts = [np.concatenate([head, cand.x0[nb:]])]
    starts += [np.concatenate([head, s]) for s in cand.starts]
    return _least_squares(cand, lambda r: r[:, train] / sigma[train], starts)


def discrepancy_scale(problem: Problem, residual: np.ndarray, basis: np.ndarray | None = None) -> float:
    """Prior sd of the discrepancy weights that predicts ``residual`` best by generalised
    cross-validation (ridge regression of the residual on the basis, whitened), at most the
    domain's ``discrepancy_scale``: the free term is as flexible as the data say, no more.
    ``basis``: another basis than the problem's discrepancy basis (its condition-free columns)."""
    B = (problem.discrepancy_basis if basis is None else basis) / problem.sigma[:, None]
    y = -residual / problem.sigma
    u, sv, _ = np.linalg.svd(B, full_matrices=False)
    uy = u.T @ y
    rest = float(y @ y - uy @ uy)
    n = len(y)
    best, best_gcv = problem.discrepancy_scale, np.inf
    for scale in problem.discrepancy_scale * np.logspace(-4, 0, 33):
        keep = sv ** 2 / (sv ** 2 + 1.0 / scale ** 2)
        rss = rest + float(np.sum(((1 - keep) * uy) ** 2))
        gcv = n * rss / max(n - keep.sum(), 1.0) ** 2
        if gcv < best_gcv:
            best, best_gcv = float(scale), gcv
    return best


def _fit_discrepancy(problem: Problem, train: np.ndarray, start: np.ndarray, scale: float, cand: Candidate,
                     basis: np.ndarray) -> np.ndarray:
    """A candidate's parameters (the base's, or an effect's) and the weights of a discrepancy ``basis``
    (prior sd ``scale``) fitted together (variable projection), from ``start``: (P + B,)."""
    sigma = problem.sigma
    b = basis[train] / sigma[train, None]
    lam = 1.0 / scale ** 2
    proj = np.linalg.solve(b.T @ b + lam * np.eye(b.shape[1]), b.T)  # (K, n_train)

    def weights(r: np.ndarray) -> np.ndarray:
        return -(r[:, train] / sigma[train]) @ proj.T

    def objective(r: np.ndarray) -> np.ndarray:
        w = weights(r)
        res = (r + w @ basis.T)[:, train] / sigma[train]
        return np.concatenate([res, w / scale], axis=1)

    x = _least_squares(cand, objective, [start])
    return np.concatenate([x, weights(cand.residual(x)[None])[0]])


@dataclass(frozen=True)
class _Model:
    """How to evaluate and linearise one model (a candidate, or a candidate plus a discrepancy)."""

    name: str
    cand: Candidate
    basis: np.ndarray | None = None  # the discrepancy's basis (N, K), its weights after the candidate's parameters
    scale: float = 1.0
    start: str = BASE  # the model whose fit on the same rows starts this one's

    def residual(self, x: np.ndarray) -> np.ndarray:
        if self.basis is None:
            return self.cand.residual(x)
        nb = len(self.cand.x0)
        return self.cand.residual(x[:nb]) + self.basis @ x[nb:]

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        if self.basis is None:
            return _fd_jacobian(self.cand, x)
        nb = len(self.cand.x0)
        return np.hstack([_fd_jacobian(self.cand, x[:nb]), self.basis])

    def precision(self) -> np.ndarray:
        own = self.cand.precision()
        if self.basis is None:
            return own
        return np.concatenate([own, np.full(self.basis.shape[1], 1.0 / self.scale ** 2)])

    def fit(self, problem: Problem, train: np.ndarray, fitted: Mapping[str, np.ndarray]) -> np.ndarray:
        """Fit on the ``train`` rows; ``fitted``: the models already fitted on them (the base first)."""
        if self.basis is not None:
            return _fit_discrepancy(problem, train, fitted[self.start], self.scale, self.cand, self.basis)
        return _fit(self.cand, problem.sigma, train, fitted.get(BASE))


def _trend_models(problem: Problem, base_residual: np.ndarray) -> list[_Model]:
    """For the effects that vary with the condition: the condition-free discrepancy beside the base
    (``CONDITION_FREE``) and beside each such effect, which a trend across the conditions tells apart
    (the condition-free term can follow any gap the conditions share, none that changes between them)."""
    varying = [c for c in problem.candidates if c.varies_with_condition]
    free = problem.condition_free_basis
    if not varying or free is None or free.shape[1] == 0:
        return []
    scale = discrepancy_scale(problem, base_residual, free)
    return [_Model(CONDITION_FREE, problem.base, free, scale)] + [
        _Model(trend_name(c.name), c, free, scale, start=c.name) for c in varying]


def trend_name(effect: str) -> str:
    """The model of ``effect`` beside the condition-free discrepancy."""
    return f"{effect}+{CONDITION_FREE}"


def _effective_dof(J: np.ndarray, sigma: np.ndarray, precision: np.ndarray) -> tuple[float, np.ndarray]:
    """``tr((J'WJ + L)^-1 J'WJ)`` (a shrunk parameter counts below 1) and the normal matrix J'WJ + L."""
    Jw = J / sigma[:, None]
    A = Jw.T @ Jw
    H = A + np.diag(precision) + 1e-12 * np.trace(A) / max(len(A), 1) * np.eye(len(A))
    return float(np.trace(np.linalg.solve(H, A))), H


def _loo(J: np.ndarray, sigma: np.ndarray, precision: np.ndarray, residual: np.ndarray) -> np.ndarray:
    """Leave-one-row-out residuals ``r / (1 - h)`` from the leverage ``h`` of each row (exact for a linear
    ridge fit, first order otherwise): how well the model interpolates each measured value."""
    Jw = J / sigma[:, None]
    _, H = _effective_dof(J, sigma, precision)
    h = np.einsum("ij,ij->i", Jw @ np.linalg.inv(H), Jw)
    return residual / (1.0 - np.clip(h, 0.0, MAX_LEVERAGE))


def _aicc(chi2: float, n: int, k: float) -> float:
    """AICc with known noise: chi-square + 2k + small-sample correction (k: effective degrees of freedom)."""
    return float(chi2 + 2 * k + (2 * k * (k + 1) / (n - k - 1) if n - k - 1 > 0 else np.inf))


# --- the diagnosis --------------------------------------------------------------------------------

def _footprints(full: Mapping[str, np.ndarray], effects: tuple[str, ...]) -> np.ndarray:
    """(N, E) where each effect acts: its correction of the refitted base, squared, normalised."""
    cols = []
    for e in effects:
        c2 = (full[BASE] - full[e]) ** 2
        cols.append(c2 / c2.sum() if c2.sum() > 0 else np.full(len(c2), 1.0 / len(c2)))
    return np.column_stack(cols) if cols else np.zeros((len(full[BASE]), 0))


def _perturbations(problem: Problem, residual: np.ndarray, edf: float, n_boot: int,
                   rng: np.random.Generator) -> np.ndarray:
    """(N, n_boot) changes of the data for a bootstrap about the best model's fit: replica = fit +
    noise, i.e. data + residual + noise. The noise is drawn from sigma when it is known; otherwise
    it is the residual itself (inflated for the model's degrees of freedom) with its sign flipped
    per block (wild bootstrap), so correlated background stays correlated."""
    n = len(residual)
    if problem.noise_known:
        return residual[:, None] + problem.sigma[:, None] * rng.standard_normal((n, n_boot))
    scale = np.sqrt(n / max(n - edf, 1.0))
    block = np.arange(n) if problem.boot_block is None else np.asarray(problem.boot_block)
    _, inverse = np.unique(block, return_inverse=True)
    signs = rng.choice([-1.0, 1.0], size=(inverse.max() + 1, n_boot))
    return residual[:, None] * (1.0 + scale * signs[inverse])


@threadpool_limits.wrap(limits=1, user_api="blas")  # thin products: BLAS threads only contend
def diagnose(problem: Problem, *, n_boot: int = N_BOOT, seed: int = 0) -> Diagnosis:
    """Run the five steps of the diagnosis on ``problem``.

    Returns
    -------
    Diagnosis
        ``ranking`` is best held-out error first and always holds ``base_refit`` and
        ``discrepancy`` beside the named effects; ``verdict`` is :func:`posture.gap.verdict.judge`'s.
    """
    sigma = problem.sigma
    n = len(sigma)
    models = [_Model(BASE, problem.base)] + [_Model(c.name, c) for c in problem.candidates]
    effects = tuple(c.name for c in problem.candidates)

    # full-data fits: parameters, effective degrees of freedom, criterion, footprints
    everything = np.ones(n, bool)
    fits: dict[str, np.ndarray] = {BASE: models[0].fit(problem, everything, {})}
    scale = discrepancy_scale(problem, problem.base.residual(fits[BASE]))
    models.append(_Model(DISCREPANCY, problem.base, problem.discrepancy_basis, scale))
    trend = _trend_models(problem, problem.base.residual(fits[BASE]))
    models += trend
    ranked = {m.name for m in models} - {m.name for m in trend}
    for m in models[1:]:
        fits[m.name] = m.fit(problem, everything, fits)
    full = {m.name: m.residual(fits[m.name]) for m in models}
    edf, crit, loo = {}, {}, {}
    for m in models:
        J = m.jacobian(fits[m.name])
        edf[m.name], _ = _effective_dof(J, sigma, m.precision())
        crit[m.name] = _aicc(float(np.sum((full[m.name] / sigma) ** 2)), n, edf[m.name])
        loo[m.name] = _loo(J, sigma, m.precision(), full[m.name])
    footprint = _footprints(full, effects)

    # every model fitted on every fold's training rows, judged on its held-out rows
    folds = problem.test_folds()
    rows = np.concatenate([np.flatnonzero(test) for _, test in folds])
    spans, start = [], 0
    for _, test in folds:
        spans.append(slice(start, start + int(test.sum())))
        start += int(test.sum())
    held = {m.name: np.empty(len(rows)) for m in models}
    fold_x: list[dict[str, np.ndarray]] = []
    for (_, test), span in zip(folds, spans):
        xs: dict[str, np.ndarray] = {}
        for m in models:
            xs[m.name] = m.fit(problem, ~test, xs)
            held[m.name][span] = m.residual(xs[m.name])[test]
        fold_x.append(xs)

    # the bootstrap: residuals of the best held-out model resampled, every fold refitted by one
    # Gauss-Newton step from its fit (exact for linear models)
    best = min((m.name for m in models if m.name in ranked), key=lambda k: float(np.mean(held[k] ** 2)))  # models' order on a tie
    delta = _perturbations(problem, full[best], edf[best], n_boot, np.random.default_rng(seed))
    sse_folds = {m.name: np.zeros((len(folds), n_boot)) for m in models}
    pred_var = {m.name: np.empty(len(rows)) for m in models}
    for i, ((_, test), span, xs) in enumerate(zip(folds, spans, fold_x)):
        train = ~test
        for m in models:
            J = m.jacobian(xs[m.name])
            _, H = _effective_dof(J[train], sigma[train], m.precision())
            g = (J[train] / sigma[train, None] ** 2).T @ delta[train]  # (P, n_boot)
            r_star = held[m.name][span, None] - delta[test] + J[test] @ np.linalg.solve(H, g)
            sse_folds[m.name][i] = np.sum(r_star ** 2, axis=0)
            pred_var[m.name][span] = np.einsum("ij,ji->i", J[test], np.linalg.solve(H, J[test].T))
    sse_boot = {k: v.sum(axis=0) for k, v in sse_folds.items()}
    fold_of = np.concatenate([np.full(int(test.sum()), i) for i, (_, test) in enumerate(folds)])
    ho = HeldOut(tuple(name for name, _ in folds), rows, held, sse_boot, pred_var, loo, effects, footprint,
                 {m.start: m.name for m in trend if m.name != CONDITION_FREE}, fold_of, sse_folds)

    names = {m.name: (m.cand.param_names + ("discrepancy_rms",) if m.basis is not None else m.cand.param_names)
             for m in models}
    values = dict(fits)
    for m in models:
        if m.basis is not None:
            nb = len(m.cand.x0)
            values[m.name] = np.append(fits[m.name][:nb], np.sqrt(np.mean((m.basis @ fits[m.name][nb:]) ** 2)))
    params = {k: {p: float(v) for p, v in zip(names[k], values[k])} for k in names}
    places = {c.name: c.place for c in problem.candidates}
    ranking, gap, verdict = judge(problem, ho, params, crit, edf, places, fits, full)
    where = localise(full[BASE], problem)
    return Diagnosis(problem.domain, gap, where, ranking, verdict, full[BASE], fits, full)

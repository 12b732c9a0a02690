"""The gap engine on a toy domain with a known answer: an exponential decay, a missing bump."""
import numpy as np
import pytest

from posture.gap.engine import BASE, DISCREPANCY, Candidate, Problem, diagnose
from skeletons.errors import GapError

X = np.linspace(0.0, 4.0, 80)
SIGMA = 0.01
PART = np.minimum((X / 4.0 * 4).astype(int), 3)  # four blocks of x


def _bump(x, centre):
    return np.exp(-0.5 * ((x - centre) / 0.4) ** 2)


def _problem(y, *, twin_factor=None):
    """Base a*exp(-b x); candidates: a bump (free height and centre), a slope; optionally a twin of
    the bump that differs from it only on a measurement not taken ('far_end')."""
    base = lambda x: x[0] * np.exp(-x[1] * X) - y  # noqa: E731
    lo, hi = np.array([0.1, 0.01]), np.array([5.0, 3.0])
    def predict(factor):
        return lambda x: {"far_end": np.array([x[2] * factor if len(x) > 2 else 0.0])}
    cands = [
        Candidate("bump", ("a", "b", "height", "centre"), np.array([1.0, 0.5, 0.0, 2.0]),
                  np.r_[lo, -1.0, 0.5], np.r_[hi, 1.0, 3.5], lambda x: base(x) + x[2] * _bump(X, x[3]),
                  predict(1.0), starts=(np.array([0.1, 1.0]), np.array([0.1, 3.0]))),
        Candidate("slope", ("a", "b", "slope"), np.array([1.0, 0.5, 0.0]), np.r_[lo, -1.0], np.r_[hi, 1.0],
                  lambda x: base(x) + x[2] * X, predict(0.0)),
    ]
    if twin_factor is not None:
        c = cands[0]
        cands.append(Candidate("twin", c.param_names, c.x0, c.lower, c.upper, c.residual, predict(twin_factor),
                               starts=c.starts))
    places = tuple({"block": int(b)} for b in range(4))
    basis = np.stack([_bump(X, c) for c in np.linspace(0, 4, 5)], axis=1)
    return Problem("toy", "rms", np.full(len(X), SIGMA), PART, PART, places,
                   Candidate(BASE, ("a", "b"), np.array([1.0, 0.5]), lo, hi, base, predict(0.0)),
                   tuple(cands), basis, 0.3, unmeasured_sigma=SIGMA)


def _measure(height, seed):
    rng = np.random.default_rng(seed)
    return 2.0 * np.exp(-0.7 * X) + height * _bump(X, 2.5) + rng.normal(0, SIGMA, len(X))


def test_injected_bump_is_found_where_it_is():
    d = diagnose(_problem(_measure(0.08, 1)), n_boot=100)
    assert d.ranking[0].effect == "bump"
    assert {f.effect for f in d.ranking} == {"bump", "slope", BASE, DISCREPANCY}
    v = d.verdict
    assert (v["effect"], v["identifiable"], v["next_measurement"]) == ("bump", True, None)
    assert v["closure"] == pytest.approx(d.ranking[0].closure)
    # the bump is the whole gap: it explains what the free discrepancy explains, nothing stays unexplained
    assert v["confidence"] == "complete" and v["explained_share"] > 0.85
    assert v["unexplained"]["share"] == pytest.approx(1.0 - v["explained_share"])
    assert d.ranking[0].closure > 0.5
    lo, hi = d.ranking[0].closure_ci
    # the refitting bootstrap gives an interval of some width about the estimate that stays clear of 0
    assert lo < d.ranking[0].closure < hi and 0.3 < lo and hi - lo < 0.5
    # effective degrees of freedom: the ridge-shrunk discrepancy weights count below one each
    disc = next(f for f in d.ranking if f.effect == DISCREPANCY)
    assert 2.0 < disc.edf < 2 + 5 and d.ranking[0].edf == pytest.approx(4.0, abs=0.05)
    assert d.ranking[0].params["centre"] == pytest.approx(2.5, abs=0.1)
    assert d.where[0]["block"] == 2  # x = 2.5 lies in the third block
    assert sum(w["share"] for w in d.where) == pytest.approx(1.0)
    assert d.gap["base_heldout"] > 2 * d.gap["noise_floor"]
    assert d.gap["noise_floor"] == pytest.approx(SIGMA)


@pytest.mark.parametrize("seed", [2, 3])
def test_nothing_injected_nothing_named(seed):
    d = diagnose(_problem(_measure(0.0, seed)), n_boot=100)
    assert d.verdict["effect"] is None
    assert SIGMA * 0.8 < d.gap["base_heldout"] < SIGMA * 1.6  # block extrapolation adds a little


def test_twins_are_not_identifiable_and_the_separating_measurement_is_named():
    d = diagnose(_problem(_measure(0.08, 4), twin_factor=-1.0), n_boot=50)
    assert d.verdict["effect"] is None
    assert d.verdict["identifiable"] is False
    assert d.verdict["next_measurement"] == "far_end"


def test_one_part_is_refused():
    p = _problem(_measure(0.0, 5))
    with pytest.raises(GapError, match="only one held-out part"):
        Problem(p.domain, p.metric, p.sigma, np.zeros(len(X), int), p.place, p.places, p.base, p.candidates,
                p.discrepancy_basis, 0.3)


def test_an_effect_fitted_onto_a_bound_of_its_range_is_flagged():
    from posture.gap.problem import Fitted
    from posture.gap.verdict import _at_bound

    base = Candidate("base_refit", ("a",), np.zeros(1), np.array([-1.0]), np.array([1.0]), lambda x: x)
    eff = Candidate("cushion", ("a", "k", "m"), np.zeros(3), np.array([-1.0, 4.0, 0.05]), np.array([1.0, 6.5, 12.0]),
                    lambda x: x)

    class P:  # only what _at_bound reads
        candidates = (eff,)

    P.base = base

    def fitted(k, m):
        return Fitted("cushion", 0.0, 0.0, 0.0, (0.0, 0.0), 0.0, {"a": 1.0, "k": k, "m": m})

    assert _at_bound(P, fitted(5.0, 3.0)) == []  # the base's own parameter on its bound does not count
    assert _at_bound(P, fitted(6.5, 3.0)) == ["k"]
    assert _at_bound(P, fitted(6.49, 0.05)) == ["k", "m"]  # within 0.5 % of the range
    assert _at_bound(P, fitted(6.4, 0.2)) == []

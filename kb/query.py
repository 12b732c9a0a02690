"""Query the knowledge base by stature and mass (and sex), vectorised over many bodies.

``KnowledgeBase(path).query(stature_m=..., mass_kg=..., sex=...)`` returns a ``KnowledgeBasePrediction``:
for every modelled quantity the mean and the **predictive sd of a new individual** of that body
(the spread of measured subjects of one size about the fitted trend, plus the uncertainty of the
fit itself: ``kb.interpolate``), whether each body lies outside the convex hull of the measured
subjects of its sex in (standardised) stature-mass space and how far, and the nearest measured
subjects. Outside the hull the sd is widened by ``1 + distance`` (distance in sd of the cohort's
stature and mass), on top of the models' own growth away from the data.

A body that is not a plausible adult (``skeletons.types.body_problems``: stature, mass, body-mass
index), has an unknown sex, or a sex the knowledge base has no subjects of, gets a masked row:
NaN values and its reason in ``problems``; the other bodies of the call are answered.

Comfort is a probability (``comfort_probabilities``): the share of drivers of this body expected
inside each comfort range under the predictive distribution, and (``comfort_distribution``) the
chance that every ranged angle is inside and the distribution of the discomfort index, by
sampling the angles with the between-subject correlations stored at build time. The verdict of
an angle (``to_dict``) is where at least half of these drivers are (inside, below or above its
range), or ``uncertain`` when no side holds half of them.
"""
from __future__ import annotations

import functools
import os
import sqlite3
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pandas as pd
from scipy.spatial import ConvexHull, QhullError, cKDTree
from scipy.special import ndtr  # standard normal CDF (scipy.stats costs seconds to import)

from posture.comfort import discomfort_scores, load_ranges, range_arrays
from posture.angle_names import ANGLE_NAMES
from skeletons.errors import KnowledgeBaseError, PostureError
from skeletons.types import body_problems, check_sex

from . import interpolate, schema

#: boundary tolerance of the hull test, in standardised units
HULL_TOL = 1e-9
N_NEAREST = 3
#: samples of the predictive distribution per body for the comfort distribution
N_SAMPLES = 4000
#: what every +- of the knowledge base is
SD_MEANING = "sd of new individuals of this body (between-subject spread + interpolation uncertainty)"


class StatureMassHull:
    """Convex hull of measured bodies in standardised stature-mass space; distance outside it.

    With fewer than three bodies, or all on a line, the hull is the segment (or point) they span.
    """

    def __init__(self, z: np.ndarray):
        pts = np.unique(np.asarray(z, float), axis=0)
        self.equations = None
        try:
            hull = ConvexHull(pts)
            self.equations = hull.equations
            ring = pts[hull.vertices]  # counter-clockwise in 2-D
        except (QhullError, ValueError):
            if len(pts) > 1:  # collinear: the extreme points along the line
                t = (pts - pts[0]) @ (pts[-1] - pts[0])
                ring = pts[[t.argmin(), t.argmax()]]
            else:
                ring = pts
        self.a = ring
        self.b = np.roll(ring, -1, axis=0)

    def distance(self, z: np.ndarray) -> np.ndarray:
        """(N,) distance outside the hull, 0 inside or on it."""
        z = np.asarray(z, float)
        d = np.zeros(len(z))
        if self.equations is not None:
            outside = (z @ self.equations[:, :2].T + self.equations[:, 2]).max(1) > HULL_TOL
        else:
            outside = np.ones(len(z), bool)
        if outside.any():  # distance to the nearest edge, x and y apart (no reductions over an axis of 2)
            zx, zy = z[outside, 0][:, None], z[outside, 1][:, None]
            ax, ay = self.a[:, 0], self.a[:, 1]
            abx, aby = self.b[:, 0] - ax, self.b[:, 1] - ay
            den = abx * abx + aby * aby
            den = np.where(den > 0, den, 1.0)
            apx, apy = zx - ax, zy - ay                            # (N, E)
            t = np.clip((apx * abx + apy * aby) / den, 0.0, 1.0)
            dx, dy = apx - t * abx, apy - t * aby
            d[outside] = np.sqrt((dx * dx + dy * dy).min(1))
        return np.where(d <= HULL_TOL, 0.0, d)


def _bodies(stature_m: Any, mass_kg: Any, where: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Broadcast bodies to 1-D float arrays and give each one's plausibility problem ("" when plausible)."""
    try:
        h, m = np.broadcast_arrays(np.atleast_1d(np.asarray(stature_m, float)), np.atleast_1d(np.asarray(mass_kg, float)))
    except (TypeError, ValueError):
        raise KnowledgeBaseError(f"{where}: stature_m and mass_kg must be numbers or arrays of one length "
                                 f"(got {np.shape(stature_m)} and {np.shape(mass_kg)}). Pass one value per body.") from None
    if h.ndim != 1:
        raise KnowledgeBaseError(f"{where}: stature_m has shape {h.shape}; pass a 1-D array, one value per body.")
    return np.array(h, float), np.array(m, float), body_problems(h, m)


def _sex_of(value: Any, known: tuple[str, ...], where: str) -> tuple[str, str]:
    """(sex, problem) of one sex value: "" for none given; the problem is "" when it is usable."""
    if value is None or (isinstance(value, float) and np.isnan(value)) or value == "":
        return "", ""
    try:
        s = check_sex(value, where=where)
    except PostureError as exc:
        return "", str(exc).removeprefix(f"{where}: ")
    if s not in known:
        return s, (f"sex={value!r}, but the knowledge base has only {', '.join(known)} subjects. "
                   f"Query without --sex or build with {s} trials.")
    return s, ""


def _sexes(sex: Any, n: int, known: tuple[str, ...], where: str) -> tuple[np.ndarray, np.ndarray | None]:
    """(n,) "female"/"male", or "" for a query that ignores sex; and each body's sex problem (None: none)."""
    if sex is None or np.ndim(sex) == 0:
        s, problem = _sex_of(sex, known, where)
        return np.full(n, s, dtype="<U6"), (np.full(n, problem) if problem else None)
    raw = np.asarray(sex)
    if raw.shape != (n,):
        raise KnowledgeBaseError(f"{where}: {raw.shape[0]} sex values for {n} bodies. Pass one sex, or one per body.")
    if raw.dtype.kind == "U" and set(known) <= {"female", "male"}:  # text: the exact names in one pass each
        exact = {v: raw == v for v in known}
        if sum(int(e.sum()) for e in exact.values()) == n:
            out = np.full(n, known[0], dtype="<U6")
            for v, rows in exact.items():
                out[rows] = v
            return out, None
    codes, uniques = pd.factorize(raw.astype(object), use_na_sentinel=False)
    found = [_sex_of(v, known, where) for v in uniques]
    out = np.array([s for s, _ in found], dtype="<U6")[codes]
    problems = [p for _, p in found]
    return out, (np.array(problems)[codes] if any(problems) else None)


@dataclass(frozen=True, eq=False)
class KnowledgeBasePrediction:
    """What the knowledge base predicts for N bodies, interpolated over the measured subjects (compare
    ``posture.predict.PackagePrediction``, one posture optimised in a vehicle package).

    Attributes
    ----------
    stature_m, mass_kg : (N,) the bodies; sex : (N,) "female"/"male", "" where sex was not given
    quantities, kinds : (Q,) names (unit in the name) and kinds (``kb.schema.KINDS``)
    mean, sd : (N, Q) prediction and its uncertainty: the sd of a new individual of this body
        (``SD_MEANING``), quantity units; NaN in a masked row
    problems : (N,) why a body was not answered ("" where it was): implausible body, unknown sex,
        or a sex the knowledge base has no subjects of
    extrapolated : (N,) True outside the hull of the measured subjects (of that sex)
    hull_distance : (N,) distance outside the hull, in cohort sd of stature and mass (NaN when masked)
    nearest : (N, k) row indices into ``subjects`` (-1 when masked); nearest_distance : (N, k) same units
        (found when first asked for: a population query does not pay for them)
    subjects : the measured subjects (``kb.schema.subject_table``)
    correlation : (Q, Q) between-subject correlation of the quantities (stored at build time)
    """

    stature_m: np.ndarray
    mass_kg: np.ndarray
    sex: np.ndarray
    quantities: tuple[str, ...]
    kinds: tuple[str, ...]
    mean: np.ndarray
    sd: np.ndarray
    problems: np.ndarray
    extrapolated: np.ndarray
    hull_distance: np.ndarray
    subjects: pd.DataFrame
    correlation: np.ndarray
    neighbours: Callable[[], tuple[np.ndarray, np.ndarray]] = field(repr=False, default=None)
    #: (package name, front x, rear x) of the H-point's seat travel when the base is in a package's frame
    seat_travel: tuple[str, float, float] | None = None
    _found: dict = field(default_factory=dict, repr=False)

    def __len__(self) -> int:
        return len(self.stature_m)

    @property
    def nearest(self) -> np.ndarray:
        """(N, k) row indices into ``subjects`` of each body's nearest measured subjects (-1 when masked)."""
        return self._neighbours()[0]

    @property
    def nearest_distance(self) -> np.ndarray:
        """(N, k) their distances, in cohort sd of stature and mass."""
        return self._neighbours()[1]

    def _neighbours(self) -> tuple[np.ndarray, np.ndarray]:
        if "nearest" not in self._found:
            self._found["nearest"] = self.neighbours()
        return self._found["nearest"]

    @property
    def valid(self) -> np.ndarray:
        """(N,) True where the body was answered."""
        return self.problems == ""

    def value(self, quantity: str) -> tuple[np.ndarray, np.ndarray]:
        """(N,) mean and sd of one quantity."""
        if quantity not in self.quantities:
            raise KnowledgeBaseError(f"query: no quantity {quantity!r} in the knowledge base. "
                                     f"It has {', '.join(self.quantities[:8])}, ...")
        j = self.quantities.index(quantity)
        return self.mean[:, j], self.sd[:, j]

    def table(self) -> pd.DataFrame:
        """One row per body: stature_m, mass_kg, sex, problem, extrapolated, hull_distance, then <q> and <q>_sd."""
        out = pd.DataFrame({"stature_m": self.stature_m, "mass_kg": self.mass_kg, "sex": self.sex,
                            "problem": self.problems, "extrapolated": self.extrapolated,
                            "hull_distance": self.hull_distance})
        cols = {}
        for j, q in enumerate(self.quantities):
            cols[q], cols[sd_name(q)] = self.mean[:, j], self.sd[:, j]
        return pd.concat([out, pd.DataFrame(cols)], axis=1)

    def ranged(self, source: str = "consensus") -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray]:
        """Angles with a comfort range that the knowledge base models: names, columns of ``quantities``, low, high (deg)."""
        low, high = range_arrays(load_ranges(source))
        names, cols, lo, hi = [], [], [], []
        for a, l, h in zip(ANGLE_NAMES, low, high):
            if np.isfinite(l) and np.isfinite(h) and f"{a}_deg" in self.quantities:
                names.append(a)
                cols.append(self.quantities.index(f"{a}_deg"))
                lo.append(l)
                hi.append(h)
        return names, np.array(cols, int), np.array(lo), np.array(hi)

    def comfort_probabilities(self, source: str = "consensus") -> dict[str, pd.DataFrame]:
        """Per body and angle with a comfort range: probability inside, below and above it.

        The probability that a new individual of this body has the angle inside its range,
        under the normal predictive distribution (mean, sd). Returns ``{"inside", "below",
        "above"}`` -> DataFrame (N bodies x angles); NaN in masked rows.
        """
        names, cols, lo, hi = self.ranged(source)
        mean, sd = self.mean[:, cols], np.maximum(self.sd[:, cols], 1e-12)  # a constant angle: 0 or 1
        below, above = ndtr((lo - mean) / sd), 1.0 - ndtr((hi - mean) / sd)
        return {k: pd.DataFrame(v, columns=names) for k, v in
                (("inside", 1.0 - below - above), ("below", below), ("above", above))}

    def comfort_distribution(self, i: int = 0, *, source: str = "consensus", n_samples: int = N_SAMPLES,
                             seed: int = 0) -> dict[str, Any]:
        """Body ``i``'s comfort as a distribution over drivers of this body (sampled, seeded).

        Angles are drawn from the predictive distribution with the stored between-subject
        correlations (left and right sides, neighbouring joints), then scored as
        ``posture.comfort`` scores a trial. Returns ``all_inside_probability`` (every ranged angle
        inside its range) and ``discomfort_index_drivers`` {mean, sd, p05, p50, p95}: the index of
        drivers of this body under today's ranges (beside ``discomfort_index``, the interpolation
        of the trials' own indices, scored when they were processed).
        """
        names, cols, lo, hi = self.ranged(source)
        if not self.valid[i] or not len(cols):
            return {"all_inside_probability": None, "discomfort_index_drivers": None}
        x = self.draws(np.array([i]), cols, n_samples, np.random.default_rng(seed))[0]
        inside = ((x >= lo) & (x <= hi)).all(1)
        index = discomfort_scores(x, lo[None, :], hi[None, :]).mean(1)
        return {"all_inside_probability": float(inside.mean()),
                "discomfort_index_drivers": {"mean": float(index.mean()), "sd": float(index.std()),
                                     **{f"p{int(p):02d}": float(np.percentile(index, p)) for p in (5, 50, 95)}}}

    def draws(self, rows: np.ndarray, cols: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
        """(len(rows), n, len(cols)) drivers drawn for bodies ``rows``: quantities ``cols`` from their
        normal predictive distribution, correlated as the stored between-subject correlation says."""
        w, v = np.linalg.eigh(self.correlation[np.ix_(cols, cols)])
        root = v * np.sqrt(np.clip(w, 0.0, None))                # corr = root root'
        z = rng.standard_normal((len(rows), n, len(cols))) @ root.T
        return self.mean[rows][:, None, cols] + z * self.sd[rows][:, None, cols]

    def to_dict(self, i: int = 0, *, source: str = "consensus") -> dict[str, Any]:
        """Body ``i`` as the JSON of ``posture kb query --json``.

        Raises
        ------
        KnowledgeBaseError
            Body ``i`` is a masked row: its reason.
        """
        if not self.valid[i]:
            raise KnowledgeBaseError(f"query: {self.problems[i]}")

        def of(kind: str) -> dict[str, tuple[float, float]]:
            return {q: (float(self.mean[i, j]), float(self.sd[i, j]))
                    for j, (q, k) in enumerate(zip(self.quantities, self.kinds)) if k == kind}

        angles = {q.removesuffix("_deg"): v for q, v in of("angle").items()}
        positions, torques, contacts = of("position"), of("torque"), of("contact")
        comfort, vib = of("comfort"), of("vibration")
        p = {k: t.iloc[i].to_dict() for k, t in self.comfort_probabilities(source).items()}
        verdicts = {a: next((k for k in ("inside", "below", "above") if p[k][a] >= 0.5), "uncertain") for a in p["inside"]}
        near = self.subjects.iloc[self.nearest[i]]
        return {
            "body": {"stature_m": float(self.stature_m[i]), "mass_kg": float(self.mass_kg[i]),
                     "sex": self.sex[i] or None},
            "sd_meaning": SD_MEANING,
            "angles_deg": {a: m for a, (m, _) in angles.items()},
            "angles_sd_deg": {a: s for a, (_, s) in angles.items()},
            "positions_m": {q: m for q, (m, _) in positions.items()},
            "positions_sd_m": {q: s for q, (_, s) in positions.items()},
            "torques_nm": {q: m for q, (m, _) in torques.items()},
            "torques_sd_nm": {q: s for q, (_, s) in torques.items()},
            "contacts_n": {q: m for q, (m, _) in contacts.items()},
            "contacts_sd_n": {q: s for q, (_, s) in contacts.items()},
            "comfort": {**{q: m for q, (m, _) in comfort.items()},
                        **{sd_name(q): s for q, (_, s) in comfort.items()},
                        "probability_inside": p["inside"], "probability_below": p["below"],
                        "probability_above": p["above"],
                        "verdicts": verdicts,
                        **self.comfort_distribution(i, source=source)},
            "vibration": {**{q: m for q, (m, _) in vib.items()}, **{sd_name(q): s for q, (_, s) in vib.items()}},
            "extrapolated": bool(self.extrapolated[i]),
            "hull_distance": float(self.hull_distance[i]),
            "nearest_subjects": [
                {"name": r.name, "sex": r.sex, "stature_m": float(r.stature_m), "mass_kg": float(r.mass_kg),
                 "distance": float(d)}
                for r, d in zip(near.itertuples(), self.nearest_distance[i])],
            "notes": self.notes(i),
        }

    def notes(self, i: int = 0) -> list[str]:
        """What body ``i``'s prediction says that cannot be: an H-point beyond the package's seat travel
        (a walkthrough: a 2.2 m driver's H-point lay 7.6 cm behind the sedan's rear end, without a word)."""
        if self.seat_travel is None or "h_point_x_m" not in self.quantities:
            return []
        name, front, rear = self.seat_travel
        x = float(self.mean[i, self.quantities.index("h_point_x_m")])
        beyond = rear - x if x < rear else x - front if x > front else 0.0
        if not np.isfinite(x) or beyond <= 0.005:
            return []
        end = "rear" if x < rear else "front"
        return [f"the H-point x {x:.3f} m lies {100 * beyond:.1f} cm beyond the {end} end of package {name!r}'s seat "
                f"travel ({rear if end == 'rear' else front:.3f} m): a driver of this body would sit at that end"
                + (", and the prediction is extrapolated" if self.extrapolated[i] else "")]


def sd_name(quantity: str) -> str:
    """``knee_l_deg`` -> ``knee_l_sd_deg``; ``discomfort_index`` -> ``discomfort_index_sd``."""
    for unit in ("_deg", "_nm", "_n", "_hz", "_ms2", "_m"):
        if quantity.endswith(unit):
            return f"{quantity.removesuffix(unit)}_sd{unit}"
    return f"{quantity}_sd"


class KnowledgeBase:
    """An opened knowledge base: the stored subjects and the models chosen at build time.

    Raises
    ------
    KnowledgeBaseError
        The file is missing, not a knowledge base, damaged (SQLite integrity check), edited into
        something inconsistent, or has no subjects or no fitted models.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        con = schema.connect(self.path)
        try:
            self._load(con)
        except KnowledgeBaseError:
            raise
        except (sqlite3.Error, ValueError, TypeError, KeyError, IndexError, np.linalg.LinAlgError) as exc:
            raise KnowledgeBaseError(f"{self.path}: inconsistent knowledge base ({type(exc).__name__}: {exc}). "
                                     f"Build a new one with 'posture kb build RESULTS --out "
                                     f"{schema.free_name(self.path)}'.") from None
        finally:
            con.close()

    def _load(self, con: sqlite3.Connection) -> None:
        self.subjects, self.values, self.kinds = schema.subject_table(con)
        rows = con.execute("SELECT quantity, method, sex_mode, params, loso_rmse, n_subjects FROM models").fetchall()
        self.metadata = {k: schema.get_meta(con, k) for (k,) in con.execute("SELECT key FROM metadata")}
        if len(self.subjects) == 0:
            raise KnowledgeBaseError(f"{self.path}: the knowledge base has no subjects. Build it again from "
                                     "results folders with 'posture kb build RESULTS --out FILE'.")
        if not rows:
            raise KnowledgeBaseError(f"{self.path}: the knowledge base has no fitted models "
                                     f"({len(self.subjects)} subjects; at least {interpolate.MIN_SUBJECTS + 1} are needed). "
                                     "Build it from more trials.")
        bad = body_problems(self.subjects["stature_m"].to_numpy(), self.subjects["mass_kg"].to_numpy())
        if (bad != "").any() or not self.subjects["sex"].isin(interpolate.SEXES).all():
            raise ValueError(f"stored subject {bad[bad != ''][0] if (bad != '').any() else 'sex'} is not plausible")
        self.choices = {r[0]: interpolate.choice_from_row(r[1:]) for r in rows}
        unknown = sorted(set(self.choices) - set(self.values.columns))
        if unknown or any(c.method not in interpolate.METHODS for c in self.choices.values()):
            raise ValueError(f"models of unknown quantities or methods ({', '.join(unknown[:3]) or 'method'})")
        sc = self.metadata["input_scaling"]
        self.scaling = interpolate.Scaling(tuple(map(float, sc["mean"])), tuple(map(float, sc["sd"])))
        if not (np.isfinite(self.scaling.mean).all() and np.all(np.asarray(self.scaling.sd) > 0)):
            raise ValueError(f"input_scaling {sc} is not finite and positive")
        sex = self.subjects["sex"].to_numpy().astype(str)
        h, m = self.subjects["stature_m"].to_numpy(float), self.subjects["mass_kg"].to_numpy(float)
        self.interpolant = interpolate.Interpolant(h, m, sex, self.values, self.choices, self.scaling)
        self.correlation = self._correlation()
        z = self.scaling(h, m)
        self._groups = {"": np.arange(len(z))} | {s: np.flatnonzero(sex == s) for s in self.interpolant.sexes}
        self._hulls = {s: StatureMassHull(z[rows]) for s, rows in self._groups.items()}
        self._trees = {s: cKDTree(z[rows]) for s, rows in self._groups.items()}

    def _correlation(self) -> np.ndarray:
        """(Q, Q) stored between-subject correlation in the order of ``quantities`` (identity where absent)."""
        stored = self.metadata.get("residual_correlation") or {}
        names, matrix = stored.get("quantities", []), np.asarray(stored.get("matrix", []), float)
        q = self.quantities
        out = np.eye(len(q))
        if len(names) and matrix.shape == (len(names), len(names)):
            index = {n: k for k, n in enumerate(names)}
            have = [j for j, n in enumerate(q) if n in index]
            src = [index[q[j]] for j in have]
            out[np.ix_(have, have)] = matrix[np.ix_(src, src)]
        return out

    @property
    def quantities(self) -> tuple[str, ...]:
        return self.interpolant.quantities

    def models(self) -> pd.DataFrame:
        """One row per quantity: method, sex_mode, params, n_subjects and every candidate's LOSO RMSE."""
        return pd.DataFrame([{"quantity": q, "kind": self.kinds[q], "method": c.method, "sex_mode": c.sex_mode,
                              "params": c.params, "n_subjects": c.n_subjects,
                              **{f"loso_rmse[{k}]": v for k, v in c.loso_rmse.items()}}
                             for q, c in self.choices.items()])

    def query(self, *, stature_m: Any, mass_kg: Any, sex: Any = None, n_nearest: int = N_NEAREST) -> KnowledgeBasePrediction:
        """Predict every modelled quantity for bodies of ``stature_m`` (m) and ``mass_kg`` (kg).

        Parameters
        ----------
        stature_m, mass_kg : float or (N,) array_like
        sex : None (sex-pooled models, hull of all subjects), "female"/"male", or (N,) of these
        n_nearest : how many nearest measured subjects to name per body (found when first asked for)

        A body that cannot be answered is a masked row with its reason in ``problems``
        (module docstring); only arguments of the wrong shape raise.
        """
        where = f"{self.path.name} query"
        h, m, problems = _bodies(stature_m, mass_kg, where)
        sex_arr, sex_problems = _sexes(sex, len(h), self.interpolant.sexes, where)
        if sex_problems is not None:  # the body's own problem first
            problems = np.where(problems == "", sex_problems, problems)
        ok = problems == ""
        q = self.quantities
        masked = not ok.all()
        hq, mq, sq = h, m, sex_arr
        if masked:  # a masked row is computed as a harmless body, then blanked: no gathering of the others
            usable = sex_arr[ok][0] if ok.any() else self.interpolant.sexes[0]
            hq = np.where(ok, h, self.scaling.mean[0])
            mq = np.where(ok, m, self.scaling.mean[1])
            sq = np.where(ok, sex_arr, usable)
        z = self.scaling(hq, mq)
        mean, sd = self.interpolant.at(z, sq)
        dist = np.zeros(len(z))
        for s, rows, sel in self._by_sex(sq):
            d = self._hulls[s].distance(z if sel is None else z[sel])
            if sel is None:
                dist = d
            else:
                dist[sel] = d
        sd *= (1.0 + dist)[:, None]
        if masked:
            bad = ~ok
            mean[bad], sd[bad], dist[bad] = np.nan, np.nan, np.nan
        return KnowledgeBasePrediction(h, m, sex_arr, q, tuple(self.kinds[x] for x in q), mean, sd,
                                       problems, ok & (np.nan_to_num(dist) > 0), dist, self.subjects, self.correlation,
                                       lambda: self._nearest(z, sq, ok, n_nearest), seat_travel=self.seat_travel)

    @functools.cached_property
    def seat_travel(self) -> tuple[str, float, float] | None:
        """(name, front x, rear x) of the seat travel of the package the base's positions are in: its
        file when it is still there, else the bundled package of that name; None otherwise."""
        stored = self.metadata.get("package")
        if not isinstance(stored, dict) or not stored.get("name"):
            return None
        from posture.package import load_package
        from skeletons.errors import PackageError

        for source in (stored.get("file"), stored.get("name")):
            if not source:
                continue
            try:
                p = load_package(source)
            except (PackageError, OSError):
                continue
            if p.name == stored["name"]:
                return p.name, float(p.h_point_front_m[0]), float(p.h_point_rear_m[0])
        return None

    def _by_sex(self, sex: np.ndarray):
        """(group, subject rows, body selection or None for all) for each sex group the bodies use."""
        for s, rows in self._groups.items():
            sel = sex == s
            if sel.all():
                yield s, rows, None
                return
            if sel.any():
                yield s, rows, sel

    def _nearest(self, z: np.ndarray, sex: np.ndarray, ok: np.ndarray, n_nearest: int) -> tuple[np.ndarray, np.ndarray]:
        """(N, k) nearest measured subjects of each body's sex group and their distances."""
        groups = list(self._by_sex(sex))
        k = min([n_nearest] + [len(rows) for _, rows, _ in groups])
        nearest, nearest_d = np.full((len(z), k), -1), np.full((len(z), k), np.nan)
        if k:
            for s, rows, sel in groups:
                dd, idx = self._trees[s].query(z if sel is None else z[sel], k=k)
                idx, dd = rows[np.reshape(idx, (-1, k))], np.reshape(dd, (-1, k))
                if sel is None:
                    nearest, nearest_d = idx, dd
                else:
                    nearest[sel], nearest_d[sel] = idx, dd
        nearest[~ok], nearest_d[~ok] = -1, np.nan
        return nearest, nearest_d


def open(path: str | Path) -> KnowledgeBase:  # noqa: A001 - kb.open(path) is the contract's name
    """Open a knowledge base built by ``posture kb build`` (``kb.builder.build``)."""
    return KnowledgeBase(path)


def opened(kb: KnowledgeBase | str | os.PathLike, where: str) -> KnowledgeBase:
    """``kb`` itself, or the knowledge base at that path (``open``): the functions that take an opened
    knowledge base take its file too (a walkthrough's ``kb.validate("kb.sqlite")`` met an AttributeError).

    Raises
    ------
    TypeError
        ``kb`` is neither (the message names ``where``, the function).
    """
    if isinstance(kb, KnowledgeBase):
        return kb
    if isinstance(kb, (str, os.PathLike)):
        return KnowledgeBase(kb)
    raise TypeError(f"{where}: expected a KnowledgeBase (kb.open(path)) or the path of a knowledge-base file, "
                    f"got {type(kb).__name__}.")

"""Lumped-parameter vibration models: point masses and Kelvin-Voigt links, held as data.

A model is a set of named masses and a list of links between named nodes; the node
``"base"`` is the excitation (seat pan / floor, vertical displacement z0) and ``"ground"`` a
node that does not move at all (a rotation held against the non-rotating vehicle frame). Each
link is a spring and a damper in parallel whose stiffness and damping are *named parameters*,
so two links can share one value (the two hips of the 5-DOF model share k3, c3) and an
identification can free any of them. A link may also be stretched by a further coordinate
through a gain parameter (``Link.coupling``: a neck stretched by the head's pitch about an
eccentric pivot), and a coordinate may be a rotation (``rotations``, inertia in kg m^2).

Everything is solved here, for one model (``transmissibility``, ``apparent_mass``, ...) or for
B parameter sets of one topology at once (``responses``, which the gap diagnosis fits with):
each link's deformation is a row of gains over [z0, z] (``link_gains``), and
``K = sum_l k_l g_l g_l^T`` (likewise C).

Equation of motion, absolute coordinates z (n,):

    M z'' + C z' + K z = Kb z0 + Cb z0'

For base excitation the acceleration, velocity and displacement transmissibilities are all
equal, z''/z0'' = z/z0 = (K - w^2 M + jw C)^-1 (Kb + jw Cb). The time response uses the
relative coordinates x = z - z0 (every mass hangs on the base through some path, so
K 1 = Kb and C 1 = Cb): M x'' + C x' + K x = -M 1 z0'', which needs only the seat
acceleration, not its integral.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Iterable, Literal, Mapping, NamedTuple

import numpy as np
import pandas as pd
from scipy import optimize, signal

from skeletons.errors import VibrationError

BASE = "base"
#: a fixed node: a link to it restrains a coordinate without passing the seat's motion on
GROUND = "ground"

#: defaults when a model does not state a parameter's bounds (N/m for k, N s/m for c)
DEFAULT_K_BOUNDS = (0.0, 2.0e6)
DEFAULT_C_BOUNDS = (0.0, 1.0e5)

Quantity = Literal["displacement", "velocity", "acceleration"]


class Resonance(NamedTuple):
    """The largest |transmissibility| of one mass: where and how high. A tuple, so ``f, peak = r`` unpacks it."""

    frequency_hz: float
    magnitude: float  # |z_i / z0| at the peak (dimensionless; rad per m for a rotation)


@dataclass(frozen=True)
class Link:
    """A Kelvin-Voigt element between nodes ``a`` and ``b`` (a mass name, ``"base"`` or ``"ground"``).

    ``k`` and ``c`` name the model parameters (N/m, N s/m) that give its stiffness and damping.
    ``coupling``: further coordinates in its deformation, ``((node, gain parameter), ...)``; the
    deformation is ``z_a - z_b - sum(value(gain) * z_node)`` (m per rad for a rotation).
    """

    a: str
    b: str
    k: str
    c: str
    label: str = ""
    coupling: tuple[tuple[str, str], ...] = ()


@dataclass(frozen=True, eq=False)
class LumpedModel:
    """Masses (kg) and links between them; ``params`` holds every link's k and c values.

    Parameters
    ----------
    masses : mapping name -> kg, in output order
    links : the Kelvin-Voigt elements
    params : mapping parameter name -> value (N/m or N s/m)
    bounds : mapping parameter name -> (low, high) for identification; parameters not
        listed get DEFAULT_K_BOUNDS, or DEFAULT_C_BOUNDS when a link uses them as damping
    name : shown in messages
    rotations : the coordinates that are rotations (their "mass" is an inertia, kg m^2); they
        count in no mass total
    """

    masses: Mapping[str, float]
    links: tuple[Link, ...]
    params: Mapping[str, float]
    bounds: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    name: str = "model"
    rotations: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        masses = {str(k): float(v) for k, v in dict(self.masses).items()}
        links = tuple(self.links)
        params = {str(k): float(v) for k, v in dict(self.params).items()}
        _check_topology(self.name, masses, links, params)
        unknown = sorted(set(self.rotations) - set(masses))
        if unknown:
            raise VibrationError(f"{self.name}: rotation(s) {', '.join(unknown)} are not coordinates of the model. "
                                 f"Name some of {', '.join(masses)}.")
        damping = {link.c for link in links}
        gains = {p for link in links for _, p in link.coupling}
        bounds = {p: DEFAULT_C_BOUNDS if p in damping else DEFAULT_K_BOUNDS for p in _used_params(links) - gains}
        bounds.update({str(k): (float(v[0]), float(v[1])) for k, v in dict(self.bounds).items()})
        object.__setattr__(self, "masses", MappingProxyType(masses))
        object.__setattr__(self, "links", links)
        object.__setattr__(self, "params", MappingProxyType(params))
        object.__setattr__(self, "bounds", MappingProxyType(bounds))
        object.__setattr__(self, "rotations", tuple(self.rotations))

    # --- views -------------------------------------------------------------------------
    @property
    def mass_names(self) -> tuple[str, ...]:
        return tuple(self.masses)

    @property
    def param_names(self) -> tuple[str, ...]:
        return tuple(self.params)

    @property
    def total_mass_kg(self) -> float:
        """Sum of the translating masses, kg."""
        return float(sum(v for m, v in self.masses.items() if m not in self.rotations))

    # --- new models --------------------------------------------------------------------
    def with_params(self, **changes: float) -> LumpedModel:
        """A copy with some parameter values changed."""
        unknown = sorted(set(changes) - set(self.params))
        if unknown:
            raise VibrationError(
                f"{self.name}: unknown parameter(s) {', '.join(unknown)}. "
                f"Known: {', '.join(self.params)}."
            )
        return LumpedModel(self.masses, self.links, {**self.params, **changes}, self.bounds, self.name, self.rotations)

    def augmented(
        self,
        *,
        masses: Mapping[str, float] | None = None,
        links: Iterable[Link] = (),
        params: Mapping[str, float] | None = None,
        bounds: Mapping[str, tuple[float, float]] | None = None,
        drop_links: Iterable[str] = (),
        replace_links: Mapping[str, Link] | None = None,
        rotations: Iterable[str] = (),
        name: str | None = None,
    ) -> LumpedModel:
        """A copy with extra masses, links and parameters (e.g. a cushion, a backrest).

        ``drop_links`` removes existing links by label; ``replace_links`` (label -> Link) puts
        another link in an existing one's place (to re-route a link through a new mass, or to
        couple it to a new coordinate); ``rotations`` marks new coordinates that are rotations.
        A mass given again (an existing name) takes the new value.
        """
        drop, swap = set(drop_links), dict(replace_links or {})
        unknown = sorted(set(swap) - {link.label for link in self.links})
        if unknown:
            raise VibrationError(f"{self.name}: no link labelled {', '.join(unknown)} to replace. "
                                 f"Labels: {', '.join(link.label for link in self.links if link.label)}.")
        kept = tuple(swap.get(link.label, link) for link in self.links if link.label not in drop or not link.label)
        new_links = kept + tuple(links)
        new_params = {**self.params, **dict(params or {})}
        used = _used_params(new_links)
        return LumpedModel(
            {**self.masses, **dict(masses or {})},
            new_links,
            {p: v for p, v in new_params.items() if p in used},
            {**{p: b for p, b in self.bounds.items() if p in used}, **dict(bounds or {})},
            name or self.name,
            self.rotations + tuple(rotations),
        )

    # --- responses (the functions below do the work) -----------------------------------
    def matrices(self) -> tuple[np.ndarray, ...]:
        """``(M, C, K, Cb, Kb)``: (n, n) mass, damping, stiffness and (n,) base-input vectors."""
        return system_matrices(self)

    def transmissibility(self, freq_hz: np.ndarray) -> np.ndarray:
        """Acceleration transmissibility mass / base, (F, n_masses) complex; columns in ``mass_names`` order."""
        return transmissibility(self, freq_hz)

    def transmissibility_table(self, freq_hz: np.ndarray) -> pd.DataFrame:
        """``transmissibility`` labelled: ``frequency_hz``, then one complex column per mass (``mass_names``)."""
        return transmissibility_table(self, freq_hz)

    def frequency_response(self, freq_hz: np.ndarray, quantity: Quantity = "acceleration") -> np.ndarray:
        """Response per unit seat acceleration, (F, n) complex: m, m/s or m/s^2 per m/s^2."""
        return frequency_response(self, freq_hz, quantity)

    def apparent_mass(self, freq_hz: np.ndarray, through: Iterable[str] | None = None) -> np.ndarray:
        """Force at the base / base acceleration, (F,) complex kg (``through``: link labels, e.g. seat)."""
        return apparent_mass(self, freq_hz, through)

    def resonances(self, fmin_hz: float = 0.5, fmax_hz: float = 30.0) -> dict[str, Resonance]:
        """Mass name -> ``Resonance(frequency_hz, magnitude)`` of its largest |transmissibility|."""
        return resonances(self, fmin_hz, fmax_hz)

    def state_space(self) -> signal.StateSpace:
        """Input seat acceleration (m/s^2), outputs absolute mass accelerations (m/s^2)."""
        return state_space(self)

    def time_response(self, t_s: np.ndarray, seat_accel_ms2: np.ndarray) -> np.ndarray:
        """Mass accelerations (T, n) m/s^2 for a seat acceleration (T,), starting at rest."""
        return time_response(self, t_s, seat_accel_ms2)

    def responses(self, freq_hz: np.ndarray, params: np.ndarray | None = None, masses: np.ndarray | None = None,
                  through: Iterable[str] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Transmissibility (B, F, n) and apparent mass (B, F) of B parameter sets of this topology."""
        return responses(self, freq_hz, params, masses, through)


def _used_params(links: Iterable[Link]) -> set[str]:
    return {p for link in links for p in (link.k, link.c, *(g for _, g in link.coupling))}


def _check_topology(name: str, masses: dict, links: tuple, params: dict) -> None:
    if not masses:
        raise VibrationError(f"{name}: the model has no masses. Give at least one mass.")
    if BASE in masses:
        raise VibrationError(f"{name}: '{BASE}' is the excitation node, not a mass. Rename the mass.")
    for m, kg in masses.items():
        if not np.isfinite(kg) or kg <= 0:
            raise VibrationError(f"{name}: mass '{m}' = {kg} kg. Masses must be positive and finite.")
    nodes = set(masses) | {BASE, GROUND}
    for link in links:
        if not isinstance(link, Link):
            raise VibrationError(f"{name}: {link!r} is not a Link. Build links with Link(a, b, k, c).")
        for end in (link.a, link.b):
            if end not in nodes:
                raise VibrationError(
                    f"{name}: link {link.k}/{link.c} ends at '{end}', which is neither a mass "
                    f"({', '.join(masses)}) nor '{BASE}' or '{GROUND}'. Add the mass or fix the link."
                )
        if link.a == link.b:
            raise VibrationError(f"{name}: link {link.k}/{link.c} joins '{link.a}' to itself. Join two nodes.")
        for node, _ in link.coupling:
            if node not in masses:
                raise VibrationError(f"{name}: link {link.k}/{link.c} is coupled to '{node}', which is not a mass. "
                                     f"Couple it to one of {', '.join(masses)}.")
    missing = sorted(_used_params(links) - set(params))
    if missing:
        raise VibrationError(f"{name}: no value for parameter(s) {', '.join(missing)}. Add them to params.")
    gains = {g for link in links for _, g in link.coupling}
    for p in _used_params(links):
        v = params[p]
        if not np.isfinite(v) or (v < 0 and p not in gains):
            raise VibrationError(f"{name}: {p} = {v}. Stiffness and damping must be finite and >= 0.")
    # every mass must reach the base (or the ground), else the model has a free rigid-body mode
    reached, frontier = {BASE, GROUND}, [BASE, GROUND]
    while frontier:
        node = frontier.pop()
        for link in links:
            for a, b in ((link.a, link.b), (link.b, link.a)):
                if a == node and b not in reached:
                    reached.add(b)
                    frontier.append(b)
    floating = [m for m in masses if m not in reached]
    if floating:
        raise VibrationError(
            f"{name}: mass(es) {', '.join(floating)} are not linked to '{BASE}' (or '{GROUND}') through any path. "
            "Add a link so every mass is supported."
        )


def link_gains(model: LumpedModel, params: Mapping[str, float] | None = None) -> np.ndarray:
    """(L, 1 + n) gains: row l is link l's deformation over ``[z0, z_1 .. z_n]`` (base first).

    +1 at end ``a``, -1 at end ``b`` (nothing for the ground), ``-value(gain)`` at each coupled
    coordinate; ``params`` overrides the model's gain values.
    """
    values = model.params if params is None else params
    col = {BASE: 0} | {m: i + 1 for i, m in enumerate(model.mass_names)}
    g = np.zeros((len(model.links), len(col)))
    for row, link in zip(g, model.links):
        if link.a in col:
            row[col[link.a]] += 1.0
        if link.b in col:
            row[col[link.b]] -= 1.0
        for node, gain in link.coupling:
            row[col[node]] -= values[gain]
    return g


def parameter_matrices(model: LumpedModel) -> tuple[np.ndarray, dict[str, tuple[np.ndarray, np.ndarray]]]:
    """``M`` and, per stiffness or damping parameter, its unit contribution to ``[K | Kb]`` (or ``[C | Cb]``), (n, n+1).

    The system is linear in k and c, so ``K = sum_p value_p * unit_p`` (identification uses this
    to re-assemble quickly); coupling gains are held at the model's values.
    """
    n = len(model.masses)
    g = link_gains(model)
    units: dict[str, np.ndarray] = {p: np.zeros((n, n + 1)) for link in model.links for p in (link.k, link.c)}
    for gl, link in zip(g, model.links):
        unit = np.hstack([np.outer(gl[1:], gl[1:]), -gl[1:, None] * gl[0]])  # K z = Kb z0: the base term moves right
        for p in (link.k, link.c):
            units[p] += unit
    M = np.diag([model.masses[m] for m in model.mass_names])
    return M, units


def _links_of(model: LumpedModel, params: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per parameter set: link stiffness k (B, L), damping c (B, L) and gains g (B, L, 1 + n)."""
    p = np.atleast_2d(np.array([model.params[q] for q in model.param_names]) if params is None
                      else np.asarray(params, float))
    column = {q: i for i, q in enumerate(model.param_names)}
    k = p[:, [column[lk.k] for lk in model.links]]
    c = p[:, [column[lk.c] for lk in model.links]]
    g = np.repeat(link_gains(model, dict.fromkeys(model.param_names, 0.0))[None], len(p), axis=0)
    index = {m: i + 1 for i, m in enumerate(model.mass_names)}
    for li, link in enumerate(model.links):
        for node, gain in link.coupling:
            g[:, li, index[node]] -= p[:, column[gain]]
    return k, c, g


def _assemble(k: np.ndarray, c: np.ndarray, g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``sum_l k_l g_l g_l^T`` and the same for c, (B, 1 + n, 1 + n) over ``[z0, z]``."""
    return np.einsum("bl,bli,blj->bij", k, g, g), np.einsum("bl,bli,blj->bij", c, g, g)


def system_matrices(model: LumpedModel) -> tuple[np.ndarray, ...]:
    """``(M, C, K, Cb, Kb)`` of ``M z'' + C z' + K z = Kb z0 + Cb z0'``."""
    kk, cc = (a[0] for a in _assemble(*_links_of(model, None)))
    M = np.diag([model.masses[m] for m in model.mass_names])
    return M, cc[1:, 1:], kk[1:, 1:], -cc[1:, 0], -kk[1:, 0]


def _freq(freq_hz: np.ndarray) -> np.ndarray:
    f = np.atleast_1d(np.asarray(freq_hz, dtype=float))
    if f.ndim != 1 or not np.all(np.isfinite(f)) or np.any(f < 0):
        raise VibrationError(
            f"frequencies: expected a 1-D array of finite values >= 0 Hz, got shape {f.shape} "
            f"with range {np.nanmin(f) if f.size else 'empty'}..{np.nanmax(f) if f.size else ''}. Pass Hz."
        )
    return f


def transmissibility(model: LumpedModel, freq_hz: np.ndarray) -> np.ndarray:
    """z_i / z0 (= z_i'' / z0''), (F, n) complex, vectorised over frequency (``responses`` of the model)."""
    return _solve(model, freq_hz)[0][0]


def transmissibility_table(model: LumpedModel, freq_hz: np.ndarray) -> pd.DataFrame:
    """``transmissibility`` as a table: ``frequency_hz`` (F,), then one complex column per mass, named as in
    ``model.mass_names`` (``np.abs(table["head"])`` is the head's magnitude)."""
    f = _freq(freq_hz)
    T = transmissibility(model, f)
    return pd.DataFrame({"frequency_hz": f, **{m: T[:, i] for i, m in enumerate(model.mass_names)}})


def frequency_response(model: LumpedModel, freq_hz: np.ndarray, quantity: Quantity = "acceleration") -> np.ndarray:
    """Absolute displacement, velocity or acceleration per unit seat acceleration, (F, n).

    The displacement and velocity responses are infinite at 0 Hz (a constant seat
    acceleration moves the body without bound); they come out as ``inf``/``nan`` there.
    """
    power = {"displacement": 2, "velocity": 1, "acceleration": 0}
    if quantity not in power:
        raise VibrationError(f"quantity={quantity!r} is unknown. Use {', '.join(power)}.")
    f = _freq(freq_hz)
    T = transmissibility(model, f)
    if power[quantity] == 0:
        return T
    jw = 2j * np.pi * f[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        return T / jw ** power[quantity]


def responses(model: LumpedModel, freq_hz: np.ndarray, params: np.ndarray | None = None,
              masses: np.ndarray | None = None, through: Iterable[str] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Responses of B parameter sets of one topology to unit seat motion, vectorised.

    Parameters
    ----------
    model : the topology (and the values used where ``params`` / ``masses`` are None).
    freq_hz : (F,) frequencies > 0, Hz.
    params : (B, P) parameter values in ``model.param_names`` order (stiffness, damping, gains).
    masses : (B, n) masses (inertias for rotations) in ``model.mass_names`` order.
    through : labels of the base links whose force gives the apparent mass (default: every base link).

    Returns
    -------
    transmissibility : (B, F, n) complex, z_i / z0 (rad per m for a rotation).
    apparent_mass : (B, F) complex kg, force through those links / seat acceleration.
    """
    return _solve(model, freq_hz, params, masses, through, apparent=True)


def _solve(model: LumpedModel, freq_hz: np.ndarray, params: np.ndarray | None = None,
           masses: np.ndarray | None = None, through: Iterable[str] | None = None,
           apparent: bool = False) -> tuple[np.ndarray, np.ndarray | None]:
    """``responses``; the apparent mass only when ``apparent`` (None otherwise)."""
    f = _freq(freq_hz)
    links = model.links
    k, c, g = _links_of(model, params)
    n, b = len(model.masses), len(k)
    inertia = np.broadcast_to(np.array([model.masses[m] for m in model.mass_names]) if masses is None
                              else np.asarray(masses, float), (b, n))
    labels = None if through is None else set(through)
    base_links = [lk for lk in links if BASE in (lk.a, lk.b)]
    unknown = sorted((labels or set()) - {lk.label for lk in base_links})
    if unknown:
        raise VibrationError(f"{model.name}: no base link labelled {', '.join(unknown)} "
                             f"(base links: {', '.join(lk.label or '?' for lk in base_links)}). Use those labels.")
    seat = np.array([BASE in (lk.a, lk.b) and (labels is None or lk.label in labels) for lk in links])
    w = 2 * np.pi * f
    kk, cc = _assemble(k, c, g)
    q = _modal_solution(kk, cc, inertia, w)
    if q is None:  # an eigenbasis too ill-conditioned for the modal sum: solve at every frequency
        z = kk[:, None] + 1j * w[None, :, None, None] * cc[:, None]
        diag = np.arange(1, n + 1)
        z[:, :, diag, diag] -= (w ** 2)[None, :, None] * inertia[:, None, :]
        q = np.linalg.solve(z[:, :, 1:, 1:], -z[:, :, 1:, :1])[..., 0]  # (B, F, n)
    if not apparent:
        return q, None
    q_full = np.concatenate([np.ones(q.shape[:2] + (1,)), q], axis=2)
    deform = q_full @ np.swapaxes(g[:, seat], 1, 2)  # (B, F, seat links)
    with np.errstate(divide="ignore", invalid="ignore"):
        am = ((k[:, None, seat] + 1j * w[None, :, None] * c[:, None, seat]) * deform).sum(axis=2) / w ** 2
    return q, am


#: eigenvector condition number above which responses (and time_response) leave the modal route
MODAL_COND_MAX = 1e6


def _modal_solution(kk: np.ndarray, cc: np.ndarray, inertia: np.ndarray, w: np.ndarray) -> np.ndarray | None:
    """z / z0 (B, F, n) by modal superposition of the first-order form, or None when ill-conditioned.

    With state [z, z'] the model is s x = A x + (b_k + s b_c) z0, A = [[0, I], [-M^-1 K, -M^-1 C]],
    b = [0; M^-1 Kb] and [0; M^-1 Cb]; with A = V diag(lambda) V^-1 the displacements are
    z(s) / z0 = [I 0] V diag(1 / (s - lambda)) V^-1 (b_k + s b_c): one eigen-decomposition per
    parameter set, then a (F, 2n) by (2n, n) product, instead of a linear solve per frequency.
    """
    b, n = inertia.shape
    minv = 1.0 / inertia
    A = np.zeros((b, 2 * n, 2 * n))
    A[:, :n, n:] = np.eye(n)
    A[:, n:, :n] = -minv[:, :, None] * kk[:, 1:, 1:]
    A[:, n:, n:] = -minv[:, :, None] * cc[:, 1:, 1:]
    inputs = np.zeros((b, 2 * n, 2))
    inputs[:, n:, 0] = -minv * kk[:, 1:, 0]  # Kb = -K[1:, 0]: the base column moved to the right
    inputs[:, n:, 1] = -minv * cc[:, 1:, 0]
    try:
        lam, V = np.linalg.eig(A)
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(lam)) or np.any(np.linalg.cond(V) > MODAL_COND_MAX):
        return None
    beta = np.linalg.solve(V, inputs.astype(complex))               # (B, 2n, 2)
    s = 1j * w
    weights = (beta[:, None, :, 0] + s[None, :, None] * beta[:, None, :, 1]) / (s[None, :, None] - lam[:, None, :])
    return weights @ np.swapaxes(V[:, :n, :], 1, 2)                  # (B, F, n)


def apparent_mass(model: LumpedModel, freq_hz: np.ndarray, through: Iterable[str] | None = None) -> np.ndarray:
    """Dynamic force into the base / base acceleration, (F,) complex kg.

    All base links (default): sum_i m_i T_i. ``through``: only the base links with these
    labels (e.g. ``["seat"]`` for a seat-pan force plate): sum (k + jw c)(1 - T_i) / (jw)^2,
    which tends to the static share of the weight those links carry, k (K^-1 M 1)_i, at 0 Hz.
    """
    f = _freq(freq_hz)
    T = transmissibility(model, f)
    names = model.mass_names
    if through is None:
        return T @ np.array([model.masses[n] for n in names])
    labels = set(through)
    base_links = [lk for lk in model.links if BASE in (lk.a, lk.b)]
    unknown = sorted(labels - {lk.label for lk in base_links})
    if unknown:
        raise VibrationError(
            f"{model.name}: no base link labelled {', '.join(unknown)} "
            f"(base links: {', '.join(lk.label or '?' for lk in base_links)}). Use those labels."
        )
    M, _, K, _, _ = system_matrices(model)
    static = np.linalg.solve(K, np.diag(M))  # sag per unit gravity, m per m/s^2
    jw = 2j * np.pi * f
    out = np.zeros(f.size, dtype=complex)
    for lk in base_links:
        if lk.label in labels:
            i = names.index(lk.a if lk.b == BASE else lk.b)
            k, c = model.params[lk.k], model.params[lk.c]
            with np.errstate(divide="ignore", invalid="ignore"):
                dynamic = (k + jw * c) * (1.0 - T[:, i]) / jw**2
            out += np.where(f > 0, dynamic, k * static[i])
    return out


def resonances(model: LumpedModel, fmin_hz: float = 0.5, fmax_hz: float = 30.0) -> dict[str, Resonance]:
    """Largest |transmissibility| per mass in [fmin, fmax]: name -> ``Resonance(frequency_hz, magnitude)``."""
    if not 0 <= fmin_hz < fmax_hz:
        raise VibrationError(f"resonances: need 0 <= fmin < fmax, got {fmin_hz}..{fmax_hz} Hz.")
    grid = np.geomspace(max(fmin_hz, 1e-3), fmax_hz, 801)
    mag = np.abs(transmissibility(model, grid))
    out = {}
    for i, name in enumerate(model.mass_names):
        j = int(np.argmax(mag[:, i]))
        lo, hi = grid[max(j - 1, 0)], grid[min(j + 1, grid.size - 1)]
        res = optimize.minimize_scalar(
            lambda f: -abs(transmissibility(model, [f])[0, i]), bounds=(lo, hi), method="bounded",
            options={"xatol": 1e-4},
        )
        f_peak, peak = (float(res.x), float(-res.fun)) if -res.fun >= mag[j, i] else (float(grid[j]), float(mag[j, i]))
        out[name] = Resonance(f_peak, peak)
    return out


def state_space(model: LumpedModel) -> signal.StateSpace:
    """State [x, x'] with x = z - z0; input z0'' (m/s^2); outputs z'' (m/s^2) per mass."""
    M, C, K, _, _ = system_matrices(model)
    n = M.shape[0]
    Minv = np.diag(1.0 / np.diag(M))
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ C]])
    B = np.concatenate([np.zeros(n), -np.ones(n)])[:, None]
    Cout = np.hstack([-Minv @ K, -Minv @ C])
    return signal.StateSpace(A, B, Cout, np.zeros((n, 1)))


def time_response(model: LumpedModel, t_s: np.ndarray, seat_accel_ms2: np.ndarray) -> np.ndarray:
    """Absolute mass accelerations (T, n) for a seat acceleration sampled at ``t_s`` (T,), from rest.

    The input is taken as linear between samples (as ``scipy.signal.lsim``), and the state
    equation is solved exactly mode by mode (``A = V diag(lambda) V^-1``; each mode a
    first-order recursion run by ``scipy.signal.lfilter``), which is ~50x faster than lsim's
    Python loop; an ill-conditioned eigenbasis falls back to lsim.
    """
    t = np.asarray(t_s, dtype=float)
    a = np.asarray(seat_accel_ms2, dtype=float)
    if t.ndim != 1 or a.shape != t.shape or t.size < 2:
        raise VibrationError(
            f"time_response: t_s and seat_accel_ms2 must be 1-D of the same length >= 2, "
            f"got {t.shape} and {a.shape}."
        )
    dt = np.diff(t)
    if not np.all(np.isfinite(a)) or not np.all(dt > 0) or np.ptp(dt) > 1e-6 * dt.mean():
        raise VibrationError(
            "time_response: need finite accelerations on a uniform, increasing time base. "
            "Resample the signal first."
        )
    ss = state_space(model)
    lam, V = np.linalg.eig(ss.A)
    if np.linalg.cond(V) > MODAL_COND_MAX:
        _, y, _ = signal.lsim(ss, a, t - t[0])
        return np.asarray(y).reshape(t.size, -1)
    h = float(dt.mean())
    beta = np.linalg.solve(V, ss.B[:, 0])
    e = np.exp(lam * h)
    g0 = (e - 1.0) / lam                        # integral of e^{lam (h - s)} over a step
    g1 = (e - 1.0 - lam * h) / (lam**2 * h)     # ... weighted by s / h (the input's ramp)
    q = np.empty((t.size, lam.size), dtype=complex)
    for i in range(lam.size):
        b = beta[i] * np.array([g1[i], g0[i] - g1[i]])
        r = signal.lfilter(b, [1.0, -e[i]], a.astype(complex))
        q[:, i] = r - e[i] ** np.arange(t.size) * b[0] * a[0]  # start from rest: q_0 = 0
    return (q @ (ss.C @ V).T).real

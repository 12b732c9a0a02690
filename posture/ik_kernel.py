"""The compiled inverse-kinematics kernel: one skeleton's tree, its markers and the per-frame solve.

``posture.fit`` describes the problem (which markers, where, which coordinates are held); this
module solves it fast. A ``Tree`` is the skeleton's Pinocchio model as flat arrays (a free-flyer
root, then one revolute joint per degree of freedom, parents numbered before children) and a
``MarkerModel`` the markers on it. The numba-compiled functions below compute, in one pass per
iteration, every marker position, the marker Jacobian columns (``w_k x (x_i - p_k)`` for a
revolute joint, the root's body-frame columns for the free flyer), the normal matrix
``J^T W J`` with the tree's branch-induced sparsity and its LTDL factorisation (Featherstone
2005: no fill-in, O(sum of depths^2) instead of O(n^3)). Frames are solved by projected
Levenberg-Marquardt (a step is kept only when the cost falls; joints at a limit that the
gradient pushes further out are fixed for that step), so a frame converges or stops after
``max_iter`` iterations, never oscillating; the whole trial's frame loop runs compiled.

The kernel's kinematics equal Pinocchio's (``tests/test_fit_kernel.py`` checks positions and
Jacobians against ``pin.framesForwardKinematics`` / ``pin.computeFrameJacobian``). The root is
updated as ``R <- R exp(w)``, ``p <- p + R v`` (same first-order step as Pinocchio's
``integrate``; the fixed points are identical).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numba import njit

from skeletons.errors import FitError

__all__ = ["Tree", "MarkerModel", "tree_of", "marker_model", "LOSSES", "solve_frame", "fit_sequence", "fit_each", "body_poses", "normal_equations", "solve_normal",
           "positions", "residuals"]

#: robust loss codes understood by the kernel (0: least squares)
LOSSES = {None: 0, "huber": 1, "cauchy": 2}
#: a joint closer than this to a limit counts as at the limit, rad
_AT_LIMIT = 1e-9
#: Levenberg-Marquardt damping: start (relative to the diagonal), floor, bounds of a failed search
_LAMBDA_START = 1e-6
_LAMBDA_MIN = 1e-9
_LAMBDA_MAX = 1e8
#: additive part of the damping (m^2 per rad^2 of step): keeps unobserved directions bounded
_DAMP_FLOOR = 1e-6


@dataclass(frozen=True, eq=False)
class Tree:
    """A skeleton's kinematic tree as arrays (revolute joint r is Pinocchio joint r + 2, body r + 1)."""

    parent: np.ndarray  # (nr,) int, parent body of each revolute joint (0 = the root)
    rotation: np.ndarray  # (nr, 3, 3) joint placement rotation in the parent body
    translation: np.ndarray  # (nr, 3) joint placement translation in the parent body, m
    axis: np.ndarray  # (nr, 3) unit rotation axis in the joint frame
    lower: np.ndarray  # (nr,) rad
    upper: np.ndarray  # (nr,) rad
    dof_parent: np.ndarray  # (nv,) int, parent degree of freedom (-1 for the first)
    support: np.ndarray  # (nb, S) int, degrees of freedom moving each body, ascending, -1 padded
    n_support: np.ndarray  # (nb,) int

    @property
    def nv(self) -> int:
        return self.dof_parent.shape[0]


@dataclass(frozen=True, eq=False)
class MarkerModel:
    """Markers on a tree: the body each is fixed to and its position in that body's frame."""

    body: np.ndarray  # (M,) int, 0 = root
    offset: np.ndarray  # (M, 3) m


#: trees of the models seen lately, by id (the model is kept, so its id stays its own)
_TREES: dict[int, tuple[pin.Model, Tree]] = {}


def tree_of(model: pin.Model) -> Tree:
    """The arrays of a free-flyer + revolute-joint Pinocchio model (the skeleton's layout), cached per model."""
    hit = _TREES.get(id(model))
    if hit is not None and hit[0] is model:
        return hit[1]
    tree = _tree_of(model)
    if len(_TREES) >= 16:
        _TREES.clear()
    _TREES[id(model)] = (model, tree)
    return tree


def _tree_of(model: pin.Model) -> Tree:
    if model.njoints < 2 or model.joints[1].shortname() != "JointModelFreeFlyer":
        raise FitError(f"{model.name}: the fit needs a free-flyer root joint; the model's first joint is "
                       f"{model.joints[1].shortname() if model.njoints > 1 else 'missing'}. Build it with build_skeleton.")
    nr = model.njoints - 2
    parent = np.empty(nr, np.int64)
    rotation = np.empty((nr, 3, 3))
    translation = np.empty((nr, 3))
    axis = np.empty((nr, 3))
    for r in range(nr):
        j = r + 2
        joint = model.joints[j]
        if joint.nq != 1 or joint.nv != 1 or joint.idx_q != 7 + r or joint.idx_v != 6 + r:
            raise FitError(f"{model.name}: joint {model.names[j]} is not a one-degree-of-freedom joint in tree order; "
                           "the fit handles the skeleton's revolute joints only. Build it with build_skeleton.")
        parent[r] = model.parents[j] - 1
        placement = model.jointPlacements[j]
        rotation[r], translation[r] = placement.rotation, placement.translation
        axis[r] = _revolute_axis(joint)
    nv = model.nv
    dof_parent = np.arange(-1, nv - 1, dtype=np.int64)  # the free flyer's six are a chain
    for r in range(nr):
        dof_parent[6 + r] = 5 if parent[r] == 0 else 6 + parent[r] - 1
    nb = nr + 1
    chains = [list(range(6))]
    for r in range(nr):
        chains.append(chains[parent[r]] + [6 + r])
    width = max(len(c) for c in chains)
    support = np.full((nb, width), -1, np.int64)
    for b, c in enumerate(chains):
        support[b, : len(c)] = c
    return Tree(parent, rotation, translation, axis, np.array(model.lowerPositionLimit[7:], float),
                np.array(model.upperPositionLimit[7:], float), dof_parent, support,
                np.array([len(c) for c in chains], np.int64))


def _revolute_axis(joint) -> np.ndarray:
    """Unit axis of a revolute joint model (aligned or unaligned)."""
    name = joint.shortname()
    if name == "JointModelRevoluteUnaligned":
        a = np.array(joint.extract().axis, float)
        return a / np.linalg.norm(a)
    for letter, a in zip("XYZ", np.eye(3)):
        if name == f"JointModelR{letter}":
            return a.copy()
    raise FitError(f"joint type {name} is not revolute; the fit handles revolute joints after the free flyer only.")


def marker_model(joint: np.ndarray, offset: np.ndarray) -> MarkerModel:
    """Markers given by their Pinocchio parent joint id (M,) and offset (M, 3) m."""
    return MarkerModel(np.asarray(joint, np.int64) - 1, np.ascontiguousarray(offset, float).reshape(-1, 3))


# ---------------------------------------------------------------- compiled kinematics


@njit(cache=True)
def _quat_to_matrix(x, y, z, w, R):
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    R[0, 0] = 1 - 2 * (y * y + z * z)
    R[0, 1] = 2 * (x * y - z * w)
    R[0, 2] = 2 * (x * z + y * w)
    R[1, 0] = 2 * (x * y + z * w)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (y * z - x * w)
    R[2, 0] = 2 * (x * z - y * w)
    R[2, 1] = 2 * (y * z + x * w)
    R[2, 2] = 1 - 2 * (x * x + y * y)


@njit(cache=True)
def _matrix_to_quat(R, out):
    """Quaternion (x, y, z, w) of a rotation matrix into ``out[0:4]`` (Shepperd's method)."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        w, x, y, z = 0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        w, x, y, z = (R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        w, x, y, z = (R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        w, x, y, z = (R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s
    n = math.sqrt(x * x + y * y + z * z + w * w)
    out[0], out[1], out[2], out[3] = x / n, y / n, z / n, w / n


@njit(cache=True)
def _axis_angle(ax, ay, az, angle, R):
    """Rotation matrix of ``angle`` about the unit axis (ax, ay, az) (Rodrigues)."""
    c, s = math.cos(angle), math.sin(angle)
    t = 1.0 - c
    R[0, 0] = c + ax * ax * t
    R[0, 1] = ax * ay * t - az * s
    R[0, 2] = ax * az * t + ay * s
    R[1, 0] = ay * ax * t + az * s
    R[1, 1] = c + ay * ay * t
    R[1, 2] = ay * az * t - ax * s
    R[2, 0] = az * ax * t - ay * s
    R[2, 1] = az * ay * t + ax * s
    R[2, 2] = c + az * az * t


@njit(cache=True)
def _kinematics(Rroot, proot, qr, parent, Rpl, tpl, axis, R, p, W):
    """World rotation R (nb, 3, 3), origin p (nb, 3) of every body and world axis W (nr, 3) of every joint."""
    R[0] = Rroot
    p[0] = proot
    A = np.empty((3, 3))
    B = np.empty((3, 3))
    for r in range(qr.shape[0]):
        b = parent[r]
        # B = R_parent @ Rpl
        for i in range(3):
            for j in range(3):
                B[i, j] = R[b, i, 0] * Rpl[r, 0, j] + R[b, i, 1] * Rpl[r, 1, j] + R[b, i, 2] * Rpl[r, 2, j]
        for i in range(3):
            p[r + 1, i] = p[b, i] + R[b, i, 0] * tpl[r, 0] + R[b, i, 1] * tpl[r, 1] + R[b, i, 2] * tpl[r, 2]
            W[r, i] = B[i, 0] * axis[r, 0] + B[i, 1] * axis[r, 1] + B[i, 2] * axis[r, 2]
        _axis_angle(axis[r, 0], axis[r, 1], axis[r, 2], qr[r], A)
        for i in range(3):
            for j in range(3):
                R[r + 1, i, j] = B[i, 0] * A[0, j] + B[i, 1] * A[1, j] + B[i, 2] * A[2, j]


@njit(cache=True)
def _marker_positions(R, p, mbody, moff, P):
    for i in range(mbody.shape[0]):
        b = mbody[i]
        for k in range(3):
            P[i, k] = p[b, k] + R[b, k, 0] * moff[i, 0] + R[b, k, 1] * moff[i, 1] + R[b, k, 2] * moff[i, 2]


@njit(cache=True)
def _cost(P, X, present, loss, scale, res, w):
    """Residual distances res (M,), IRLS weights w (M,) and the cost (sum of squared, or robust) of P."""
    total = 0.0
    for i in range(P.shape[0]):
        if not present[i]:
            res[i] = np.nan
            w[i] = 0.0
            continue
        d0, d1, d2 = X[i, 0] - P[i, 0], X[i, 1] - P[i, 1], X[i, 2] - P[i, 2]
        r2 = d0 * d0 + d1 * d1 + d2 * d2
        r = math.sqrt(r2)
        res[i] = r
        if loss == 0:
            w[i] = 1.0
            total += r2
        elif loss == 1:  # Huber: rho = r^2 (r <= c), 2 c r - c^2 beyond
            if r <= scale:
                w[i] = 1.0
                total += r2
            else:
                w[i] = scale / r
                total += 2.0 * scale * r - scale * scale
        else:  # Cauchy
            w[i] = 1.0 / (1.0 + r2 / (scale * scale))
            total += scale * scale * math.log(1.0 + r2 / (scale * scale))
    return total


@njit(cache=True)
def _normal_equations(R, p, W, P, X, w, mbody, support, n_support, H, g):
    """H = J^T W J (lower triangle, ancestor pairs only) and g = J^T W (X - P) of the markers."""
    nv = H.shape[0]
    for a in range(nv):
        g[a] = 0.0
        for b in range(nv):
            H[a, b] = 0.0
    width = support.shape[1]
    C = np.empty((width, 3))
    for i in range(P.shape[0]):
        wi = w[i]
        if wi == 0.0:
            continue
        b = mbody[i]
        ns = n_support[b]
        e0, e1, e2 = X[i, 0] - P[i, 0], X[i, 1] - P[i, 1], X[i, 2] - P[i, 2]
        x0, x1, x2 = P[i, 0] - p[0, 0], P[i, 1] - p[0, 1], P[i, 2] - p[0, 2]
        for k in range(3):  # root translation, body frame: columns of R_root
            C[k, 0], C[k, 1], C[k, 2] = R[0, 0, k], R[0, 1, k], R[0, 2, k]
        for k in range(3):  # root rotation, body frame: (R_root e_k) x (x - p_root)
            a0, a1, a2 = R[0, 0, k], R[0, 1, k], R[0, 2, k]
            C[3 + k, 0] = a1 * x2 - a2 * x1
            C[3 + k, 1] = a2 * x0 - a0 * x2
            C[3 + k, 2] = a0 * x1 - a1 * x0
        for s in range(6, ns):
            r = support[b, s] - 6
            a0, a1, a2 = W[r, 0], W[r, 1], W[r, 2]
            y0, y1, y2 = P[i, 0] - p[r + 1, 0], P[i, 1] - p[r + 1, 1], P[i, 2] - p[r + 1, 2]
            C[s, 0] = a1 * y2 - a2 * y1
            C[s, 1] = a2 * y0 - a0 * y2
            C[s, 2] = a0 * y1 - a1 * y0
        for s in range(ns):
            ka = support[b, s]
            c0, c1, c2 = wi * C[s, 0], wi * C[s, 1], wi * C[s, 2]
            g[ka] += c0 * e0 + c1 * e1 + c2 * e2
            for u in range(s + 1):
                H[ka, support[b, u]] += c0 * C[u, 0] + c1 * C[u, 1] + c2 * C[u, 2]


@njit(cache=True)
def _ltdl_solve(H, dof_parent, b, x):
    """Solve H x = b in place of H (LTDL with branch-induced sparsity, Featherstone 2005)."""
    n = H.shape[0]
    for k in range(n - 1, -1, -1):
        if H[k, k] < 1e-300:
            H[k, k] = 1e-300
        i = dof_parent[k]
        while i >= 0:
            a = H[k, i] / H[k, k]
            j = i
            while j >= 0:
                H[i, j] -= a * H[k, j]
                j = dof_parent[j]
            H[k, i] = a
            i = dof_parent[i]
    for k in range(n):
        x[k] = b[k]
    for k in range(n - 1, -1, -1):
        i = dof_parent[k]
        while i >= 0:
            x[i] -= H[k, i] * x[k]
            i = dof_parent[i]
    for k in range(n):
        x[k] /= H[k, k]
    for k in range(n):
        i = dof_parent[k]
        while i >= 0:
            x[k] -= H[k, i] * x[i]
            i = dof_parent[i]


@njit(cache=True)
def _root_from_q(q, Rroot, proot):
    _quat_to_matrix(q[3], q[4], q[5], q[6], Rroot)
    proot[0], proot[1], proot[2] = q[0], q[1], q[2]


@njit(cache=True)
def _root_step(Rroot, proot, dv, Rout, pout):
    """Rout = R exp([w]), pout = p + R v for the body-frame step dv = (v, w)."""
    for i in range(3):
        pout[i] = proot[i] + Rroot[i, 0] * dv[0] + Rroot[i, 1] * dv[1] + Rroot[i, 2] * dv[2]
    wx, wy, wz = dv[3], dv[4], dv[5]
    angle = math.sqrt(wx * wx + wy * wy + wz * wz)
    E = np.empty((3, 3))
    if angle < 1e-12:
        for i in range(3):
            for j in range(3):
                E[i, j] = 1.0 if i == j else 0.0
    else:
        _axis_angle(wx / angle, wy / angle, wz / angle, angle, E)
    for i in range(3):
        for j in range(3):
            Rout[i, j] = Rroot[i, 0] * E[0, j] + Rroot[i, 1] * E[1, j] + Rroot[i, 2] * E[2, j]


@njit(cache=True)
def _root_offset(Rroot, Rtarget, out):
    """out (3,) = log(Rtarget^T Rroot): the root's rotation from the target, in the root's own axes."""
    E = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            E[i, j] = Rtarget[0, i] * Rroot[0, j] + Rtarget[1, i] * Rroot[1, j] + Rtarget[2, i] * Rroot[2, j]
    c = min(max(0.5 * (E[0, 0] + E[1, 1] + E[2, 2] - 1.0), -1.0), 1.0)
    angle = math.acos(c)
    s = math.sin(angle)
    f = 0.5 if s < 1e-9 else 0.5 * angle / s  # small angles: log(E) ~ (E - E^T) / 2
    out[0] = f * (E[2, 1] - E[1, 2])
    out[1] = f * (E[0, 2] - E[2, 0])
    out[2] = f * (E[1, 0] - E[0, 1])


@njit(cache=True)
def _root_prior_cost(Rroot, Rtarget, prior, r0):
    """Cost of the root's rotation away from ``Rtarget`` (weights^2 ``prior[3:6]``); r0 gets the offset."""
    _root_offset(Rroot, Rtarget, r0)
    return prior[3] * r0[0] * r0[0] + prior[4] * r0[1] * r0[1] + prior[5] * r0[2] * r0[2]


@njit(cache=True)
def _prior_cost(qr, q0r, prior):
    total = 0.0
    for r in range(qr.shape[0]):
        d = qr[r] - q0r[r]
        total += prior[6 + r] * d * d
    return total


@njit(cache=True)
def _solve(q, X, present, parent, Rpl, tpl, axis, lower, upper, dof_parent, support, n_support, mbody, moff,
           prior, q0, loss, scale, max_iter, tol, qout, res):
    """Projected Levenberg-Marquardt on one frame from ``q`` (nq,); writes qout, res. Returns (converged, cost, iterations).

    ``prior`` (nv,) weights^2: of each joint coordinate towards ``q0``'s, and (``prior[3:6]``, about the
    root's own axes) of the root's rotation towards ``q0``'s quaternion; the root's position is free.
    """
    nr = parent.shape[0]
    nb = nr + 1
    nv = nr + 6
    M = mbody.shape[0]
    R = np.empty((nb, 3, 3))
    p = np.empty((nb, 3))
    W = np.empty((nr, 3))
    Rt = np.empty((nb, 3, 3))
    pt = np.empty((nb, 3))
    Wt = np.empty((nr, 3))
    P = np.empty((M, 3))
    Pt = np.empty((M, 3))
    w = np.empty(M)
    wt = np.empty(M)
    rt = np.empty(M)
    H = np.empty((nv, nv))
    A = np.empty((nv, nv))
    g = np.empty(nv)
    dq = np.empty(nv)
    Rroot = np.empty((3, 3))
    proot = np.empty(3)
    Rr2 = np.empty((3, 3))
    pr2 = np.empty(3)
    qr = q[7:].copy()
    q0r = q0[7:]
    qrt = np.empty(nr)
    use_root = prior[3] > 0.0 or prior[4] > 0.0 or prior[5] > 0.0  # the root's rotation pulled (unseen)
    Rtarget = np.empty((3, 3))
    r0 = np.zeros(3)
    r0t = np.zeros(3)
    if use_root:
        _quat_to_matrix(q0[3], q0[4], q0[5], q0[6], Rtarget)
    for r in range(nr):
        qr[r] = min(max(qr[r], lower[r]), upper[r])
    _root_from_q(q, Rroot, proot)
    _kinematics(Rroot, proot, qr, parent, Rpl, tpl, axis, R, p, W)
    _marker_positions(R, p, mbody, moff, P)
    cost = _cost(P, X, present, loss, scale, res, w) + _prior_cost(qr, q0r, prior)
    if use_root:
        cost += _root_prior_cost(Rroot, Rtarget, prior, r0)
    lam = _LAMBDA_START
    converged = False
    it = 0
    while it < max_iter:
        it += 1
        _normal_equations(R, p, W, P, X, w, mbody, support, n_support, H, g)
        for r in range(nr):  # the prior: H += diag(p), g -= p (q - q0)
            k = 6 + r
            H[k, k] += prior[k]
            g[k] -= prior[k] * (qr[r] - q0r[r])
        if use_root:
            for i in range(3):  # the root's rotation: log(Rt^T R exp(dw)) ~ r0 + dw
                H[3 + i, 3 + i] += prior[3 + i]
                g[3 + i] -= prior[3 + i] * r0[i]
        accepted = False
        while not accepted:
            for a in range(nv):
                for b in range(a + 1):
                    A[a, b] = H[a, b]
                A[a, a] = H[a, a] * (1.0 + lam) + lam * _DAMP_FLOOR
            rhs = g.copy()
            for r in range(nr):  # at a limit and pushed further out: fixed for this step
                k = 6 + r
                if (qr[r] <= lower[r] + _AT_LIMIT and g[k] < 0.0) or (qr[r] >= upper[r] - _AT_LIMIT and g[k] > 0.0):
                    A[k, k] = 1e12 * (1.0 + A[k, k])
                    rhs[k] = 0.0
            _ltdl_solve(A, dof_parent, rhs, dq)
            for r in range(nr):
                qrt[r] = min(max(qr[r] + dq[6 + r], lower[r]), upper[r])
            _root_step(Rroot, proot, dq, Rr2, pr2)
            _kinematics(Rr2, pr2, qrt, parent, Rpl, tpl, axis, Rt, pt, Wt)
            _marker_positions(Rt, pt, mbody, moff, Pt)
            cost_t = _cost(Pt, X, present, loss, scale, rt, wt) + _prior_cost(qrt, q0r, prior)
            if use_root:
                cost_t += _root_prior_cost(Rr2, Rtarget, prior, r0t)
            if cost_t <= cost:
                accepted = True
                moved = 0.0
                for i in range(M):
                    if present[i]:
                        d0, d1, d2 = Pt[i, 0] - P[i, 0], Pt[i, 1] - P[i, 1], Pt[i, 2] - P[i, 2]
                        moved = max(moved, d0 * d0 + d1 * d1 + d2 * d2)
                qr[:] = qrt
                Rroot[:] = Rr2
                proot[:] = pr2
                R[:] = Rt
                p[:] = pt
                W[:] = Wt
                P[:] = Pt
                w[:] = wt
                res[:] = rt
                r0[:] = r0t
                cost = cost_t
                lam = max(lam / 3.0, _LAMBDA_MIN)
                if math.sqrt(moved) < tol:
                    converged = True
            else:
                lam *= 8.0
                if lam > _LAMBDA_MAX:
                    break
        if converged or not accepted:
            converged = converged or lam > _LAMBDA_MAX  # no step lowers the cost: a minimum
            break
    proot_q = proot
    qout[0], qout[1], qout[2] = proot_q[0], proot_q[1], proot_q[2]
    quat = np.empty(4)
    _matrix_to_quat(Rroot, quat)
    if quat[0] * q[3] + quat[1] * q[4] + quat[2] * q[5] + quat[3] * q[6] < 0.0:  # keep the quaternion's sign continuous
        quat = -quat
    qout[3:7] = quat
    qout[7:] = qr
    return converged, cost, it


@njit(cache=True)
def _extrapolate(q, previous, lower, upper, out):
    """Constant-velocity guess from the two previous frames (root: R q_prev^T R; joints: 2 q - q_prev), clipped."""
    Ra = np.empty((3, 3))
    Rb = np.empty((3, 3))
    _quat_to_matrix(q[3], q[4], q[5], q[6], Ra)
    _quat_to_matrix(previous[3], previous[4], previous[5], previous[6], Rb)
    D = Ra @ Rb.T @ Ra
    quat = np.empty(4)
    _matrix_to_quat(D, quat)
    if quat[0] * q[3] + quat[1] * q[4] + quat[2] * q[5] + quat[3] * q[6] < 0.0:
        quat = -quat
    for i in range(3):
        out[i] = 2.0 * q[i] - previous[i]
    out[3:7] = quat
    for r in range(lower.shape[0]):
        out[7 + r] = min(max(2.0 * q[7 + r] - previous[7 + r], lower[r]), upper[r])


@njit(cache=True)
def _rms(res):
    total, n = 0.0, 0
    for r in res:
        if r == r:  # not NaN
            total += r * r
            n += 1
    return math.sqrt(total / n) if n else np.inf


@njit(cache=True)
def _sequence(q_start, X, present, enough, parent, Rpl, tpl, axis, lower, upper, dof_parent, support, n_support,
              mbody, moff, prior, q0, temporal, loss, scale, max_iter, tol, retry_factor, retry_margin, Q, Res, conv,
              tries):
    """Fit frames in order, each from the constant-velocity guess of the two before it.

    Each coordinate is pulled weakly towards the neutral posture (weight^2 ``prior``) and towards
    the previous frame's value (``temporal``): a direction that markers stop seeing for a few
    frames (a trunk whose markers are hidden) stays where it was instead of drifting. ``temporal[3:6]``
    pulls the root's rotation towards the previous frame's (``prior[3:6]`` must be 0: the neutral
    posture has no orientation), and then the guess keeps the previous frame's root rotation instead
    of extrapolating it: a rotation that no marker sees would otherwise carry its velocity on.

    A frame whose RMS jumps above ``retry_factor`` x the previous one + ``retry_margin`` (the guess
    fell into another minimum after fast motion) is solved again from the previous frame's
    posture, with twice the iterations; the lower cost wins. ``tries`` (T,) counts the solves.
    """
    T, M = X.shape[0], X.shape[1]
    nq = q_start.shape[0]
    q = q_start.copy()
    previous = q_start.copy()
    guess = np.empty(nq)
    qa = np.empty(nq)
    qb = np.empty(nq)
    ra = np.empty(M)
    rb = np.empty(M)
    last_rms = np.inf
    weight = prior + temporal
    hold_root = temporal[3] > 0.0 or temporal[4] > 0.0 or temporal[5] > 0.0
    target = q0.copy()
    for t in range(T):
        if not enough[t]:
            _positions_residuals(q, X[t], present[t], parent, Rpl, tpl, axis, mbody, moff, Res[t])
            Q[t] = q
            continue
        for k in range(6, weight.shape[0]):
            if weight[k] > 0.0:
                target[k + 1] = (prior[k] * q0[k + 1] + temporal[k] * q[k + 1]) / weight[k]
        target[3:7] = q[3:7]  # the root's rotation is pulled (temporal[3:6]) towards the previous frame's only
        _extrapolate(q, previous, lower, upper, guess)
        if hold_root:  # an unseen root rotation: no velocity carried on
            guess[3:7] = q[3:7]
        ok, cost, _ = _solve(guess, X[t], present[t], parent, Rpl, tpl, axis, lower, upper, dof_parent, support,
                             n_support, mbody, moff, weight, target, loss, scale, max_iter, tol, qa, ra)
        tries[t] = 1
        rms = _rms(ra)
        if not rms <= retry_factor * last_rms + retry_margin:
            ok_b, cost_b, _ = _solve(q, X[t], present[t], parent, Rpl, tpl, axis, lower, upper, dof_parent, support,
                                     n_support, mbody, moff, weight, target, loss, scale, 2 * max_iter, tol, qb, rb)
            tries[t] = 2
            if cost_b < cost:
                qa[:] = qb
                ra[:] = rb
                ok = ok_b
                rms = _rms(rb)
        previous[:] = q
        q[:] = qa
        Res[t] = ra
        conv[t] = ok
        Q[t] = qa
        last_rms = rms


@njit(cache=True)
def _batch(Q_start, X, present, parent, Rpl, tpl, axis, lower, upper, dof_parent, support, n_support, mbody, moff,
           prior, q0, loss, scale, max_iter, tol, Q, Res, conv):
    """Fit each frame from its own start posture (no warm start across frames)."""
    for t in range(X.shape[0]):
        ok, _, _ = _solve(Q_start[t], X[t], present[t], parent, Rpl, tpl, axis, lower, upper, dof_parent, support,
                          n_support, mbody, moff, prior, q0, loss, scale, max_iter, tol, Q[t], Res[t])
        conv[t] = ok


@njit(cache=True)
def _poses(Q, parent, Rpl, tpl, axis, R, p):
    """World rotation R (T, nb, 3, 3) and origin p (T, nb, 3) of every body at each posture Q (T, nq)."""
    nr = parent.shape[0]
    W = np.empty((nr, 3))
    Rroot = np.empty((3, 3))
    proot = np.empty(3)
    for t in range(Q.shape[0]):
        _root_from_q(Q[t], Rroot, proot)
        _kinematics(Rroot, proot, Q[t, 7:].copy(), parent, Rpl, tpl, axis, R[t], p[t], W)


@njit(cache=True)
def _positions_residuals(q, X, present, parent, Rpl, tpl, axis, mbody, moff, res):
    nr = parent.shape[0]
    R = np.empty((nr + 1, 3, 3))
    p = np.empty((nr + 1, 3))
    W = np.empty((nr, 3))
    P = np.empty((mbody.shape[0], 3))
    Rroot = np.empty((3, 3))
    proot = np.empty(3)
    _root_from_q(q, Rroot, proot)
    _kinematics(Rroot, proot, q[7:], parent, Rpl, tpl, axis, R, p, W)
    _marker_positions(R, p, mbody, moff, P)
    w = np.empty(mbody.shape[0])
    _cost(P, X, present, 0, 1.0, res, w)
    return P


# ---------------------------------------------------------------- Python entry points


def _model_args(tree: Tree, markers: MarkerModel) -> tuple:
    return (tree.parent, tree.rotation, tree.translation, tree.axis, tree.lower, tree.upper, tree.dof_parent,
            tree.support, tree.n_support, markers.body, markers.offset)


def positions(tree: Tree, markers: MarkerModel, q: np.ndarray) -> np.ndarray:
    """(M, 3) world marker positions at ``q`` (nq,), m."""
    M = markers.body.shape[0]
    return _positions_residuals(np.ascontiguousarray(q, float), np.zeros((M, 3)), np.zeros(M, np.bool_),
                                tree.parent, tree.rotation, tree.translation, tree.axis, markers.body, markers.offset,
                                np.empty(M))


def residuals(tree: Tree, markers: MarkerModel, q: np.ndarray, X: np.ndarray, present: np.ndarray) -> np.ndarray:
    """(M,) distance model-measured marker at ``q``, m; NaN where missing."""
    res = np.empty(markers.body.shape[0])
    _positions_residuals(np.ascontiguousarray(q, float), np.nan_to_num(X), np.ascontiguousarray(present, np.bool_),
                         tree.parent, tree.rotation, tree.translation, tree.axis, markers.body, markers.offset, res)
    return res


def solve_frame(tree: Tree, markers: MarkerModel, q: np.ndarray, X: np.ndarray, present: np.ndarray, *,
                prior: np.ndarray, q0: np.ndarray, loss: int = 0, scale: float = 1.0, max_iter: int = 10,
                tol_m: float = 1e-3) -> tuple[np.ndarray, np.ndarray, bool, int]:
    """Fit one frame from ``q``: X (M, 3) targets, present (M,) bool. Returns q, residuals (M,) m, converged, iterations."""
    qout = np.empty_like(q, dtype=float)
    res = np.empty(markers.body.shape[0])
    a = _model_args(tree, markers)
    ok, _, it = _solve(np.ascontiguousarray(q, float), np.nan_to_num(X), np.ascontiguousarray(present, np.bool_),
                       *a, prior, q0, loss, scale, max_iter, tol_m, qout, res)
    return qout, res, bool(ok), int(it)


def fit_sequence(tree: Tree, markers: MarkerModel, q_start: np.ndarray, X: np.ndarray, present: np.ndarray,
                 enough: np.ndarray, *, prior: np.ndarray, q0: np.ndarray, temporal: np.ndarray | None = None,
                 loss: int = 0, scale: float = 1.0, max_iter: int = 10, tol_m: float = 1e-3,
                 retry_factor: float = 2.0, retry_margin_m: float = 0.01):
    """Fit (T, M, 3) frames in order from ``q_start``. Returns Q (T, nq), residuals (T, M), converged (T,), solves (T,).

    ``prior`` (nv,) weights^2 towards ``q0``, ``temporal`` (nv,) towards the previous frame's posture.
    """
    temporal = np.zeros(tree.nv) if temporal is None else np.ascontiguousarray(temporal, float)
    T, M = X.shape[:2]
    Q = np.empty((T, q_start.shape[0]))
    Res = np.full((T, M), np.nan)
    conv = np.zeros(T, np.bool_)
    tries = np.zeros(T, np.int64)
    _sequence(np.ascontiguousarray(q_start, float), np.nan_to_num(X), np.ascontiguousarray(present, np.bool_),
              np.ascontiguousarray(enough, np.bool_), *_model_args(tree, markers), prior, q0, temporal, loss, scale,
              max_iter, tol_m, retry_factor, retry_margin_m, Q, Res, conv, tries)
    return Q, Res, conv, tries


def normal_equations(tree: Tree, markers: MarkerModel, q: np.ndarray, X: np.ndarray,
                     present: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``J^T J`` (nv, nv, symmetric) and ``J^T (X - x(q))`` (nv,) of the present markers at ``q``."""
    nr = tree.parent.shape[0]
    R, p, W = np.empty((nr + 1, 3, 3)), np.empty((nr + 1, 3)), np.empty((nr, 3))
    Rroot, proot = np.empty((3, 3)), np.empty(3)
    q = np.ascontiguousarray(q, float)
    _root_from_q(q, Rroot, proot)
    _kinematics(Rroot, proot, q[7:].copy(), tree.parent, tree.rotation, tree.translation, tree.axis, R, p, W)
    P = np.empty((markers.body.shape[0], 3))
    _marker_positions(R, p, markers.body, markers.offset, P)
    H, g = np.empty((tree.nv, tree.nv)), np.empty(tree.nv)
    _normal_equations(R, p, W, P, np.nan_to_num(X), np.asarray(present, float), markers.body, tree.support,
                      tree.n_support, H, g)
    H = np.tril(H)
    return H + np.tril(H, -1).T, g


def solve_normal(tree: Tree, H: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve ``H x = b`` for a normal matrix of the tree (sparse LTDL; ``H`` is not changed)."""
    x = np.empty(tree.nv)
    _ltdl_solve(np.array(H, float), tree.dof_parent, np.asarray(b, float), x)
    return x


def fit_each(tree: Tree, markers: MarkerModel, Q_start: np.ndarray, X: np.ndarray, present: np.ndarray, *,
             prior: np.ndarray, q0: np.ndarray, loss: int = 0, scale: float = 1.0, max_iter: int = 10,
             tol_m: float = 1e-3):
    """Fit (T, M, 3) frames, each from its own start Q_start (T, nq). Returns Q, residuals (T, M), converged (T,)."""
    T, M = X.shape[:2]
    Q = np.empty((T, Q_start.shape[1]))
    Res = np.full((T, M), np.nan)
    conv = np.zeros(T, np.bool_)
    _batch(np.ascontiguousarray(Q_start, float), np.nan_to_num(X), np.ascontiguousarray(present, np.bool_),
           *_model_args(tree, markers), prior, q0, loss, scale, max_iter, tol_m, Q, Res, conv)
    return Q, Res, conv


def body_poses(tree: Tree, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World rotation (T, nb, 3, 3) and origin (T, nb, 3) m of every body (body b = Pinocchio joint b + 1) at Q (T, nq)."""
    Q = np.ascontiguousarray(np.atleast_2d(Q), float)
    nb = tree.parent.shape[0] + 1
    R, p = np.empty((Q.shape[0], nb, 3, 3)), np.empty((Q.shape[0], nb, 3))
    _poses(Q, tree.parent, tree.rotation, tree.translation, tree.axis, R, p)
    return R, p

"""Estimators: least squares on the base parameters, and a physically consistent fit of the full parameters.

- OLS: β̂ = argmin ‖W_b β − τ‖² over the stacked base regressor W_b (rows: samples × joints).
- WLS (Gautier & Poignet 2001): each joint's rows weighted by 1/σ̂_j, σ̂_j² the OLS residual variance of joint j;
  covariance (W_bᵀ Σ⁻¹ W_b)⁻¹.
- Consistent fit: the full parameters π, each body's pseudo-inertia J(π_b) ⪰ 0 (Wensing, Kim & Slotine, RA-L 2018;
  it implies positive mass, positive principal moments and the triangle inequality), friction and armature
  ≥ 0, minimising the same weighted residual plus ``prior_weight``·‖π − π_CAD‖² over the inertial parameters
  (the regulariser picks, among the parameters the data cannot tell apart, those nearest the CAD model; each
  entry scaled by the CAD body's mass and size so that the weight is dimensionless).

  The constraint set is a product of 4×4 positive-semidefinite cones, so the problem is a semidefinite program:
  convex, with a unique optimum and a certificate of (in)feasibility. A well-kept interior-point solver
  (Clarabel, through cvxpy) solves it to tolerance in a few iterations, which a hand-written projected gradient
  would neither guarantee nor certify. SCS is used only when Clarabel is not installed, and said so; a solver
  that fails is an error, never a silent fallback. The data term enters through a square root of the normal
  matrix of the weighted regressor (the same residual up to a constant), so the cost does not grow with the
  samples.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..foundation.errors import SoarobotError
from ..recursions.regressors import ParameterLayout, pseudo_inertia
from .threads import serial_kernels


# J(π_b) = [[Ī_tr − Ī, h], [hᵀ, m]] with Ī_tr = ½ tr(Ī) 1 (Wensing et al. 2018): its 16 entries, row by row, as
# a linear map of a body's 10 parameters (m, h_x, h_y, h_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz)
PSEUDO_INERTIA_MAP = np.zeros((16, 10))
for _i, _row in enumerate(
    [
        [(4, 0.5), (6, 0.5), (9, 0.5), (4, -1.0)],
        [(5, -1.0)],
        [(7, -1.0)],
        [(1, 1.0)],
        [(5, -1.0)],
        [(4, 0.5), (6, 0.5), (9, 0.5), (6, -1.0)],
        [(8, -1.0)],
        [(2, 1.0)],
        [(7, -1.0)],
        [(8, -1.0)],
        [(4, 0.5), (6, 0.5), (9, 0.5), (9, -1.0)],
        [(3, 1.0)],
        [(1, 1.0)],
        [(2, 1.0)],
        [(3, 1.0)],
        [(0, 1.0)],
    ]
):
    for _k, _c in _row:
        PSEUDO_INERTIA_MAP[_i, _k] += _c
del _i, _row, _k, _c


@dataclass
class Fit:
    """An estimate: ``beta`` (base), ``full`` (full parameters, consistent fit only), covariance of beta,
    residual standard deviation per joint, and notes."""

    method: str
    beta: np.ndarray
    cov: np.ndarray | None = None
    sigma: np.ndarray | None = None
    full: np.ndarray | None = None
    notes: dict = field(default_factory=dict)


def stack(Y: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N, n, P) regressors and (N, n) torques as (N·n, P) and (N·n,), rows sample-major."""
    return Y.reshape(-1, Y.shape[-1]), np.asarray(tau).reshape(-1)


def _lsq(A: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least squares by the normal equations with the columns normalised: β and (AᵀA)⁻¹. For a base regressor
    that passed :func:`~soarobot.identification.pipeline.check_excitation` (condition number ≤ 1e3) the normal
    matrix's condition number is at most 1e6, so this loses at most 6 of 16 digits, and it is a matrix product
    instead of a QR of the tall (N·n × r) matrix (ten times faster here)."""
    G = A.T @ A
    d = 1.0 / np.sqrt(np.maximum(np.diag(G), 1e-300))
    inv = d[:, None] * np.linalg.inv(G * np.outer(d, d)) * d[None, :]
    return inv @ (A.T @ y), inv


def row_joints(rows: int, n: int, joint=None) -> np.ndarray:
    """The joint of each stacked row: sample-major rows (0, 1, …, n−1 repeated) unless ``joint`` gives them (the
    rows of a stack some rows were taken out of, :func:`~soarobot.identification.pipeline.identify`)."""
    if joint is None:
        if rows % n:
            raise SoarobotError(f"{rows} stacked rows are not whole samples of {n} joints; give each row's joint")
        return np.tile(np.arange(n), rows // n)
    joint = np.asarray(joint)
    if joint.shape != (rows,):
        raise SoarobotError(f"joint index of the rows: {joint.shape} for {rows} rows")
    return joint


def _per_joint(r: np.ndarray, joint: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Σ r² and the row count of each joint."""
    return np.bincount(joint, r * r, minlength=n), np.bincount(joint, minlength=n)


def ols(Wb: np.ndarray, tau: np.ndarray, n: int, joint=None) -> Fit:
    """OLS; σ̂_j² the residual variance of joint j's rows (with each joint's share of the degrees of freedom).
    ``joint``: the joint of each row (:func:`row_joints`)."""
    beta, inv = _lsq(Wb, tau)
    dof = max(len(tau) - Wb.shape[1], 1)
    if joint is None:  # whole samples: the residual as (samples × joints)
        r = (tau - Wb @ beta).reshape(-1, n)
        sigma = np.sqrt((r**2).sum(axis=0) / (dof / n))
        return Fit("OLS", beta, (r**2).sum() / dof * inv, sigma)
    r = tau - Wb @ beta
    ss, count = _per_joint(r, row_joints(len(tau), n, joint), n)
    sigma = np.sqrt(ss / np.maximum(count * dof / len(tau), 1e-300))
    return Fit("OLS", beta, ss.sum() / dof * inv, sigma)


def wls(Wb: np.ndarray, tau: np.ndarray, n: int, sigma=None, joint=None) -> Fit:
    """WLS: each joint's rows weighted by 1/σ_j, with σ_j the OLS residual's standard deviation of that joint
    (or ``sigma`` given); the covariance (WᵀΣ⁻¹W)⁻¹ and the weighted fit's per-joint residual σ. ``joint``: the
    joint of each row (:func:`row_joints`)."""
    sigma = ols(Wb, tau, n, joint).sigma if sigma is None else np.asarray(sigma)
    rows = row_joints(len(tau), n, joint)
    w = (1.0 / np.maximum(sigma, 1e-12 * max(sigma.max(), 1e-300)))[rows]
    beta, inv = _lsq(Wb * w[:, None], tau * w)
    if joint is None:
        r = (tau - Wb @ beta).reshape(-1, n)
        return Fit("WLS", beta, inv, r.std(axis=0), {"weights": sigma.tolist()})
    r = tau - Wb @ beta
    ss, count = _per_joint(r, rows, n)
    s1 = np.bincount(rows, r, minlength=n)
    mean = s1 / np.maximum(count, 1)
    return Fit(
        "WLS", beta, inv, np.sqrt(np.maximum(ss / np.maximum(count, 1) - mean**2, 0.0)), {"weights": sigma.tolist()}
    )


def solver_name() -> str:
    """Clarabel, or SCS if Clarabel is not installed (said in the fit's notes); an error without either."""
    import cvxpy as cp

    have = cp.installed_solvers()
    for s in ("CLARABEL", "SCS"):
        if s in have:
            return s
    raise SoarobotError(f"the consistent fit needs an SDP solver (Clarabel or SCS) in cvxpy; installed: {have}")


def _scales(layout: ParameterLayout, prior: np.ndarray, Wt: np.ndarray, scale: float) -> tuple:
    """(s, each body's (mass, size)) of :func:`consistent`'s scaling π = s ⊙ x: each CAD body's mass (m),
    mass·size (h) and mass·size² (Ī); ‖τ̃‖/‖W̃ column‖ for friction and armature."""
    P = layout.size
    s = np.ones(P)
    sizes = []
    for b in range(layout.bodies):
        pb = prior[layout.body_slice(b)]
        m = max(pb[0], 1e-3)
        size = max(np.sqrt(max(pb[4] + pb[6] + pb[9], 1e-12) / m), 1e-2)
        sizes.append((m, size))
        s[layout.body_slice(b)] = np.array([m] + [m * size] * 3 + [m * size**2] * 6)
    cols = np.linalg.norm(Wt, axis=0)
    for sl in (layout.friction_slice, layout.armature_slice):
        if sl is not None:
            s[sl] = scale / np.maximum(cols[sl], 1e-12 * scale)
    return s, sizes


def consistent(
    W: np.ndarray,
    tau: np.ndarray,
    n: int,
    layout: ParameterLayout,
    prior: np.ndarray,
    *,
    sigma=None,
    prior_weight: float = 1e-3,
    fixed=None,
    joint=None,
) -> Fit:
    """The physically consistent fit (module docstring) of the full parameters from the full stacked regressor W.
    ``fixed``: a boolean mask of parameters held at ``prior`` (e.g. the known arm in payload identification);
    ``joint``: the joint of each row (:func:`row_joints`).
    """
    import cvxpy as cp

    P = layout.size
    sigma = np.ones(n) if sigma is None else np.asarray(sigma)
    w = (1.0 / np.maximum(sigma, 1e-12))[row_joints(len(tau), n, joint)]
    Wt, yt = W * w[:, None], tau * w
    # ‖W̃π − τ̃‖² = ‖R₁₁π − r‖² + const with R₁₁ = Λ^½Vᵀ, r = Λ^-½Vᵀ W̃ᵀτ̃ from W̃ᵀW̃ = VΛVᵀ (directions with
    # λ below round-off carry no data)
    lam, V = np.linalg.eigh(Wt.T @ Wt)
    keep = lam > 1e-12 * lam.max()
    R11 = np.sqrt(lam[keep])[:, None] * V[:, keep].T
    r = (V[:, keep].T @ (Wt.T @ yt)) / np.sqrt(lam[keep])
    scale = np.sqrt(yt @ yt)  # the data term normalised by ‖τ̃‖²
    prior = np.asarray(prior, dtype=np.float64)
    # Scaling, so that the solver sees numbers near 1: π = s ⊙ x with s each CAD body's mass (m), mass·size (h)
    # and mass·size² (Ī), and ‖τ̃‖/‖W̃ column‖ for friction and armature; each pseudo-inertia is congruence-scaled
    # by D = diag(1/size, 1/size, 1/size, 1)/√m (D J Dᵀ ⪰ 0 exactly when J ⪰ 0).
    s, sizes = _scales(layout, prior, Wt, scale)
    x = cp.Variable(P)
    cons = []
    for b, (m, size) in enumerate(sizes):
        # D J(π_b) Dᵀ as one constant (16 × P) matrix times x: the problem is then built (canonicalised by cvxpy)
        # from one product per body instead of sixteen scalar expressions, a fifth of the time (issue 29 item 5)
        d = np.array([1 / size, 1 / size, 1 / size, 1.0]) / np.sqrt(m)
        A = np.zeros((16, P))
        A[:, layout.body_slice(b)] = (np.outer(d, d).reshape(16, 1) * PSEUDO_INERTIA_MAP) * s[layout.body_slice(b)]
        Jd = cp.reshape(A @ x, (4, 4), order="C")
        cons.append((Jd + Jd.T) / 2 >> 0)
    for sl in (layout.friction_slice, layout.armature_slice):
        if sl is not None:
            cons.append(x[sl] >= 0)
    x0 = prior / s
    if fixed is not None and np.any(fixed):
        idx = np.flatnonzero(fixed)
        cons.append(x[idx] == x0[idx])
    # the prior term is dimensionless: the inertial parameters' distance to the CAD ones in the scaled units
    wprior = np.zeros(P)
    wprior[layout.links] = 1.0
    if layout.payload_slice is not None:
        wprior[layout.payload_slice] = 1.0
    cost = cp.sum_squares((R11 * s[None, :]) @ x - r) / scale**2 + prior_weight * cp.sum_squares(
        cp.multiply(wprior, x - x0)
    )
    prob = cp.Problem(cp.Minimize(cost), cons)
    name = solver_name()
    try:
        with serial_kernels():  # again: cvxpy may have loaded scipy, and its own OpenBLAS, just now
            prob.solve(solver=name)
    except cp.error.SolverError as e:
        raise SoarobotError(f"the consistent fit failed in {name}: {e}") from None
    if prob.status not in ("optimal", "optimal_inaccurate") or x.value is None:
        raise SoarobotError(f"the consistent fit failed: {name} reports {prob.status}")
    full = s * np.asarray(x.value)
    notes = {
        "solver": name,
        "status": prob.status,
        "prior_weight": prior_weight,
        "min_pseudo_inertia_eigenvalue": min_pseudo_eigenvalues(full, layout).min().item(),
    }
    if name != "CLARABEL":
        notes["solver_note"] = "Clarabel is not installed; SCS (first-order, lower accuracy) was used"
    return Fit("consistent", np.array([]), None, None, full, notes)


def min_pseudo_eigenvalues(full: np.ndarray, layout: ParameterLayout) -> np.ndarray:
    """The smallest eigenvalue of each body's pseudo-inertia (≥ 0 for a physical body)."""
    return np.array(
        [np.linalg.eigvalsh(pseudo_inertia(full[layout.body_slice(b)])).min() for b in range(layout.bodies)]
    )

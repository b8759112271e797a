"""Base parameters: the combinations of the full parameters that the joint torques determine (Gautier & Khalil
1990), found numerically (Gautier 1991) from the full regressor stacked at random states.

QR with column pivoting of the stacked regressor W = [W_b W_d] Π picks r = rank(W) independent columns; the
others are exact combinations of them, W_d = W_b K with K = R₁₁⁻¹ R₁₂. Then W π = W_b β with the base parameters
β = π_b + K π_d. The rank counts singular values above ``RANK_TOL`` times the largest of the column-normalised W
(so units do not decide it). Columns with no effect on any torque (W's column zero) are named as such.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.chain import SerialChain
from ..foundation.errors import SoarobotError
from ..recursions.regressors import ParameterLayout, parameter_layout, regressor_batch
from .threads import serial_kernels

RANK_TOL = 1e-9
BASE_SAMPLES = 150  # random states stacked; each gives n rows


@dataclass(frozen=True)
class BaseMap:
    """Full → base parameters: ``beta = full[independent] + K @ full[dependent]``; ``E`` the (r × P) matrix with
    β = E π. ``names`` are the full parameters' names (:class:`ParameterLayout`)."""

    layout: ParameterLayout
    independent: np.ndarray
    dependent: np.ndarray
    K: np.ndarray
    names: tuple
    singular_values: np.ndarray

    @property
    def rank(self) -> int:
        return len(self.independent)

    @property
    def E(self) -> np.ndarray:
        E = np.zeros((self.rank, self.layout.size))
        E[np.arange(self.rank), self.independent] = 1.0
        E[:, self.dependent] = self.K
        return E

    def base(self, full) -> np.ndarray:
        return self.E @ np.asarray(full, dtype=np.float64)

    def columns(self, Y: np.ndarray) -> np.ndarray:
        """The base regressor: the independent columns of a full regressor (…, P)."""
        return Y[..., self.independent]

    def unidentifiable(self) -> list[str]:
        """Parameters that appear in no base parameter (their columns are zero)."""
        used = np.abs(self.K).max(axis=0) > 1e-8 if self.rank else np.zeros(len(self.dependent), bool)
        return [self.names[d] for d, u in zip(self.dependent, used) if not u]

    def describe(self) -> str:
        """The map in words, one base parameter a line."""
        lines = [
            f"{self.rank} base parameters of {self.layout.size} "
            f"(rank of the stacked regressor; smallest kept singular value "
            f"{self.singular_values[self.rank - 1] / self.singular_values[0]:.1e} of the largest)"
        ]
        for i, b in enumerate(self.independent):
            terms = [(self.K[i, j], self.names[d]) for j, d in enumerate(self.dependent) if abs(self.K[i, j]) > 1e-8]
            name = self.names[b]
            if not terms:
                lines.append(f"β{i + 1} = {name}: identifiable on its own")
                continue
            combo = " ".join(f"{'+' if c >= 0 else '−'} {abs(c):.6g}·{nm}" for c, nm in terms)
            together = ", ".join(nm for _, nm in terms)
            lines.append(f"β{i + 1} = {name} {combo}: {name} and {together} appear only together, as this sum")
        none = self.unidentifiable()
        if none:
            lines.append(f"not identifiable at all (no effect on any joint torque): {', '.join(none)}")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return {
            "rank": self.rank,
            "size": self.layout.size,
            "names": list(self.names),
            "independent": [self.names[i] for i in self.independent],
            "dependent": [self.names[i] for i in self.dependent],
            "K": self.K.tolist(),
            "unidentifiable": self.unidentifiable(),
        }


def random_regressor(chain: SerialChain, samples: int, seed: int, **groups) -> np.ndarray:
    """The full regressor stacked at ``samples`` random states ((samples·n) × P): q uniform in the joint ranges
    (±π where open), q̇ and q̈ standard normal."""
    from ..recursions.validate import random_states

    Q, QD, QDD = random_states(chain, samples, seed)
    return regressor_batch(chain, Q, QD, QDD, **groups).reshape(-1, parameter_layout(chain.dof, **groups).size)


def pivoted_qr(W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """R and the column order of W Π = Q R (Householder QR with column pivoting, Businger & Golub 1965)."""
    A = np.array(W, dtype=np.float64)
    m, n = A.shape
    perm = np.arange(n)
    norms = (A * A).sum(axis=0)
    for k in range(min(m, n)):
        j = k + int(np.argmax(norms[k:]))
        if j != k:
            A[:, [k, j]] = A[:, [j, k]]
            perm[[k, j]] = perm[[j, k]]
            norms[[k, j]] = norms[[j, k]]
        x = A[k:, k]
        alpha = -np.copysign(np.linalg.norm(x), x[0]) if x[0] != 0 else -np.linalg.norm(x)
        v = x.copy()
        v[0] -= alpha
        vn = v @ v
        if vn > 0:
            A[k:, k:] -= np.outer(v, (2.0 / vn) * (v @ A[k:, k:]))
        norms[k + 1 :] = (A[k + 1 :, k + 1 :] ** 2).sum(axis=0)
    return np.triu(A[:n]), perm


@serial_kernels()
def base_parameters(
    chain: SerialChain,
    *,
    samples: int = BASE_SAMPLES,
    seed: int = 2024,
    payload: bool = False,
    friction: bool = False,
    armature: bool = False,
) -> BaseMap:
    """The base-parameter map of ``chain`` with the given column groups (module docstring)."""
    groups = dict(payload=payload, friction=friction, armature=armature)
    layout = parameter_layout(chain.dof, **groups)
    W = random_regressor(chain, samples, seed, **groups)
    scale = np.linalg.norm(W, axis=0)
    live = scale > 1e-12 * max(scale.max(), 1e-300)
    Wn = np.where(live, W / np.where(live, scale, 1.0), 0.0)
    s = np.linalg.svd(Wn, compute_uv=False)
    rank = int((s > RANK_TOL * s[0]).sum())
    R, perm = pivoted_qr(Wn)
    od = np.argsort(perm[rank:])  # dependent parameters in the full vector's order
    ind, dep = perm[:rank], perm[rank:][od]
    # W_d = W_b K in the scaled columns: K̃ = R₁₁⁻¹ R₁₂, then undo the column scaling
    Kt = np.linalg.solve(R[:rank, :rank], R[:rank, rank:][:, od]) if rank else np.zeros((0, len(dep)))
    K = Kt * scale[dep][None, :] / scale[ind][:, None]
    K[np.abs(K) < 1e-10 * max(1.0, np.abs(K).max(initial=0.0))] = 0.0
    order = np.argsort(ind)  # base parameters in the full vector's order
    if np.linalg.norm(W[:, dep] - W[:, ind] @ K) > 1e-8 * np.linalg.norm(W):
        raise SoarobotError(
            f"chain {chain.name!r}: the base-parameter map does not reproduce the regressor "
            "(numerically ill-conditioned model)"
        )
    return BaseMap(layout, ind[order], dep, K[order], tuple(layout.names), s)

"""The one place that absorbs MuJoCo API changes across the versions soarobot supports (see pyproject.toml).

Changes handled: MuJoCo 3.10 changed ``mj_fullM`` from ``(model, dst, qM)`` to ``(model, data, dst)``,
and 4.x removed ``MjData.qM`` from the Python bindings.
"""

from __future__ import annotations

import mujoco
import numpy as np


def mujoco_version() -> tuple[int, ...]:
    """The installed MuJoCo version as integers, e.g. (4, 0, 1)."""
    return tuple(int("".join(ch for ch in part if ch.isdigit()) or 0) for part in mujoco.__version__.split(".")[:3])


_FULLM_TAKES_DATA = mujoco_version() >= (3, 10)


def dense_mass_matrix(model, data) -> np.ndarray:
    """The joint-space mass matrix M(q) (nv×nv, armature included) at the state last computed in ``data``
    (call ``mj_forward`` or at least ``mj_crb`` first)."""
    dst = np.zeros((model.nv, model.nv))
    if _FULLM_TAKES_DATA:
        mujoco.mj_fullM(model, data, dst)
    else:
        mujoco.mj_fullM(model, dst, data.qM)
    return dst

"""Where the time of one per-call function goes (docs/performance.md, "Per call from Python, round 2"): the parts
of ``mass_matrix`` and ``jacobian`` on the IRB 6620 (the recursion, its link poses, the kernel through numba's
dispatcher and through its compiled entry point, np.empty), the cost of numba's NRT for a kernel's array
arguments, and three ways to give the mass-matrix kernel its work arrays. Every part is timed in one process,
the parts taking turns (thread CPU time, best of 25 rounds of 20 000 calls). Run:
``python benchmarks/api_call_parts.py``.
"""

import os
import tempfile
import time

import numpy as np
import pinocchio as pin
from numba import njit

import soarobot as so
from soarobot.bench import suite as bench
from soarobot.recursions import dynamics as D
from soarobot.recursions import kinematics as K
from soarobot.recursions.dynamics import _crba_api, CrbaData
from soarobot.recursions.dynamics import crba_data as _crba_data
from soarobot.recursions.dynamics import crba_in as _crba_in
from soarobot.foundation._numba import view as _view
from soarobot.recursions.kinematics import compiled_model
from soarobot.recursions.kinematics import jacobian_api as _jacobian_api
from soarobot.recursions.kinematics import poses as _poses

N = 20000


def repeat(f):
    def loop():
        for _ in range(N):
            f()

    return loop


def best_of(cases: dict, rounds: int = 25) -> dict:
    for f in cases.values():
        f()
    best = dict.fromkeys(cases, float("inf"))
    for _ in range(rounds):
        for name, f in cases.items():
            t0 = time.thread_time()
            f()
            best[name] = min(best[name], (time.thread_time() - t0) / N * 1e6)
    return best


# the mass-matrix kernel in a compiled loop, its work arrays three ways
@njit
def _with_own_arrays(L, q, M, N):
    for _ in range(N):
        _crba_in(L, _crba_data(q.shape[0]), q, M)


@njit
def _poses_loop(L, q, R, p, h, N):
    for _ in range(N):
        _poses(L, q, R, p, h)


@njit
def _with_reshape_views(L, q, w, M, N):
    n = q.shape[0]
    for _ in range(N):
        d = CrbaData(
            w[: 9 * n].reshape((n, 3, 3)),
            w[9 * n : 12 * n].reshape((n, 3)),
            w[12 * n : 15 * n].reshape((n, 3)),
            w[15 * n : 21 * n].reshape((n, 6)),
        )
        _crba_in(L, d, q, M)


@njit
def _with_intrinsic_views(L, q, w, M, N):
    n = q.shape[0]
    for _ in range(N):
        d = CrbaData(
            _view(w, 0, (n, 3, 3)), _view(w, 9 * n, (n, 3)), _view(w, 12 * n, (n, 3)), _view(w, 15 * n, (n, 6))
        )
        _crba_in(L, d, q, M)


def main():
    chain = so.load_robot("irb6620")
    n = chain.dof
    q = bench._state(chain)[0]
    model = bench.pinocchio_model(chain, tempfile.mkdtemp())
    data = model.createData()
    one = bench.scaling_chain(1)
    model1 = bench.pinocchio_model(one, tempfile.mkdtemp())
    data1, q1 = model1.createData(), np.zeros(1)
    fid = model.getFrameId(chain.tip_name)
    D.mass_matrix(chain, q)
    K.jacobian(chain, q)
    A = chain._cache["api"][0]
    L, M, J, w = compiled_model(chain), np.empty((n, n)), np.empty((6, n)), np.empty(21 * n)
    crba_entry, jacobian_entry = D._crba_entry, K._jacobian_entry
    compiled, compiled_jacobian = njit(_crba_api.py_func), njit(_jacobian_api.py_func)
    shape = (n, n)
    poses = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3))

    @njit
    def kernel_loop(A, q, M, N):
        for _ in range(N):
            compiled(A, q, M)

    @njit
    def jacobian_loop(A, q, J, N):
        for _ in range(N):
            compiled_jacobian(A, q, J)

    def nothing(chain, q, *, out=None):
        return None

    m2, v1 = "float64[:, ::1]", "float64[::1]"
    sig5 = f"boolean({m2}, {v1}, {v1}, {v1}, {v1})"
    body = lambda A, a, b, c, d: a[0] > 0  # noqa: E731
    nrt, no_nrt = njit(sig5)(body), njit(sig5, _nrt=False)(body)
    nrt_entry = nrt.overloads[nrt.signatures[0]].entry_point
    no_nrt_entry = no_nrt.overloads[no_nrt.signatures[0]].entry_point
    empty1 = njit(f"boolean({v1})", _nrt=False)(lambda a: a[0] > 0)
    empty3 = njit(f"boolean({m2}, {v1}, {m2})", _nrt=False)(lambda A, q, M: q[0] > 0)
    x = np.ones(n)

    print(f"load average at start {os.getloadavg()}")
    parts = best_of(
        {
            "mass_matrix(chain, q)": repeat(lambda: D.mass_matrix(chain, q)),
            "mass_matrix(chain, q, out=M)": repeat(lambda: D.mass_matrix(chain, q, out=M)),
            "  _crba_api through the dispatcher": repeat(lambda: _crba_api(A, q, M)),
            "  _crba_api through its entry point": repeat(lambda: crba_entry(A, q, M)),
            "  _crba_api in a compiled loop": lambda: kernel_loop(A, q, M, N),
            "    of which the link poses": lambda: _poses_loop(L, q, *poses, N),
            "pin.crba": repeat(lambda: pin.crba(model, data, q)),
            "pin.crba, a 1-joint model": repeat(lambda: pin.crba(model1, data1, q1)),
            "jacobian(chain, q)": repeat(lambda: K.jacobian(chain, q)),
            "jacobian(chain, q, out=J)": repeat(lambda: K.jacobian(chain, q, out=J)),
            "  _jacobian_api through its entry point": repeat(lambda: jacobian_entry(A, q, J)),
            "  _jacobian_api in a compiled loop": lambda: jacobian_loop(A, q, J, N),
            "pin.computeFrameJacobian": repeat(
                lambda: pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
            ),
            "a Python function doing nothing": repeat(lambda: nothing(chain, q)),
            "np.empty((6, 6))": repeat(lambda: np.empty((n, n))),
            "np.empty(shape), the shape made once": repeat(lambda: np.empty(shape)),
            "an empty kernel, 1 array": repeat(lambda: empty1(x)),
            "an empty kernel, 3 arrays": repeat(lambda: empty3(A, x, M)),
            "an empty kernel, 5 arrays, NRT": repeat(lambda: nrt(A, x, x, x, x)),
            "an empty kernel, 5 arrays, no NRT": repeat(lambda: no_nrt(A, x, x, x, x)),
            "  the same through its entry point, NRT": repeat(lambda: nrt_entry(A, x, x, x, x)),
            "  the same through its entry point, no NRT": repeat(lambda: no_nrt_entry(A, x, x, x, x)),
            "the mass-matrix recursion, own work arrays": lambda: _with_own_arrays(L, q, M, N),
            "  work arrays as reshaped slices of one": lambda: _with_reshape_views(L, q, w, M, N),
            "  work arrays as kinematics._view of one": lambda: _with_intrinsic_views(L, q, w, M, N),
            "a Python loop doing nothing": repeat(lambda: None),
        }
    )
    print(f"IRB 6620, µs of CPU time per call, best of 25 rounds of {N} (the parts taking turns)")
    for name, t in parts.items():
        print(f"  {name:44s} {t:7.3f}")
    print(f"load average at end {os.getloadavg()}")


if __name__ == "__main__":
    main()

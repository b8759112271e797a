"""The serial chain's kernels against the tree's on the same robot (issue 30): the IRB 6620's URDF read as a
SerialChain and as a KinematicTree (parent[k] = k − 1), and Baxter (19 joints, five branches) as a tree, with
Pinocchio beside both.

Per call from Python, µs of the thread's CPU time (``time.thread_time``), the best of 15 rounds of 2000 calls in
which the functions take turns, so that a change in the machine's load hits all alike. The chain's functions are
the public ones (``soarobot.inverse_dynamics`` …, their fast per-call path); the tree's are
``soarobot.recursions.tree_dynamics``'s. Run: ``python benchmarks/tree_vs_chain.py``.
"""

import os
import time
import warnings

import numpy as np
import pinocchio as pin

import soarobot as so
from soarobot.model.tree import KinematicTree
from soarobot.recursions import tree_dynamics as td


def cpu_us(fns, number=2000, repeat=15):
    for fn in fns:
        fn()
    best = [float("inf")] * len(fns)
    for _ in range(repeat):
        for i, fn in enumerate(fns):
            t0 = time.thread_time()
            for _ in range(number):
                fn()
            best[i] = min(best[i], (time.thread_time() - t0) / number * 1e6)
    return best


def pin_maps(model, tree):
    joints = [model.joints[model.getJointId(n)] for n in tree.joint_names]

    def q_of(q):
        out = np.zeros(model.nq)
        for x, j in zip(q, joints):
            if j.nq == 2:
                out[j.idx_q : j.idx_q + 2] = np.cos(x), np.sin(x)
            else:
                out[j.idx_q] = x
        return out

    return q_of


def rows(label, path, chain=None, mimic=False):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", so.SoarobotWarning)
        tree = KinematicTree.from_urdf(path, mimic_independent=mimic)
    model = pin.buildModelFromUrdf(os.fspath(path))
    data = model.createData()
    rng = np.random.default_rng(0)
    n = tree.dof
    q, v, a, tau = rng.uniform(-1, 1, n), rng.normal(size=n), rng.normal(size=n), rng.normal(size=n)
    qp = pin_maps(model, tree)(q)
    # Pinocchio's vectors are in its own joint order; the timing does not depend on which entry is which
    cases = {
        "inverse dynamics": (
            lambda: so.inverse_dynamics(chain, q, v, a),
            lambda: td.inverse_dynamics(tree, q, v, a),
            lambda: pin.rnea(model, data, qp, v, a),
        ),
        "mass matrix": (
            lambda: so.mass_matrix(chain, q),
            lambda: td.mass_matrix(tree, q),
            lambda: pin.crba(model, data, qp),
        ),
        "bias forces": (
            lambda: so.bias_forces(chain, q, v),
            lambda: td.bias_forces(tree, q, v),
            lambda: pin.nonLinearEffects(model, data, qp, v),
        ),
        "forward dynamics": (
            lambda: so.forward_dynamics(chain, q, v, tau),
            lambda: td.forward_dynamics(tree, q, v, tau),
            lambda: pin.aba(model, data, qp, v, tau),
        ),
    }
    print(f"\n{label}: {n} joints, {len(tree.leaves())} leaves" + (" (a serial chain)" if tree.is_chain() else ""))
    print(f"  {'µs per call':<20}{'chain':>10}{'tree':>10}{'Pinocchio':>12}")
    for name, (fc, ft, fp) in cases.items():
        fns = [ft, fp] if chain is None else [fc, ft, fp]
        t = cpu_us(fns)
        c = "—" if chain is None else f"{t[0]:.2f}"
        print(f"  {name:<20}{c:>10}{t[-2]:>10.2f}{t[-1]:>12.2f}")


def main():
    print("Per call from Python, µs of thread CPU time, best of 15 rounds of 2000 calls taking turns.")
    print(
        f"numpy {np.__version__}, pinocchio {pin.__version__}, load average {os.getloadavg()[0]:.2f} "
        f"on {os.cpu_count()} cores at the start"
    )
    path = so.irb6620_urdf_path()
    rows("IRB 6620 (URDF)", path, so.SerialChain.from_urdf(path))
    from importlib import metadata
    from pathlib import Path

    dist = metadata.distribution("example-robot-data")
    baxter = next(
        Path(dist.locate_file(f)) for f in dist.files if str(f).endswith("baxter_description/urdf/baxter.urdf")
    )
    rows("Baxter", baxter, None, mimic=True)
    print(f"\nload average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()

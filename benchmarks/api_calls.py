"""Every per-call function against Pinocchio, side by side in one process (issue 19): the IRB 6620 and the
Panda arm of example-robot-data (7 joints, tip panda_hand_tcp), each with and without ``out=``.

Times are the thread's CPU time (``time.thread_time``, which does not count the time other processes take
the core), the minimum of 21 loops of 5000 calls; in each of the 21 rounds SOA, SOA with ``out=`` and Pinocchio
take turns, so that a change in the machine's load hits all three alike. SOA and Pinocchio run on the same model
(the URDF soarobot writes for the chain) and the same state. Run:
``python benchmarks/api_calls.py > benchmarks/api-calls.txt``.
"""

import os
import tempfile
import time

from importlib import metadata
from pathlib import Path

import numpy as np
import pinocchio as pin

import soarobot as so
from soarobot.bench import suite as bench
from soarobot.recursions import dynamics as D
from soarobot.recursions import kinematics as K
from soarobot.recursions import regressors as R


def cpu_us(fns, number=5000, repeat=21):
    """µs of CPU time per call of each of ``fns`` (None: not timed), the best of ``repeat`` rounds in which they
    take turns."""
    for fn in fns:
        if fn is not None:
            fn()
    best = [float("inf")] * len(fns)
    for _ in range(repeat):
        for i, fn in enumerate(fns):
            if fn is None:
                continue
            t0 = time.thread_time()
            for _ in range(number):
                fn()
            best[i] = min(best[i], (time.thread_time() - t0) / number)
    return [b * 1e6 for b in best]


def rows(chain):
    model = bench.pinocchio_model(chain, tempfile.mkdtemp())
    data = model.createData()
    q, qd, qdd = bench._state(chain)
    n = chain.dof
    fid = model.getFrameId(chain.tip_name)
    Dm = bench._mass_parameters(chain)
    v, M, J = np.empty(n), np.empty((n, n)), np.empty((6, n))
    world = pin.LOCAL_WORLD_ALIGNED
    return [
        (
            "inverse dynamics",
            lambda: D.inverse_dynamics(chain, q, qd, qdd),
            lambda: D.inverse_dynamics(chain, q, qd, qdd, out=v),
            lambda: pin.rnea(model, data, q, qd, qdd),
        ),
        (
            "mass matrix",
            lambda: D.mass_matrix(chain, q),
            lambda: D.mass_matrix(chain, q, out=M),
            lambda: pin.crba(model, data, q),
        ),
        (
            "bias forces",
            lambda: D.bias_forces(chain, q, qd),
            lambda: D.bias_forces(chain, q, qd, out=v),
            lambda: pin.nonLinearEffects(model, data, q, qd),
        ),
        (
            "gravity torques",
            lambda: D.gravity_torques(chain, q),
            lambda: D.gravity_torques(chain, q, out=v),
            lambda: pin.computeGeneralizedGravity(model, data, q),
        ),
        (
            "forward dynamics",
            lambda: D.forward_dynamics(chain, q, qd, qdd),
            lambda: D.forward_dynamics(chain, q, qd, qdd, out=v),
            lambda: pin.aba(model, data, q, qd, qdd),
        ),
        (
            "tip Jacobian",
            lambda: K.jacobian(chain, q),
            lambda: K.jacobian(chain, q, out=J),
            lambda: pin.computeFrameJacobian(model, data, q, fid, world),
        ),
        (
            "mass regressor",
            lambda: D.mass_regressor(chain, q, qd, qdd),
            lambda: D.mass_regressor(chain, q, qd, qdd, out=M),
            lambda: pin.computeJointTorqueRegressor(model, data, q, qd, qdd) @ Dm,
        ),
        # regressors.regressor has no out= (its width depends on the column groups asked for)
        (
            "full regressor",
            lambda: R.regressor(chain, q, qd, qdd),
            None,
            lambda: pin.computeJointTorqueRegressor(model, data, q, qd, qdd),
        ),
    ]


def main():
    dist = metadata.distribution("example-robot-data")  # a data-only wheel: its robots folder under cmeel.prefix
    panda = next(
        str(Path(dist.locate_file(f)))
        for f in dist.files
        if str(f).endswith("robots/panda_description/urdf/panda.urdf")
    )
    print(f"load average at start {os.getloadavg()}")
    for chain in (so.load_robot("irb6620"), so.SerialChain.from_urdf(panda, tip_link="panda_hand_tcp")):
        print(f"\n{chain.name} ({chain.dof} joints), µs of CPU time per call, min of 21 × 5000")
        print(f"  {'call':18s} {'SOA':>7s} {'SOA out=':>9s} {'Pinocchio':>10s} {'ratio':>6s} {'out=':>6s}")
        for label, f, f_out, f_pin in rows(chain):
            t, t_out, t_pin = cpu_us([f, f_out, f_pin])
            if f_out is None:
                print(f"  {label:18s} {t:7.3f} {'—':>9s} {t_pin:10.3f} {t / t_pin:6.2f} {'—':>6s}")
            else:
                print(f"  {label:18s} {t:7.3f} {t_out:9.3f} {t_pin:10.3f} {t / t_pin:6.2f} {t_out / t_pin:6.2f}")
    print(f"\nload average at end {os.getloadavg()}")


if __name__ == "__main__":
    main()

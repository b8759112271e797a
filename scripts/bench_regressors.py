"""Time the full regressor (soarobot.recursions.regressors) beside Pinocchio's computeJointTorqueRegressor on the IRB 6620,
from Python, per call and batched; SOA and Pinocchio take turns and the best of the repeats counts
(soarobot.bench.suite.paired). Run: python scripts/bench_regressors.py > scripts/bench_regressors.txt"""

import os
import tempfile

import numpy as np
import pinocchio as pin

import soarobot as so
from soarobot.bench.suite import machine, paired
from soarobot.recursions.export import write_urdf
from soarobot.recursions.regressors import regressor, regressor_batch
from soarobot.recursions.validate import pinocchio_model

chain = so.load_irb6620()
path = os.path.join(tempfile.mkdtemp(), "irb6620.urdf")
write_urdf(chain, path)
model, _ = pinocchio_model(path, chain)
data = model.createData()
rng = np.random.default_rng(0)
N = 10_000
Q, QD, QDD = rng.uniform(-1, 1, (N, 6)), rng.normal(size=(N, 6)), rng.normal(size=(N, 6))
q, qd, qdd = Q[0], QD[0], QDD[0]
one = paired(
    {
        "pin": lambda: pin.computeJointTorqueRegressor(model, data, q, qd, qdd),
        "ours": lambda: regressor(chain, q, qd, qdd),
        "full": lambda: regressor(chain, q, qd, qdd, payload=True, friction=True, armature=True),
        "sl": lambda: regressor(chain, q, qd, qdd, qd_ref=qdd),
    },
    repeat=9,
)
regressor_batch(chain, Q, QD, QDD)
many = paired(
    {
        "loop": lambda: [pin.computeJointTorqueRegressor(model, data, Q[i], QD[i], QDD[i]).copy() for i in range(N)],
        "batch": lambda: regressor_batch(chain, Q, QD, QDD),
    },
    repeat=5,
    target=0.1,
)
m = machine()
print(f"machine: {m['cpu']}, {m['logical_cpus']} logical CPUs, load average {m['load_average']}, {m['date']}")
print("IRB 6620 (n = 6), per call from Python, best of 9 alternating loops")
print(f"pinocchio computeJointTorqueRegressor             {one['pin'] * 1e6:7.2f} us")
print(
    f"soarobot regressor (60 columns)                   {one['ours'] * 1e6:7.2f} us  ({one['ours'] / one['pin']:.2f}x Pinocchio)"
)
print(f"soarobot regressor + payload, friction, armature  {one['full'] * 1e6:7.2f} us")
print(f"soarobot Slotine-Li regressor                     {one['sl'] * 1e6:7.2f} us")
print(f"N = {N} states: loop over Pinocchio               {many['loop'] * 1e3:7.2f} ms")
print(
    f"N = {N} states: regressor_batch                   {many['batch'] * 1e3:7.2f} ms  ({many['loop'] / many['batch']:.1f}x faster)"
)

"""Typed uses of the public API, for the type checker (.ci/run: mypy over this file): each call as the docs
show it, so that a signature or a return type that stops matching them fails CI. Not a test module: pytest does
not collect it, and nothing here runs."""

from __future__ import annotations

import numpy as np

from soarobot.model.chain import SerialChain
from soarobot.control import Controller, make_controller
from soarobot.recursions.dynamics import forward_dynamics, inverse_dynamics, mass_matrix
from soarobot.recursions.ik import inverse_kinematics
from soarobot.recursions.kinematics import jacobian, tip_pose
from soarobot.plant import MujocoPlant
from soarobot.model.robots import irb6620_mjcf_path, load_robot
from soarobot.simulation.scenario import Scenario, make_trajectory, run_scenario, simulate_scenario
from soarobot.simulation.simulator import SimulationResult, simulate
from soarobot.control.trajectories import JointSine


def uses() -> None:
    chain: SerialChain = load_robot("irb6620")
    q = np.zeros(chain.dof)
    M: np.ndarray = mass_matrix(chain, q)
    tau: np.ndarray = inverse_dynamics(chain, q, q, q)
    qdd: np.ndarray = forward_dynamics(chain, q, q, tau)
    J: np.ndarray = jacobian(chain, q)
    T: np.ndarray = tip_pose(chain, q)
    q_ik: np.ndarray = inverse_kinematics(chain, T, q0=q)
    c: Controller = make_controller("ctc", chain.scaled(1.5), Kp=100.0, Kv=20.0)
    plant = MujocoPlant(chain, irb6620_mjcf_path())
    r: SimulationResult = simulate(c, JointSine(q, np.full(chain.dof, 0.1), 0.25), plant, 1.0)
    s: Scenario = Scenario(controller="passivity", duration=2.0, plant="soa")
    r2: SimulationResult = run_scenario(s)
    metrics: dict = r2.metrics
    # docs/python-api.md: the MuJoCo plant of any chain, the scenario's pieces
    p2: MujocoPlant = MujocoPlant.from_chain(chain, folder="model", control_dt=1e-3)
    r3: SimulationResult = simulate(c, make_trajectory("joint-sine", chain, 1.0), p2, 1.0)
    r4: SimulationResult = simulate_scenario(s)
    # docs/writing-a-controller.md: a law's public hooks
    q1, qd1, q_des, qd_des, qdd_des = c.inputs(q, q, q, q, q)
    t2: np.ndarray = c.finish(q1, qd1)
    del M, qdd, J, q_ik, r, metrics, r3, r4, q_des, qd_des, qdd_des, t2

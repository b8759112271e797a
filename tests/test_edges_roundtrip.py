"""Issue 33, item 3: round trips and tables at their edges — exact zeros (a Coulomb-only joint, a viscous-only
joint, a frictionless one, zero armature), one joint, the first and the last joint — checked by name and by
value: the URDF and parameter-TOML writers read back, the MJCF writer's joint terms in MuJoCo, the identified
model's files when the fit puts a friction coefficient exactly at 0, and the sweep table's per-joint columns."""

import numpy as np
import pytest

import soarobot as so
from helpers import random_chain
from soarobot.recursions.export import mjcf_for_chain, urdf_string, write_urdf
from soarobot.identification.output import parameter_toml
from soarobot.identification.pipeline import chain_from_full
from soarobot.recursions.regressors import parameter_layout, parameter_vector
from soarobot.model.robots import chain_from_parameters

# per joint (viscous, Coulomb): Coulomb only on the first and on the last joint, viscous only, neither, both
EDGES = [(0.0, 7.5), (3.25, 0.0), (0.0, 0.0), (1.5, 2.5), (0.0, 0.0), (0.0, 0.125)]


def edged(chain):
    fv, fc = np.array(EDGES[: chain.dof]).T
    if chain.dof < len(EDGES):  # the last joint keeps the last edge (Coulomb only)
        fv[-1], fc[-1] = EDGES[-1]
    arm = np.zeros(chain.dof)
    arm[0] = 0.25
    return chain.replace(damping=fv, friction=fc, armature=arm)


@pytest.fixture(params=[1, 6], ids=["one-joint", "six-joints"])
def chain(request):
    return edged(random_chain(np.random.default_rng(request.param), request.param))


def test_urdf_keeps_every_joints_friction_even_with_zero_damping(chain, tmp_path):
    path = tmp_path / "a.urdf"
    write_urdf(chain, path)
    back = so.SerialChain.from_urdf(str(path), tip_link=chain.tip_name)
    assert back.joint_names == chain.joint_names
    np.testing.assert_array_equal(back.damping, chain.damping)
    np.testing.assert_array_equal(back.friction, chain.friction)
    assert back.friction[-1] == EDGES[-1][1] and back.damping[-1] == 0.0  # the last joint, Coulomb only
    if chain.dof > 1:
        assert back.friction[0] == 7.5 and back.damping[1] == 3.25 and back.friction[1] == 0.0
    np.testing.assert_array_equal(back.masses, chain.masses)
    np.testing.assert_allclose(back.inertias, chain.inertias, rtol=0, atol=1e-15)


def test_parameter_toml_round_trip_keeps_zeros_and_the_last_joint(chain, tmp_path):
    path = tmp_path / "m.toml"
    path.write_text(parameter_toml(chain))
    back = chain_from_parameters(path)
    assert back.joint_names == chain.joint_names and back.dof == chain.dof
    for name in ("damping", "friction", "armature", "masses", "lower", "upper"):
        np.testing.assert_array_equal(getattr(back, name), getattr(chain, name), err_msg=name)
    np.testing.assert_allclose(back.inertias, chain.inertias, rtol=0, atol=1e-15)
    q = np.linspace(-0.5, 0.5, chain.dof)
    np.testing.assert_allclose(
        so.inverse_dynamics(back, q, q, q), so.inverse_dynamics(chain, q, q, q), rtol=1e-12, atol=1e-12
    )


def test_mjcf_joint_terms_reach_mujoco_joint_by_joint(chain, tmp_path):
    import mujoco

    scene = mjcf_for_chain(chain, tmp_path, visuals=False)
    m = mujoco.MjModel.from_xml_path(scene)
    ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in chain.joint_names]
    dofs = m.jnt_dofadr[ids]
    np.testing.assert_array_equal(m.dof_damping[dofs], chain.damping)
    np.testing.assert_array_equal(m.dof_frictionloss[dofs], chain.friction)
    np.testing.assert_array_equal(m.dof_armature[dofs], chain.armature)


def test_identified_model_files_keep_a_friction_fitted_exactly_zero(tmp_path):
    """The consistent fit keeps friction ≥ 0, so a coefficient can land exactly at 0: chain_from_full and the
    URDF and TOML written from it keep the other coefficient of that joint (the last joint's Coulomb friction
    with its viscous coefficient at 0, the first joint's viscous with Coulomb 0), and negative values from
    least squares are clipped to 0, not dropped."""
    irb = so.load_irb6620()
    layout = parameter_layout(6, friction=True)
    full = parameter_vector(irb, friction=True)
    f = np.array([[4.0, 0.0], [2.0, 3.0], [0.0, 0.0], [1.0, -0.5], [0.5, 0.25], [0.0, 6.0]])
    full[layout.friction_slice] = f.ravel()
    model = chain_from_full(irb, full)
    np.testing.assert_array_equal(model.damping, [4.0, 2.0, 0.0, 1.0, 0.5, 0.0])
    np.testing.assert_array_equal(model.friction, [0.0, 3.0, 0.0, 0.0, 0.25, 6.0])
    np.testing.assert_allclose(model.masses, irb.masses, rtol=1e-12)
    urdf = tmp_path / "model.urdf"
    urdf.write_text(urdf_string(model))
    back = so.SerialChain.from_urdf(str(urdf), tip_link=irb.tip_name)
    np.testing.assert_array_equal(back.damping, model.damping)
    np.testing.assert_array_equal(back.friction, model.friction)
    toml = tmp_path / "model.toml"
    toml.write_text(parameter_toml(model))
    again = chain_from_parameters(toml)
    np.testing.assert_array_equal(again.damping, model.damping)
    np.testing.assert_array_equal(again.friction, model.friction)


def test_sweep_table_per_joint_columns_by_name_and_value(tmp_path):
    """batch_table writes METRIC_k from element k − 1 of the run's vector, for the first and the last joint too;
    a run that is not ok has nulls in every column."""
    from soarobot.sweep import load_sweep
    from soarobot.sweep.table import batch_table, metric_columns

    path = tmp_path / "s.toml"
    path.write_text(
        '[sweep]\ncontrollers = ["ctc", "act"]\nmetrics = ["rms", "joint_rms_second_half", '
        '"final_masses"]\n[random]\ndraws = 2\nseed = 1\n'
    )
    sweep = load_sweep(path)
    cols = [c for c, _, _ in metric_columns(sweep)]
    assert cols[:2] == ["rms", "joint_rms_second_half_1"] and "joint_rms_second_half_6" in cols
    assert "final_masses_6" in cols and "final_masses_7" not in cols
    vec = np.array([11.0, 12.0, 13.0, 14.0, 15.0, 16.0])
    rows = [
        {
            "run": i,
            "draw": i // 2,
            "controller": ("ctc", "act")[i % 2],
            "status": "ok",
            "message": None,
            "metrics": {
                "rms": float(i),
                "joint_rms_second_half": (vec + 10 * i).tolist(),
                "final_masses": (-vec - i).tolist(),
                "saturated_fraction": 0.0,
            },
        }
        for i in range(3)
    ]
    rows.append({"run": 3, "draw": 1, "controller": "act", "status": "error", "message": "x", "metrics": None})
    t = batch_table(sweep, rows).to_pydict()
    for i in range(3):
        for k in range(6):
            assert t[f"joint_rms_second_half_{k + 1}"][i] == vec[k] + 10 * i
            assert t[f"final_masses_{k + 1}"][i] == -vec[k] - i
    assert all(t[c][3] is None for c in cols)

"""The full regressors (soarobot.recursions.regressors) against Pinocchio's computeJointTorqueRegressor, against our own
inverse dynamics on random chains (τ = Y π with friction and armature), the Slotine–Li identity, and the payload
columns against a chain with the payload merged into its last link. Tolerance: 1e-9 relative."""

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import soarobot as so
from helpers import ERD_ARMS, chain_and_pin, erd_arm, pin_q, random_chain, random_state, rel_err
from soarobot.recursions import regressors as rg

TOL = 1e-9


def _pin_regressor_error(chain, model, rng, samples=3):
    data = model.createData()
    worst = 0.0
    for _ in range(samples):
        q, v, a = random_state(chain, rng)
        Yp = pin.computeJointTorqueRegressor(model, data, pin_q(model, q), v, a)
        worst = max(worst, rel_err(rg.regressor(chain, q, v, a), Yp))
    return worst


@pytest.mark.parametrize("name,rel,tip", ERD_ARMS, ids=[a[0] for a in ERD_ARMS])
def test_regressor_equals_pinocchio_on_example_robot_data(name, rel, tip):
    chain, model, _, rng = erd_arm(name, rel, tip)
    assert _pin_regressor_error(chain, model, rng) < TOL


def test_regressor_equals_pinocchio_on_irb6620(tmp_path):
    chain = so.load_irb6620()
    model, _ = chain_and_pin(chain, tmp_path)
    assert _pin_regressor_error(chain, model, np.random.default_rng(1)) < TOL
    # and our parameter vector is Pinocchio's own dynamic parameters of the same links
    pi = np.concatenate([model.inertias[k + 1].toDynamicParameters() for k in range(chain.dof)])
    np.testing.assert_allclose(rg.parameter_vector(chain), pi, rtol=1e-12, atol=1e-12)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 8))
def test_random_chain_equals_pinocchio(seed, n, tmp_path):
    rng = np.random.default_rng(seed)
    chain = random_chain(rng, n)
    model, _ = chain_and_pin(chain, tmp_path)
    assert _pin_regressor_error(chain, model, rng, samples=1) < TOL


def _with_joint_terms(chain, rng):
    n = chain.dof
    return chain.replace(
        damping=rng.uniform(0.1, 3.0, n), friction=rng.uniform(0.1, 5.0, n), armature=rng.uniform(0.01, 1.0, n)
    )


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 9))
def test_full_regressor_times_parameters_is_inverse_dynamics(seed, n):
    """τ = Y π: inertial columns, friction (damping = viscous, chain.friction = Coulomb) and armature columns
    against inverse_dynamics, which has damping and armature but no Coulomb term (added here)."""
    rng = np.random.default_rng(seed)
    chain = _with_joint_terms(chain=random_chain(rng, n), rng=rng)
    q, v, a = random_state(chain, rng)
    Y = rg.regressor(chain, q, v, a, friction=True, armature=True)
    pi = rg.parameter_vector(chain, friction=True, armature=True)
    layout = rg.parameter_layout(n, friction=True, armature=True)
    assert Y.shape == (n, layout.size) and len(layout.names) == layout.size
    expected = so.inverse_dynamics(chain, q, v, a) + chain.friction * np.sign(v)
    assert rel_err(Y @ pi, expected) < TOL
    # batched form, row for row
    Q, QD, QDD = (np.stack([random_state(chain, rng)[i] for _ in range(5)]) for i in range(3))
    Yb = rg.regressor_batch(chain, Q, QD, QDD, friction=True, armature=True)
    for i in range(5):
        assert rel_err(Yb[i], rg.regressor(chain, Q[i], QD[i], QDD[i], friction=True, armature=True)) < TOL


def test_smoothed_coulomb_column():
    chain = random_chain(np.random.default_rng(2), 3)
    v = np.array([0.5, -0.002, 0.0])
    Y = rg.regressor(chain, np.zeros(3), v, np.zeros(3), friction=True, smooth=0.01)
    cols = rg.parameter_layout(3, friction=True).friction_slice
    np.testing.assert_allclose(np.diag(Y[:, cols][:, 1::2]), np.tanh(v / 0.01), rtol=1e-14)
    np.testing.assert_allclose(np.diag(Y[:, cols][:, 0::2]), v, rtol=1e-14)
    with pytest.raises(so.SoarobotError, match="smooth"):
        rg.regressor(chain, np.zeros(3), v, np.zeros(3), friction=True, smooth=0.0)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 8))
def test_slotine_li_identity(seed, n):
    """Y(q, q̇, q̇_r, q̈_r) π = 𝓜 q̈_r + C(q, q̇) q̇_r + g + armature q̈_r + friction at q̇, with 𝓜̇ − 2C skew
    (𝓜̇ by central differences along q̇)."""
    rng = np.random.default_rng(seed)
    chain = _with_joint_terms(random_chain(rng, n), rng)
    q, v, _ = random_state(chain, rng)
    vr, ar = rng.normal(size=n), rng.normal(size=n)
    Y = rg.regressor(chain, q, v, ar, qd_ref=vr, friction=True, armature=True)
    pi = rg.parameter_vector(chain, friction=True, armature=True)
    M = so.mass_matrix(chain, q)  # includes the armature
    C = so.coriolis_matrix(chain, q, v)
    expected = M @ ar + C @ vr + so.gravity_torques(chain, q) + chain.damping * v + chain.friction * np.sign(v)
    assert rel_err(Y @ pi, expected) < TOL
    # C from our columns: Y at q̈_r = 0, q̇_r = e_j, without gravity
    Cy = np.column_stack(
        [
            rg.regressor(chain, q, v, np.zeros(n), qd_ref=np.eye(n)[j], gravity=np.zeros(3))
            @ chain.inertial_parameters().reshape(-1)
            for j in range(n)
        ]
    )
    eps = 1e-6
    Mdot = (so.mass_matrix(chain, q + eps * v) - so.mass_matrix(chain, q - eps * v)) / (2 * eps)
    S = Mdot - 2 * Cy
    assert np.abs(S + S.T).max() < 1e-6 * max(1.0, np.abs(Mdot).max())


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 8))
def test_payload_columns_equal_merged_chain(seed, n):
    rng = np.random.default_rng(seed)
    chain = random_chain(rng, n)
    d = rng.uniform(0.05, 0.5, 3)
    d[2] = abs(d[0] - d[1]) + 0.5 * (d[0] + d[1] - abs(d[0] - d[1]))
    payload = (rng.uniform(1, 50), rng.normal(scale=0.2, size=3), np.diag(d))
    merged = rg.with_payload(chain, payload)
    q, v, a = random_state(chain, rng)
    Y = rg.regressor(chain, q, v, a, payload=True)
    pi = rg.parameter_vector(chain, payload=payload)
    assert rel_err(Y @ pi, so.inverse_dynamics(merged, q, v, a)) < TOL
    # the payload's own columns are those of the last link when the tip frame is the last link's frame
    flush = chain.replace(tip=np.eye(4))
    Yf = rg.regressor(flush, q, v, a, payload=True)
    np.testing.assert_allclose(Yf[:, 10 * n :], Yf[:, 10 * (n - 1) : 10 * n], atol=1e-12)


def test_body_parameters_round_trip_and_pseudo_inertia():
    rng = np.random.default_rng(4)
    m, c, I = 7.0, rng.normal(size=3), np.diag([0.3, 0.4, 0.5])
    pi = rg.body_parameters(m, c, I)
    m2, c2, I2 = rg.body_from_parameters(pi)
    assert m2 == m and np.allclose(c2, c) and np.allclose(I2, I)
    assert np.linalg.eigvalsh(rg.pseudo_inertia(pi)).min() > 0
    # a rod that breaks the triangle inequality has an indefinite pseudo-inertia
    assert (
        np.linalg.eigvalsh(rg.pseudo_inertia(rg.body_parameters(1.0, np.zeros(3), np.diag([0.1, 0.1, 0.3])))).min() < 0
    )


def test_bad_input_is_refused_naming_it():
    chain = random_chain(np.random.default_rng(5), 3)
    with pytest.raises(so.SoarobotError, match=r"qd\[1\] is nan: every entry must be finite"):
        rg.regressor(chain, np.zeros(3), np.array([0, np.nan, 0]), np.zeros(3))  # refused by the kernel, named
    with pytest.raises(so.SoarobotError, match=r"qd\[1\] is nan"):
        rg.regressor(chain, np.zeros(3), [0, np.nan, 0], np.zeros(3))  # a list: converted and checked first
    for bad, what in (
        (["0", "1", "2"], "strings"),
        (np.zeros(3) + 0j, "complex"),
        (np.ma.masked_array(np.zeros(3), [0, 1, 0]), "masked"),
        ([0, None, 0], "real numbers"),
    ):
        with pytest.raises(so.SoarobotError, match=what):
            rg.regressor(chain, bad, np.zeros(3), np.zeros(3))
    with pytest.raises(so.SoarobotError, match=r"q must have shape \(3,\)"):
        rg.regressor(chain, np.zeros(4), np.zeros(3), np.zeros(3))
    with pytest.raises(so.SoarobotError, match=r"QDD\[1, 1\] is inf"):
        rg.regressor_batch(chain, np.zeros((2, 3)), np.zeros((2, 3)), np.array([[0, 0, 0], [0, np.inf, 0]]))
    with pytest.raises(so.SoarobotError, match=r"QDD\[1, 1\] is inf"):  # a list: converted and checked first
        rg.regressor_batch(chain, np.zeros((2, 3)), np.zeros((2, 3)), [[0, 0, 0], [0, np.inf, 0]])


def test_regressor_gives_the_float64_answer_for_every_real_array():
    """Lists, float32, read-only, strided and byte-swapped arrays in every position, and a float64 array with an
    entry beyond checks.MAX_ABS (which the compiled fast path declines), give what the checked path gives: the
    answer of the contiguous float64 arrays to the last bit, or its error (for the entry beyond MAX_ABS)."""
    rng = np.random.default_rng(11)
    chain = random_chain(rng, 4)
    args = [rng.normal(size=4) for _ in range(4)] + [np.array([0.1, -0.2, -9.7])]
    call = lambda a: rg.regressor(
        chain, a[0], a[1], a[2], qd_ref=a[3], gravity=a[4], payload=True, friction=True, armature=True, smooth=0.05
    )
    want = call(args)
    for at in range(5):
        x = args[at]
        strided = np.zeros(2 * x.size)
        strided[::2] = x
        readonly = x.copy()
        readonly.flags.writeable = False
        for variant in (list(x), x.astype(">f8"), strided[::2], readonly):
            np.testing.assert_array_equal(call([variant if k == at else a for k, a in enumerate(args)]), want)
        single = x.astype(np.float32)
        np.testing.assert_array_equal(
            call([single if k == at else a for k, a in enumerate(args)]),
            call([single.astype(np.float64) if k == at else a for k, a in enumerate(args)]),
        )
    np.testing.assert_array_equal(rg.regressor(chain, *args[:3]), rg.regressor(chain, *map(list, args[:3])))
    huge = args[0].copy()
    huge[1] = 1e200  # refused alike, as a float64 array and as a list
    for variant in (huge, list(huge)):
        with pytest.raises(so.SoarobotError, match=r"q\[1\] is 1e\+200"):
            rg.regressor(chain, variant, args[1], args[2])
    with pytest.raises(so.SoarobotError, match="smooth"):
        rg.regressor(chain, *args[:3], friction=True, smooth=-1.0)


def test_regressor_refuses_what_every_other_call_refuses_with_the_same_error():
    """Plain float64 arrays too: an entry beyond checks.MAX_ABS (1e100) in any state argument, and a gravity
    that is not finite or beyond it, are refused as inverse dynamics refuses them, naming the argument (the
    compiled fast path refuses them; the checked path then names them rather than computing with them)."""
    from soarobot.recursions import dynamics as dyn

    chain = random_chain(np.random.default_rng(6), 3)
    z = np.zeros(3)
    big, nan = np.array([0.0, 1e150, 0.0]), np.array([0.0, 0.0, np.nan])

    def error(call):
        with pytest.raises(so.SoarobotError) as info:
            call()
        return str(info.value)

    for args, same in (
        ((big, z, z), (big, z, z)),
        ((z, big, z), (z, big, z)),
        ((z, z, big), (z, z, big)),
        ((z, nan, z), (z, nan, z)),
    ):
        assert error(lambda: rg.regressor(chain, *args)) == error(lambda: dyn.inverse_dynamics(chain, *same))
    assert (
        error(lambda: rg.regressor(chain, z, z, z, qd_ref=big))
        == "qd_ref[1] is 1e+150: every entry must be at most 1e+100 in magnitude"
    )
    for g in (nan, np.array([0.0, 0.0, 1e150]), [0.0, 0.0, np.inf]):
        expected = error(lambda: dyn.inverse_dynamics(chain, z, z, z, gravity=g))
        assert expected.startswith("gravity[2] is ")
        assert error(lambda: rg.regressor(chain, z, z, z, gravity=g)) == expected
        assert error(lambda: rg.regressor(chain, z, z, z, payload=True, friction=True, gravity=g)) == expected
        assert error(lambda: rg.regressor_batch(chain, z[None], z[None], z[None], gravity=g)) == expected
    Z, B = np.zeros((2, 3)), np.zeros((2, 3))
    B[1, 2] = -1e150
    for args in ((B, Z, Z), (Z, B, Z), (Z, Z, B)):
        assert error(lambda: rg.regressor_batch(chain, *args)) == error(
            lambda: dyn.inverse_dynamics_batch(chain, *args)
        )
    assert (
        error(lambda: rg.regressor_batch(chain, Z, Z, Z, QD_ref=B))
        == "QD_ref[1, 2] is -1e+150: every entry must be at most 1e+100 in magnitude"
    )
    # at the limit itself nothing is refused, and the fast path's answer is the checked path's
    edge = np.array([0.0, 1e100, 0.0])
    assert np.array_equal(rg.regressor(chain, z, z, edge), rg.regressor(chain, z, z, list(edge)))

"""The realistic plant's sensing chain (soarobot.plant.sensing): encoder step and error bound, the difference filters'
step and frequency responses and group delay against their formulas (scipy.signal)."""

import math

import numpy as np
import pytest
from scipy import signal

from soarobot.plant.sensing import (
    group_delay,
    lowpass_alpha,
    quantisation_step,
    quantise,
    sense,
    sensing_reset,
    sensing_state,
)

DT = 1e-3


def test_encoder_step_is_a_motor_turn_over_counts_and_gear():
    step = quantisation_step(2**20, [200.0, 100.0])
    assert step == pytest.approx([2 * math.pi / (2**20 * 200), 2 * math.pi / (2**20 * 100)], rel=1e-15)
    assert step[0] == pytest.approx(2.996e-8, rel=1e-3)


def test_encoder_error_is_at_most_half_a_step_and_reaches_it():
    step = quantisation_step(4096, [50.0] * 3)
    x = np.random.default_rng(1).uniform(-3, 3, (20000, 3))
    err = np.abs(np.array([quantise(r, step) for r in x]) - x)
    assert (err <= step / 2 * (1 + 1e-12)).all()
    assert err.max() > 0.499 * step[0]  # uniform over the step: the bound is tight


def _run(q, cutoff_v, cutoff_a, n=1):
    s = sensing_state(n, DT, None, cutoff_v, cutoff_a, True, True)
    sensing_reset(s, np.atleast_1d(q[0]), np.zeros(n))
    qd, qdd = [], []
    for x in q[1:]:
        sense(s, np.atleast_1d(x), np.zeros(n), np.zeros(n), None)
        qd.append(s.qd[0])
        qdd.append(s.qdd[0])
    return np.array(qd), np.array(qdd)


def test_velocity_step_response_is_the_low_pass_of_the_difference():
    v0, fc = 0.7, 100.0
    a = lowpass_alpha(fc, DT)
    q = v0 * DT * np.arange(200)  # a velocity step at t = 0
    qd, _ = _run(q, fc, 50.0)
    k = np.arange(1, 200)
    assert np.allclose(qd, v0 * (1 - (1 - a) ** k), rtol=0, atol=1e-12)


def test_acceleration_of_a_parabola_converges_to_its_second_derivative():
    acc = 2.5
    t = DT * np.arange(2000)
    _, qdd = _run(0.5 * acc * t**2, 250.0, 50.0)
    assert qdd[-1] == pytest.approx(acc, rel=1e-9)


@pytest.mark.parametrize("f", [2.0, 20.0, 80.0])
def test_velocity_frequency_response_matches_its_transfer_function(f):
    fc = 250.0
    a = lowpass_alpha(fc, DT)
    b_v, a_v = np.array([a, -a]) / DT, np.array([1.0, -(1 - a)])  # H_v(z) = (1 − z⁻¹)/T · α/(1 − (1 − α)z⁻¹)
    w = 2 * math.pi * f * DT
    _, h = signal.freqz(b_v, a_v, worN=[w])
    k = np.arange(4000)
    qd, _ = _run(np.sin(w * k), fc, 50.0)
    tail = slice(2000, None)
    basis = np.column_stack([np.sin(w * k[1:]), np.cos(w * k[1:])])[tail]
    c, *_ = np.linalg.lstsq(basis, qd[tail], rcond=None)
    measured = c[0] + 1j * c[1]  # the response to sin is Im(H e^{jωk}) = |H| sin(ωk + ∠H)
    assert measured == pytest.approx(h[0], rel=1e-6)


def test_group_delay_formula_matches_scipy_at_low_frequency():
    for fc in (50.0, 250.0):
        a = lowpass_alpha(fc, DT)
        # the difference alone delays by ½ a period; the chain b = α(1 − z⁻¹), a = 1 − (1 − α)z⁻¹
        _, gd = signal.group_delay(([a, -a], [1.0, -(1 - a)]), w=[1e-4])
        assert group_delay(a, DT) == pytest.approx(gd[0] * DT, rel=1e-6)


def test_industrial_filters_delays_as_stated_in_the_config():
    a_v, a_a = lowpass_alpha(250.0, DT), lowpass_alpha(50.0, DT)
    assert group_delay(a_v, DT) == pytest.approx(7.6e-4, rel=1e-2)
    assert group_delay(a_v, DT) + group_delay(a_a, DT) == pytest.approx(3.96e-3, rel=1e-2)


@pytest.mark.parametrize("f", [1.0, 10.0, 40.0])
def test_acceleration_frequency_response_is_both_stages_in_series(f):
    fv, fa = 250.0, 50.0
    av, aa = lowpass_alpha(fv, DT), lowpass_alpha(fa, DT)
    # H_a(z) = H_v(z) · α_a (1 − z⁻¹)/T / (1 − (1 − α_a) z⁻¹)
    b = np.convolve([av, -av], [aa, -aa]) / DT**2
    a = np.convolve([1.0, -(1 - av)], [1.0, -(1 - aa)])
    w = 2 * math.pi * f * DT
    _, h = signal.freqz(b, a, worN=[w])
    k = np.arange(6000)
    _, qdd = _run(np.sin(w * k), fv, fa)
    tail = slice(3000, None)
    basis = np.column_stack([np.sin(w * k[1:]), np.cos(w * k[1:])])[tail]
    c, *_ = np.linalg.lstsq(basis, qdd[tail], rcond=None)
    assert c[0] + 1j * c[1] == pytest.approx(h[0], rel=1e-6)

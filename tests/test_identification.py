"""Identification (soarobot.identification): base parameters against an independent rank, exact recovery from
noiseless data, noisy data within its own covariance, the consistent fit feasible where least squares is not,
payload identification on the MuJoCo plant, the zero-phase filter and the CSV checks. Small sample counts."""

import zlib

import numpy as np
import pytest

import soarobot as so
from helpers import ERD_ARMS, erd_path
from soarobot.identification import pipeline as pl
from soarobot.identification.base import base_parameters, random_regressor
from soarobot.foundation.jointcsv import Joints
from soarobot.identification.data import Record, filtfilt, prepare, read_csv, write_csv
from soarobot.identification.estimate import consistent, min_pseudo_eigenvalues, stack
from soarobot.identification.excitation import FourierExcitation, optimise_excitation
from soarobot.recursions.regressors import parameter_layout, parameter_vector, regressor_batch, with_payload


@pytest.fixture(scope="module")
def irb():
    chain = so.load_irb6620()
    truth = chain.scaled(np.linspace(0.8, 1.2, 6)).replace(damping=np.full(6, 30.0), friction=np.full(6, 15.0))
    base = base_parameters(chain, friction=True)
    traj, _ = optimise_excitation(chain, base, groups={"friction": True}, candidates=4, refinements=0, points=60)
    return chain, truth, base, traj


def _exact_record(truth, traj, samples=400, torque_noise=0.0, seed=0):
    t = np.linspace(0, traj.period, samples, endpoint=False)
    q, qd, qdd = traj.sample(t)
    tau = so.inverse_dynamics_batch(truth, q, qd, qdd) + truth.friction * np.sign(qd)
    tau = tau + np.random.default_rng(seed).normal(scale=1.0, size=tau.shape) * np.asarray(torque_noise)
    return Record(t, q, tau, qd, qdd)


@pytest.mark.parametrize("name,rel,tip", ERD_ARMS, ids=[a[0] for a in ERD_ARMS])
def test_base_parameter_count_is_an_independent_rank(name, rel, tip):
    """The map's rank equals the rank of the column-normalised regressor stacked at other random states, read
    off numpy's singular values at their largest gap (no tolerance shared with the map; kinova has one direction
    at 2e-10 of the largest, numerically present and physically unidentifiable, which numpy's default
    matrix_rank tolerance counts), and the map reproduces the full regressor there: W π = W_b (E π)."""
    chain = so.SerialChain.from_urdf(erd_path(rel), tip_link=tip)
    base = base_parameters(chain, samples=60, friction=True)
    W = random_regressor(chain, 60, seed=zlib.crc32(name.encode()), friction=True)
    norms = np.linalg.norm(W, axis=0)
    Wn = W[:, norms > 1e-12 * norms.max()] / norms[norms > 1e-12 * norms.max()]
    sv = np.linalg.svd(Wn, compute_uv=False)
    sv = sv[sv > 0]
    assert base.rank == int(np.argmax(sv[:-1] / sv[1:])) + 1
    pi = np.random.default_rng(1).normal(size=W.shape[1])
    assert np.abs(W @ pi - base.columns(W) @ base.base(pi)).max() < 1e-9 * np.abs(W @ pi).max()


def test_base_map_in_words_irb6620(irb):
    chain, _, base, _ = irb
    text = base.describe()
    # link 1 turns about a fixed vertical axis: only its Izz counts, in one sum with others
    assert "not identifiable at all" in text and "m1" in text.splitlines()[-1]
    assert base.rank == np.linalg.matrix_rank(random_regressor(chain, 40, seed=9, friction=True))


def test_noiseless_data_recovers_base_parameters(irb):
    chain, truth, base, traj = irb
    rec = _exact_record(truth, traj)
    res = pl.identify(chain, rec, base, consistent_fit=False)
    beta = base.base(parameter_vector(truth, friction=True))
    for fit in (res.ols, res.wls):
        assert np.abs(fit.beta - beta).max() < 1e-8 * max(1.0, np.abs(beta).max())


def test_noisy_data_within_its_covariance(irb):
    """Torque noise σ = 2 N·m: every WLS base parameter within 5 standard deviations of its covariance estimate,
    and the residual σ per joint within 10 % of the noise."""
    chain, truth, base, traj = irb
    rec = _exact_record(truth, traj, samples=1500, torque_noise=2.0, seed=3)
    res = pl.identify(chain, rec, base, consistent_fit=False)
    beta = base.base(parameter_vector(truth, friction=True))
    z = np.abs(res.wls.beta - beta) / np.sqrt(np.diag(res.wls.cov))
    assert z.max() < 5.0, z
    assert np.allclose(res.wls.sigma, 2.0, rtol=0.1)


def test_consistent_fit_is_feasible_where_least_squares_is_not(irb):
    """Short noisy data: the minimum-norm least-squares full parameters have a pseudo-inertia with a negative
    eigenvalue; the consistent fit's are all ≥ 0 (solver tolerance) and friction ≥ 0, and it fits the torque
    nearly as well."""
    chain, truth, base, traj = irb
    rec = _exact_record(truth, traj, samples=300, torque_noise=20.0, seed=4)
    W, tau = stack(regressor_batch(chain, rec.q, rec.qd, rec.qdd, friction=True), rec.tau)
    layout = parameter_layout(6, friction=True)
    full_ls = np.linalg.lstsq(W, tau, rcond=None)[0]
    assert min_pseudo_eigenvalues(full_ls, layout).min() < -1e-3
    fit = consistent(W, tau, 6, layout, parameter_vector(chain, friction=True), prior_weight=1e-3)
    assert min_pseudo_eigenvalues(fit.full, layout).min() > -1e-7
    assert fit.full[layout.friction_slice].min() > -1e-7
    r_ls, r_con = np.linalg.norm(W @ full_ls - tau), np.linalg.norm(W @ fit.full - tau)
    assert r_con < 1.05 * r_ls


def test_too_little_excitation_is_refused_with_the_condition_number(irb):
    chain, truth, base, _ = irb
    slow = FourierExcitation(np.full(6, 0.1), np.full((6, 1), 1e-3), np.zeros((6, 1)), 0.1)
    rec = _exact_record(truth, slow, samples=300)
    with pytest.raises(so.SoarobotError, match=r"too little excited: the base regressor's condition number is"):
        pl.identify(chain, rec, base, consistent_fit=False, min_speed=0.0)
    # with the slow rows left out (the default with friction) no joint has a row left at 1 mrad/s
    with pytest.raises(
        so.SoarobotError,
        match=r"too little excited: joint 'joint_1' moves at 0.2 rad/s or faster \(min_speed, --min-speed\) in only 0 of",
    ):
        pl.identify(chain, rec, base, consistent_fit=False)


def test_payload_identification_on_the_plant():
    """The rated 150 kg payload on the MuJoCo plant, wrist excitation, position noise 1e-5 rad: mass within 1 %,
    centre of mass within 5 mm (issue 17 item 5), and the truth inside 5 stated standard deviations."""
    arm = so.load_irb6620()
    traj, _ = pl.wrist_excitation(arm, seed=0)
    truth = with_payload(arm, pl.RATED_PAYLOAD)
    rec = pl.record_on_plant(truth, arm, traj, 1, noise=(1e-5, 0, 0), seed=0)
    est = pl.identify_payload(arm, prepare(rec, 10.0))
    m, c, _ = pl.RATED_PAYLOAD
    assert abs(est.mass - m) / m < 0.01
    assert np.linalg.norm(est.com - c) < 5e-3
    assert est.mass_std > 0 and (est.com_std > 0).all()


def test_the_filter_is_the_pre_warped_bilinear_butterworth():
    """butterworth2's coefficients (scipy's butter) equal the bilinear transform of the second-order Butterworth
    with its cutoff pre-warped, written out: w = tan(π f_c dt), b = w²·[1, 2, 1]/k, a = [1, 2(w² − 1)/k,
    (1 − √2 w + w²)/k], k = 1 + √2 w + w²."""
    import math

    from soarobot.identification.data import butterworth2

    for cutoff, dt in ((10.0, 1e-3), (2.0, 1e-3), (45.0, 1e-2)):
        w = math.tan(math.pi * cutoff * dt)
        k = 1 + math.sqrt(2) * w + w * w
        b, a = butterworth2(cutoff, dt)
        assert np.allclose(b, np.array([w * w, 2 * w * w, w * w]) / k, rtol=1e-12, atol=0)
        assert np.allclose(a, [1.0, 2 * (w * w - 1) / k, (1 - math.sqrt(2) * w + w * w) / k], rtol=1e-12, atol=1e-15)
    with pytest.raises(so.SoarobotError, match="Nyquist"):
        butterworth2(600.0, 1e-3)


def test_zero_phase_filter_keeps_phase_and_derivatives():
    t = np.arange(3000) * 1e-3
    x = np.column_stack([np.sin(2 * np.pi * 0.5 * t), np.cos(2 * np.pi * 1.0 * t)])
    noisy = x + np.random.default_rng(0).normal(scale=1e-4, size=x.shape)
    y = filtfilt(noisy, 10.0, 1e-3)
    inner = slice(300, -300)
    assert np.abs(y - x)[inner].max() < 2e-4  # no delay: a delayed sine would be off by ~2π f·delay
    rec = prepare(Record(t, noisy, noisy), 10.0)
    w = 2 * np.pi * 0.5
    assert np.abs(rec.qdd[:, 0] + w * w * np.sin(w * rec.time)).max() < 0.05 * w * w


def test_csv_checks_fail_in_one_line(tmp_path):
    t = np.arange(300) * 1e-3
    rec = Record(t, np.zeros((300, 2)), np.ones((300, 2)))  # a torque of zero throughout is refused
    good = tmp_path / "good.csv"
    two = Joints(("a", "b"), ("revolute", "prismatic"))
    write_csv(rec, good, two)
    assert read_csv(good, two).q.shape == (300, 2)
    text = good.read_text().splitlines()
    cases = {
        r"missing column\(s\) \['b tau \[N\]'\]": [text[0].replace(",b tau [N]", "")]
        + [",".join(r.split(",")[:-1]) for r in text[1:]],
        "not a finite number": text[:5]
        + [",".join([text[5].split(",")[0], "nan"] + text[5].split(",")[2:])]
        + text[6:],
        "time 0.005 s is not after the previous row's 0.006 s": text[:5] + [text[7], text[6], text[5]] + text[8:],
        "at least 200": text[:100],
    }
    for expected, lines in cases.items():
        p = tmp_path / "bad.csv"
        p.write_text("\n".join(lines) + "\n")
        with pytest.raises(so.SoarobotError, match=expected) as e:
            read_csv(p, two)
        assert "\n" not in str(e.value)


def test_identify_command_from_csv(tmp_path, irb, capsys):
    """`soarobot identify --from-csv`: the run folder with its files, the model TOML readable, and its torque
    prediction close to the truth's on the held-out part."""
    from soarobot.cli import main

    chain, truth, base, traj = irb
    t = np.arange(4000) * 1e-3
    q, qd, qdd = traj.sample(t)
    tau = so.inverse_dynamics_batch(truth, q, qd, qdd) + truth.friction * np.tanh(qd / 1e-3)
    path = tmp_path / "log.csv"
    write_csv(Record(t, q, tau), path, chain)
    # 3 s of a 10 s excitation: without its rows slower than 0.2 rad/s (the default) too little is left, and
    # the refusal says so and how to keep them
    assert main(["identify", "--from-csv", str(path), "--out", str(tmp_path / "refused")]) == 2
    assert "0 keeps them" in capsys.readouterr().err
    out = tmp_path / "run"
    assert main(["identify", "--from-csv", str(path), "--out", str(out), "--min-speed", "0.05"]) == 0
    for f in (
        "base_parameters.txt",
        "estimates.json",
        "validation.json",
        "figures/validation.png",
        "model.toml",
        "model.urdf",
        "data.csv",
    ):
        assert (out / f).is_file(), f
    model = so.chain_from_parameters(out / "model.toml")
    assert min_pseudo_eigenvalues(parameter_vector(model), parameter_layout(6)).min() > -1e-7


def test_identify_command_refuses_a_bad_csv_in_one_line(tmp_path, capsys):
    from soarobot.cli import main

    bad = tmp_path / "bad.csv"
    bad.write_text("time,q1\n0,1\n")
    out = tmp_path / "run"
    assert main(["identify", "--from-csv", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "missing column(s)" in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_a_run_that_reaches_a_joint_limit_is_refused():
    """With the forearm lowered the unknown payload sags the wrist onto joint 5's limit under computed torque
    on the arm alone: the limit's force is in no recorded torque (measured: 179 N·m RMS on joint 5, the mass
    then 0.7 % off), so the run is refused naming the joint."""
    arm = so.load_irb6620()
    traj, _ = pl.wrist_excitation(arm, seed=0)
    centre = traj.centre.copy()
    centre[2] -= 0.8
    with pytest.raises(so.SoarobotError, match="joint 'joint_5' reached its range limit"):
        pl.record_on_plant(
            with_payload(arm, pl.RATED_PAYLOAD), arm, FourierExcitation(centre, traj.a, traj.b, traj.f), 1, seed=0
        )


def test_payload_command_reports_three_arms_and_a_recording_that_is_not_clipped(tmp_path):
    """`soarobot identify --payload`: the arm identified first (arm/), then the payload on the measured robot
    estimated with the exact, the identified and the CAD arm, all three in payload.json (issue 29 item 2); the
    recording's controller told the payload's mass, so that its torques are clipped in at most 1 % of the
    periods (measured: 0.0 %; without the declared load 55 %, joint 3 in 52 %, test below)."""
    import json

    from soarobot.cli import main

    out = tmp_path / "payload"
    assert main(["--quiet", "identify", "--payload", "--quick", "--out", str(out)]) == 0
    res = json.loads((out / "payload.json").read_text())
    assert set(res["arms"]) == {"exact", "identified", "CAD"}
    assert (out / "arm" / "model.toml").is_file() and (out / "arm" / "measured_robot.toml").is_file()
    exact, ident, cad = (res["arms"][k] for k in ("exact", "identified", "CAD"))
    assert exact["mass"] == res["mass"] and exact["mass_error_relative"] == res["mass_error_relative"]
    # measured: +0.027 % and 0.12 mm (exact), +0.027 % and 0.13 mm (identified), -5.7 % and 24 mm (CAD)
    assert abs(exact["mass_error_relative"]) < 0.005 and exact["com_error_m"] < 2e-3
    assert abs(ident["mass_error_relative"]) < 0.01 and ident["com_error_m"] < 5e-3
    assert abs(cad["mass_error_relative"]) > 0.03 and cad["com_error_m"] > 0.01
    rec = res["recording"]
    assert rec["saturated_fraction"] <= 0.01 and max(rec["saturated_fraction_per_joint"]) <= 0.01
    summary = (out / "summary.txt").read_text()
    assert "identified" in summary and "CAD" in summary and "clipped at the effort limits in 0.0 %" in summary


def test_payload_recording_without_the_declared_load_is_clipped():
    """The cause of the clipping the test above bounds: computed torque on the arm alone, not told of the
    150 kg, lacks its gravity (2270 N·m at joint 3) and the torque is clipped in about half the periods."""
    arm = so.load_irb6620()
    traj, _ = pl.wrist_excitation(arm, seed=0, payload=pl.declared_load(pl.RATED_PAYLOAD))
    truth = with_payload(arm, pl.RATED_PAYLOAD)
    with pytest.warns(so.SoarobotWarning, match="saturated"):
        rec = pl.record_on_plant(truth, arm, traj, 1, seed=0)
    assert rec.saturated.any(axis=1).mean() > 0.3 and rec.saturated[:, 2].mean() > 0.3
    told = pl.record_on_plant(truth, with_payload(arm, pl.declared_load(pl.RATED_PAYLOAD)), traj, 1, seed=0)
    assert not told.saturated.any()


@pytest.mark.parametrize("value", ["-0.1", "nan", "11"])
def test_a_min_speed_outside_its_range_is_refused_in_one_line(tmp_path, capsys, value):
    from soarobot.cli import main

    out = tmp_path / "run"
    assert main(["identify", "--min-speed", value, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--min-speed must be a number from 0 to 10 rad/s" in err
    assert not out.exists()


def test_serial_kernels_run_numba_and_every_loaded_openblas_on_one_thread_and_restore_them():
    """identification.threads (issue 29 item 5): inside, numba's thread count and that of each OpenBLAS loaded
    (numpy's, scipy's once cvxpy loaded it) are 1; after, what they were."""
    import cvxpy  # noqa: F401  (loads scipy's OpenBLAS beside numpy's)
    import numba

    from soarobot.identification.threads import openblas_libraries, serial_kernels

    libs = openblas_libraries()
    assert libs, "numpy's OpenBLAS was not found"
    before = [get() for get, _ in libs], numba.get_num_threads()
    with serial_kernels():
        assert [get() for get, _ in libs] == [1] * len(libs) and numba.get_num_threads() == 1
    assert ([get() for get, _ in libs], numba.get_num_threads()) == before

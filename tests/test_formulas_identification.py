"""Issue 33, item 1: what `soarobot identify` reports, recomputed from the files it wrote by formulas written
here: the held-out split of a CSV (the last quarter, row for row), the base map (W_d = W_b K at fresh random
states, by name), OLS and WLS (numpy's lstsq on the saved data, the residual σ per joint with r parameters
spread over n joints), the validation figures of the CAD, identified (links only), identified + friction, OLS
and WLS models (RMS of Y_b β − τ per joint, and over the RMS torque), the base-parameter errors against the
robot the plant measured (measured_robot.toml; the plain |β̂ − β| / |β|, each parameter's torque share on the
validation file, medians, maxima and worst names over the significant ones per group, the negligible ones' error
as a torque share, and every row of base_parameter_errors.txt), the mass errors and the summary's percentages.
One quick plant run and one CSV run."""

import json

import numpy as np
import pytest

import soarobot as so
from soarobot.identification.base import random_regressor
from soarobot.identification.data import DEFAULT_CUTOFF, Record, prepare, read_csv, write_csv
from soarobot.identification.run import TRUTH_FILES, VALIDATION_SHARE, run_identification, true_robot
from soarobot.recursions.regressors import parameter_vector, regressor_batch
from soarobot.model.robots import chain_from_parameters


@pytest.fixture(scope="module")
def irb():
    return so.load_irb6620()


@pytest.fixture(scope="module")
def plant_run(irb, tmp_path_factory):
    out = tmp_path_factory.mktemp("ident") / "plant"
    result = run_identification(irb, str(out), quick=True, seed=0, progress=None)
    return out, result


def load(out, name):
    with open(out / name) as f:
        return json.load(f)


def base_regressor(irb, out, csv, cutoff=DEFAULT_CUTOFF):
    """Y_b at the prepared samples of one of the run's CSV files, from base_parameters.json by name."""
    bp = load(out, "base_parameters.json")
    rec = prepare(read_csv(out / csv, irb), cutoff)
    Y = regressor_batch(irb, rec.q, rec.qd, rec.qdd, friction=True)
    idx = [bp["names"].index(nm) for nm in bp["independent"]]
    return rec, Y[..., idx], Y, bp


def test_base_map_reproduces_the_regressor_at_fresh_states_by_name(irb, plant_run):
    out, _ = plant_run
    bp = load(out, "base_parameters.json")
    assert bp["rank"] == len(bp["independent"]) == 48 and bp["size"] == 72
    assert sorted(bp["independent"] + bp["dependent"]) == sorted(bp["names"])
    W = random_regressor(irb, 40, seed=12345, friction=True)
    ind = [bp["names"].index(nm) for nm in bp["independent"]]
    dep = [bp["names"].index(nm) for nm in bp["dependent"]]
    K = np.array(bp["K"])
    assert np.abs(W[:, dep] - W[:, ind] @ K).max() < 1e-8 * np.abs(W).max()
    assert np.linalg.matrix_rank(W[:, ind]) == 48
    # link 1 turns about a fixed vertical axis: its mass and first moments move no torque
    assert {"m1", "mx1", "my1", "mz1"} <= set(bp["unidentifiable"])
    assert all(np.abs(K[:, dep.index(bp["names"].index(nm))]).max() == 0 for nm in bp["unidentifiable"])


def test_least_squares_figures_are_numpys_lstsq_on_the_saved_data(irb, plant_run):
    out, _ = plant_run
    rec, Yb, _, _ = base_regressor(irb, out, "data.csv")
    A, y = Yb.reshape(-1, 48), rec.tau.reshape(-1)
    est = load(out, "estimates.json")
    # each joint's rows slower than min_speed (0.2 rad/s by default) are left out of the fits
    assert est["min_speed"] == 0.2
    keep = (np.abs(rec.qd) >= est["min_speed"]).reshape(-1)
    assert 0.5 < keep.mean() < 0.9 and est["rows_kept"] == pytest.approx(keep.mean(), rel=1e-12)
    joint = np.tile(np.arange(6), len(rec.time))[keep]
    A, y = A[keep], y[keep]
    beta = np.linalg.lstsq(A, y, rcond=None)[0]
    np.testing.assert_allclose(est["OLS"]["beta"], beta, rtol=1e-6, atol=1e-6 * np.abs(beta).max())
    r = y - A @ beta
    dof = len(y) - 48
    sigma = np.sqrt(np.bincount(joint, r * r) / (np.bincount(joint) * dof / len(y)))
    np.testing.assert_allclose(est["OLS"]["sigma"], sigma, rtol=1e-6)
    s2 = (r**2).sum() / dof
    np.testing.assert_allclose(est["OLS"]["std"], np.sqrt(np.diag(s2 * np.linalg.inv(A.T @ A))), rtol=1e-5)
    w = 1 / sigma[joint]
    wbeta = np.linalg.lstsq(A * w[:, None], y * w, rcond=None)[0]
    np.testing.assert_allclose(est["WLS"]["beta"], wbeta, rtol=1e-6, atol=1e-6 * np.abs(wbeta).max())
    np.testing.assert_allclose(
        est["WLS"]["std"], np.sqrt(np.diag(np.linalg.inv((A * w[:, None]).T @ (A * w[:, None])))), rtol=1e-5
    )
    # the consistent fit's β is the base map of its full parameters
    bp = load(out, "base_parameters.json")
    full = np.array(est["consistent"]["full"])
    ind = [bp["names"].index(nm) for nm in bp["independent"]]
    dep = [bp["names"].index(nm) for nm in bp["dependent"]]
    np.testing.assert_allclose(
        est["consistent"]["beta"], full[ind] + np.array(bp["K"]) @ full[dep], rtol=1e-9, atol=1e-9 * np.abs(full).max()
    )


def base_of(bp, full):
    """β = π_b + K π_d, from base_parameters.json by name."""
    full = np.asarray(full, dtype=np.float64)
    ind = [bp["names"].index(nm) for nm in bp["independent"]]
    dep = [bp["names"].index(nm) for nm in bp["dependent"]]
    return full[ind] + np.array(bp["K"]) @ full[dep]


def model_betas(irb, out):
    """Each reported model's base parameters, from the files: the CAD model's full vector; the consistent fit's
    full parameters with their friction entries (named Fv*, Fc* in estimates.json) zeroed ("identified") and
    as they are ("identified + friction"); OLS and WLS as estimates.json holds them."""
    bp, est = load(out, "base_parameters.json"), load(out, "estimates.json")
    full = np.array(est["consistent"]["full"])
    friction = np.array([nm[:2] in ("Fv", "Fc") and nm[2:].isdigit() for nm in est["names"]])
    assert friction.sum() == 12 and est["names"] == bp["names"]  # viscous and Coulomb of each of 6 joints
    links = np.where(friction, 0.0, full)
    return {
        "CAD": base_of(bp, parameter_vector(irb, friction=True)),
        "identified": base_of(bp, links),
        "identified + friction": base_of(bp, full),
        "OLS": np.array(est["OLS"]["beta"]),
        "WLS": np.array(est["WLS"]["beta"]),
    }


def summary_section(out, title):
    """The indented lines under the summary.txt line starting with ``title``: {model name: the rest}; a model's
    name fills the first 22 characters after the indent."""
    lines = (out / "summary.txt").read_text().splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.startswith(title))
    rows = {}
    for ln in lines[start + 1 :]:
        if not ln.startswith("  "):
            break
        rows[ln[2:24].strip()] = ln[24:]
    return rows


def check_validation(irb, out, cutoff=DEFAULT_CUTOFF):
    """validation.json and summary.txt of the run folder ``out`` against the formulas, on validation.csv
    filtered at ``cutoff``."""
    rec, Yb, Y, bp = base_regressor(irb, out, "validation.csv", cutoff)
    val = load(out, "validation.json")
    rms = np.sqrt((rec.tau**2).mean(axis=0))
    np.testing.assert_allclose(val["rms_torque"], rms, rtol=1e-9)
    preds = {k: Yb @ b for k, b in model_betas(irb, out).items()}
    # the CAD model's own prediction, through the full vector rather than the base map
    np.testing.assert_allclose(
        preds["CAD"], Y @ parameter_vector(irb, friction=True), rtol=1e-9, atol=1e-9 * np.abs(rec.tau).max()
    )
    assert set(val["fits"]) == set(preds)
    for k, pred in preds.items():
        err = np.sqrt(((pred - rec.tau) ** 2).mean(axis=0))
        np.testing.assert_allclose(val["fits"][k]["rms_error"], err, rtol=1e-6, err_msg=k)
        np.testing.assert_allclose(val["fits"][k]["relative"], err / rms, rtol=1e-6, err_msg=k)
    # the summary prints those numbers, in percent, per joint, in the same order
    shown = summary_section(out, "validation torque RMS error per joint")
    assert set(shown) == set(preds)
    for k in preds:
        values = [float(x) for x in shown[k].replace("%", " ").split()]
        np.testing.assert_allclose(values, 100 * np.array(val["fits"][k]["relative"]), atol=0.006, err_msg=k)
    return val


def test_validation_figures_recomputed_on_the_validation_file(irb, plant_run):
    out, _ = plant_run
    val = check_validation(irb, out)
    # the fitted models predict the held-out torque far better than the CAD model does, on every joint
    fits = val["fits"]
    assert max(fits["identified + friction"]["relative"][:3]) < 0.05 < min(fits["CAD"]["relative"][:3])
    assert (np.array(fits["identified + friction"]["relative"]) < 0.75 * np.array(fits["CAD"]["relative"])).all()


def test_base_parameter_errors_against_the_true_robot(irb, plant_run):
    out, result = plant_run
    bp, val, est = load(out, "base_parameters.json"), load(out, "validation.json"), load(out, "estimates.json")
    truth = true_robot(irb, 0)
    measured = chain_from_parameters(out / TRUTH_FILES[0])  # the robot the plant measured, as written
    np.testing.assert_allclose(
        parameter_vector(measured, friction=True), parameter_vector(truth, friction=True), rtol=1e-12, atol=1e-15
    )
    beta_true = base_of(bp, parameter_vector(measured, friction=True))
    np.testing.assert_allclose(val["true_base"], beta_true, rtol=1e-12, atol=1e-12 * np.abs(beta_true).max())
    # each parameter's size: column i's torque β_i as a share of the joints' RMS torques, on validation.csv
    rec, Yb, _, _ = base_regressor(irb, out, "validation.csv")
    rms_tau = np.sqrt((rec.tau**2).mean(axis=0))

    def share(x):  # max over joints j of RMS_t(Yb[t, j, i] x_i) / RMS_t(τ_j)
        return np.array(
            [max(np.sqrt(np.mean((Yb[:, j, i] * x[i]) ** 2)) / rms_tau[j] for j in range(6)) for i in range(len(x))]
        )

    tab = val["base_parameter_error"]
    assert tab["significant_share"] == 1e-3  # the 0.1 % of report.py's docstring
    s_true = share(beta_true)
    significant = s_true >= 1e-3
    names = bp["independent"]
    group = np.array(["friction" if nm[:2] in ("Fv", "Fc") else "inertial" for nm in names])
    assert (group == "friction").sum() == 12 and significant.sum() > 20  # 2 friction terms of each of 6 joints
    fits = model_betas(irb, out)
    assert list(tab["summary"]) == list(fits)
    rows = tab["parameters"]
    assert [r["name"] for r in rows] == names
    table = (out / "base_parameter_errors.txt").read_text().splitlines()
    assert table[0].split()[:4] == ["β", "group", "true", "share"] and len(table) == 1 + len(names)
    for i, r in enumerate(rows):
        assert r["group"] == group[i] and r["significant"] == significant[i], r["name"]
        assert r["true"] == pytest.approx(beta_true[i], rel=1e-12, abs=1e-15)
        assert r["torque_share"] == pytest.approx(s_true[i], rel=1e-9, abs=1e-15)
    for k, b in fits.items():
        d = b - beta_true
        rel = np.abs(d) / np.abs(beta_true)  # plain relative: no floor, no absolute error in its place
        err_share = share(d)
        for i, r in enumerate(rows):
            assert r[k]["estimate"] == pytest.approx(b[i], rel=1e-6, abs=1e-9 * np.abs(b).max()), (k, r["name"])
            assert r[k]["relative_error"] == pytest.approx(rel[i], rel=1e-5), (k, r["name"])
            assert r[k]["torque_share_of_error"] == pytest.approx(err_share[i], rel=1e-5, abs=1e-12), (k, r["name"])
        for g in ("inertial", "friction"):
            rep = tab["summary"][k][g]
            sig = np.flatnonzero(significant & (group == g))
            assert rep["relative_error"]["count"] == sig.size
            assert rep["relative_error"]["median"] == pytest.approx(np.median(rel[sig]), rel=1e-5), (k, g)
            assert rep["relative_error"]["max"] == pytest.approx(rel[sig].max(), rel=1e-5), (k, g)
            assert rep["relative_error"]["worst"] == names[sig[np.argmax(rel[sig])]], (k, g)
            neg = np.flatnonzero(~significant & (group == g))
            assert rep["negligible"]["count"] == neg.size
            if neg.size:
                assert rep["negligible"]["torque_share_of_error"]["max"] == pytest.approx(
                    err_share[neg].max(), rel=1e-5
                )
                assert rep["negligible"]["torque_share_of_error"]["worst"] == names[neg[np.argmax(err_share[neg])]]
        # the summary line of model k, in percent
        line = summary_section(out, "base-parameter error")[k]
        for g in ("inertial", "friction"):
            sig = np.flatnonzero(significant & (group == g))
            j = sig[np.argmax(rel[sig])]
            assert (
                f"{g} ({sig.size}) median {100 * np.median(rel[sig]):.3g} %, largest {100 * rel[j]:.3g} % ({names[j]})"
            ) in line, (k, line)
        neg = np.flatnonzero(~significant)
        assert f"; {neg.size} negligible, their error at most {100 * err_share[neg].max():.2g} %" in line
        # base_parameter_errors.txt: every row's true value, share, and each model's estimate and error
        col = list(fits).index(k)
        for i, ln in enumerate(table[1:]):
            cells = ln.replace("%", " ").split()
            assert cells[:2] == [names[i], group[i]] and ln.endswith("(negligible)") != significant[i]
            assert float(cells[2]) == pytest.approx(beta_true[i], rel=1e-4, abs=1e-300)
            assert float(cells[3]) == pytest.approx(100 * s_true[i], rel=5e-3)
            shown, e = cells[4 + 2 * col], cells[5 + 2 * col]
            assert float(shown) == pytest.approx(b[i], rel=1e-4, abs=1e-9 * np.abs(b).max()), (k, names[i])
            assert (e == "—") if beta_true[i] == 0 else float(e) == pytest.approx(100 * rel[i], rel=5e-3), (k, names[i])
    # what makes the table worth having: the identified links beat the CAD model's, and friction is known only
    # to the model that identified it (100 % off without it)
    inertial = tab["summary"]
    assert (
        inertial["identified"]["inertial"]["relative_error"]["median"]
        < 0.2 * inertial["CAD"]["inertial"]["relative_error"]["median"]
    )
    assert inertial["identified"]["friction"]["relative_error"]["median"] == pytest.approx(1.0, rel=1e-12)
    assert inertial["identified + friction"]["friction"]["relative_error"]["median"] < 0.5
    # the consistent fit's masses, through model.toml, against the truth's
    model = chain_from_parameters(out / "model.toml")
    np.testing.assert_allclose(val["mass_error_consistent"], model.masses - measured.masses, rtol=1e-9, atol=1e-9)
    assert (model.masses > 0).all()
    urdf = so.SerialChain.from_urdf(str(out / "model.urdf"), tip_link=irb.tip_name)
    np.testing.assert_array_equal(urdf.damping, model.damping)
    np.testing.assert_array_equal(urdf.friction, model.friction)
    f = np.clip(np.array(est["consistent"]["full"])[-12:].reshape(6, 2), 0, None)
    np.testing.assert_allclose(model.damping, f[:, 0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(model.friction, f[:, 1], rtol=1e-12, atol=1e-12)
    assert result["base"].rank == 48


def test_a_csv_is_split_at_its_last_quarter_row_for_row(irb, plant_run, tmp_path):
    """`soarobot identify --from-csv … --cutoff 5`: data.csv holds the first ⌊0.75 N⌋ rows of the input and
    validation.csv the rest, each value unchanged; the validation figures are those of the held-out part
    filtered at the 5 Hz asked for."""
    from soarobot.cli import main

    out, _ = plant_run
    a, b = read_csv(out / "data.csv", irb), read_csv(out / "validation.csv", irb)
    t = np.concatenate([a.time, a.time[-1] + a.dt + b.time])
    rec = Record(t, np.vstack([a.q, b.q]), np.vstack([a.tau, b.tau]))
    path = tmp_path / "log.csv"
    write_csv(rec, path, irb)
    n = len(t)
    split = int(n * (1 - VALIDATION_SHARE))
    assert VALIDATION_SHARE == 0.25 and split == n - n // 4
    run = tmp_path / "run"
    assert main(["--quiet", "identify", "--from-csv", str(path), "--out", str(run), "--cutoff", "5"]) == 0
    d, v = read_csv(run / "data.csv", irb), read_csv(run / "validation.csv", irb)
    np.testing.assert_array_equal(d.time, t[:split])
    np.testing.assert_array_equal(v.time, t[split:])
    np.testing.assert_array_equal(np.vstack([d.q, v.q]), rec.q)
    np.testing.assert_array_equal(np.vstack([d.tau, v.tau]), rec.tau)
    val = check_validation(irb, run, cutoff=5.0)
    assert "base_parameter_error" not in val  # no truth for a CSV


def test_payload_command_reports_against_the_rated_payload(irb, tmp_path):
    """`soarobot identify --payload --quick`: payload.json's estimate is the weighted least squares of the
    payload columns on its own data.csv (τ − τ_arm = Y_p π_p, the arm the measured robot with its friction, rows
    weighted by the OLS residual σ per joint); mass and centre of mass, their errors against the rated 150 kg
    and the summary line follow from it."""
    from soarobot.cli import main
    from soarobot.identification import pipeline as pl
    from soarobot.recursions.regressors import body_from_parameters, parameter_layout

    out = tmp_path / "payload"
    assert main(["--quiet", "identify", "--payload", "--quick", "--out", str(out)]) == 0
    res = load(out, "payload.json")
    arm = so.chain_from_parameters(out / "arm" / "measured_robot.toml")
    rec = prepare(read_csv(out / "data.csv", irb), DEFAULT_CUTOFF)
    Y = regressor_batch(arm, rec.q, rec.qd, rec.qdd, payload=True, friction=True)
    lay = parameter_layout(6, payload=True, friction=True)
    A = Y[..., lay.payload_slice].reshape(-1, 10)
    y = (rec.tau - Y @ parameter_vector(arm, payload=np.zeros(10), friction=True)).reshape(-1)
    b0 = np.linalg.lstsq(A, y, rcond=None)[0]
    sigma = np.sqrt((((y - A @ b0).reshape(-1, 6)) ** 2).sum(axis=0) / ((len(y) - 10) / 6))
    w = np.tile(1 / sigma, len(rec.time))
    pi = np.linalg.lstsq(A * w[:, None], y * w, rcond=None)[0]
    np.testing.assert_allclose(res["parameters"], pi, rtol=1e-6, atol=1e-8 * np.abs(pi).max())
    m, c, I = body_from_parameters(pi)
    m0, c0, _ = pl.RATED_PAYLOAD
    assert res["mass"] == pytest.approx(m, rel=1e-6) and abs(m - m0) / m0 < 0.01
    np.testing.assert_allclose(res["com"], c, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(res["inertia_about_com"], I, rtol=1e-5, atol=1e-6)
    assert res["truth"] == {
        "mass": 150.0,
        "com": [0.0, 0.0, 0.2],
        "inertia_about_com": np.diag([1.5, 1.5, 1.0]).tolist(),
    }
    assert res["mass_error_relative"] == pytest.approx((res["mass"] - 150.0) / 150.0, rel=1e-12)
    assert res["com_error_m"] == pytest.approx(np.linalg.norm(np.array(res["com"]) - [0, 0, 0.2]), rel=1e-12)
    assert res["mass_std"] == pytest.approx(np.sqrt(np.array(res["covariance"])[0][0]), rel=1e-12)
    summary = (out / "summary.txt").read_text()
    assert f"mass {res['mass']:.4f} ± {res['mass_std']:.4f} kg" in summary
    assert f"against the truth: mass {100 * res['mass_error_relative']:+.3f} %" in summary

"""`soarobot identify`'s measurement options end to end (issue 33 item 2): --seed, --noise, --torque-noise,
--periods, --cutoff, --tip-link, --robot, --plant-preset, --torque-constant-error and --quick each passed on
the command line and its effect read back from the run folder: the same seed gives the same files, another
seed another excitation and another "true" robot; torque noise is in the recorded torques (σ as asked) and
raises the held-out error; --periods records that many excitation periods; --tip-link ends the chain at the
link named (and a link that is not there is refused naming it)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

import soarobot as so
from soarobot.cli import main

PLANT_DT = 1e-3
SAMPLES_PER_PERIOD = 10_000  # the full identification's excitation: 0.1 Hz, recorded at 1 kHz


@pytest.fixture(scope="module")
def identify(tmp_path_factory):
    """identify with these options (always --quick), run once per distinct argv; returns the run folder."""
    done: dict[tuple, Path] = {}
    root = tmp_path_factory.mktemp("identify")

    def run(*argv) -> Path:
        if argv not in done:
            out = root / f"run{len(done)}"
            assert main(["-q", "identify", "--quick", *argv, "--out", str(out)]) == 0
            done[argv] = out
        return done[argv]

    return run


def read_table(path: Path) -> tuple[list[str], np.ndarray]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


def estimates(folder: Path) -> dict:
    e = json.loads((folder / "estimates.json").read_text())
    e.pop("timings_s")  # wall times differ from run to run
    return e


def test_identify_seed_repeats_and_changes_the_run(identify):
    """--seed 0 twice: every file the same (the wall times aside); --seed 1: another excitation, another made-up
    true robot, other estimates."""
    a, b, c = identify("--seed", "0"), identify("--seed", "0", "--noise", "1e-5"), identify("--seed", "1")
    assert a != b  # two runs, not one cached
    for name in ("excitation.json", "measured_robot.toml", "data.csv", "validation.json", "model.toml"):
        assert (a / name).read_text() == (b / name).read_text(), name
        assert (a / name).read_text() != (c / name).read_text(), name
    assert estimates(a) == estimates(b) and estimates(a)["OLS"] != estimates(c)["OLS"]
    ea, ec = json.loads((a / "excitation.json").read_text()), json.loads((c / "excitation.json").read_text())
    assert not np.allclose(ea["a"], ec["a"])


def test_identify_torque_noise_raises_the_error_figures(identify):
    """--torque-noise 5: the recorded torques are the noiseless run's plus noise of σ = 5 N·m on every joint (the
    motion itself unchanged), and the held-out error figures rise: on the wrist joints, whose RMS torques are a
    few N·m, each fit's RMS error grows by more than the noise that passes the 10 Hz filter would add alone at
    a tenth of σ (in quadrature), and so does the relative error the report prints."""
    clean, noisy = identify("--seed", "0"), identify("--seed", "0", "--torque-noise", "5")
    head, c = read_table(clean / "data.csv")
    head2, n = read_table(noisy / "data.csv")
    assert head == head2 and c.shape == n.shape
    q = [i for i, h in enumerate(head) if h.endswith("q [rad]")]
    tau = [i for i, h in enumerate(head) if h.endswith("tau [Nm]")]
    assert len(q) == len(tau) == 6
    np.testing.assert_array_equal(n[:, q], c[:, q])
    sigma = (n[:, tau] - c[:, tau]).std(axis=0)
    np.testing.assert_allclose(sigma, 5.0, rtol=0.05)
    fit_clean = json.loads((clean / "validation.json").read_text())["fits"]
    fit_noisy = json.loads((noisy / "validation.json").read_text())["fits"]
    for name in ("OLS", "WLS", "identified + friction"):
        for j in (3, 4, 5):
            e0, e1 = fit_clean[name]["rms_error"][j], fit_noisy[name]["rms_error"][j]
            assert e1**2 - e0**2 > (0.1 * 5.0) ** 2, (name, j, e0, e1)
            assert fit_noisy[name]["relative"][j] > fit_clean[name]["relative"][j]


def test_identify_periods_records_more_samples(identify):
    """--periods 2 records two excitation periods (20 000 samples at 1 kHz) instead of one; the held-out run is
    one period either way."""
    one, two = identify("--seed", "0"), identify("--seed", "0", "--periods", "2")
    for folder, periods in ((one, 1), (two, 2)):
        _, data = read_table(folder / "data.csv")
        _, held = read_table(folder / "validation.csv")
        assert len(data) == periods * SAMPLES_PER_PERIOD and len(held) == SAMPLES_PER_PERIOD
        assert data[-1, 0] - data[0, 0] == pytest.approx((len(data) - 1) * PLANT_DT)
    assert estimates(one)["OLS"] != estimates(two)["OLS"]


def test_identify_payload_seed_noise_and_periods(identify):
    """The payload identification takes the same options: same seed the same estimate, another seed another (3:
    seeds 1 and 2 fail today, test_identify_payload_seeds_1_and_2_stay_in_range);
    --noise is the recorded q's white noise: on the joints the wrist excitation holds (1-3) its second
    difference has σ·√6 (√6·1e-5 at the default, √6·1e-4 with --noise 1e-4, almost nothing with --noise 0),
    on the moving wrist at least that; --torque-noise is σ of noise on the recorded torques alone; --periods 3 records three wrist periods."""
    a, b, c = identify("--payload"), identify("--payload", "--seed", "0"), identify("--payload", "--seed", "3")
    pa, pb, pc = (json.loads((x / "payload.json").read_text()) for x in (a, b, c))
    assert pa == pb and pa["mass"] != pc["mass"]
    assert abs(pa["mass_error_relative"]) < 2e-3 and abs(pc["mass_error_relative"]) < 2e-3
    head, qa = read_table(a / "data.csv")
    q = [i for i, h in enumerate(head) if h.endswith("q [rad]")]
    for noise, table in ((1e-5, qa), (1e-4, read_table(identify("--payload", "--noise", "1e-4") / "data.csv")[1])):
        second = np.diff(table[:, q], n=2, axis=0).std(axis=0)
        np.testing.assert_allclose(second[:3], np.sqrt(6) * noise, rtol=0.15)
        assert (second[3:] > 0.9 * np.sqrt(6) * noise).all(), second
    _, q0 = read_table(identify("--payload", "--noise", "0") / "data.csv")
    assert q0.shape == qa.shape and np.diff(q0[:, q[:3]], n=2, axis=0).std(axis=0).max() < 0.5 * np.sqrt(6) * 1e-5
    noisy_folder = identify("--payload", "--torque-noise", "2")
    _, noisy_table = read_table(noisy_folder / "data.csv")
    tau = [i for i, h in enumerate(head) if h.endswith("tau [Nm]")]
    np.testing.assert_array_equal(noisy_table[:, q], qa[:, q])  # the same motion, measured with torque noise
    np.testing.assert_allclose((noisy_table[:, tau] - qa[:, tau]).std(axis=0), 2.0, rtol=0.06)
    noisy = json.loads((noisy_folder / "payload.json").read_text())
    assert noisy["mass"] != pa["mass"] and noisy["mass_std"] > pa["mass_std"]
    _, three = read_table(identify("--payload", "--periods", "3") / "data.csv")
    assert len(three) == 3 * len(qa)


def test_identify_cutoff_is_used_and_reported(identify, tmp_path, capsys):
    """--cutoff 4 filters the same record at 4 Hz instead of 10: the same data.csv, another estimate (the payload
    report does not state the cutoff; the full identification says it, from a CSV here)."""
    cut = identify("--payload", "--cutoff", "4")
    default = identify("--payload")
    assert (cut / "data.csv").read_text() == (default / "data.csv").read_text()
    pc, pd = (json.loads((x / "payload.json").read_text()) for x in (cut, default))
    assert pc["mass"] != pd["mass"] and abs(pc["mass_error_relative"]) < 1e-2
    out = tmp_path / "csv"
    capsys.readouterr()
    assert (
        main(
            ["identify", "--from-csv", str(identify("--seed", "0") / "data.csv"), "--cutoff", "7.5", "--out", str(out)]
        )
        == 0
    )
    assert "zero-phase Butterworth (2nd order, forward-backward) at 7.5 Hz" in capsys.readouterr().out


def test_identify_tip_link_ends_the_chain_there(identify, tmp_path, capsys):
    """--robot the shipped URDF with --tip-link link_5: a five-joint chain (the payload at link 5), identified;
    the robot's own tip keeps six; a link that is not there is refused naming it, and nothing is written."""
    urdf = str(so.irb6620_urdf_path())
    head6, _ = read_table(identify("--payload", "--robot", urdf) / "data.csv")
    folder5 = identify("--payload", "--robot", urdf, "--tip-link", "link_5")
    head5, _ = read_table(folder5 / "data.csv")
    assert [h for h in head6 if h.endswith("q [rad]")] == [f"joint_{k} q [rad]" for k in range(1, 7)]
    assert [h for h in head5 if h.endswith("q [rad]")] == [f"joint_{k} q [rad]" for k in range(1, 6)]
    p5 = json.loads((folder5 / "payload.json").read_text())
    assert abs(p5["mass_error_relative"]) < 2e-3
    out = tmp_path / "bad"
    capsys.readouterr()
    assert main(["identify", "--payload", "--robot", urdf, "--tip-link", "nope", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "tip_link 'nope' is not a link" in err and "link_5" in err
    assert not out.exists()
    assert main(["identify", "--robot", str(tmp_path / "none.urdf"), "--out", str(out)]) == 2
    assert "none.urdf" in capsys.readouterr().err


def test_identify_on_the_industrial_plant(identify):
    """--plant-preset industrial measures through the preset's sensing chain and the drives' currents and
    identifies the drives' inertia too (the armature's base parameters beside the links' and friction's);
    --torque-constant-error 0.1 is what the report says it measured with."""
    plain = identify("--seed", "0")
    real = identify("--plant-preset", "industrial", "--torque-constant-error", "0.1")
    summary = (real / "summary.txt").read_text()
    assert "the 'industrial' plant's sensing chain" in summary and "off by up to ±10 %" in summary
    assert "industrial" not in (plain / "summary.txt").read_text()
    names = json.loads((real / "base_parameters.json").read_text())["names"]
    plain_names = json.loads((plain / "base_parameters.json").read_text())["names"]
    assert len(names) > len(plain_names) and any(n.startswith("Ia") for n in names)
    assert not any(n.startswith("Ia") for n in plain_names)


def test_identify_quick_shortens_the_excitation_search(tmp_path, monkeypatch, capsys):
    """--quick searches 10 candidate excitations refined 10 times; without it the search's own defaults (40 and
    60). The search is stopped at its first call here (a refusal: nothing is written)."""
    import inspect

    from soarobot import SoarobotError
    from soarobot.identification import excitation, run as ident_run

    seen = []

    def recorded(*args, **kw):
        seen.append({k: kw.get(k) for k in ("candidates", "refinements")})
        raise SoarobotError("stopped by the test")

    monkeypatch.setattr(ident_run, "optimise_excitation", recorded)
    for name, extra in (("quick", ["--quick"]), ("full", [])):
        assert main(["-q", "identify", *extra, "--out", str(tmp_path / name)]) == 2
        assert "stopped by the test" in capsys.readouterr().err and not (tmp_path / name).exists()
    defaults = inspect.signature(excitation.optimise_excitation).parameters
    assert seen == [{"candidates": 10, "refinements": 10}, {"candidates": None, "refinements": None}]
    assert defaults["candidates"].default > 10 and defaults["refinements"].default > 10


@pytest.mark.parametrize("seed", ["1", "2"])
def test_identify_payload_seeds_1_and_2_stay_in_range(seed, tmp_path):
    """Found by this file (issue 33): the payload excitation of seeds 1 and 2 drove joint_3 into its range limit
    (about 70 % of the periods saturated) while the recording controller did not know the payload's weight;
    told its mass (identification.pipeline.declared_load) the run stays in range, and saturates in under a fifth
    of the periods (seed 1: 9 %, on joint_3), far from the 55-70 % of the failure."""
    assert main(["-q", "identify", "--payload", "--quick", "--seed", seed, "--out", str(tmp_path / "p")]) == 0
    recording = json.loads((tmp_path / "p" / "payload.json").read_text())["recording"]
    assert recording["saturated_fraction"] < 0.2, recording

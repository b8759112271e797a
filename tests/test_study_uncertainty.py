"""The study's uncertainty group (issue 16, item 4): the five scenarios in the shipped scenarios.toml, selected by
--group or by name, every setting tagged, and one scenario run `--quick` through `soarobot study --only` with its
scores, estimates per parameter group, excitation words and payload figure."""

import json
import os

import numpy as np
import pytest

from soarobot import SoarobotError
from soarobot.cli import main
from soarobot.study import DEFAULT_CONFIG, load_config

UNCERTAINTY = ["payload-unknown", "payload-pickup", "cad-uncertainty", "friction-unknown", "all-three"]
CONTROLLERS = [
    "ctc",
    "craig-masses",
    "slotine-li-masses",
    "craig-full",
    "slotine-li-full",
    "slotine-li-payload-friction",
]


@pytest.fixture(scope="module")
def payload_unknown(tmp_path_factory):
    """`soarobot study --quick --only payload-unknown`: 4 s runs of the six controllers, the rated 150 kg unknown."""
    out = tmp_path_factory.mktemp("unc") / "study"
    assert main(["--quiet", "study", "--quick", "--only", "payload-unknown", "--out", str(out)]) == 0
    with open(out / "summary.json") as f:
        return out, json.load(f)


def test_groups_select_the_scenarios():
    assert [s.name for s in load_config(group="uncertainty").scenarios] == UNCERTAINTY
    thesis = [s.name for s in load_config().scenarios]
    assert thesis and not set(thesis) & set(UNCERTAINTY)
    others = [s.name for g in ("realistic", "disturbance", "tree") for s in load_config(group=g).scenarios]
    assert [s.name for s in load_config(group="all").scenarios] == thesis + UNCERTAINTY + others
    one = load_config(only=["payload-pickup"], quick=True).scenarios[0]
    assert one.payload == "rated" and one.gains == "rated-load" and one.controllers == tuple(CONTROLLERS)
    assert one.pickup_time == one.duration / 2  # the 10 s pick-up moved into the 4 s quick run
    assert load_config(only=["payload-pickup"]).scenarios[0].pickup_time == 10.0
    with pytest.raises(SoarobotError, match="group must be one of"):
        load_config(group="nope")


def test_uncertainty_settings_are_tagged_and_checked(tmp_path):
    config = load_config(group="uncertainty")
    for s in config.scenarios:
        for key in s.truth:
            if key == "pickup_time" and not s.pickup_time:
                continue  # not in the file: carried from the start
            assert f"scenario.{s.name}.{key}" in config.provenance
    text = DEFAULT_CONFIG.read_text(encoding="utf-8")
    cases = [
        (
            "\n".join(x for x in text.splitlines() if not x.startswith('"scenario.cad-uncertainty.inertia_seed"')),
            "no tag for 'scenario.cad-uncertainty.inertia_seed'",
        ),
        (text.replace("pickup_time = 10.0", "pickup_time = 30.0"), "pickup_time must be a number of seconds in"),
        (text.replace('friction = "assumed"', 'friction = "lots"', 1), 'friction must be "assumed"'),
        (text.replace('payload = "rated"', 'payload = "anvil"', 1), "payload must be one of the presets"),
        (text.replace('\ngains = "rated-load"', '\ngains = "high"', 1), "gains must be one of"),
        (text.replace('group = "uncertainty"', 'group = "other"', 1), "group must be one of"),
        (
            text.replace("inertia_spread = 0.3", "inertia_spread = 1.5", 1),
            r"inertia_spread must be a number in \(0, 1\)",
        ),
    ]
    for i, (bad, match) in enumerate(cases):
        p = tmp_path / f"bad{i}.toml"
        p.write_text(bad, encoding="utf-8")
        with pytest.raises(SoarobotError, match=match):
            load_config(p, group="all")


def test_the_command_line_refuses_only_with_group(tmp_path):
    out = tmp_path / "x"
    assert main(["--quiet", "study", "--group", "uncertainty", "--only", "payload-unknown", "--out", str(out)]) == 2
    assert main(["--quiet", "study", "--only", "nope", "--out", str(out)]) == 2
    assert not out.exists()


def test_payload_unknown_quick_scores(payload_unknown):
    """Measured when built (4 s runs, errors over the last 2 s): joint error ÷ computed torque's 0.31 for
    Slotine–Li on payload + friction and 0.34 on the full vector, tip 0.16 and 0.14; mass-only Slotine–Li 0.95.
    Craig's law with its acceleration gains for the rated load (study/uncertain.rated_load): on masses 17.7×,
    saturated in 6 % of the periods, on the full vector 7.1×, 11 % (with computed torque's scaled gains instead,
    as before: 32× and 97 % saturated on masses). The test asks for the orders: the payload-aware Slotine–Li laws
    under half of computed torque's error, the mass-only one not; Craig no longer saturated in most periods, and
    still behind computed torque while its 𝓜̂ learns the payload."""
    _, summary = payload_unknown
    (s,) = summary["scenarios"]
    assert s["name"] == "payload-unknown" and s["group"] == "uncertainty" and s["gains"] == "rated-load"
    rows = s["controllers"]
    assert list(rows) == CONTROLLERS and not summary["diverged"]
    for c in ("slotine-li-payload-friction", "slotine-li-full"):
        assert rows[c]["ratio_to_ctc"] < 0.5 and rows[c]["tip_rms_ratio"] < 0.5
    assert rows["slotine-li-masses"]["ratio_to_ctc"] > 0.5
    for c in ("craig-masses", "craig-full"):
        assert rows[c]["saturated_percent"] < 50 and rows[c]["ratio_to_ctc"] > 1


def test_payload_unknown_estimates_per_group(payload_unknown):
    """The payload + friction law's payload estimate after 4 s (measured: 151.8 kg, centre of mass 34 mm off);
    friction, absent from the plant, estimated ≥ 0; the mass-only laws' link-6 mass driven up by the payload."""
    out, summary = payload_unknown
    rows = summary["scenarios"][0]["controllers"]
    p = rows["slotine-li-payload-friction"]["estimates"]["payload"]
    assert p["true_mass"] == 150.0 and abs(p["mass_error_relative"]) < 0.15 and p["com_error_mm"] < 60
    f = rows["slotine-li-payload-friction"]["estimates"]["friction"]
    assert min(f["viscous"] + f["coulomb"]) >= 0 and "coulomb_error_relative" not in f
    assert rows["slotine-li-masses"]["estimates"]["links"]["mass_error_relative"][5] > 1.0
    assert "payload" not in rows["ctc"].get("estimates", {})
    with np.load(out / "payload-unknown" / "slotine-li-payload-friction" / "estimates.npz") as z:
        H = z["pi_hat"]
    assert H.shape[0] == 400 and H[-1, 60] == pytest.approx(p["mass"])  # every 10 ms of the 4 s; π̂'s payload mass
    md = (out / "summary.md").read_text(encoding="utf-8")
    assert "final parameter estimates" in md and "What the trajectory excites" in md
    assert "- payload:" in md and "- friction:" in md and "- links:" in md


def test_payload_unknown_figures_and_resume(payload_unknown):
    out, _ = payload_unknown
    folder = out / "payload-unknown"
    assert (folder / "payload.png").stat().st_size > 10_000
    assert (folder / "errors.png").is_file()
    stamp = (folder / "craig-full" / "done.json").stat().st_mtime_ns
    assert (
        main(
            ["--quiet", "study", "--quick", "--only", "payload-unknown", "--out", str(out), "--resume", "--no-figures"]
        )
        == 0
    )
    assert (folder / "craig-full" / "done.json").stat().st_mtime_ns == stamp  # the same spec: kept, not redone
    assert os.path.isfile(out / "model" / "payload-unknown" / "scene.xml")


def test_payload_masses_figure_scores_the_bare_links(payload_unknown):
    """masses.png compares the link-mass estimates with the bare links, as the summary's tables do: the plant's
    tip body also carries the 150 kg payload, which is no link's mass."""
    from soarobot.simulation.simulator import SimulationResult
    from soarobot.study import figures
    from soarobot.plant.uncertainty import payload_parameters

    out, _ = payload_unknown
    s = load_config(quick=True, only=["payload-unknown"]).scenarios[0]
    folder = out / "payload-unknown"
    ref = SimulationResult.load(folder / "ctc")
    bare = figures.true_link_masses(s, ref, str(folder))
    extra = np.zeros(len(bare))
    extra[-1] = payload_parameters(s.payload)[0]
    assert np.allclose(ref.true_masses - bare, extra, rtol=0, atol=1e-9)
    assert (folder / "masses.png").is_file()


def test_rated_load_gains_per_law():
    """gains = "rated-load" (study/uncertain.rated_load): computed torque's acceleration gains scaled by
    m_rated/m̂ (its 𝓜̂ stays payload-free), Slotine–Li's torque gain K_D = ω m_rated, Craig's ω², 2ω (its 𝓜̂
    learns the load). Once Craig's 𝓜̂ carries the payload its gains act as they are, and the scaled ones would
    make the wrist's 1 ms loop unstable (measured in a run: spectral radius 5.46, every period saturated)."""
    import soarobot as so
    from soarobot.control import loop_poles
    from soarobot.study import uncertain

    irb = so.load_irb6620()
    q0 = np.array([0.0, 0.3, -0.3, 0.0, 0.6, 0.0])
    ctc = uncertain.rated_load("ctc", {"Kp": 100.0, "Kv": 20.0}, irb, q0)
    craig = uncertain.rated_load("act-full", {"Kp": 1.0, "Kv": 1.0, "params": "full"}, irb, q0)
    sl = uncertain.rated_load("slotine-li-full", {"lam": 1.0}, irb, q0)
    assert craig == {"Kp": 100.0, "Kv": 20.0, "params": "full"} and sl["lam"] == 10.0
    assert min(ctc["Kp"]) > 100.0 and len(sl["KD"]) == 6
    assert np.abs(loop_poles(ctc["Kp"], ctc["Kv"], 1e-3)).max(axis=1)[4:].min() > 1.0  # wrist unstable as they are
    assert np.abs(loop_poles(craig["Kp"], craig["Kv"], 1e-3)).max() < 1.0


def test_the_payload_figure_leaves_no_figure_open(payload_unknown, tmp_path):
    """payload.png is drawn on a figure of its own: drawing it again (as a worker does for each payload scenario)
    writes the same file and leaves pyplot holding no more figures than before."""
    import matplotlib.pyplot as plt

    from soarobot.study.uncertain_figures import payload_figure

    out, _ = payload_unknown
    s = load_config(quick=True, only=["payload-unknown"]).scenarios[0]
    before = set(plt.get_fignums())
    path = payload_figure(s, str(out / "payload-unknown"))
    assert path is not None and os.path.getsize(path) > 10_000
    assert set(plt.get_fignums()) == before

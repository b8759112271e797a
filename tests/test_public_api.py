"""The public API a Python user meets (issue 31): the MuJoCo plant of any chain (MujocoPlant.from_chain), the
Controller's public hooks, the top-level names, and the guide's worked example run as written."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import numpy as np
import pytest

import soarobot as so
from soarobot.foundation.errors import SoarobotError
from soarobot.plant import MujocoPlant

from helpers import erd_path

DOCS = Path(__file__).resolve().parents[1] / "docs"
UR5 = "ur_description/urdf/ur5_robot.urdf"


def python_blocks(page: Path) -> list[str]:
    """The ```python blocks of a docs page, in order."""
    return re.findall(r"^```python\n(.*?)^```$", page.read_text(encoding="utf-8"), re.S | re.M)


def test_top_level_names():
    from soarobot.control.base import Controller
    from soarobot.simulation import scenario

    assert so.Controller is Controller
    assert so.make_trajectory is scenario.make_trajectory and so.make_plant is scenario.make_plant
    assert so.Scenario is scenario.Scenario and so.simulate_scenario is scenario.simulate_scenario
    for name in (
        "Controller",
        "make_trajectory",
        "Scenario",
        "simulate_scenario",
        "run_scenario",
        "make_plant",
        "MujocoPlant",
    ):
        assert name in so.__all__


RECORDED = ("time", "q", "qd", "q_des", "tau_demand", "tau", "tau_applied", "tip")


def test_plant_from_urdf_chain_is_the_scenarios_plant(tmp_path):
    """A plant built from a URDF chain with the public API runs the same bits as the one simulate_scenario
    exports for the same robot."""
    path = erd_path(UR5)
    scenario = so.Scenario("ctc", "joint-sine", 1.2, 0.3, robot=path, model_dir=str(tmp_path / "scenario"))
    reference = so.simulate_scenario(scenario)

    chain = so.SerialChain.from_urdf(path)
    plant = MujocoPlant.from_chain(chain)
    folder = Path(plant.mjcf).parent
    assert plant.mjcf.endswith(".xml") and folder.is_dir()
    mine = so.simulate(
        so.make_controller("ctc", chain.scaled(1.2)), so.make_trajectory("joint-sine", chain, 0.3), plant, 0.3
    )
    assert reference.time.size == mine.time.size == 300
    for key in RECORDED:
        assert np.array_equal(getattr(reference, key), getattr(mine, key)), key
    assert mine.metrics["max"] > 0
    # the exported MJCF lives as long as the plant
    del plant
    import gc

    gc.collect()
    assert not folder.exists()

    # into a folder of the user's: the same file name a run records
    kept = MujocoPlant.from_chain(chain, folder=tmp_path / "mine")
    assert Path(kept.mjcf).parent == tmp_path / "mine" and (tmp_path / "mine" / "scene.xml").is_file()


def test_plant_from_mjcf_chain_uses_that_mjcf():
    shipped = so.load_irb6620()
    plant = MujocoPlant.from_chain(shipped)
    assert Path(plant.mjcf) == Path(so.irb6620_mjcf_path())
    assert np.allclose(plant.true_masses, shipped.masses, rtol=1e-9)
    with pytest.raises(SoarobotError, match=r"link 'link_1' of chain .* has mass .*changed after it was read"):
        MujocoPlant.from_chain(shipped.scaled(1.5))
    exported = MujocoPlant.from_chain(shipped.scaled(1.5).replace(source=""))
    assert np.allclose(exported.true_masses, 1.5 * shipped.masses, rtol=1e-9)
    with pytest.raises(SoarobotError, match="needs a SerialChain or a KinematicTree, got str"):
        MujocoPlant.from_chain("irb6620")
    with pytest.raises(
        SoarobotError, match=r"MujocoPlant.from_chain\(chain\) builds the plant of any chain \('irb6620'\)"
    ):
        MujocoPlant(shipped)


class Doubled(so.Controller):
    """A law of one's own written with the public hooks only: τ = 2 q_des (a test stand-in)."""

    name = "doubled"

    def torque(self, q, qd, qdd, q_des, qd_des, qdd_des):
        q, qd, q_des, qd_des, qdd_des = self.inputs(q, qd, q_des, qd_des, qdd_des)
        self.demand[:] = 2.0 * q_des / self.scale
        return self.finish(q, qd)

    def error_gains(self, q0):
        return np.full(self.n, 100.0), np.full(self.n, 20.0)

    scale = 1.0


def test_controller_public_hooks():
    irb = so.load_irb6620()
    c = Doubled(irb)
    limits = np.asarray(irb.effort_limits)
    q_des = np.array([1.0, -2.0, 0.5, 0.0, 0.1, 1e6])
    tau = c.torque([0.0] * 6, np.zeros(6), None, q_des, np.zeros(6), np.zeros(6))
    assert tau is c.tau and np.array_equal(tau[:5], 2 * q_des[:5]) and tau[5] == limits[5]
    assert c.saturated.tolist() == [False] * 5 + [True]
    with pytest.raises(SoarobotError, match=r"q_des must have shape \(6,\)"):
        c.torque(np.zeros(6), np.zeros(6), None, np.zeros(5), np.zeros(6), np.zeros(6))
    with pytest.raises(SoarobotError, match="measured q"):
        c.torque([np.nan] + [0.0] * 5, np.zeros(6), None, q_des, np.zeros(6), np.zeros(6))
    c.scale = 0.0  # a demand that is not finite, from the law itself: refused, not sent to the plant
    with (
        np.errstate(divide="ignore", invalid="ignore"),
        pytest.raises(SoarobotError, match="doubled controller: a reference or gain is not finite"),
    ):
        c.torque(np.zeros(6), np.zeros(6), None, q_des, np.zeros(6), np.zeros(6))


def test_controller_guide_example_runs_as_written(tmp_path, monkeypatch):
    """docs/writing-a-controller.md's worked example: it uses no underscore name, and prints what the page
    shows."""
    page = DOCS / "writing-a-controller.md"
    example = next(b for b in python_blocks(page) if "class FeedforwardPD" in b)
    assert not re.search(r"\._[a-z]", example), "the guide's example calls a private name"
    monkeypatch.chdir(tmp_path)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(example, str(page), "exec"), {"__name__": "guide"})
    text = page.read_text(encoding="utf-8")
    shown = text.split("Its output", 1)[1].split("```\n", 2)[1]
    assert out.getvalue() == shown

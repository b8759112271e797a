"""Control of a kinematic tree (issue 30, item 3) on Baxter from example-robot-data: the MuJoCo plant exported
from the tree (its mass matrix, bias and passive forces, hand sites = the tree's recursions and frames)."""

import dataclasses
import warnings

import mujoco
import numpy as np
import pytest

import soarobot as so
from helpers import erd_path
from soarobot.foundation.mujoco_compat import dense_mass_matrix
from soarobot.model.tree import KinematicTree
from soarobot.plant.mujoco import MujocoPlant
from soarobot.recursions import tree_dynamics as td
from soarobot.recursions.frames import frame_pose

BAXTER = "baxter_description/urdf/baxter.urdf"
TOL = 1e-10  # relative to the largest entry


@pytest.fixture(scope="module")
def baxter() -> KinematicTree:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", so.SoarobotWarning)
        return KinematicTree.from_urdf(erd_path(BAXTER), mimic_independent=True)


def random_state(tree, rng):
    lo = np.where(np.isfinite(tree.lower), tree.lower, -np.pi)
    hi = np.where(np.isfinite(tree.upper), tree.upper, np.pi)
    return rng.uniform(lo, hi), rng.uniform(-1.0, 1.0, tree.dof)


def test_mujoco_plant_of_a_tree_is_the_tree(baxter):
    plant = MujocoPlant.from_chain(baxter)
    m, d = plant.m, plant.d
    assert (m.nq, m.nv, m.nu) == (19, 19, 19)
    assert [m.joint(i).name for i in range(m.njnt)] == list(baxter.joint_names)
    # the URDF's effort limits: the MJCF's control ranges, the plant's limits (50 N·m shoulders and elbows, 15 the
    # wrists, 20 N the fingers)
    assert np.array_equal(plant.limits, baxter.effort_limits)
    assert plant.limits[baxter.joint_names.index("left_s1")] == 50.0
    assert np.array_equal(m.actuator_ctrlrange[:, 1], baxter.effort_limits)
    rng = np.random.default_rng(30)
    worst = {"M": 0.0, "bias": 0.0, "passive": 0.0, "site": 0.0}
    for _ in range(5):
        q, qd = random_state(baxter, rng)
        plant.reset(q, qd)  # mj_forward at (q, q̇)
        M, Ms = dense_mass_matrix(m, d), td.mass_matrix(baxter, q)
        # the tree's bias includes the URDF damping ⊙ q̇, which MuJoCo keeps in qfrc_passive
        bias = td.bias_forces(baxter, q, qd) - baxter.damping * qd
        worst["M"] = max(worst["M"], np.abs(M - Ms).max() / np.abs(Ms).max())
        worst["bias"] = max(worst["bias"], np.abs(d.qfrc_bias - bias).max() / np.abs(bias).max())
        worst["passive"] = max(worst["passive"], np.abs(d.qfrc_passive + baxter.damping * qd).max())
        for hand in ("left_gripper", "right_gripper"):
            site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, hand)
            T = frame_pose(baxter, q, hand)
            err = max(np.abs(d.site_xpos[site] - T[:3, 3]).max(), np.abs(d.site_xmat[site] - T[:3, :3].ravel()).max())
            worst["site"] = max(worst["site"], err)
    assert max(worst.values()) < TOL, worst


# ---------------------------------------------------------------------------------------------------------
# the tree laws: the chain's laws on a serial chain read as a tree
# ---------------------------------------------------------------------------------------------------------
def test_tree_laws_on_a_chain_are_the_chain_laws():
    from soarobot.control import AdaptiveComputedTorque, ComputedTorque, SlotineLi
    from soarobot.control.tree import TreeAdaptiveComputedTorque, TreeComputedTorque, TreeSlotineLi

    path = str(so.irb6620_urdf_path())
    chain, tree = so.SerialChain.from_urdf(path), KinematicTree.from_urdf(path)
    chain_model, tree_model = chain.scaled(1.5), tree.scaled(1.5)
    rng = np.random.default_rng(6)
    pairs = [
        (ComputedTorque(chain_model, Kp=80.0, Kv=17.0), TreeComputedTorque(tree_model, Kp=80.0, Kv=17.0)),
        (SlotineLi(chain_model, lam=8.0, gamma=300.0), TreeSlotineLi(tree_model, lam=8.0, gamma=300.0)),
        (AdaptiveComputedTorque(chain_model, gamma=300.0), TreeAdaptiveComputedTorque(tree_model, gamma=300.0)),
    ]
    worst = {}
    for ours, theirs in ((t, c) for c, t in pairs):
        q0 = rng.uniform(-1, 1, 6)
        ours.reset(q0, np.zeros(6))
        theirs.reset(q0, np.zeros(6))
        for _ in range(20):  # the adaptive law's estimates move every period, on both
            x = [rng.uniform(-1, 1, 6) for _ in range(6)]
            ours.torque(*x)
            theirs.torque(*x)
            key = ours.name
            worst[key] = max(
                worst.get(key, 0.0), np.abs(ours.demand - theirs.demand).max() / np.abs(theirs.demand).max()
            )
            if ours.phi_hat is not None:
                worst["m_hat"] = max(worst.get("m_hat", 0.0), np.abs(ours.phi_hat - theirs.phi_hat).max())
        gains = [np.asarray(a) for a in (*ours.error_gains(q0), *theirs.error_gains(q0))]
        assert np.allclose(gains[0], gains[2], rtol=1e-12) and np.allclose(gains[1], gains[3], rtol=1e-12)
    assert max(worst.values()) < 1e-12, worst


def test_tree_laws_refuse_what_is_not_a_tree_or_not_finite(baxter):
    from soarobot.control.tree import TreeComputedTorque, TreeSlotineLi

    with pytest.raises(so.SoarobotError, match="must be a KinematicTree"):
        TreeComputedTorque(so.SerialChain.from_urdf(str(so.irb6620_urdf_path())))
    law = TreeSlotineLi(baxter)
    law.reset(np.zeros(19), np.zeros(19))
    x = [np.zeros(19) for _ in range(6)]
    x[0] = np.full(19, np.nan)
    with pytest.raises(so.SoarobotError, match="measured q"):
        law.torque(*x)
    with pytest.raises(so.SoarobotError, match="Kp"):
        TreeComputedTorque(baxter, Kp=-1.0)


# ---------------------------------------------------------------------------------------------------------
# the dual-arm scenario: both hands on mirrored ellipses, the model's masses wrong
# ---------------------------------------------------------------------------------------------------------
DURATION = 8.0  # two turns of the 4 s ellipse


@pytest.fixture(scope="module")
def dual_arm():
    from soarobot.simulation.dual_arm import dual_arm_ellipses

    return dual_arm_ellipses(erd_path(BAXTER), DURATION)


@pytest.fixture(scope="module")
def runs(dual_arm):
    from soarobot.simulation.dual_arm import run_dual_arm

    cases = [("ctc", 1.0), ("ctc", 1.5), ("slotine-li", 1.5), ("act", 1.5), ("ctc", 0.7), ("slotine-li", 0.7)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", so.SoarobotWarning)  # the start's saturation, asserted below
        return {case: run_dual_arm(dual_arm, *case) for case in cases}


def test_the_hands_trace_mirrored_ellipses_within_the_joint_ranges(dual_arm, runs):
    from soarobot.simulation.dual_arm import reflection

    tree, S = dual_arm.tree, reflection((0.0, 1.0, 0.0))
    run = runs[("ctc", 1.0)]
    left, right = run.frame_des
    # the right hand's desired pose is the left's reflected about the sagittal plane, all along the run
    assert np.abs(right[:, :3, 3] - left[:, :3, 3] @ S).max() < 1e-9
    assert np.abs(right[:, :3, :3] - S @ left[:, :3, :3] @ S).max() < 1e-9
    # the left hand's desired positions are the ellipse's (IK per arm, mapped onto the tree by joint name)
    ellipse = dual_arm.trajectory.parts[0][0]
    assert np.abs(left[:, :3, 3] - ellipse.tip_target(run.result.time)[:, :3, 3]).max() < 1e-6
    Q = run.result.q_des
    assert (Q >= tree.lower - 1e-12).all() and (Q <= tree.upper + 1e-12).all()
    # the head and the fingers are held still, the fingers a quarter open (off their stops at 0)
    held = [tree.joint_names.index(j) for j in ("head_pan", "l_gripper_l_finger_joint", "r_gripper_r_finger_joint")]
    assert np.ptp(Q[:, held], axis=0).max() == 0.0
    assert Q[0, held].tolist() == pytest.approx([0.0, 0.0208333 / 4, -0.0208333 / 4], abs=1e-6)


def test_computed_torque_on_the_whole_tree(runs):
    m = runs[("ctc", 1.0)].task_metrics()
    assert m["all"]["max"] < 2e-5  # the exact model: measured 6e-6 m
    # the URDF's 50 N·m at the shoulders (s1) clip the wrong models' first periods only: measured 1.8 % of the
    # periods (×1.5), none with the exact model or ×0.7
    saturated = {case: run.result.saturated.any(axis=1).mean() for case, run in runs.items() if case[0] == "ctc"}
    assert saturated[("ctc", 1.0)] == 0.0 and saturated[("ctc", 0.7)] == 0.0
    assert 0.0 < saturated[("ctc", 1.5)] < 0.03 and not runs[("ctc", 1.5)].result.saturated[4000:].any()
    for factor, measured in ((1.5, 0.0375), (0.7, 0.0466)):
        # the wrong masses leave a bounded error (gravity's share over K_p): measured 37.5 mm (×1.5), 46.6 mm (×0.7)
        m = runs[("ctc", factor)].task_metrics()["all"]
        assert 0.5 * measured < m["max_second_half"] < 1.3 * measured, (factor, m)


def test_slotine_li_on_the_tree_removes_the_wrong_masses_error(dual_arm, runs):
    for factor in (1.5, 0.7):
        ctc = runs[("ctc", factor)].task_metrics()["all"]
        adaptive = runs[("slotine-li", factor)]
        sl = adaptive.task_metrics()["all"]
        # measured: RMS over the second half 0.120 mm (×1.5) and 0.073 mm (×0.7), against 36.8 and 45.8 mm; the
        # torque saturates at the shoulders' 50 N·m in the first periods only (0.2 % and 0.5 % of the periods)
        assert sl["rms_second_half"] < 4e-4, (factor, sl)
        assert ctc["rms_second_half"] > 50 * sl["rms_second_half"], (factor, ctc, sl)
        # every held joint stays put: the head and the fingers
        e = adaptive.result.error[len(adaptive.result.time) // 2 :]
        held = [dual_arm.tree.joint_names.index(j) for j in ("head_pan", "l_gripper_l_finger_joint")]
        assert np.abs(e[:, held]).max() < 1e-3


def test_craigs_law_on_the_tree_removes_the_wrong_masses_error(runs):
    ctc = runs[("ctc", 1.5)].task_metrics()["all"]
    act = runs[("act", 1.5)]
    m = act.task_metrics()["all"]
    # measured: 0.36 mm RMS over the second half (left 0.40, right 0.32), against computed torque's 36.8 mm
    assert m["rms_second_half"] < 1e-3 and ctc["rms_second_half"] > 50 * m["rms_second_half"], m
    assert (
        act.result.config["controller"]["type"] == "tree-act" and act.result.config["plant"]["acceleration"] == "ideal"
    )


def test_the_mujoco_plant_and_the_soa_plant_of_the_tree_agree_in_closed_loop(dual_arm):
    from soarobot.plant.tree import TreeSoaPlant
    from soarobot.simulation.dual_arm import run_dual_arm

    short = dataclasses.replace(dual_arm, duration=2.0)
    for law in ("ctc", "act", "slotine-li"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", so.SoarobotWarning)  # the start's saturation
            mj, soa = (run_dual_arm(short, law, 1.5, plant=p) for p in ("mujoco", "soa"))
        # the same dynamics (to 1e-15) under the same classical RK4: measured 3e-16 rad over 2 s
        assert np.abs(mj.result.q - soa.result.q).max() < 1e-12, law
        assert np.abs(mj.frame - soa.frame).max() < 1e-12, law
    with pytest.raises(so.SoarobotError, match="needs a KinematicTree"):
        TreeSoaPlant(so.SerialChain.from_urdf(str(so.irb6620_urdf_path())))
    from soarobot.control.tree import TreeComputedTorque
    from soarobot.simulation.tree import simulate_tree

    plant = TreeSoaPlant(dual_arm.tree)
    with pytest.raises(so.SoarobotError, match="frame 'left_hand_typo' is not a link of tree 'baxter'"):
        simulate_tree(TreeComputedTorque(dual_arm.tree), dual_arm.trajectory, plant, 0.1, frames=["left_hand_typo"])
    # the desired motion is checked as a chain's: a held finger outside its range is refused, named
    from soarobot.control.tree import BranchTrajectory

    hold = dual_arm.trajectory.hold.copy()
    hold[dual_arm.tree.joint_names.index("l_gripper_l_finger_joint")] = -0.01
    bad = BranchTrajectory(dual_arm.tree, [], hold=hold)
    with pytest.raises(so.SoarobotError, match="leaves the range of joint 'l_gripper_l_finger_joint' at t = 0.000 s"):
        simulate_tree(TreeComputedTorque(dual_arm.tree), bad, plant, 0.1)


# ---------------------------------------------------------------------------------------------------------
# soarobot simulate --trajectory dual-ellipse, and its video
# ---------------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def tree_run_dir(tmp_path_factory):
    from soarobot.cli import main

    out = tmp_path_factory.mktemp("tree") / "run"
    argv = ["simulate", "--robot", erd_path(BAXTER), "--trajectory", "dual-ellipse", "--controller", "slotine-li"]
    argv += ["--hands", "left_gripper", "right_gripper"]
    assert main([*argv, "--mass-factor", "1.5", "--duration", "1", "--out", str(out), "-q"]) == 0
    return out


def test_simulate_runs_the_dual_arm_scenario(tree_run_dir, capsys):
    import json

    from soarobot.cli import main

    config = json.loads((tree_run_dir / "config.json").read_text())
    metrics = json.loads((tree_run_dir / "metrics.json").read_text())
    assert len(config["joint_names"]) == 19 and config["frames"] == ["left_gripper", "right_gripper"]
    assert config["plant"]["mjcf"].endswith("model/baxter.xml")
    for hand in ("left_gripper", "right_gripper"):
        assert 0 < metrics["frames"][hand]["max"] < 2e-3  # the adaptation's first second: measured 0.5 mm
    assert np.load(tree_run_dir / "results.npz")["q"].shape == (1000, 19)
    # the chain's options that a tree does not take are named
    base = ["simulate", "--robot", "baxter", "--trajectory", "dual-ellipse", "--duration", "0.1"]
    for extra, named in (
        (["--plant-preset", "industrial"], "--plant-preset"),
        (["--controller", "pdg"], "--controller pdg"),
    ):
        assert main([*base, *extra, "--out", str(tree_run_dir.parent / "refused")]) == 2
        assert f"{named} do not apply to --trajectory dual-ellipse" in capsys.readouterr().err
    assert not (tree_run_dir.parent / "refused").exists()
    soa = tree_run_dir.parent / "soa"
    assert main([*base, "--plant", "soa", "--out", str(soa), "-q"]) == 0
    assert json.loads((soa / "config.json").read_text())["plant"]["type"] == "soa"
    assert not (soa / "model").exists()  # no MJCF for the SOA plant
    assert main(["simulate", "--hands", "a", "b", "--out", str(tree_run_dir.parent / "refused")]) == 2
    assert "--hands applies to --trajectory dual-ellipse" in capsys.readouterr().err
    assert main(["simulate", "--robot", "baxter", "--out", str(tree_run_dir.parent / "refused")]) == 2
    assert "robot 'baxter' (example-robot-data's) is a tree: it runs with --trajectory dual-ellipse" in (
        capsys.readouterr().err
    )


def test_the_video_shows_both_arms(tree_run_dir):
    from soarobot import render

    try:
        render.gl_backend()
    except so.SoarobotError as e:
        pytest.skip(f"no OpenGL backend for offscreen rendering: {e}")
    # from the front (azimuth 180): the left arm on the picture's right, the right arm on its left
    img = list(render.frames(tree_run_dir, fps=2, width=320, height=240, overlay=False, azimuth=180, elevation=-10))[-1]
    orange = (img[..., 0] > 180) & (img[..., 1] > 60) & (img[..., 1] < 150) & (img[..., 2] < 60)
    left_third, right_third = orange[:, :107].sum(), orange[:, 213:].sum()
    assert left_third > 400 and right_third > 400, (left_third, right_third)  # measured 972 and 1238
    # and each hand its desired path (green), the right hand's from its MJCF site (render.replay._more_tips)
    r, g, b = (img[..., k].astype(int) for k in range(3))
    green = (g > 150) & (g > r + 60) & (g > b + 60)
    assert green[:, :107].sum() > 10 and green[:, 213:].sum() > 10, (green[:, :107].sum(), green[:, 213:].sum())


def test_the_html_page_draws_both_hands_paths(tree_run_dir, tmp_path):
    import os

    from soarobot.cli import main
    from test_render_html import CHROMIUM, CHROMIUM_ARGS

    out = tmp_path / "run.html"
    assert main(["animate", str(tree_run_dir), "--html", str(out), "-q"]) == 0
    if not os.path.exists(CHROMIUM):
        pytest.skip(f"no {CHROMIUM}")
    sync_playwright = pytest.importorskip("playwright.sync_api").sync_playwright
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={"width": 1280, "height": 720}, device_scale_factor=1)
        errors = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(out.as_uri())
        page.wait_for_function("window.soarobot && window.soarobot.drawn > 0", timeout=60_000)
        # the bodies' origins, then the left hand's desired and actual balls, then the right hand's
        first = np.array(page.evaluate("window.soarobot.project()"))
        page.evaluate("window.soarobot.setTime(0.98)")
        last = np.array(page.evaluate("window.soarobot.project()"))
        box = page.locator("#viewport").bounding_box()
        browser.close()
    assert errors == []
    left, right = first[-4], first[-2]
    assert abs(left[0] - right[0]) > 100  # the two hands' desired points, far apart across the picture
    for x, y in first[-4:]:
        assert box["x"] <= x <= box["x"] + box["width"] and box["y"] <= y <= box["y"] + box["height"]
    assert np.abs(last[-2] - first[-2]).max() > 5  # the right hand's ball moves along its path

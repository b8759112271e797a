"""soarobot animate --html: one self-contained page, checked in a real browser (Debian's headless Chromium,
driven by Playwright): the robot is drawn where its forward kinematics puts it, the scrubber moves it, the
plots' cursor follows, and the page asks for nothing over the network."""

from __future__ import annotations

import io
import json
import math
import os
import re
import shutil

import numpy as np
import pytest

from soarobot import render
from soarobot.cli import main
from soarobot.foundation.errors import SoarobotError

CHROMIUM = "/usr/bin/chromium"
# As root in a sandbox without a GPU: no sandbox, WebGL on SwiftShader (ANGLE's CPU renderer), and none of
# Chromium's own background connections (the machine's network is closed to them).
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
BACKGROUND = np.array([0xEE, 0xF0, 0xF3])  # the 3D view's background, #eef0f3 in replay.js


def missing(reason: str):
    """Skip when the browser is missing here; under CI (CI=true, where .ci/run installs Chromium and the test
    extra brings Playwright) fail instead, so the page is never left untested there."""
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(f"CI=true but {reason}")
    pytest.skip(reason)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    from soarobot.simulation.scenario import run_scenario

    out = tmp_path_factory.mktemp("html") / "run"
    # one second of the tip ellipse, model 1.5x too heavy: the arm turns visibly, the tip leaves the path
    run_scenario("ctc", "ellipse", 1.5, 1.0).save(out)
    return out


@pytest.fixture(scope="module")
def browser():
    if not os.path.exists(CHROMIUM):
        missing(f"no {CHROMIUM} (apt-get install chromium)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        missing("Playwright is not installed (it is in the test extra)")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield b
        b.close()


def _open(browser, path):
    """A 1280x720 page at ``path``, loaded and drawn once; returns (page, requests, errors)."""
    page = browser.new_page(viewport={"width": 1280, "height": 720}, device_scale_factor=1)
    requests, errors = [], []
    page.on("request", lambda r: requests.append(r.url))
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(path.as_uri())
    page.wait_for_function("window.soarobot && window.soarobot.drawn > 0", timeout=60_000)
    return page, requests, errors


def _view(page) -> np.ndarray:
    """The 3D view as an RGB array (a screenshot of its element)."""
    from PIL import Image

    png = page.locator("#viewport").screenshot()
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)


def _robot_pixels(img: np.ndarray) -> np.ndarray:
    """Pixels that are neither the background nor the grey floor grid: coloured (the orange links, the
    trails), or much darker than the grid (the dark grey motor housings)."""
    spread = img.max(axis=2) - img.min(axis=2)
    off = np.abs(img - BACKGROUND).max(axis=2)
    return (off > 40) & ((spread > 60) | (img.max(axis=2) < 130))


def _bbox(page, pad: int) -> tuple[slice, slice]:
    """Rows and columns of the 3D view that hold every body origin and both tips (projected by the page's own
    camera), widened by ``pad`` pixels."""
    pts = np.array(page.evaluate("window.soarobot.project()"))
    box = page.locator("#viewport").bounding_box()
    x, y = pts[:, 0] - box["x"], pts[:, 1] - box["y"]
    rows = slice(max(0, int(y.min()) - pad), min(int(box["height"]), int(math.ceil(y.max())) + pad))
    cols = slice(max(0, int(x.min()) - pad), min(int(box["width"]), int(math.ceil(x.max())) + pad))
    return rows, cols


def test_page_draws_the_robot_and_the_scrubber_moves_it(browser, run_dir, tmp_path, capsys):
    out = tmp_path / "run.html"
    assert main(["animate", str(run_dir), "--html", str(out)]) == 0
    samples = np.load(run_dir / "results.npz")["time"]
    frames = int(math.floor((samples[-1] - samples[0]) * 50 + 1e-9)) + 1
    assert frames == 50
    said = capsys.readouterr().out
    assert re.fullmatch(rf"wrote {re.escape(str(out))}: 1 run, {frames} frames, \d+\.\d MB\n", said)
    assert 0.9e6 < out.stat().st_size < 3e6  # three.js and uPlot inlined (~1.0 MB), one second of run

    page, requests, errors = _open(browser, out)
    assert page.evaluate("window.soarobot.webgl") is True
    assert errors == []
    # the page is self-contained: the only URL ever asked for is the file itself
    assert {u for u in requests if not u.startswith("data:")} == {out.as_uri()}
    assert page.text_content("#time") == f"t = 0.00 s of {(frames - 1) / 50:.2f} s"
    assert page.evaluate("window.soarobot.frame") == 0

    first = _view(page)
    rows, cols = _bbox(page, pad=40)
    robot = _robot_pixels(first)
    inside = robot[rows, cols].sum()
    # the robot is drawn, and where the kinematics puts it: a good share of its box is robot, and nearly
    # every robot pixel is in that box
    assert inside > 0.08 * robot[rows, cols].size and inside > 3000
    assert inside > 0.9 * robot.sum()
    cursor0 = page.evaluate("parseFloat(document.querySelector('.cursor').style.left)")
    tips0 = np.array(page.evaluate("window.soarobot.project()"))

    # the scrubber to the end, as a user's drag would (its input event)
    page.evaluate("""() => { const s = document.getElementById('scrubber');
                             s.value = s.max; s.dispatchEvent(new Event('input')); }""")
    page.wait_for_function(f"window.soarobot.frame === {frames - 1}")
    page.wait_for_timeout(200)  # the next animation frame draws it
    assert page.text_content("#time") == f"t = {(frames - 1) / 50:.2f} s of {(frames - 1) / 50:.2f} s"
    last = _view(page)
    changed = (np.abs(last - first).max(axis=2) > 40).sum()
    assert changed > 2000  # the picture changed: the arm moved
    tips1 = np.array(page.evaluate("window.soarobot.project()"))
    assert np.abs(tips1 - tips0).max() > 20  # by more than 20 pixels somewhere on the screen
    rows, cols = _bbox(page, pad=40)
    robot = _robot_pixels(last)
    assert robot[rows, cols].sum() > 0.9 * robot.sum()  # and it is drawn where it now is
    cursor1 = page.evaluate("parseFloat(document.querySelector('.cursor').style.left)")
    assert cursor1 > cursor0 + 200  # the plots' time cursor followed, across most of the plot

    # a click on a plot moves the replay to the time under the mouse
    over = page.locator(".u-over").first.bounding_box()
    page.mouse.click(over["x"] + 0.25 * over["width"], over["y"] + over["height"] / 2)
    t_plot = page.evaluate("window.soarobot.time")
    assert t_plot == pytest.approx(0.25 * samples[-1], abs=0.03)

    # play runs the clock forward (at a quarter of real time, so that it cannot loop back to the start
    # while a slow software renderer answers)
    page.select_option("#speed", "0.25")
    page.click("#play")
    assert page.text_content("#play") == "Pause"
    page.wait_for_timeout(400)
    assert t_plot + 0.05 < page.evaluate("window.soarobot.time") < samples[-1]
    page.click("#play")
    assert page.text_content("#play") == "Play"
    assert errors == []
    page.screenshot(path=str(tmp_path / "page.png"))
    page.close()


def test_study_page_has_a_run_selector(browser, run_dir, tmp_path):
    study = tmp_path / "study"
    for name in ("scenario/ctc", "scenario/slow"):
        shutil.copytree(run_dir, study / name)
    (study / "summary.json").write_text("{}")
    page_file = tmp_path / "study.html"
    p = render.write_html(study, page_file, speed=0.5)
    assert (p.runs, p.frames, p.model_changed) == (2, 100, [])
    page, requests, errors = _open(browser, page_file)
    options = page.eval_on_selector_all("#run option", "os => os.map(o => o.textContent)")
    assert options == ["scenario/ctc", "scenario/slow"]
    assert page.input_value("#speed") == "0.5"
    page.evaluate("window.soarobot.setTime(0.5)")
    page.select_option("#run", index=1)
    assert page.evaluate("window.soarobot.time") == pytest.approx(0.5)  # the time is kept across runs
    assert page.text_content("#title") == "irb6620, ctc, ellipse, model masses x1.5"
    assert errors == [] and {u for u in requests if not u.startswith("data:")} == {page_file.as_uri()}
    page.close()


def test_page_data_and_refusals(run_dir, tmp_path, capsys):
    out = tmp_path / "p.html"
    p = render.write_html(run_dir, out, fps=10)
    assert p.frames == 10 and p.runs == 1 and out.stat().st_size == p.size
    html = out.read_text()
    data = json.loads(
        re.search(r'<script type="application/json" id="soarobot-data">(.*?)</script>', html, re.S)
        .group(1)
        .replace("<\\/", "</")
    )
    run = data["runs"][0]
    scene = data["scenes"][run["scene"]]
    # the IRB 6620's visual geoms: 13 primitives (cylinders and capsules) on its 7 moving bodies, no mesh
    assert len(scene["geoms"]) == 13 and scene["meshes"] == [] and scene["nbody"] == 8
    assert sorted({g["kind"] for g in scene["geoms"]}) == ["capsule", "cylinder"]
    # the stored poses are MuJoCo's forward kinematics of the recorded q: the tip body at the last frame
    import base64

    import mujoco

    replay = render.load_replay(run_dir)
    pos = np.frombuffer(base64.b64decode(run["pos"]), np.float32).reshape(10, 8, 3)
    d = mujoco.MjData(replay.model)
    d.qpos[replay.qpos_adr] = replay.state_at(0.9)[0]
    mujoco.mj_kinematics(replay.model, d)
    assert np.abs(pos[9] - d.xpos).max() < 1e-6
    assert [pl["title"] for pl in run["plots"]] == [
        "joint error e = q_d − q [deg]",
        "tip position error [mm]",
        "torque τ [N·m]",
    ]
    with pytest.raises(SoarobotError, match="exists; pass --force"):
        render.write_html(run_dir, out)
    with pytest.raises(SoarobotError, match="must end in .html"):
        render.write_html(run_dir, tmp_path / "p.htm5")
    (tmp_path / "empty").mkdir()
    with pytest.raises(SoarobotError, match="holds no run folder"):
        render.write_html(tmp_path / "empty", tmp_path / "q.html")
    with pytest.raises(SoarobotError, match="fps must be between 1 and 240"):
        render.write_html(run_dir, tmp_path / "q.html", fps=0)
    assert main(["-q", "animate", str(run_dir), "--html", str(tmp_path / "q.html"), "--width", "320"]) == 2
    assert "--width is for a video" in capsys.readouterr().err
    with pytest.raises(SystemExit) as usage:  # argparse's usage error: one line, exit 2
        main(["-q", "animate", str(run_dir), "--html", str(tmp_path / "q.html"), "--out", "v.mp4"])
    assert usage.value.code == 2
    assert "not allowed with argument" in capsys.readouterr().err
    assert not (tmp_path / "q.html").exists()


def test_meshes_and_capsules_for_bare_links(browser, run_dir, tmp_path):
    """A model whose link_6 is a mesh (an STL, blue) and whose other links have no visual geom: the mesh goes into
    the page as MuJoCo compiled it and is drawn; each other link becomes a grey capsule from its origin to its
    child's (link_3: to link_4's), and nothing else of the robot is drawn."""
    import struct

    import mujoco

    from soarobot.model.robots import irb6620_mjcf_path

    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], np.float32) * 0.15
    with open(tmp_path / "tool.stl", "wb") as f:  # a binary STL tetrahedron
        f.write(b"\0" * 80 + struct.pack("<I", 4))
        for a, b, c in [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]:
            f.write(struct.pack("<12fH", 0, 0, 0, *v[a], *v[b], *v[c], 0))
    xml = irb6620_mjcf_path().read_text()
    xml = re.sub(
        r'(<body name="link_6".*?)<geom class="visual"[^>]*/>',
        r'\1<geom class="visual" type="mesh" mesh="tool" rgba="0.1 0.3 0.95 1"/>',
        xml,
        flags=re.S,
    )
    xml = re.sub(r'\s*<geom class="visual" type="(cylinder|capsule)"[^>]*/>', "", xml)
    xml = xml.replace("<worldbody>", '<asset><mesh name="tool" file="tool.stl"/></asset>\n  <worldbody>')
    mjcf = tmp_path / "irb6620-mesh.xml"
    mjcf.write_text(xml)
    model = mujoco.MjModel.from_xml_path(str(mjcf))
    assert model.nmesh == 1

    out = tmp_path / "mesh.html"
    render.write_html(run_dir, out, mjcf=mjcf, fps=5)
    data = json.loads(
        re.search(r'id="soarobot-data">(.*?)</script>', out.read_text(), re.S).group(1).replace("<\\/", "</")
    )
    scene = data["scenes"][0]
    import base64

    (mesh,) = scene["meshes"]
    verts = np.frombuffer(base64.b64decode(mesh["vert"]), np.float32).reshape(-1, 3)
    faces = np.frombuffer(base64.b64decode(mesh["face"]), np.uint32).reshape(-1, 3)
    assert np.array_equal(verts, model.mesh_vert) and np.array_equal(faces, model.mesh_face) and len(faces) == 4
    link3 = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "link_3")
    assert [ln for ln in scene["links"] if ln["body"] == link3] == [
        {
            "body": link3,
            "to": [0.0, 0.0, 0.2],
            "radius": pytest.approx(0.03 * np.linalg.norm(model.body_pos[1:], axis=1).sum()),
        }
    ]
    assert [(g["body"], g["kind"]) for g in scene["geoms"]] == [(model.nbody - 1, "mesh")]
    assert sorted(ln["body"] for ln in scene["links"]) == list(range(1, model.nbody - 1))

    page, _, errors = _open(browser, out)
    page.screenshot(path=str(tmp_path / "mesh.png"))
    img = _view(page)
    blue = (img[..., 2] > 150) & (img[..., 2] > img[..., 0] + 60) & (img[..., 2] > img[..., 1] + 40)
    assert blue.sum() > 100  # the mesh is drawn
    rows, cols = _bbox(page, pad=40)
    assert blue[rows, cols].sum() > 0.95 * blue.sum()  # where the last body is
    # the capsules: neither background nor floor grid nor blue, inside the robot's box; no orange anywhere
    robot = (np.abs(img - BACKGROUND).max(axis=2) > 40) & ~blue & (img.max(axis=2) < 200)
    robot[-40:, :300] = False  # the legend's text
    assert robot[rows, cols].sum() > 2000 and robot[rows, cols].sum() > 0.9 * robot.sum()
    orange = (img[..., 0] > 180) & (img[..., 1] > 60) & (img[..., 1] < 150) & (img[..., 2] < 60)
    assert orange.sum() == 0
    assert errors == []
    page.close()

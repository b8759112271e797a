"""soarobot animate / view: offscreen video of a run with the desired (green) and actual (red) tip paths."""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

from soarobot import render
from soarobot.cli import main
from soarobot.foundation.errors import SoarobotError


def missing(reason: str):
    """Skip a test whose backend is missing here; under CI (CI=true) the backends are installed, so a missing
    one fails the test instead of letting the area go untested."""
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(f"CI=true but {reason}")
    pytest.skip(reason)


@pytest.fixture(scope="module")
def ffmpeg():
    """imageio-ffmpeg (and imageio), for the tests that write or read video."""
    try:
        import imageio  # noqa: F401
        import imageio_ffmpeg
    except ImportError:
        missing("video needs the 'video' extra (imageio-ffmpeg)")
    return imageio_ffmpeg


@pytest.fixture(scope="module")
def backend():
    """The OpenGL backend, for the tests that render."""
    try:
        return render.gl_backend()
    except SoarobotError as e:
        missing(f"no OpenGL backend for offscreen rendering: {e}")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    from soarobot.simulation.scenario import run_scenario

    out = tmp_path_factory.mktemp("render") / "run"
    # half the tip ellipse with a model 1.5x too heavy: the actual tip leaves the desired path visibly
    run_scenario("ctc", "ellipse", 1.5, 2.0).save(out)
    return out


def test_animate_mp4_has_the_expected_frames(backend, ffmpeg, run_dir, tmp_path, capsys):
    out = tmp_path / "run.mp4"
    assert main(["animate", str(run_dir), "--out", str(out), "--fps", "10", "--width", "160", "--height", "120"]) == 0
    captured = capsys.readouterr()
    assert "frames 100.0 %" in captured.err  # progress
    assert f"wrote {out}: 20 frames, 160x120 at 10 fps" in captured.out
    assert out.stat().st_size > 1000
    n, secs = ffmpeg.count_frames_and_secs(str(out))
    assert n == render.frame_count(2.0, 10, 1.0) == 20 and secs == pytest.approx(2.0)
    assert [p.name for p in tmp_path.iterdir()] == ["run.mp4"]  # the temporary file was renamed
    assert main(["animate", str(run_dir), "--out", str(out)]) == 2  # refused without --force
    assert "exists" in capsys.readouterr().err
    assert "mujoco.viewer" not in sys.modules  # the batch path never loads the interactive viewer


def test_animate_gif_with_speed(backend, ffmpeg, run_dir, tmp_path):
    import imageio.v3 as iio

    a = render.animate(run_dir, tmp_path / "run.gif", fps=4, width=96, height=64, speed=2.0)
    assert a.frames == 4 and a.backend == backend and not a.model_changed
    images = iio.imread(tmp_path / "run.gif", index=None)
    assert images.shape[:3] == (4, 64, 96)


def _colour_pixels(img):
    r, g, b = (img[..., k].astype(int) for k in range(3))
    green = (g > 150) & (g > r + 60) & (g > b + 60)
    red = (r > 120) & (g < 50) & (b < 50)  # the arm's orange has g > 100
    return int(green.sum()), int(red.sum())


def test_frames_show_the_robot_and_both_trails(backend, run_dir):
    imgs = list(render.frames(run_dir, fps=2, width=320, height=240, overlay=False))
    assert len(imgs) == 4 and imgs[0].shape == (240, 320, 3) and imgs[0].dtype == np.uint8
    first, last = _colour_pixels(imgs[0]), _colour_pixels(imgs[-1])
    assert last[0] > 40 and last[1] > 20  # green desired path and red actual trace drawn
    assert last[0] > first[0] and last[1] > first[1]  # the trails grow with time
    robot = (imgs[-1][..., 0] > 180) & (imgs[-1][..., 1] > 60) & (imgs[-1][..., 1] < 150) & (imgs[-1][..., 2] < 60)
    assert robot.sum() > 2000  # the orange arm fills a good part of the picture
    plain = next(render.frames(run_dir, fps=2, width=320, height=240))
    assert not np.array_equal(plain, imgs[0])  # the overlay writes text


def test_changed_model_is_reported(run_dir, tmp_path):
    import shutil

    from soarobot.model.robots import irb6620_mjcf_path

    copy = tmp_path / "run"
    shutil.copytree(run_dir, copy)
    mjcf = tmp_path / "irb6620.xml"
    mjcf.write_text(irb6620_mjcf_path().read_text())
    cfg = (copy / "run.json").read_text().replace(str(os.path.abspath(irb6620_mjcf_path())), str(mjcf))
    (copy / "run.json").write_text(cfg)
    assert not render.load_replay(copy, mjcf=mjcf).changed_files
    mjcf.write_text(mjcf.read_text().replace('rgba="0.93 0.45 0.1 1"', 'rgba="0.2 0.45 0.9 1"'))
    assert render.load_replay(copy, mjcf=mjcf).changed_files == [str(mjcf)]


def test_no_gl_backend_is_a_clear_error(run_dir, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(render.backend, "_backend", None)
    monkeypatch.setattr(render.backend, "_probe", lambda b: f"{b} library not found")
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    assert main(["-q", "animate", str(run_dir), "--out", str(tmp_path / "v.mp4")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "no OpenGL backend for offscreen rendering works (egl: egl library not found; osmesa: " in err
    monkeypatch.setenv("MUJOCO_GL", "glfw")
    with pytest.raises(SoarobotError, match="MUJOCO_GL='glfw' cannot render offscreen"):
        render.gl_backend()
    assert not (tmp_path / "v.mp4").exists()


def test_bad_settings_are_refused(run_dir, tmp_path):
    with pytest.raises(SoarobotError, match="must end in .mp4 or .gif"):
        render.animate(run_dir, tmp_path / "v.avi")
    with pytest.raises(SoarobotError, match="even"):
        render.animate(run_dir, tmp_path / "v.mp4", width=321)
    with pytest.raises(SoarobotError, match="speed"):
        render.animate(run_dir, tmp_path / "v.mp4", speed=0)
    with pytest.raises(SoarobotError, match="not a run folder"):  # animate reads the run after finding a backend
        render.load_replay(tmp_path)


def test_view_without_display_says_so(run_dir, monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    assert main(["view", str(run_dir)]) == 2
    err = capsys.readouterr().err
    assert "no display" in err and "soarobot animate" in err


def test_relative_mjcf_is_found_from_another_folder(tmp_path, monkeypatch):
    from soarobot.model.robots import irb6620_mjcf_path

    work = tmp_path / "work"
    (work / "model").mkdir(parents=True)
    (work / "model" / "robot.xml").write_text(irb6620_mjcf_path().read_text())
    monkeypatch.chdir(work)
    assert (
        main(["-q", "simulate", "--duration", "0.1", "--mjcf", "model/robot.xml", "--out", "run", "--no-figures"]) == 0
    )
    monkeypatch.chdir(tmp_path)  # the run recorded "model/robot.xml" relative to work/
    assert render.load_replay(work / "run").mjcf == str(work / "model" / "robot.xml")


def test_a_backend_asked_for_is_the_only_one_tried(monkeypatch):
    tried = []
    monkeypatch.setattr(render.backend, "_backend", None)
    monkeypatch.setattr(render.backend, "_probe", lambda b: tried.append(b) or "cannot open display")
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    with pytest.raises(SoarobotError, match="MUJOCO_GL=osmesa does not work here .cannot open display.; unset"):
        render.gl_backend()
    assert tried == ["osmesa"]


def test_the_overlay_fits_small_frames():
    """The overlay's font follows the frame's height, and the run's label is broken at commas into lines that
    fit beside the time (a 320×240 GIF clipped it at the font of 640×480)."""
    from soarobot.render.video import _font_scale, _wrapped

    assert [_font_scale(h) for h in (240, 480, 960)] == [50, 100, 150]
    label = "irb6620, ctc, ellipse, model masses x1.5, noise (1e-05, 0.001, 0)"
    for width, height in ((320, 240), (640, 480), (1280, 960)):
        scale = _font_scale(height)
        lines = _wrapped(label, width, scale).split("\n")
        assert ", ".join(line.rstrip(",") for line in lines) == label
        assert all(len(line) * 0.11 * scale <= 0.65 * width or ", " not in line for line in lines)
    assert len(_wrapped(label, 320, 50).split("\n")) > 1 and _wrapped(label, 1280, 150).count("\n") <= 1

"""MuJoCo's interactive viewer playing a replay (needs a display; ``mujoco.viewer`` is imported only here)."""

from __future__ import annotations

import math
import os
import sys

from ..foundation.errors import SoarobotError
from .backend import BACKENDS
from .replay import load_replay, read_record
from .video import Scene


def _display_problem() -> str | None:
    """Why no window can be opened here, or None."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return "no display (neither DISPLAY nor WAYLAND_DISPLAY is set)"
    if os.environ.get("MUJOCO_GL", "").lower() in BACKENDS:
        return f"MUJOCO_GL={os.environ['MUJOCO_GL']} selects an offscreen backend; unset it for the viewer"
    return _glfw_problem()


def _glfw_problem() -> str | None:
    """Why GLFW (the viewer's window library) cannot start here, or None. Asked before the viewer starts,
    because the viewer itself ends the whole process (MuJoCo's fatal error, exit 1) when GLFW fails."""
    import warnings

    try:
        import glfw
    except ImportError as e:
        return f"GLFW is not available ({e})"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ok = glfw.init()
    if ok:
        return None
    said = "; ".join(" ".join(str(w.message).split()) for w in caught) or "glfw.init() failed"
    return f"GLFW cannot start on display {os.environ.get('DISPLAY') or os.environ.get('WAYLAND_DISPLAY')!r}: {said}"


def view(run_dir, *, speed: float = 1.0, mjcf=None, loop: bool = True) -> None:
    """Play a run in MuJoCo's interactive viewer at ``speed`` times real time (looping unless ``loop`` is
    False) until the window is closed. Needs a display; on macOS run it under ``mjpython``."""
    import time

    record = read_record(run_dir)  # a bad folder is refused before the display is looked at
    why = _display_problem()
    if why is not None:
        raise SoarobotError(
            f"cannot open the viewer: {why}. Render a video instead: "
            f"soarobot animate {os.fspath(run_dir)} --out run.mp4"
        )
    if not (math.isfinite(speed) and speed > 0):
        raise SoarobotError(f"speed must be a finite number > 0 (1 = real time), got {speed}")
    replay = load_replay(run_dir, mjcf, record=record)
    import mujoco
    import mujoco.viewer

    fps = 60.0
    drawing = Scene(replay, fps, speed)
    with mujoco.viewer.launch_passive(replay.model, drawing.data) as v:
        v.cam.lookat[:], v.cam.distance = drawing.camera.lookat, drawing.camera.distance
        v.cam.azimuth, v.cam.elevation = drawing.camera.azimuth, drawing.camera.elevation
        i, start = 0, time.perf_counter()
        while v.is_running():
            with v.lock():
                drawing.pose(i)
                v.user_scn.ngeom = 0
                drawing.add_trails(i, v.user_scn)
            v.sync()
            i = int((time.perf_counter() - start) * fps)
            if i >= drawing.n_frames:
                if not loop:
                    break
                i, start = 0, time.perf_counter()
            time.sleep(1 / fps)

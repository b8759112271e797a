"""Drawing a replay: the camera, the tip trails, frames rendered offscreen, and videos encoded by ffmpeg."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from ..foundation.errors import SoarobotError
from ..foundation.runs import atomic_path
from .backend import gl_context, gl_backend
from .replay import Replay, check_output, load_replay, read_record

# The trails are drawn as capsules; more points than this per trail are thinned out evenly. With Mesa's
# software rasteriser the capsules' triangles dominate the cost of a frame, hence also the coarser
# tessellation below (16x8 instead of MuJoCo's 28x16 is not visible at video sizes) and 2048² shadows.
MAX_TRAIL_POINTS = 150
# The green trail is see-through so that the red trace inside it stays visible where the two coincide.
GREEN, GREEN_FAINT, RED = (0.1, 0.85, 0.2, 0.5), (0.1, 0.85, 0.2, 0.2), (0.9, 0.05, 0.05, 1.0)


MAX_FRAMES = 216_000  # two hours at 30 fps: more is a run's time scaled by mistake (or a tampered record)


def frame_count(duration: float, fps: float, speed: float) -> int:
    """Frames of a video of a ``duration`` s run at ``fps`` frames/s played ``speed`` times real time:
    round(duration·fps/speed), at least 1, at most MAX_FRAMES. Frame i shows run time i·speed/fps."""
    n = duration * fps / speed
    if not n <= MAX_FRAMES:  # also NaN
        raise SoarobotError(
            f"a {duration:g} s run at {fps:g} fps and speed {speed:g} would take {n:.3g} frames, "
            f"more than the {MAX_FRAMES} a video may have; raise --speed or lower --fps"
        )
    return max(1, int(round(n)))


def _check_video_settings(fps, width, height, speed) -> None:
    if not (
        isinstance(width, int)
        and isinstance(height, int)
        and 16 <= width <= 4096
        and 16 <= height <= 4096
        and width % 2 == 0
        and height % 2 == 0
    ):
        raise SoarobotError(
            f"video size {width}x{height}: width and height must be even whole numbers of pixels "
            "from 16 to 4096 (H.264 needs even sizes)"
        )
    if not (math.isfinite(fps) and 1 <= fps <= 120):
        raise SoarobotError(f"fps must be between 1 and 120, got {fps}")
    if not (math.isfinite(speed) and speed > 0):
        raise SoarobotError(f"speed must be a finite number > 0 (1 = real time), got {speed}")


def _default_azimuth(path: np.ndarray) -> float:
    """150° (MuJoCo's view from the front left), unless the desired tip path lies in a plane that is not
    horizontal: then the camera looks at that plane from the side away from the base, turned 35° so the
    arm keeps its depth, and the path is seen nearly face-on."""
    c = path - path.mean(axis=0)
    if len(path) < 3:
        return 150.0
    _, sv, vt = np.linalg.svd(c, full_matrices=False)
    normal = vt[2]
    if sv[1] <= 0 or sv[2] > 0.1 * sv[1] or abs(normal[2]) > 0.7:
        return 150.0
    outward = path.mean(axis=0)[:2]
    f = -normal[:2] * (1.0 if normal[:2] @ outward >= 0 else -1.0)
    return (math.degrees(math.atan2(f[1], f[0])) + 35.0) % 360.0


def _view_points(replay: Replay) -> np.ndarray:
    """Points the picture must hold: both tip paths and, at a dozen instants of the run, the corners of the
    box around each robot geom's bounding sphere (meshes reach well past the body origins: a wrist's
    flange, a motor housing)."""
    import mujoco

    m = replay.model
    d = mujoco.MjData(m)
    robot = np.flatnonzero((m.geom_bodyid > 0) & (m.geom_rgba[:, 3] > 0))  # the floor hangs on the world body
    pts = [replay.tip_des, replay.tip, *(p for _, des, act in getattr(replay, "more_tips", ()) for p in (des, act))]
    corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
    for k in np.linspace(0, len(replay.q) - 1, min(len(replay.q), 12)).astype(int):
        d.qpos[replay.qpos_adr] = replay.q[k]
        mujoco.mj_kinematics(m, d)
        pts.append(d.xpos[1:])
        if robot.size:
            pts.append((d.geom_xpos[robot, None, :] + m.geom_rbound[robot, None, None] * corners).reshape(-1, 3))
    return np.vstack(pts)


def _camera(replay: Replay, azimuth: float | None, elevation: float | None, aspect: float = 4 / 3):
    """A free camera that keeps the whole robot (its geoms, at a sample of the run) and both paths in view
    for the whole run, at any robot size: it looks at the centre of the box around those points from the
    least distance at which every point falls inside the view of a ``aspect`` (width / height) picture,
    with a margin that leaves the overlay's line of text at the top clear."""
    import mujoco

    m = replay.model
    pts = _view_points(replay)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    lo[2] = min(lo[2], 0.0)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = (lo + hi) / 2
    cam.azimuth = _default_azimuth(replay.tip_des) if azimuth is None else azimuth
    cam.elevation = -20.0 if elevation is None else elevation
    # MuJoCo's free camera sits at lookat − distance·forward, its axes given by azimuth and elevation
    az, el = math.radians(cam.azimuth), math.radians(cam.elevation)
    forward = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    up = np.array([-math.sin(el) * math.cos(az), -math.sin(el) * math.sin(az), math.cos(el)])
    right = np.cross(forward, up)
    rel = np.vstack([pts, [lo, hi]]) - cam.lookat
    tan_half = math.tan(math.radians(m.vis.global_.fovy) / 2)  # fovy is the vertical field of view
    half_v, half_h = 0.88 * tan_half, 0.95 * tan_half * aspect
    # a point at offset p is in view when |p·up| ≤ half_v·(distance + p·forward), and likewise across
    need = np.maximum(np.abs(rel @ up) / half_v, np.abs(rel @ right) / half_h) - rel @ forward
    cam.distance = max(float(need.max()), 1e-3 + float(np.abs(rel @ forward).max()))
    return cam


def _trail_radius(replay: Replay) -> float:
    """Trail thickness proportional to the robot's size in the picture (about 1/300 of the view)."""
    span = np.ptp(np.vstack([replay.tip_des, replay.tip, np.zeros((1, 3))]), axis=0).max()
    return float(np.clip(span / 150, 0.004, 0.03))


def _thin(idx: np.ndarray, most: int) -> np.ndarray:
    """At most ``most`` of the indices ``idx``, evenly spread, first and last kept."""
    if len(idx) <= most:
        return idx
    return idx[np.unique(np.linspace(0, len(idx) - 1, most).round().astype(int))]


class Scene:
    """The per-frame drawing: MuJoCo's own scene of the model, plus the trails added as extra geoms."""

    def __init__(self, replay: Replay, fps: float, speed: float, azimuth=None, elevation=None, aspect=4 / 3):
        import mujoco

        self.mj, self.replay = mujoco, replay
        self.n_frames = frame_count(replay.duration, fps, speed)
        self.frame_times = replay.time[0] + np.arange(self.n_frames) * speed / fps
        states = [replay.state_at(t) for t in self.frame_times]
        self.frame_q = np.array([s[0] for s in states])
        self.frame_tip = np.array([s[2] for s in states])
        self.frame_des = np.array([s[1] for s in states])
        keep = _thin(np.arange(len(replay.time)), MAX_TRAIL_POINTS)
        self.trail_time, self.des_path, self.act_path = replay.time[keep], replay.tip_des[keep], replay.tip[keep]
        # a tree's other hands: their paths on the same samples and their points at the frame times
        self.more = [
            (
                des[keep],
                act[keep],
                _rows_at(replay.time, des, self.frame_times),
                _rows_at(replay.time, act, self.frame_times),
            )
            for _, des, act in getattr(replay, "more_tips", ())
        ]
        self.radius = _trail_radius(replay)
        self.data = mujoco.MjData(replay.model)
        self.option, self.perturb = mujoco.MjvOption(), mujoco.MjvPerturb()
        self.camera = _camera(replay, azimuth, elevation, aspect)
        trails = 1 + len(self.more)
        self.scene = mujoco.MjvScene(replay.model, maxgeom=replay.model.ngeom + trails * (3 * MAX_TRAIL_POINTS + 16))

    def _geom(self, scene):
        if scene.ngeom >= scene.maxgeom:
            raise RuntimeError(f"scene full ({scene.maxgeom} geoms): the trails need more room")
        scene.ngeom += 1
        return scene.geoms[scene.ngeom - 1]

    def _polyline(self, scene, pts, radius, rgba) -> None:
        mj, rgba = self.mj, np.asarray(rgba, np.float32)
        for a, b in zip(pts[:-1], pts[1:]):
            if np.any(a != b):
                g = self._geom(scene)
                mj.mjv_initGeom(g, mj.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), np.zeros(9), rgba)
                mj.mjv_connector(g, mj.mjtGeom.mjGEOM_CAPSULE, radius, a, b)

    def _ball(self, scene, p, radius, rgba) -> None:
        self.mj.mjv_initGeom(
            self._geom(scene),
            self.mj.mjtGeom.mjGEOM_SPHERE,
            np.full(3, radius),
            np.asarray(p, float),
            np.eye(3).ravel(),
            np.asarray(rgba, np.float32),
        )

    def pose(self, i: int) -> None:
        """Put the model in frame ``i``'s configuration (positions only: nothing here needs dynamics)."""
        d = self.data
        d.qpos[self.replay.qpos_adr] = self.frame_q[i]
        self.mj.mj_kinematics(self.replay.model, d)
        self.mj.mj_camlight(self.replay.model, d)

    def add_trails(self, i: int, scene) -> None:
        """Append frame ``i``'s trails to ``scene``: the desired path ahead (faint) and behind (solid green),
        the actual tip's trace (red, thinner, drawn over the green) and a ball at each current tip point; the same
        for every other hand of a tree's run."""
        self._trail(scene, i, self.des_path, self.act_path, self.frame_des[i], self.frame_tip[i])
        for des, act, des_now, act_now in self.more:
            self._trail(scene, i, des, act, des_now[i], act_now[i])

    def _trail(self, scene, i: int, des_path, act_path, des_now, act_now) -> None:
        t, r = self.frame_times[i], self.radius
        past = self.trail_time <= t
        ahead = np.flatnonzero(~past)
        if len(ahead) and ahead[0] > 0:
            ahead = np.concatenate([[ahead[0] - 1], ahead])
        self._polyline(scene, des_path[ahead], 0.6 * r, GREEN_FAINT)
        self._polyline(scene, np.vstack([des_path[past], des_now]), r, GREEN)
        self._polyline(scene, np.vstack([act_path[past], act_now]), 0.5 * r, RED)
        self._ball(scene, des_now, 2.2 * r, GREEN[:3] + (1.0,))
        self._ball(scene, act_now, 1.8 * r, RED)


def _rows_at(T: np.ndarray, X: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The rows of X (sampled at times T) at times t, linearly interpolated column by column (held at the ends),
    as :meth:`Replay.state_at` interpolates the tip."""
    return np.column_stack([np.interp(t, T, X[:, j]) for j in range(X.shape[1])])


def frames(
    run_dir,
    *,
    fps: float = 25,
    width: int = 640,
    height: int = 480,
    speed: float = 1.0,
    mjcf=None,
    azimuth: float | None = None,
    elevation: float | None = None,
    overlay: bool = True,
    replay=None,
):
    """Iterate over the video frames of a run: RGB uint8 arrays of shape (height, width, 3), one per
    :func:`frame_count`, rendered offscreen one at a time. ``azimuth``/``elevation`` (degrees) turn the
    camera (default: see :func:`_default_azimuth`, elevation −20); ``overlay`` writes the run time and a legend into the picture."""
    _check_video_settings(fps, width, height, speed)
    backend = gl_backend()
    replay = load_replay(run_dir, mjcf, width, height) if replay is None else replay
    import mujoco

    from ..foundation.plots import run_label

    drawing = Scene(replay, fps, speed, azimuth, elevation, width / height)
    ctx = gl_context(backend, width, height)
    scale = _font_scale(height)
    con = mujoco.MjrContext(replay.model, getattr(mujoco.mjtFontScale, f"mjFONTSCALE_{scale}"))
    try:
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, con)
        rect = mujoco.MjrRect(0, 0, width, height)
        rgb = np.empty((height, width, 3), dtype=np.uint8)
        label = _wrapped(run_label(replay.config), width, scale)
        for i in range(drawing.n_frames):
            drawing.pose(i)
            mujoco.mjv_updateScene(
                replay.model,
                drawing.data,
                drawing.option,
                drawing.perturb,
                drawing.camera,
                mujoco.mjtCatBit.mjCAT_ALL,
                drawing.scene,
            )
            drawing.add_trails(i, drawing.scene)
            mujoco.mjr_render(rect, drawing.scene, con)
            if overlay:
                mujoco.mjr_overlay(
                    mujoco.mjtFont.mjFONT_NORMAL,
                    mujoco.mjtGridPos.mjGRID_TOPLEFT,
                    rect,
                    f"t = {drawing.frame_times[i]:.2f} s",
                    label,
                    con,
                )
                mujoco.mjr_overlay(
                    mujoco.mjtFont.mjFONT_NORMAL,
                    mujoco.mjtGridPos.mjGRID_BOTTOMLEFT,
                    rect,
                    "green: desired tip path\nred: actual tip" if height >= 360 else "green: desired\nred: actual",
                    "",
                    con,
                )
            mujoco.mjr_readPixels(rgb, None, rect, con)
            yield np.ascontiguousarray(rgb[::-1])  # OpenGL's rows run bottom to top
    finally:
        con.free()
        ctx.free()


def _font_scale(height: int) -> int:
    """MuJoCo's font scale (%) for a frame ``height`` px high: the overlay's lines take about the same share of
    the frame at 240, 480 and 960 px (at 150 % a 320×240 GIF's title ran off the frame and its legend covered a
    quarter of it)."""
    return 50 if height < 360 else 100 if height < 720 else 150


def _wrapped(text: str, width: int, scale: int) -> str:
    """``text`` broken at commas into lines that fit beside the time in a frame ``width`` px wide (MuJoCo's
    normal font is about 0.11·scale px a character)."""
    most = max(12, int(0.65 * width / (0.11 * scale)))
    lines, line = [], ""
    for word in text.split(", "):
        candidate = f"{line}, {word}" if line else word
        if len(candidate) > most and line:
            lines.append(line + ",")
            line = word
        else:
            line = candidate
    return "\n".join(lines + [line])


@dataclass
class Animation:
    """What :func:`animate` wrote."""

    path: str
    frames: int
    fps: float
    width: int
    height: int
    backend: str
    mjcf: str
    model_changed: bool  # the MJCF's content differs from the one the run recorded


def _encoder(path: str, width: int, height: int, fps: float):
    """An imageio-ffmpeg writer generator for ``path`` (.mp4: H.264; .gif: a palette per frame, so nothing
    is held back for a global palette)."""
    try:
        import imageio_ffmpeg
    except ImportError:
        raise SoarobotError("writing video needs imageio-ffmpeg: pip install 'soarobot[video]'") from None
    if path.lower().endswith(".gif"):
        kw = dict(
            codec="gif",
            pix_fmt_out="pal8",
            quality=None,
            macro_block_size=1,
            output_params=["-vf", "split[a][b];[a]palettegen=stats_mode=single[p];[b][p]paletteuse=new=1"],
        )
    else:
        kw = dict(
            codec="libx264",
            pix_fmt_out="yuv420p",
            quality=7,
            macro_block_size=2,
            output_params=["-movflags", "+faststart"],
        )
    w = imageio_ffmpeg.write_frames(path, (width, height), fps=fps, ffmpeg_log_level="error", **kw)
    w.send(None)  # start ffmpeg
    return w


VIDEO_SUFFIXES = (".mp4", ".gif")


def animate(
    run_dir,
    out,
    *,
    fps: float = 25,
    width: int = 640,
    height: int = 480,
    speed: float = 1.0,
    mjcf=None,
    azimuth: float | None = None,
    elevation: float | None = None,
    force: bool = False,
    progress=None,
) -> Animation:
    """Render the run folder ``run_dir`` to the video ``out`` (.mp4 or .gif) and return what was written.

    Refuses an existing ``out`` unless ``force``. The video is written to a temporary file beside ``out``
    and renamed when complete. ``progress(fraction)`` is called about every 10 % of the frames."""
    out = check_output(out, VIDEO_SUFFIXES, "video", force)
    _check_video_settings(fps, width, height, speed)
    record = read_record(run_dir)  # a bad folder is refused before the backend probe
    backend = gl_backend()
    replay = load_replay(run_dir, mjcf, width, height, record=record)
    n = frame_count(replay.duration, fps, speed)
    every = max(1, n // 10)
    with atomic_path(out, suffix=os.path.splitext(out)[1].lower()) as tmp:  # ffmpeg picks the format by the extension
        writer = _encoder(tmp, width, height, fps)
        try:
            for i, img in enumerate(
                frames(
                    run_dir,
                    fps=fps,
                    width=width,
                    height=height,
                    speed=speed,
                    azimuth=azimuth,
                    elevation=elevation,
                    replay=replay,
                )
            ):
                writer.send(img)
                if progress is not None and ((i + 1) % every == 0 or i + 1 == n):
                    progress((i + 1) / n)
        finally:
            writer.close()
    return Animation(
        path=out,
        frames=n,
        fps=fps,
        width=width,
        height=height,
        backend=backend,
        mjcf=replay.mjcf,
        model_changed=bool(replay.changed_files),
    )

"""A run (or every run of a study) replayed in a browser: one self-contained HTML page, no server, no network.

The page holds a three.js scene of the robot, with play, pause, a speed choice and a time scrubber, and uPlot
plots of the run beside it (joint errors, tip error, torques), which share the replay's time cursor: a vertical
line at the replay time, and a click or drag on a plot moves the replay there.

What is drawn is what ``soarobot animate`` draws: the run's MJCF (see :func:`soarobot.render.replay.load_replay`),
its visible geoms (groups 0 to 2, as MuJoCo shows by default) as meshes (MuJoCo's own compiled vertices and
faces) or primitives (sphere, capsule, ellipsoid, cylinder, box), and a capsule from a body's origin to each
child's origin for a body that has no visible geom. The body poses are computed here, by MuJoCo's forward
kinematics (``mj_kinematics``) of the recorded q(t) interpolated at ``fps`` frames per second of run time,
and stored in the page as float32; the camera is the video's (:func:`soarobot.render.video._camera`).

three.js and uPlot are package data (``render/web/``, fetched by ``scripts/vendor_web.sh`` at pinned versions
with their licences) and are inlined: three.js as ``data:`` URLs in an import map, so the page works from
``file://``. Python: :func:`write_html`.
"""

from __future__ import annotations

import base64
import json
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from ..foundation.errors import SoarobotError
from ..foundation.runs import atomic_path
from .replay import Replay, check_output, load_replay, read_record

# Display rate of the replay, frames per second of run time (ours: smooth at real time, and 1 s of run
# costs 50 poses per body in the page).
HTML_FPS = 50.0
# Columns of the plots' envelope (see soarobot.foundation.plots.envelope): about the plots' width in pixels.
PLOT_COLUMNS = 800
MAX_HTML_FRAMES = 100_000  # 2000 s of run at 50 fps; past that the page would be hundreds of MB

# MuJoCo geom types (mjtGeom) drawn, by the names the page's script knows them by
_GEOM_KINDS = {2: "sphere", 3: "capsule", 4: "ellipsoid", 5: "cylinder", 6: "box", 7: "mesh"}


def _b64(a, dtype) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype=dtype).tobytes()).decode("ascii")


def _web_file(name: str) -> str:
    path = resources.files("soarobot.render") / "web" / name
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SoarobotError(
            f"the page's script {name} is missing from soarobot/render/web/; the installation is "
            "incomplete (bash scripts/vendor_web.sh fetches it)"
        ) from None


def _data_url(js: str) -> str:
    return "data:text/javascript;base64," + base64.b64encode(js.encode("utf-8")).decode("ascii")


def _import_map() -> str:
    """The import map that serves three.js from data: URLs. three.module.min.js imports its core by a relative
    name, which a data: URL cannot resolve: that name is replaced by the bare name ``three/core``."""
    module = _web_file("three.module.min.js")
    relative = 'from"./three.core.min.js"'
    if module.count(relative) != 2:
        raise SoarobotError(
            f"soarobot/render/web/three.module.min.js: expected two imports {relative}, found "
            f"{module.count(relative)}; the vendored three.js is not the version the page is made for"
        )
    module = module.replace(relative, 'from"three/core"')
    return json.dumps(
        {
            "imports": {
                "three": _data_url(module),
                "three/core": _data_url(_web_file("three.core.min.js")),
                "three/addons/controls/OrbitControls.js": _data_url(_web_file("OrbitControls.js")),
            }
        }
    )


def _shown_geoms(model) -> list[int]:
    """The geoms MuJoCo shows by default: groups 0 to 2, not fully transparent, of a type the page draws,
    on a body other than the world (the floor is the page's own)."""
    rgba = _geom_rgba(model)
    return [
        g
        for g in range(model.ngeom)
        if int(model.geom_group[g]) <= 2
        and rgba[g, 3] > 0
        and int(model.geom_type[g]) in _GEOM_KINDS
        and int(model.geom_bodyid[g]) > 0
    ]


def _geom_rgba(model) -> np.ndarray:
    rgba = np.array(model.geom_rgba, dtype=float)
    mat = np.asarray(model.geom_matid)
    has = mat >= 0
    rgba[has] = np.asarray(model.mat_rgba)[mat[has]]
    return rgba


def _robot_scene(replay: Replay) -> dict:
    """The robot's drawing: per geom its body, kind, size, local pose (position, quaternion w x y z) and colour;
    the meshes they use; and the capsules of the bodies with no visible geom."""
    m = replay.model
    geoms, meshes, mesh_index = [], [], {}
    shown = _shown_geoms(m)
    rgba = _geom_rgba(m)
    for g in shown:
        kind = _GEOM_KINDS[int(m.geom_type[g])]
        entry = {
            "body": int(m.geom_bodyid[g]),
            "kind": kind,
            "size": [float(s) for s in m.geom_size[g]],
            "pos": [float(v) for v in m.geom_pos[g]],
            "quat": [float(v) for v in m.geom_quat[g]],
            "rgba": [float(v) for v in rgba[g]],
        }
        if kind == "mesh":
            mid = int(m.geom_dataid[g])
            if mid not in mesh_index:
                v0, nv = int(m.mesh_vertadr[mid]), int(m.mesh_vertnum[mid])
                f0, nf = int(m.mesh_faceadr[mid]), int(m.mesh_facenum[mid])
                mesh_index[mid] = len(meshes)
                meshes.append(
                    {
                        "vert": _b64(m.mesh_vert[v0 : v0 + nv], np.float32),
                        "face": _b64(m.mesh_face[f0 : f0 + nf], np.uint32),
                    }
                )
            entry["mesh"] = mesh_index[mid]
        geoms.append(entry)
    with_geom = {int(m.geom_bodyid[g]) for g in shown}
    reach = float(np.linalg.norm(np.asarray(m.body_pos[1:]), axis=1).sum()) or 1.0
    radius = float(np.clip(0.03 * reach, 0.005, 0.1))  # ours: a link's thickness about 3 % of the arm's reach
    links = []
    for b in range(1, m.nbody):
        if b in with_geom:
            continue
        for c in range(b + 1, m.nbody):
            if int(m.body_parentid[c]) == b and np.linalg.norm(m.body_pos[c]) > 1e-9:
                links.append({"body": b, "to": [float(v) for v in m.body_pos[c]], "radius": radius})
        # a body with no visible geom and no child away from its origin (a wrist's last body): a ball
        if not any(link["body"] == b for link in links):
            links.append({"body": b, "to": [0.0, 0.0, 0.0], "radius": radius})
    return {"geoms": geoms, "meshes": meshes, "links": links, "nbody": int(m.nbody)}


def _frames(replay: Replay, fps: float):
    """The frame times (fps of run time, from the first sample to the last) and, per frame, every body's
    position and quaternion (w x y z) from MuJoCo's forward kinematics of q interpolated there, with the
    desired and actual tip positions."""
    import mujoco

    n = int(math.floor((replay.time[-1] - replay.time[0]) * fps + 1e-9)) + 1
    if n > MAX_HTML_FRAMES:
        raise SoarobotError(
            f"a {replay.duration:g} s run at {fps:g} fps would make {n} frames, more than the "
            f"{MAX_HTML_FRAMES} a page may hold; lower --fps"
        )
    times = replay.time[0] + np.arange(n) / fps
    m, d = replay.model, mujoco.MjData(replay.model)
    pos = np.empty((n, m.nbody, 3))
    quat = np.empty((n, m.nbody, 4))
    tips = np.empty((n, 2, 3))
    for i, t in enumerate(times):
        q, des, act = replay.state_at(t)
        d.qpos[replay.qpos_adr] = q
        mujoco.mj_kinematics(m, d)
        pos[i], quat[i] = d.xpos, d.xquat
        tips[i] = des, act
    return times, pos, quat, tips


def _more_tips_at(replay: Replay, times: np.ndarray) -> np.ndarray:
    """(frames, hands, 2, 3): the desired and actual position of each of a tree's other hands at the frame
    times, interpolated as the tip is (:func:`soarobot.render.video._rows_at`)."""
    from .video import _rows_at

    more = getattr(replay, "more_tips", ())
    out = np.empty((len(times), len(more), 2, 3))
    for h, (_, des, act) in enumerate(more):
        out[:, h, 0], out[:, h, 1] = _rows_at(replay.time, des, times), _rows_at(replay.time, act, times)
    return out


def _series(t: np.ndarray, columns: dict[str, np.ndarray]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The samples to plot: the union over the columns of their envelope indices (no peak lost)."""
    from ..foundation.plots import envelope

    keep = np.unique(np.concatenate([envelope(y, PLOT_COLUMNS) for y in columns.values()]))
    return t[keep], {k: y[keep] for k, y in columns.items()}


def _plots(arrays: dict, joint_names: list[str]) -> list[dict]:
    """The plots of a run: joint errors e = q_d − q (eq. 4.3) in degrees, the tip position error in mm, and the
    torques τ in N·m when the run records them."""
    t = np.asarray(arrays["time"], float)
    plots = []
    if "q_des" in arrays:
        e = np.degrees(np.asarray(arrays["q_des"], float) - np.asarray(arrays["q"], float))
        plots.append(("joint error e = q_d − q [deg]", {name: e[:, k] for k, name in enumerate(joint_names)}))
    tip_err = 1e3 * np.linalg.norm(
        np.asarray(arrays["tip_des"], float)[:, :3, 3] - np.asarray(arrays["tip"], float)[:, :3, 3], axis=1
    )
    plots.append(("tip position error [mm]", {"|p_d − p|": tip_err}))
    if "tau" in arrays:
        tau = np.asarray(arrays["tau"], float)
        plots.append(("torque τ [N·m]", {name: tau[:, k] for k, name in enumerate(joint_names)}))
    out = []
    for title, columns in plots:
        ts, ys = _series(t, columns)
        out.append(
            {
                "title": title,
                "t": _b64(ts, np.float64),
                "series": [{"label": k, "y": _b64(y, np.float32)} for k, y in ys.items()],
            }
        )
    return out


def _camera(replay: Replay, azimuth, elevation) -> dict:
    """The video's camera (its look-at point, distance, azimuth, elevation, vertical field of view) as a
    position for three.js."""
    from .video import _camera as video_camera

    cam = video_camera(replay, azimuth, elevation, 4 / 3)
    az, el = math.radians(cam.azimuth), math.radians(cam.elevation)
    forward = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    eye = np.asarray(cam.lookat) - cam.distance * forward
    return {
        "target": [float(v) for v in cam.lookat],
        "eye": [float(v) for v in eye],
        "fovy": float(replay.model.vis.global_.fovy),
        "distance": float(cam.distance),
    }


def _run_entry(run_dir, mjcf, fps: float, label: str, azimuth, elevation) -> tuple[dict, Replay]:
    from ..foundation.plots import run_label

    record = read_record(run_dir)
    replay = load_replay(run_dir, mjcf, record=record)
    run, arrays = record
    n = replay.q.shape[1]
    names = list(run.config.get("joint_names") or [f"joint {k + 1}" for k in range(n)])
    times, pos, quat, tips = _frames(replay, fps)
    floor_z = float(min(0.0, np.min(pos[:, 1:, 2]) - 0.05))
    entry = {
        "label": label,
        "title": run_label(replay.config),
        "mjcf": replay.mjcf,
        "t0": float(times[0]),
        "fps": fps,
        "frames": len(times),
        "nbody": int(replay.model.nbody),
        "pos": _b64(pos, np.float32),
        "quat": _b64(quat, np.float32),
        "tips": _b64(tips, np.float32),
        # a tree's other hands (render.replay.more_tips): per frame, per hand, desired and actual position
        "hands": len(replay.more_tips),
        "more": _b64(_more_tips_at(replay, times), np.float32),
        "camera": _camera(replay, azimuth, elevation),
        "floor": floor_z,
        "plots": _plots(arrays, names),
        "model_changed": bool(replay.changed_files),
    }
    return entry, replay


def _runs_in(folder: Path) -> list[Path]:
    """A run folder itself, or every run folder (a folder holding results.npz) under a study's (any folder holding run folders)."""
    if (folder / "results.npz").is_file():
        return [folder]
    return sorted(p.parent for p in folder.rglob("results.npz"))


@dataclass
class HtmlPage:
    """What :func:`write_html` wrote."""

    path: str
    runs: int
    frames: int  # over all runs
    size: int  # bytes
    model_changed: list  # the runs whose MJCF differs from the one they recorded


_TEMPLATE_FILE = "replay.html"


def page_html(entries: list[dict], scenes: list[dict], title: str, speed: float = 1.0) -> str:
    """The page's text: the template with the libraries and the runs' data put in."""
    data = json.dumps({"title": title, "runs": entries, "scenes": scenes, "speed": speed}, separators=(",", ":"))
    data = data.replace("</", "<\\/")  # nothing in the data may close its <script>
    html = _web_file(_TEMPLATE_FILE)
    parts = {
        "@TITLE@": title.replace("&", "&amp;").replace("<", "&lt;"),
        "@IMPORTMAP@": _import_map(),
        "@UPLOT_CSS@": _web_file("uPlot.min.css"),
        "@UPLOT_JS@": _web_file("uPlot.iife.min.js"),
        "@APP_JS@": _web_file("replay.js"),
        "@DATA@": data,
    }
    for key, text in parts.items():
        if html.count(key) != 1:
            raise SoarobotError(f"soarobot/render/web/{_TEMPLATE_FILE}: expected one {key}, found {html.count(key)}")
    # one pass, so that nothing inserted is itself searched for the next key
    out, rest = [], html
    while True:
        hits = [(rest.find(k), k) for k in parts if rest.find(k) >= 0]
        if not hits:
            break
        at, key = min(hits)
        out += [rest[:at], parts[key]]
        rest = rest[at + len(key) :]
    return "".join(out) + rest


def write_html(
    path,
    out,
    *,
    fps: float = HTML_FPS,
    mjcf=None,
    speed: float = 1.0,
    azimuth: float | None = None,
    elevation: float | None = None,
    force: bool = False,
    progress=None,
) -> HtmlPage:
    """Write ``out``, one self-contained HTML page replaying the run folder ``path``, or every run folder under
    ``path`` (a study's folder, or any folder holding run folders), with a run selector. Each run is shown on its own MJCF (or
    ``mjcf`` for all); ``fps`` is the replay's frames per second of run time; ``speed`` the playback speed
    the page starts with; ``azimuth``/``elevation`` (degrees) turn the starting camera as in
    :func:`soarobot.render.video.frames` (the page's camera can be turned with the mouse). Refuses an existing ``out``
    unless ``force``; the page is written to a temporary file and renamed. ``progress(fraction)`` is called
    after each run."""
    out = check_output(out, (".html", ".htm"), "page", force)
    if not (math.isfinite(fps) and 1 <= fps <= 240):
        raise SoarobotError(f"fps must be between 1 and 240, got {fps}")
    if not (math.isfinite(speed) and 0 < speed <= 100):
        raise SoarobotError(f"speed must be a number > 0 and at most 100 (1 = real time), got {speed}")
    root = Path(path)
    if not root.is_dir():
        raise SoarobotError(f"run folder {root} does not exist")
    run_dirs = _runs_in(root)
    if not run_dirs:
        raise SoarobotError(f"{root} holds no run folder (no results.npz in it or under it)")
    entries, scenes, scene_of, changed = [], [], {}, []
    for k, run_dir in enumerate(run_dirs):
        label = "." if run_dir == root else str(run_dir.relative_to(root))
        entry, replay = _run_entry(run_dir, mjcf, fps, label, azimuth, elevation)
        if replay.mjcf not in scene_of:
            scene_of[replay.mjcf] = len(scenes)
            scenes.append(_robot_scene(replay))
        entry["scene"] = scene_of[replay.mjcf]
        if entry["model_changed"]:
            changed.append(str(run_dir))
        entries.append(entry)
        if progress is not None:
            progress((k + 1) / len(run_dirs))
    title = entries[0]["title"] if len(entries) == 1 else f"{root.name}: {len(entries)} runs"
    text = page_html(entries, scenes, title, speed)
    with atomic_path(out, suffix=".html") as tmp:
        Path(tmp).write_text(text, encoding="utf-8")
    return HtmlPage(
        path=out,
        runs=len(entries),
        frames=sum(e["frames"] for e in entries),
        size=len(text.encode("utf-8")),
        model_changed=changed,
    )

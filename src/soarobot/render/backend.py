"""The OpenGL backend for offscreen rendering (EGL, else OSMesa), probed in a child process, and the
offscreen context made from it."""

from __future__ import annotations

import os
import subprocess
import sys

from ..foundation.errors import SoarobotError

BACKENDS = ("egl", "osmesa")

_backend: str | None = None

# Run in a child process with MUJOCO_GL set: exits 0 only if a context can be made current and MuJoCo can
# render into it (an OSMesa too old for MuJoCo fails at MjrContext, not at the context).
_PROBE = """
import sys, mujoco
from mujoco.{backend} import GLContext
ctx = GLContext(32, 32)
ctx.make_current()
m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size="0.1"/></worldbody></mujoco>')
con = mujoco.MjrContext(m, mujoco.mjtFontScale.mjFONTSCALE_100)
con.free()
ctx.free()
"""


def _probe(backend: str) -> str | None:
    """None if ``backend`` works in a fresh process, else the reason it does not (the error's last line)."""
    env = {**os.environ, "MUJOCO_GL": backend}
    env.pop("PYOPENGL_PLATFORM", None)
    try:
        r = subprocess.run(
            [sys.executable, "-c", _PROBE.format(backend=backend)], env=env, capture_output=True, text=True, timeout=60
        )
    except subprocess.TimeoutExpired:
        return "timed out after 60 s"
    if r.returncode == 0:
        return None
    lines = [ln.strip() for ln in (r.stderr or r.stdout).splitlines() if ln.strip()]
    return lines[-1] if lines else f"exit status {r.returncode}"


def gl_backend() -> str:
    """The OpenGL backend for offscreen rendering: ``MUJOCO_GL`` if the user set it to egl or osmesa (only
    that one is tried), otherwise the first of egl, osmesa that works. Raises :class:`SoarobotError` naming
    each backend's failure when none works. The result is cached; when MuJoCo is not yet imported,
    ``MUJOCO_GL`` is set to it so that MuJoCo's own rendering uses it too."""
    global _backend
    if _backend is not None:
        return _backend
    asked = os.environ.get("MUJOCO_GL", "").strip().lower()
    if asked and asked not in BACKENDS:
        raise SoarobotError(
            f"MUJOCO_GL={asked!r} cannot render offscreen; set it to one of {list(BACKENDS)} or "
            "unset it (soarobot then tries egl, then osmesa)"
        )
    failures = []
    for backend in [asked] if asked else BACKENDS:
        why = _probe(backend)
        if why is None:
            if "mujoco" not in sys.modules:
                os.environ["MUJOCO_GL"] = backend
            _backend = backend
            return backend
        failures.append(f"{backend}: {why}")
    if asked:
        raise SoarobotError(
            f"offscreen rendering with MUJOCO_GL={asked} does not work here ({why}); unset "
            "MUJOCO_GL to let soarobot try egl, then osmesa"
        )
    raise SoarobotError(
        "no OpenGL backend for offscreen rendering works (" + "; ".join(failures) + "). "
        "Install an EGL driver (e.g. Mesa's libegl1 / libgl1-mesa-dri) or OSMesa (libosmesa6)"
    )


def gl_context(backend: str, width: int, height: int):
    """A current offscreen GL context of ``backend``, made directly (not through mujoco.Renderer, whose
    backend was fixed when MuJoCo was first imported)."""
    try:
        if backend == "egl":
            from mujoco.egl import GLContext
        else:
            from mujoco.osmesa import GLContext
        ctx = GLContext(width, height)
        ctx.make_current()
    except (ImportError, RuntimeError, OSError) as e:
        raise SoarobotError(
            f"the {backend} OpenGL backend could not be started in this process ({e}); set "
            f"MUJOCO_GL={backend} before anything imports MuJoCo or PyOpenGL"
        ) from None
    return ctx

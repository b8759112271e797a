"""Seeing a run: its recorded motion replayed on the MuJoCo model, to a video file or in the viewer.

``soarobot animate RUN --out run.mp4`` renders offscreen, so it needs no display: MuJoCo draws into an
OpenGL context made by EGL (GPU, or Mesa's software EGL on a machine without one), else by OSMesa. The
backend is probed in a child process first, because a failed attempt in this process would leave PyOpenGL
bound to the wrong platform; the backend found is put in ``MUJOCO_GL`` before this process imports
MuJoCo. Frames go one at a time to ffmpeg (imageio-ffmpeg), so memory does not grow with the length of
the run. The desired tip path is drawn green (faint ahead of the robot, solid where it has been) and the
actual tip's trace red, thinner, on top of it.

``soarobot animate RUN --html page.html`` writes one self-contained page instead (module ``html``): the
robot in three.js with play, pause and a time scrubber, the run's plots beside it on the same time cursor;
for a study's folder, every run with a selector. It needs no OpenGL here and opens offline.

``soarobot view RUN`` plays the same replay in MuJoCo's interactive viewer; it needs a display, and
``mujoco.viewer`` is imported only there.

Python: :func:`animate`, :func:`frames` (an iterator of RGB images), :func:`view`, :func:`gl_backend`,
:func:`load_replay`, :func:`write_html`. Modules: ``backend`` (the OpenGL backend), ``replay`` (the run read back and its
model), ``video`` (camera, trails, frames, encoding), ``html`` (the browser page), ``viewer`` (the interactive viewer).
"""

from .backend import BACKENDS, gl_backend
from .html import HTML_FPS, HtmlPage, write_html
from .replay import Replay, load_replay
from .video import MAX_TRAIL_POINTS, VIDEO_SUFFIXES, Animation, animate, frame_count, frames
from .viewer import view

__all__ = [
    "BACKENDS",
    "HTML_FPS",
    "MAX_TRAIL_POINTS",
    "VIDEO_SUFFIXES",
    "Animation",
    "HtmlPage",
    "Replay",
    "animate",
    "frame_count",
    "frames",
    "gl_backend",
    "load_replay",
    "view",
    "write_html",
]

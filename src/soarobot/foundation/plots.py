"""Figures of one closed-loop run, for its run folder (``soarobot simulate``) and for anyone's reports.

Figures are built on :class:`matplotlib.figure.Figure` directly, not through pyplot, so they need no
display, keep no global state and can be made in worker processes.
"""

from __future__ import annotations

import numpy as np


def pyplot():
    """matplotlib's pyplot on the Agg backend (files, never a window), for the figures that are built through
    it (the study's and the sweep's), in processes that may have no display. Where pyplot is already in use
    (a notebook's inline figures, a user's window) its backend is left as the user chose it: the figures are
    written to files and closed either way."""
    import sys

    import matplotlib

    if "matplotlib.pyplot" not in sys.modules:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def write_png(fig, file, compress_level: int = 2) -> None:
    """Draw ``fig`` on its Agg canvas at its own dpi and write it to the binary file object ``file`` as the PNG
    that ``fig.savefig(file, format="png", dpi=fig.dpi)`` writes: the same RGBA pixels, the same metadata
    (matplotlib's Software text, the dpi) and the same chunks, in about half the time. Pillow, behind
    savefig, tries every PNG row filter on every row to pick one, which costs more than the compression; here
    every row is left unfiltered (filter type 0) and zlib compresses at ``compress_level``: on the study's
    figures, mostly flat white, the files come out about 5 % bigger than Pillow's at level 3."""
    import struct
    import zlib

    import matplotlib as mpl

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    fig.canvas.draw()
    rgba = np.asarray(fig.canvas.buffer_rgba())
    h, w = rgba.shape[:2]
    rows = np.zeros((h, 1 + 4 * w), np.uint8)  # each row: its filter type (0, none), then its bytes
    rows[:, 1:] = rgba.reshape(h, 4 * w)
    per_metre = round(fig.dpi / 0.0254)
    file.write(
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 6, 0, 0, 0))  # 8-bit RGBA, not interlaced
        + chunk(b"tEXt", f"Software\0Matplotlib version{mpl.__version__}, https://matplotlib.org/".encode("latin-1"))
        + chunk(b"pHYs", struct.pack(">IIB", per_metre, per_metre, 1))  # pixels per metre
        + chunk(b"IDAT", zlib.compress(rows, compress_level))
        + chunk(b"IEND", b"")
    )


def envelope(y, buckets: int) -> np.ndarray:
    """The indices of the samples of ``y`` (1-D) to draw at a resolution of ``buckets`` columns: ``y`` cut into
    ``buckets`` runs of consecutive samples (the last one shorter) and, of each run, the sample of its minimum
    and that of its maximum, in time order, with the first and last samples. A line through them spans in
    each run exactly the values the data spans there, so no peak is lost however narrow; drawn one run to a
    pixel column, it covers the pixels the whole data would. All indices when ``y`` has no more than
    2·buckets samples."""
    y = np.asarray(y)
    n = len(y)
    if n <= 2 * buckets:
        return np.arange(n)
    size = -(-n // buckets)  # samples per run
    runs = -(-n // size)
    # the last run padded with its last sample, which leaves its minimum and maximum as they are
    padded = np.concatenate([y, np.full(runs * size - n, y[-1])]).reshape(runs, size)
    start = np.arange(runs) * size
    picks = np.concatenate([[0], start + padded.argmin(axis=1), start + padded.argmax(axis=1), [n - 1]])
    return np.unique(np.minimum(picks, n - 1))  # sorted: in time order


def plot_envelope(ax, t, y, buckets: int | None = None, **style):
    """``ax.plot(t, y)`` of the samples that :func:`envelope` keeps at ``buckets`` runs of samples (default:
    one run a pixel column of the axes as they are laid out now): the pixels the whole data would cover,
    peaks included, for a fraction of the points. Returns the line."""
    idx = envelope(y, int(np.ceil(ax.bbox.width)) if buckets is None else buckets)
    return ax.plot(t[idx], y[idx], **style)[0]


def run_label(config: dict) -> str:
    """A one-line description of a run from its configuration, e.g. "irb6620, act, ellipse, model masses x1.5";
    a robot given as a file is named by its file name, per-link mass factors are listed."""
    import os

    parts = [str(config.get(k)) for k in ("robot", "controller_name", "trajectory_name") if config.get(k)]
    if parts and config.get("robot"):
        parts[0] = os.path.basename(str(config["robot"]))
    factor = config.get("mass_factor")
    if factor is not None:
        factors = np.atleast_1d(np.asarray(factor, dtype=float))
        text = f"{factors[0]:g}" if factors.size == 1 else "(" + ", ".join(f"{f:g}" for f in factors) + ")"
        parts.append(f"model masses x{text}")
    return ", ".join(parts)


def tracking_figure(result, title: str | None = None):
    """A figure of a run's tracking (:class:`soarobot.simulation.simulator.SimulationResult`, or anything with its
    arrays): joint errors e = q_d − q (eq. 4.3) in degrees; tip position error ‖p_d − p‖ in mm; commanded
    torques as a fraction of the effort limits (when the configuration records them); and for adaptive
    controllers the link-mass estimates φ̂ relative to the true masses. Each curve is drawn through its
    :func:`envelope` at one run of samples a pixel column of the figure's width at its 120 dpi (the
    resolution a run folder saves it at; the axes are narrower), so a run's 10^4 and more samples become at
    most about two thousand points a curve and no peak is lost. Returns the Figure."""
    from matplotlib.figure import Figure

    t = np.asarray(result.time)
    e = np.asarray(result.q_des) - np.asarray(result.q)
    tip_err = np.linalg.norm(np.asarray(result.tip_des)[:, :3, 3] - np.asarray(result.tip)[:, :3, 3], axis=1)
    config = getattr(result, "config", {}) or {}
    limits = (config.get("plant") or {}).get("effort_limits") if isinstance(config.get("plant"), dict) else None
    phi = getattr(result, "phi_hat", None)
    panels = 2 + (limits is not None) + (phi is not None)
    fig = Figure(figsize=(8, 2.2 * panels + 0.6), dpi=120, layout="constrained")
    axes = fig.subplots(panels, 1, sharex=True)
    columns = int(np.ceil(fig.bbox.width))  # the axes' own width is known only once the layout is drawn
    n = e.shape[1]
    labels = [f"joint {k + 1}" for k in range(n)]

    ax = axes[0]
    for k in range(n):
        plot_envelope(ax, t, np.degrees(e[:, k]), columns, lw=1, label=labels[k])
    ax.set_ylabel("e = q_d − q [deg]")
    ax.legend(ncol=min(n, 6), fontsize=7, loc="upper right")
    ax = axes[1]
    plot_envelope(ax, t, 1e3 * tip_err, columns, color="tab:red", lw=1)
    ax.set_ylabel("tip error [mm]")
    ax.set_ylim(bottom=0)
    i = 2
    if limits is not None:
        ax = axes[i]
        ratio = np.asarray(result.tau) / np.asarray(limits, float)
        for k in range(n):
            plot_envelope(ax, t, ratio[:, k], columns, lw=1, label=labels[k])
        ax.axhline(1, color="k", lw=0.6, ls="--")
        ax.axhline(-1, color="k", lw=0.6, ls="--")
        ax.set_ylabel("τ / τ_max")
        i += 1
    if phi is not None:
        ax = axes[i]
        rel = np.asarray(phi) / np.asarray(result.true_masses, float)
        for k in range(n):
            plot_envelope(ax, t, rel[:, k], columns, lw=1, label=labels[k])
        ax.axhline(1, color="k", lw=0.6, ls="--")
        ax.set_ylabel("φ̂ / m_true")
    axes[-1].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(True, lw=0.3)
    title = run_label(config) if title is None else title
    if title:
        fig.suptitle(title)
    return fig

"""The uncertainty group's own figure: per scenario with a payload, ``payload.png``, the payload-adaptive
controllers' estimates of the payload's mass and centre of mass (tip frame, tool0 on the IRB 6620: z out of the
flange) against the truth, from the ``estimates.npz`` of their run folders (:mod:`soarobot.study.uncertain`)."""

from __future__ import annotations

import os

import numpy as np

from ..foundation.plots import pyplot as _pyplot
from .scenarios import Scenario

FIGURE = "payload.png"


def payload_figure(s: Scenario, folder: str) -> str | None:
    """Write ``folder``/payload.png for scenario ``s`` (its run folders in ``folder``); None when ``s`` has no
    payload or no controller of it estimates one."""
    if s.payload is None:
        return None
    from ..recursions.regressors import parameter_layout
    from ..plant.uncertainty import payload_parameters
    from .figures import DPI, _save, _style

    runs = {}
    for c in s.controllers:
        path = os.path.join(folder, c, "estimates.npz")
        params = s.controller_params.get(c, {}).get("params", "")
        if os.path.isfile(path) and ("payload" in params or params == "full"):
            with np.load(path) as z:
                runs[c] = (z["time"], z["pi_hat"])
    if not runs:
        return None
    plt = _pyplot()
    fig, axes = plt.subplots(1, 4, figsize=(15, 3.6), dpi=DPI)
    p = payload_parameters(s.payload)
    m0, c0 = p[0], p[1:4] / p[0]
    for c, (t, H) in runs.items():
        n = (H.shape[1] - 10) // 12  # π̂ holds 10 per link, the payload's 10 and 2 per joint
        sl = parameter_layout(n, payload=True, friction=True).payload_slice
        m = H[:, sl.start]
        style = _style(s, c)
        axes[0].plot(t, m, **style)
        for k in range(3):
            axes[k + 1].plot(t, H[:, sl.start + 1 + k] / np.maximum(m, 1e-12), **style)
    t = np.linspace(0.0, s.duration, 400)
    held = t >= s.pickup_time
    axes[0].plot(t, np.where(held, m0, 0.0), "k--", lw=1.2, label="truth")
    for k, name in enumerate("xyz"):
        axes[k + 1].plot(t, np.where(held, c0[k], np.nan), "k--", lw=1.2, label="truth")
        axes[k + 1].set(
            ylabel=f"centre of mass {name} (m)", title=f"payload COM {name}" + (" (flange axis)" if name == "z" else "")
        )
    axes[0].set(ylabel="mass (kg)", title="payload mass")
    for ax in axes:
        ax.set_xlabel("time (s)")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"{s.name}: {s.title}: payload estimates against the truth (dashed)", fontsize=11)
    path = os.path.join(folder, FIGURE)
    try:
        _save(fig, path)
    finally:
        plt.close(fig)  # made afresh for each scenario (not one of figures._reused's): pyplot would keep it
    return path

"""The study's figures, one set per scenario, in the spirit of thesis figs. 6.15–6.57 (PNG, headless)."""

from __future__ import annotations

import os

import numpy as np

from ..foundation.plots import (
    plot_envelope as _plot,
)  # one run of samples a pixel column of the axes: about 300 of 10^4
from ..foundation.plots import write_png
from ..foundation.plots import pyplot as _pyplot
from .scenarios import DONE, Scenario
from .summary import factor_text

PALETTE = ("tab:blue", "tab:red", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:gray", "tab:olive")
STYLES = ("-", "--", "-.", ":")
DEG = 180.0 / np.pi
# the figures of a scenario, as scenario_figures(only=...) names them ("tip": tip_path.png and tip_error.png;
# "hands", a tree scenario's: hand_error.png)
FIGURES = ("desired", "errors", "torques", "masses", "tip", "hands")
DPI = 100  # every figure is made and written at this resolution
MAX_POINTS = 800  # plotted samples of a 3D tip path (the runs have up to 10^5): a smooth line, fast to draw


def warm_up() -> None:
    """Get this process ready to draw: pyplot imported and the font of the figures' text loaded and laid out
    once (a study's worker does this while the main process checks the scenarios)."""
    plt = _pyplot()
    fig = plt.figure(figsize=(1.0, 1.0), dpi=DPI)
    fig.text(0.5, 0.5, "joint 1 (deg) 0.5", fontsize=10)
    fig.canvas.draw()
    plt.close(fig)


def _every(n: int) -> slice:
    return slice(None, None, max(1, n // MAX_POINTS))


_FIGURES: dict = {}  # this process's figures, by shape, drawn anew for each scenario (see _reused)


def _reused(key, make):
    """The figure ``make()`` returns, made once per process for each ``key`` and cleared of its curves, legends
    and limits before each later use: the axes, their ticks and the fonts' layouts are made once, and creating
    them is a third of the time of a study figure. Drawn again, a figure comes out as one made afresh
    (tests/test_figures.py compares their pixels)."""
    import matplotlib as mpl
    import matplotlib.pyplot as plt

    if key not in _FIGURES or not plt.fignum_exists(_FIGURES[key][0].number):  # new, or closed by its user
        _FIGURES[key] = make()
        return _FIGURES[key]

    fig = _FIGURES[key][0]
    # the margins a new figure starts from: the layout is measured on them (the tick count depends on the size)
    fig.subplots_adjust(
        **{k: mpl.rcParams[f"figure.subplot.{k}"] for k in ("left", "right", "bottom", "top", "wspace", "hspace")}
    )
    for ax in fig.axes:
        for artist in (*ax.lines, *ax.collections, *ax.texts):
            artist.remove()
        if ax.get_legend() is not None:
            ax.get_legend().remove()
        ax.set_yscale("linear")  # with its default tick locators and formatters
        ax.relim()  # no data: the next curves set the limits, as on a new axes
        ax.set_autoscale_on(True)
    return _FIGURES[key]


def _grid(plt, title: str, ylabel: str, n: int, names, sharey=False):
    cols = 3 if n > 3 else n
    rows = int(np.ceil(n / cols))
    fig, axes = _reused(
        ("grid", n, sharey),
        lambda: plt.subplots(
            rows, cols, figsize=(4.2 * cols, 2.8 * rows + 0.6), dpi=DPI, sharex=True, sharey=sharey, squeeze=False
        ),
    )
    fig.suptitle(title, fontsize=12)
    for k, ax in enumerate(axes.flat):
        if k >= n:
            ax.set_visible(False)
            continue
        ax.set_title(names[k], fontsize=10)
        ax.grid(True, alpha=0.3)
        if k % cols == 0:
            ax.set_ylabel(ylabel)
        else:
            _no_label(ax.yaxis)
        if k >= n - cols:
            ax.set_xlabel("time (s)")
        else:
            _no_label(ax.xaxis)
    return fig, list(axes.flat)[:n]


def _no_label(axis) -> None:
    """An axis without a label: hidden, and at a fixed place, so that neither the layout nor the draw works out
    where an empty label goes (from every tick label's extent: a fifth of a grid's draw)."""
    axis.label.set_visible(False)
    axis.set_label_coords(0.5, 0.5)


def _style(s: Scenario, c: str) -> dict:
    """The same colour and dash for a controller in every figure of a scenario (its place in the list)."""
    i = s.controllers.index(c)
    return {"color": PALETTE[i % len(PALETTE)], "ls": STYLES[i % len(STYLES)], "label": s.label(c)}


def _per_controller(axes, s: Scenario, runs: dict, series, legend: int = 0) -> None:
    """On each joint's axes, one curve per controller of ``series(result)[:, k]`` against time. On every axes
    the curves are drawn largest first, so a small curve is never hidden under a larger one, with a dash per
    controller where they coincide."""
    data = {c: (r.time, series(r)) for c, r in runs.items()}
    for k, ax in enumerate(axes):
        order = sorted(data, key=lambda c: -float(np.nanmax(np.abs(data[c][1][:, k]), initial=0.0)))
        lines = {}
        for z, c in enumerate(order):  # each later curve thinner: where two coincide, both stay visible
            t, y = data[c]
            lines[c] = _plot(ax, t, y[:, k], lw=max(1.0, 2.6 - 0.4 * z), zorder=2 + z, **_style(s, c))
        if k == legend:
            extra = [h for h in ax.get_lines() if h.get_label() == "true"]
            handles = extra + [lines[c] for c in s.controllers if c in lines]  # the study's order
            ax.legend(handles=handles, fontsize=7, loc="best")


def _place_grid(fig, axes) -> bool:
    """Set the subplot margins of a figure whose ``axes`` fill a grid row by row (:func:`_grid`'s figures and
    the tip error's single axes) to what tight_layout gives, the same padding and extents, measured for less:
    tight_layout takes each axes' whole tight bbox and so works out every axis's ticks several times over
    (for the axis, its spines and its title); here each y axis is measured once, the x axes of the bottom
    row only (the rows above show no x tick labels, the x axes being shared) and the titles, which are one
    line of text. Legends are left out, being inside the axes. The margins come out the same to the pixel,
    for less work than tight_layout does. Returns False, leaving the figure to tight_layout, when the last row is not full: the axes above its
    gaps then carry an x label between the rows."""
    import matplotlib as mpl
    from matplotlib.transforms import Bbox

    rows, cols = axes[0].get_subplotspec().get_gridspec().get_geometry()
    if len(axes) != rows * cols:
        return False
    renderer = fig.canvas.get_renderer()
    inch = fig.dpi
    pad = 1.08 * mpl.rcParams["font.size"] / 72 * inch
    tick = mpl.rcParams["xtick.major.size"] / 72 * inch  # the x tick marks below the upper rows
    left, right = np.zeros((rows, cols)), np.zeros((rows, cols))
    top, bottom = np.zeros((rows, cols)), np.zeros((rows, cols))
    for k, ax in enumerate(axes):
        i, j = divmod(k, cols)
        ax.title.set_y(1.0)  # where the draw starts placing it (a draw before this one may have lifted it)
        box, title = ax.bbox, ax.title.get_window_extent(renderer)
        boxes = [box, ax.yaxis.get_tightbbox(renderer), title]
        offset = ax.yaxis.offsetText
        lifted = False
        if offset.get_visible() and offset.get_text():
            o = offset.get_window_extent(renderer)
            if Bbox.intersection(title, o) is not None:  # the draw lifts the title by the offset text's top
                boxes.append(title.translated(0, o.y1 - box.y1))
                lifted = True
        # a title that stays where it is is left there by the draw, which would otherwise measure the whole y
        # axis of every axes once more (for its offset text) only to find so: a fifth of a grid's draw
        ax._autotitlepos = lifted
        if i == rows - 1:
            boxes.append(ax.xaxis.get_tightbbox(renderer))
        tight = Bbox.union([b for b in boxes if b is not None])
        left[i, j], right[i, j] = box.x0 - tight.x0, tight.x1 - box.x1
        top[i, j] = tight.y1 - box.y1
        bottom[i, j] = box.y0 - tight.y0 if i == rows - 1 else max(box.y0 - tight.y0, tick)
    w, h = fig.get_size_inches() * inch
    suptitle = sum(t.get_window_extent(renderer).height + pad for t in fig.texts)  # the suptitle, above the axes
    margins = dict(
        left=left[:, 0].max() + pad,
        right=right[:, -1].max() + pad,
        top=top[0].max() + pad + suptitle,
        bottom=bottom[-1].max() + pad,
    )
    wgap = (right[:, :-1] + left[:, 1:]).max() + pad if cols > 1 else 0.0
    hgap = (bottom[:-1] + top[1:]).max() + pad if rows > 1 else 0.0
    ax_w = (w - margins["left"] - margins["right"] - (cols - 1) * wgap) / cols
    ax_h = (h - margins["top"] - margins["bottom"] - (rows - 1) * hgap) / rows
    fig.subplots_adjust(
        left=margins["left"] / w,
        right=1 - margins["right"] / w,
        bottom=margins["bottom"] / h,
        top=1 - margins["top"] / h,
        wspace=wgap / ax_w,
        hspace=hgap / ax_h,
    )
    return True


def _save(fig, path, grid=None):
    """Lay out and write a figure: with :func:`_place_grid` when ``grid`` (its axes) is given, else with
    tight_layout."""
    from ..foundation.runs import atomic_open

    if grid is None:
        fig.tight_layout()
    elif not _place_grid(fig, grid):  # a grid with gaps in its last row (a tree's 19 joints): below its title
        renderer = fig.canvas.get_renderer()
        title = sum(t.get_window_extent(renderer).height for t in fig.texts) * 1.3
        fig.tight_layout(rect=(0.0, 0.0, 1.0, 1.0 - title / (fig.get_size_inches()[1] * fig.dpi)))
    # tight_layout leaves a placeholder layout engine on the figure, and savefig does a whole extra draw
    # (without rasterising) for any figure that has an engine; with none the figure is drawn only once
    fig.set_layout_engine(None)
    with atomic_open(path, "wb") as f:
        write_png(fig, f)  # what savefig writes, for half the time of its PNG encoding


_LOADED: dict = {}  # this process's runs of the last scenario drawn: {run folder: (its files' stamp, the run)}


def _load(result_class, run_folder: str):
    """``result_class.load(run_folder)``, kept for later calls on the same scenario (the study's last scenario is
    drawn one figure a task, a worker drawing several); read again when a file of the folder has changed
    (name, size or modification time), and only the last scenario's runs are kept."""
    stamp = sorted((e.name, e.stat().st_size, e.stat().st_mtime_ns) for e in os.scandir(run_folder) if e.is_file())
    kept = _LOADED.get(run_folder)
    if kept is not None and kept[0] == stamp:
        return kept[1]
    scenario = os.path.dirname(run_folder)
    for key in [k for k in _LOADED if os.path.dirname(k) != scenario]:
        del _LOADED[key]
    _LOADED[run_folder] = (stamp, result_class.load(run_folder))
    return _LOADED[run_folder][1]


def has_figure(s: Scenario, name: str) -> bool:
    """Whether scenario ``s`` has the figure ``name`` of :data:`FIGURES`: the tip's only on the ellipse, the hands'
    only on a tree (the masses' only with an adaptive controller, which the runs tell). A tree scenario has no
    tip figures: its hands' errors against time are hand_error.png, and their paths in 3D are what ``soarobot
    animate`` draws from the run folder."""
    if name == "hands":
        return s.robot is not None
    return name != "tip" or s.trajectory == "ellipse"


def scenario_figures(s: Scenario, folder: str, only=None) -> list[str]:
    """Write the figures of one scenario from its run folders, or ``only`` those of :data:`FIGURES` named
    there; returns their paths."""
    from ..simulation.simulator import SimulationResult

    want = set(FIGURES if only is None else only)
    plt = _pyplot()
    runs = {
        c: _load(SimulationResult, os.path.join(folder, c))
        for c in (("ctc",) if want == {"desired"} else s.controllers)
    }
    ref = runs["ctc"]
    n = ref.q.shape[1]
    joints, scale, unit = [f"joint {k + 1}" for k in range(n)], DEG, "deg"
    if s.robot is not None:  # a tree's joints by name (19 on Baxter), its sliders (the fingers) in mm
        from .tree import joint_units

        joints, scale, unit = *joint_units(ref), "deg; mm"
    head = f"§{s.thesis} {s.title}" if s.thesis else s.title
    paths = []

    if "desired" in want:
        paths.append(_desired(plt, head, ref, joints, folder, scale, unit))
    if "errors" in want:
        fig, axes = _grid(plt, f"{head}: joint error e = q_d − q", f"e ({unit})", n, joints)
        _per_controller(axes, s, runs, lambda r: r.error * scale)
        paths.append(os.path.join(folder, "errors.png"))
        _save(fig, paths[-1], grid=axes)
    if "torques" in want:
        paths.append(_torques(plt, head, s, runs, joints, folder))
    adaptive = {c: r for c, r in runs.items() if r.phi_hat is not None}
    if "masses" in want and adaptive:
        paths.append(_masses(plt, head, s, adaptive, ref, folder))
    if "tip" in want and has_figure(s, "tip"):
        paths += _tip_figures(plt, head, s, runs, folder)
    if "hands" in want and has_figure(s, "hands"):
        paths.append(_hand_error(plt, head, s, runs, folder))
    return paths


def _desired(plt, head: str, ref, joints: list, folder: str, scale=DEG, unit: str = "deg") -> str:
    fig, axes = _grid(plt, f"{head}: desired joint trajectory", f"q_d ({unit})", len(joints), joints)
    q_des = ref.q_des * scale
    for k, ax in enumerate(axes):
        _plot(ax, ref.time, q_des[:, k], color="k")
    path = os.path.join(folder, "desired.png")
    _save(fig, path, grid=axes)
    return path


def _torques(plt, head: str, s: Scenario, runs: dict, joints: list, folder: str) -> str:
    n = len(joints)
    limits = np.asarray(runs["ctc"].config["plant"]["effort_limits"], float)
    where = "the URDF's effort limits" if s.robot is not None else "the Table 6.2 limits"
    fig, axes = _grid(
        plt,
        f"{head}: commanded torque (clipped at {where}, dashed) and, dotted, the demand beyond them",
        "τ (N·m)",
        n,
        joints,
    )
    _per_controller(axes, s, runs, lambda r: r.tau, legend=n - 1)  # the wrist's panel has room
    for k, ax in enumerate(axes):
        for sign in (1, -1):
            ax.axhline(sign * limits[k], color="k", ls="--", lw=1.0, zorder=1)
    _demand_beyond_limits(axes, s, runs)
    path = os.path.join(folder, "torques.png")
    _save(fig, path, grid=axes)
    return path


def _demand_beyond_limits(axes, s: Scenario, runs: dict) -> None:
    """Each controller's demanded torque where the clip changed it (NaN elsewhere), dotted in its colour over the
    clipped curves: what the law asked for beyond the limits, which the clipped torque alone hides."""
    for c, r in runs.items():
        beyond = np.where(r.tau_demand != r.tau, r.tau_demand, np.nan)
        if not np.isfinite(beyond).any():
            continue
        style = {**_style(s, c), "ls": ":", "label": f"{s.label(c)}, demanded"}
        for k, ax in enumerate(axes):
            if np.isfinite(beyond[:, k]).any():
                _plot(ax, r.time, beyond[:, k], lw=1.2, zorder=30, **style)


# The ticks of the masses' log axes (φ̂ / true mass, kept within 0.1×–10×): the coarsest of these ladders that puts
# at least three ticks on an axis. Every axis spans at least 0.8–1.25, where the finest one has five.
RATIO_TICKS = (
    (0.1, 0.2, 0.5, 1, 2, 5, 10),
    (0.1, 0.2, 0.3, 0.5, 0.7, 1, 1.5, 2, 3, 5, 7, 10),
    (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1, 1.1, 1.2, 1.5, 2, 3, 4, 5, 7, 10),
)


def ratio_ticks(lo: float, hi: float) -> list:
    """The ticks of a mass-ratio axis from ``lo`` to ``hi``: of :data:`RATIO_TICKS`, the first ladder with three
    or more ticks in the range (the last one's otherwise)."""
    for ladder in RATIO_TICKS:
        ticks = [t for t in ladder if lo <= t <= hi]
        if len(ticks) >= 3:
            break
    return ticks


def true_link_masses(s: Scenario, ref, folder: str) -> np.ndarray:
    """The link masses the estimates are scored against: the plant's bodies (``ref.true_masses``); in a scenario
    whose plant differs from the model beyond the masses (an uncertainty scenario), its true robot's bare links,
    as the summary's tables score them (the plant's tip body also carries a payload there)."""
    if not s.truth:
        return np.asarray(ref.true_masses, float)
    from ..model.robots import load_robot
    from ..foundation.runs import read_json
    from .uncertain import true_robot

    run = read_json(os.path.join(folder, "ctc", DONE))["spec"]["run"]  # the run settings of the study
    nominal = load_robot(run.get("robot", "irb6620"), tip_link=run.get("tip_link"))
    return np.asarray(true_robot(nominal, s.truth).masses, float)


# Why eq. 5.27's one scalar swings early (measured on sine-x2: 2× → 0.48× at 54 ms, 1.37× at 0.1 s, within 3 % by
# 0.3 s): the gain rule puts the averaged estimate's mode at T = 0.1 s, the PD loop's own time constant, where the
# averaging it rests on does not hold, so estimate and error ring together before they settle.
RANK_ONE_NOTE = (
    "eq. 5.27 with Γ by rule: its one scalar overshoots the truth and rings (period ≈ 0.1 s) in the first "
    "0.3 s, the rule having set its mode at the PD loop's own T = 0.1 s; the errors are scored from half-way"
)


def _rank_one_overshoots(s: Scenario, c: str, r, true) -> bool:
    """Whether controller c runs eq. 5.27 (one scalar) and its estimate crossed the truth by more than a quarter
    within the first 0.5 s, the swing :data:`RANK_ONE_NOTE` explains."""
    if not (s.law(c) == "act" and s.controller_params.get(c, {}).get("regressor") == "thesis"):
        return False
    ratio = r.phi_hat[r.time < 0.5, 0] / true[0]
    start = ratio[0] - 1.0
    return bool(start != 0.0 and (np.sign(start) * (ratio - 1.0)).min() < -0.25)


def _masses(plt, head: str, s: Scenario, adaptive: dict, ref, folder: str) -> str:
    n = ref.q.shape[1]
    sine = (s.trajectory_type or s.trajectory) == "joint-sine"
    true = true_link_masses(s, ref, folder)
    names = [f"link {k + 1}, {true[k]:.3g} kg" + (" (little excited)" if sine and k < 2 else "") for k in range(n)]
    title = f"{head}: link-mass estimates (model starts at {factor_text(s.mass_factor)})"
    if any(_rank_one_overshoots(s, c, r, true) for c, r in adaptive.items()):
        title += "\n" + RANK_ONE_NOTE
    fig, axes = _grid(plt, title, "φ̂ / true mass", n, names)
    for ax in axes:
        ax.axhline(1.0, color="k", ls="--", lw=1.2, label="true", zorder=1)
    _per_controller(axes, s, adaptive, lambda r: r.phi_hat / true)
    # a log axis: the estimates are kept within 0.1×–10× the model's masses (§5.3.4), never near 0
    for ax in axes:
        ax.set_yscale("log")
        lo, hi = ax.get_ylim()
        lo, hi = min(lo, 0.8), max(hi, 1.25)
        ax.set_ylim(lo, hi)
        ticks = ratio_ticks(lo, hi)
        ax.set_yticks(ticks)
        ax.set_yticklabels([f"{t:g}" for t in ticks])
        ax.minorticks_off()
    path = os.path.join(folder, "masses.png")
    _save(fig, path, grid=axes)
    return path


def _tip_figures(plt, head: str, s: Scenario, runs: dict, folder: str) -> list[str]:
    cols = min(2, len(runs))
    rows = int(np.ceil(len(runs) / cols))
    fig = plt.figure(figsize=(5.0 * cols, 4.6 * rows), dpi=DPI)
    fig.suptitle(f"{head}: tip path (desired green, actual red)", fontsize=12)
    for i, (c, r) in enumerate(runs.items()):
        ax = fig.add_subplot(rows, cols, i + 1, projection="3d")
        sl = _every(len(r.time))
        pd, pa = r.tip_des[sl, :3, 3], r.tip[sl, :3, 3]
        ax.plot(*pd.T, color="green", lw=2.0, label="desired")
        ax.plot(*pa.T, color="red", lw=1.0, label="actual")
        ax.set_title(s.label(c), fontsize=10)
        # no lift: in the fixed default view the 3D axes' tick labels stay below the top of the axes (the draw
        # would otherwise measure all three 3D axes to find so, a fifth of this figure's time)
        ax._autotitlepos = False
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
        span = np.ptp(np.vstack([pd, pa]), axis=0).max() / 2 + 1e-3
        mid = pd.mean(axis=0)
        ax.set_xlim(mid[0] - span, mid[0] + span)
        ax.set_ylim(mid[1] - span, mid[1] + span)
        ax.set_zlim(mid[2] - span, mid[2] + span)
        if i == 0:
            ax.legend(fontsize=7)
    path3d = os.path.join(folder, "tip_path.png")
    _save(fig, path3d)
    plt.close(fig)  # not reused: a 3D axes does not come out the same when drawn again

    fig, ax = _reused("tip error", lambda: plt.subplots(figsize=(8, 3.6), dpi=DPI))
    err = {c: np.linalg.norm(r.tip_des[:, :3, 3] - r.tip[:, :3, 3], axis=1)[:, None] * 1e3 for c, r in runs.items()}
    lines = {}
    for z, c in enumerate(sorted(err, key=lambda c: -float(err[c].max()))):  # largest first, later ones thinner
        lines[c] = _plot(ax, runs[c].time, err[c][:, 0], lw=max(1.0, 2.6 - 0.4 * z), zorder=2 + z, **_style(s, c))
    ax.set_ylim(bottom=0)
    ax.set_title(f"{head}: tip position error", fontsize=10)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("‖p_d − p‖ (mm)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(handles=[lines[c] for c in s.controllers if c in lines], fontsize=8)
    path_err = os.path.join(folder, "tip_error.png")
    _save(fig, path_err, grid=[ax])
    return [path3d, path_err]


def _hand_error(plt, head: str, s: Scenario, runs: dict, folder: str) -> str:
    """A tree scenario's hand_error.png: each hand's position error ‖p_d − p‖ against time, one panel a hand, a
    curve per controller (the hands posed from the recorded q_des and q, :func:`soarobot.study.tree.hand_errors`)."""
    from .tree import hand_errors

    errors = {c: hand_errors(r) for c, r in runs.items()}
    hands = errors["ctc"][0]
    fig, axes = _reused(
        ("hands", len(hands)),
        lambda: plt.subplots(len(hands), 1, figsize=(8, 2.6 * len(hands) + 0.6), dpi=DPI, sharex=True, squeeze=False),
    )
    axes = list(axes.flat)
    fig.suptitle(f"{head}:\nhand position error", fontsize=11)
    for k, (ax, hand) in enumerate(zip(axes, hands)):
        lines = {}
        order = sorted(errors, key=lambda c: -float(errors[c][2][k].max(initial=0.0)))
        for z, c in enumerate(order):  # largest first, later ones thinner
            _, t, e = errors[c]
            lines[c] = _plot(ax, t, e[k], lw=max(1.0, 2.6 - 0.4 * z), zorder=2 + z, **_style(s, c))
        ax.set_yscale("log")  # computed torque's tens of mm beside the adaptive laws' tenths
        ax.set_title(hand, fontsize=10)
        ax.set_ylabel("‖p_d − p‖ (mm)")
        ax.grid(True, which="both", alpha=0.3)
        if k == 0:
            ax.legend(handles=[lines[c] for c in s.controllers if c in lines], fontsize=8)
    axes[-1].set_xlabel("time (s)")
    path = os.path.join(folder, "hand_error.png")
    _save(fig, path, grid=axes)
    return path

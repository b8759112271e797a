"""The sweep's report from its table: summary.md / summary.json (per controller: statuses, saturation, the
medians and 5th/95th percentiles of the error ratios to computed torque, how often each beats it) and the
figures (ECDFs of the ratios, error against the mass mismatch, a gain heat map when gains are swept)."""

from __future__ import annotations

import json
import math
import textwrap
import os

import numpy as np

from ..foundation.plots import pyplot as _pyplot
from ..foundation.runs import atomic_open
from .spec import REFERENCE, SHARED_GAINS, Sweep, known_controllers, study_controllers

LABELS = {
    "ctc": "computed torque",
    "act": "adaptive (Craig)",
    "slotine-li": "adaptive (Slotine–Li)",
    "pdg": "PD + gravity",
}
COLORS = {"ctc": "tab:blue", "act": "tab:orange", "slotine-li": "tab:green", "pdg": "tab:gray"}
STUDY_COLORS = ("tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan")


def controller_label(c: str) -> str:
    """A controller's label: its own, or a study law's from its [controller.NAME] table."""
    return LABELS.get(c) or study_controllers()[c][2] or c


def color(c: str) -> str:
    """Controller ``c``'s colour in the sweep's figures: the built-in laws' own, a study law's from STUDY_COLORS."""
    return COLORS.get(c) or STUDY_COLORS[list(study_controllers()).index(c) % len(STUDY_COLORS)]


# how the summary shows a metric: (label, unit, scale from the metric's unit)
DISPLAY = {
    "rms_second_half": ("joint RMS error, 2nd half", "deg", 180 / math.pi),
    "max_second_half": ("joint max error, 2nd half", "deg", 180 / math.pi),
    "rms": ("joint RMS error", "deg", 180 / math.pi),
    "max": ("joint max error", "deg", 180 / math.pi),
    "tip_position_rms_mm_second_half": ("tip RMS error, 2nd half", "mm", 1.0),
    "tip_position_max_mm_second_half": ("tip max error, 2nd half", "mm", 1.0),
    "tip_position_rms_mm": ("tip RMS error", "mm", 1.0),
    "tip_position_max_mm": ("tip max error", "mm", 1.0),
}


def _label(metric: str) -> str:
    return DISPLAY.get(metric, (metric.replace("_", " "), "", 1.0))[0]


def _column(data: dict, name: str) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in data[name]], dtype=float)


def summarize(sweep: Sweep, data: dict, rows=None) -> dict:
    """Per controller: run counts by status, the share saturated, and per ratio metric the median, 5th and
    95th percentiles and the share below 1 (over the draws where both it and computed torque ran ok).
    ``rows``: a mask of the table's rows to summarize (default: all)."""
    ctrl = np.array(data["controller"])
    status = np.array(data["status"])
    rows = np.ones(len(ctrl), dtype=bool) if rows is None else rows
    sat = _column(data, "saturated_fraction")
    out = {}
    for c in sweep.controllers:
        mine = rows & (ctrl == c)
        ok = mine & (status == "ok")
        row = {
            "runs": int(mine.sum()),
            **{s: int((mine & (status == s)).sum()) for s in ("ok", "diverged", "refused", "error")},
        }
        row["diverged_fraction"] = row["diverged"] / max(1, row["runs"])
        row["saturated_fraction"] = float((sat[ok] > 0).mean()) if ok.any() else math.nan
        row["metrics"] = {}
        for m in sweep.ratios:
            v = _column(data, m)[ok]
            r = _column(data, f"ratio_{m}")[mine]
            r = r[np.isfinite(r)]
            scale = DISPLAY.get(m, ("", "", 1.0))[2]
            row["metrics"][m] = {
                "median": float(np.median(v) * scale) if v.size else math.nan,
                "ratio_n": int(r.size),
                "ratio_median": float(np.median(r)) if r.size else math.nan,
                "ratio_p5": float(np.percentile(r, 5)) if r.size else math.nan,
                "ratio_p95": float(np.percentile(r, 95)) if r.size else math.nan,
                "beats_reference": float((r < 1).mean()) if r.size else math.nan,
            }
        out[c] = row
    return out


FIGURES = ("ratio_ecdf.png", "error_vs_mismatch.png", "gain_heatmap.png")  # what figures/ gets, no more
MAX_GRID_POINTS = 12  # summary.md breaks the ratios down per grid point up to this many


def by_grid_point(sweep: Sweep, data: dict) -> list[dict]:
    """The summary of each grid point's draws: [{"point": {key: value}, "controllers": summarize(...)}]."""
    if not sweep.grid or sweep.n_draws // sweep.draws > MAX_GRID_POINTS:
        return []
    point = np.array(data["draw"]) // sweep.draws
    return [
        {
            "point": {k: sweep.draw(g * sweep.draws)[k] for k in sweep.grid},
            "controllers": summarize(sweep, data, point == g),
        }
        for g in range(sweep.n_draws // sweep.draws)
    ]


def _fmt(x, f="{:.3g}") -> str:
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else f.format(x)


def markdown(sweep: Sweep, summary: dict, timing: dict) -> str:
    """The sweep's summary.md: runs and draws, what was swept, each controller's error ratios to computed
    torque, and the timing."""
    per = summary["controllers"]
    lines = [
        f"# Sweep: {sweep.title}",
        "",
        f"{summary['runs']} runs = {summary['draws']} draws × {len(sweep.controllers)} "
        f"controller{'s' if len(sweep.controllers) > 1 else ''} "
        f"({', '.join(sweep.controllers)}), from `{os.path.basename(sweep.source)}`; robot {sweep.robot}, "
        f"plant {sweep.plant}.",
        "",
    ]
    if sweep.swept:
        lines += ["Swept: " + ", ".join(f"`{k}`" for k in sweep.swept) + ".", ""]
    lines += [
        "| controller | runs | ok | diverged | diverged (%) | refused | error | saturated (% of ok) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c, r in per.items():
        lines.append(
            f"| {controller_label(c)} | {r['runs']} | {r['ok']} | {r['diverged']} | "
            f"{_fmt(100 * r['diverged_fraction'], '{:.1f}')} | {r['refused']} | {r['error']} | "
            f"{_fmt(100 * r['saturated_fraction'], '{:.1f}')} |"
        )
    for m in sweep.ratios:
        unit = DISPLAY.get(m, ("", "", 1))[1]
        lines += [
            "",
            f"**{_label(m)}** ({m}): the median value, and the ratio of each run's to computed torque's on "
            "the same draw (draws where both ran ok):",
            "",
            f"| controller | median ({unit or 'value'}) | ratio median | ratio 5th pct | ratio 95th pct | "
            "beats computed torque (ratio < 1) |",
            "|---|---|---|---|---|---|",
        ]
        for c, r in per.items():
            s = r["metrics"][m]
            beats = "–" if c == REFERENCE else f"{_fmt(100 * s['beats_reference'], '{:.1f} %')} of {s['ratio_n']}"
            lines.append(
                f"| {controller_label(c)} | {_fmt(s['median'])} | {_fmt(s['ratio_median'])} | {_fmt(s['ratio_p5'])} | "
                f"{_fmt(s['ratio_p95'])} | {beats} |"
            )
    if summary.get("grid_points") and len(per) > 1:
        lines += [
            "",
            "Per grid point, the ratio medians (5th–95th percentile) and how often each beats computed torque:",
            "",
            "| "
            + " | ".join(sweep.grid)
            + " | controller | "
            + " | ".join(f"{_label(m)} ÷ CTC" for m in sweep.ratios)
            + " |",
            "|" + "---|" * (len(sweep.grid) + 1 + len(sweep.ratios)),
        ]
        for g in summary["grid_points"]:
            for c, r in g["controllers"].items():
                if c == REFERENCE:
                    continue
                cells = [
                    f"{_fmt(s['ratio_median'])} ({_fmt(s['ratio_p5'])}–{_fmt(s['ratio_p95'])}), < 1 in "
                    f"{_fmt(100 * s['beats_reference'], '{:.0f} %')}"
                    for s in r["metrics"].values()
                ]
                lines.append(
                    "| "
                    + " | ".join(f"{v}" for v in g["point"].values())
                    + f" | {controller_label(c)} | "
                    + " | ".join(cells)
                    + " |"
                )
    lines += _timing_lines(timing)
    return "\n".join(lines) + "\n"


def _timing_lines(timing: dict) -> list[str]:
    """summary.md's last lines: where and how long the runs ran, each controller's median wall time per run and
    the loops that ran them."""
    lines: list[str] = []
    if timing.get("run_s"):
        n = timing.get("workers", 0)
        lines += [
            "",
            f"Ran in {timing['run_s']:.1f} s on {n} worker{'s' if n != 1 else ''} "
            f"({timing.get('where', 'Dask')}, "
            f"batches of {timing.get('batch_size')} runs; numba warm-up {timing.get('warm_s', 0):.1f} s).",
        ]
    if timing.get("loops"):
        median = ", ".join(f"{c} {v:.3g} s" for c, v in timing["run_wall_time_s_median"].items())
        loops = ", ".join(f"{n} {loop}" for loop, n in sorted(timing["loops"].items()))
        lines += ["", f"Wall time per run, median: {median}. Loops: {loops}."]
    return lines


def write_report(sweep: Sweep, results_path: str, out_dir: str, *, figures: bool = True, timing=None) -> dict:
    """summary.md, summary.json and (with ``figures``) figures/*.png from results.parquet; returns the summary."""
    import pyarrow.parquet as pq

    data = pq.read_table(results_path).to_pydict()
    timing = dict(timing or {})
    status = data["status"]
    summary = {
        "source": sweep.source,
        "runs": len(status),
        "draws": sweep.n_draws,
        "statuses": {s: status.count(s) for s in sorted(set(status))},
        "controllers": summarize(sweep, data),
        "grid_points": by_grid_point(sweep, data),
        "timing": timing,
    }
    for name, text in (
        ("summary.json", json.dumps(summary, indent=2, default=float) + "\n"),
        ("summary.md", markdown(sweep, summary, timing)),
    ):
        with atomic_open(os.path.join(out_dir, name)) as f:
            f.write(text)
    if figures:
        summary["figures"] = write_figures(sweep, data, os.path.join(out_dir, "figures"))
    return summary


# ---------------------------------------------------------------------------------------------------------
# figures
# ---------------------------------------------------------------------------------------------------------
def _save(fig, path: str, rect=(0.0, 0.0, 1.0, 1.0)) -> str:
    """Lay ``fig`` out within ``rect`` (of the figure: room left for a legend outside it) and write it."""
    import matplotlib.pyplot as plt

    fig.tight_layout(rect=rect)
    with atomic_open(path, "wb") as f:
        fig.savefig(f, format="png", dpi=110)
    plt.close(fig)
    return path


def gain_keys(sweep: Sweep) -> list[str]:
    """The swept settings that are controller gains (shared or one controller's) with one number per draw
    (a gain swept as per-joint lists has no axis to plot on)."""
    out = []
    for k in sweep.swept:
        owner = k.split(".", 1)[0]
        scalar = (
            all(isinstance(v, (int, float)) for v in sweep.grid[k])
            if k in sweep.grid
            else sweep.random[k].kind != "choice" or all(isinstance(v, (int, float)) for v in sweep.random[k].args)
        )
        if (
            (k in SHARED_GAINS or (owner in known_controllers() and "." in k))
            and k.split(".")[-1] != "regressor"
            and scalar
        ):
            out.append(k)
    return out


def mass_keys(sweep: Sweep) -> list[str]:
    """The swept keys that are mass factors (``mass_factor`` or ``mass_factor_link<k>``) or the payload's mass."""
    return [k for k in sweep.swept if k in ("mass_factor", "payload_mass") or k.startswith("mass_factor_link")]


def write_figures(sweep: Sweep, data: dict, folder: str) -> list[str]:
    """Write the sweep's figures into ``folder`` (created if needed): the ratio ECDF, the error against mass
    mismatch and the gain heat map, each when the sweep has what it needs; returns their paths."""
    os.makedirs(folder, exist_ok=True)
    plt = _pyplot()
    ratios = bool(_others(sweep))  # the ratio figures need a controller besides the reference
    paths = [_ecdf_figure(plt, sweep, data, folder)] if ratios else []
    if mass_keys(sweep):
        paths.append(_mismatch_figure(plt, sweep, data, folder))
    if gain_keys(sweep) and ratios:
        paths.append(_gain_figure(plt, sweep, data, folder))
    return [p for p in paths if p]


def _others(sweep: Sweep) -> list[str]:
    return [c for c in sweep.controllers if c != REFERENCE]


def _ecdf_figure(plt, sweep, data, folder):
    ctrl = np.array(data["controller"])
    ms = list(sweep.ratios)
    fig, axes = plt.subplots(1, len(ms), figsize=(5.6 * len(ms), 4.2), squeeze=False)
    for ax, m in zip(axes[0], ms):
        r = _column(data, f"ratio_{m}")
        for c in _others(sweep):
            x = np.sort(r[(ctrl == c) & np.isfinite(r)])
            if not x.size:
                continue
            y = np.arange(1, x.size + 1) / x.size
            ax.step(
                x,
                y,
                where="post",
                color=color(c),
                lw=1.8,
                label=f"{controller_label(c)}: median {np.median(x):.2g}, < 1 in {100 * (x < 1).mean():.0f} %",
            )
        ax.axvline(1.0, color=color(REFERENCE), ls="--", lw=1.2, label="computed torque (ratio 1)")
        ax.set_xscale("log")
        ax.set_ylim(0, 1.02)
        ax.set_xlabel(f"{_label(m)} ÷ computed torque's (same draw)")
        ax.set_ylabel("fraction of draws ≤ x")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    fig.suptitle(f"{sweep.title}: error ratios to computed torque ({sweep.n_draws} draws)", fontsize=11)
    return _save(fig, os.path.join(folder, FIGURES[0]))


def _binned_median(x, y, bins: int = 8):
    """Medians of y in equal-count bins of x: (bin centres, medians)."""
    order = np.argsort(x)
    x, y = x[order], y[order]
    parts = [p for p in np.array_split(np.arange(x.size), min(bins, max(1, x.size // 5))) if p.size]
    return np.array([np.median(x[p]) for p in parts]), np.array([np.median(y[p]) for p in parts])


def _mismatch_figure(plt, sweep, data, folder):
    keys = mass_keys(sweep)
    m = sweep.ratios[0]
    label, unit, scale = DISPLAY.get(m, (m, "", 1.0))
    ctrl = np.array(data["controller"])
    ok = np.array(data["status"]) == "ok"
    v = _column(data, m) * scale
    cols = min(3, len(keys))
    rows = math.ceil(len(keys) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.4 * cols, 3.3 * rows + 0.5), squeeze=False, sharey=True)
    split = False
    for ax, k in zip(axes.flat, keys):
        x = _column(data, k)
        groups = _other_grid_points(sweep, data, k)  # a median line per point of the other grid keys
        split |= len(groups) > 1
        for c in sweep.controllers:
            sel = ok & (ctrl == c) & np.isfinite(x)
            ax.scatter(x[sel], v[sel], s=7, alpha=0.35, color=color(c), edgecolors="none")
            for style, (name, members) in zip(_STYLES, groups):
                part = sel & members
                if part.sum() >= 5:
                    bx, by = _binned_median(x[part], v[part])
                    ax.plot(bx, by, style, color=color(c), lw=2.0, label=controller_label(c) + name)
        if k != "payload_mass":
            ax.axvline(1.0, color="k", lw=0.8, alpha=0.5)
        ax.set_yscale("log")
        ax.set_xlabel(f"{k} (kg, true)" if k == "payload_mass" else f"{k} (model ÷ true)")
        ax.grid(True, which="both", alpha=0.3)
    for ax in axes[:, 0]:
        ax.set_ylabel(f"{label} ({unit})" if unit else label)
    for ax in list(axes.flat)[len(keys) :]:
        ax.set_visible(False)
    handles, names = axes.flat[0].get_legend_handles_labels()
    if handles and not split:
        axes.flat[0].legend(fontsize=7, loc="best")
    bottom = 0.0
    if handles and split:  # a line per controller and grid point: below the panels, not over the runs
        ncol = 2 if cols > 1 else 1  # one panel is too narrow for two columns of these labels
        extra = 0.17 * math.ceil(len(names) / ncol)  # inches, a legend row each
        w, h = fig.get_size_inches()
        fig.set_size_inches(w, h + extra)
        fig.legend(handles, names, fontsize=7, loc="lower center", ncol=ncol, frameon=False)
        bottom = (extra + 0.1) / (h + extra)
    lines = "binned medians, one line style per grid point" if split else "binned medians"
    title = f"{sweep.title}: error against the mass mismatch (dots: runs; lines: {lines})"
    fig.suptitle(textwrap.fill(title, 50 * cols), fontsize=11)  # wrapped to the panels' width
    return _save(fig, os.path.join(folder, FIGURES[1]), rect=(0.0, bottom, 1.0, 1.0))


_STYLES = ("-", "--", ":", "-.")  # the median lines of up to four grid points; more are pooled in one


def _other_grid_points(sweep, data, key: str) -> list[tuple[str, np.ndarray]]:
    """(legend suffix, rows) of each point of the grid keys other than ``key``, when there are 2 to 4 of them
    (the medians of runs at different grid settings would zigzag between them: a pick-up at 0 s or at 10 s);
    else one group of all rows."""
    others = [g for g in sweep.grid if g != key]
    rows = np.ones(len(data["controller"]), dtype=bool)
    if not others:
        return [("", rows)]
    values = [tuple(_column_values(data, g)) for g in others]
    points = sorted(set(zip(*values)), key=str)
    if not 2 <= len(points) <= len(_STYLES):
        return [("", rows)]
    at = list(zip(*values))
    return [
        (", " + ", ".join(f"{g} = {v}" for g, v in zip(others, p)), np.array([a == p for a in at], dtype=bool))
        for p in points
    ]


def _column_values(data: dict, name: str) -> list:
    """A column as Python values (a grid key's may be strings, which :func:`_column` does not take)."""
    return np.asarray(data[name]).tolist()


def _levels(x: np.ndarray, grid_values, bins: int = 6):
    """Bin edges for a gain axis: its grid values, or equal-count bins of its random draws."""
    if grid_values is not None:
        vals = np.array(sorted(float(v) for v in grid_values))
        return vals, [np.isclose(x, v) for v in vals], [f"{v:.3g}" for v in vals]
    edges = np.quantile(x, np.linspace(0, 1, bins + 1))
    idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, bins - 1)
    centres = np.sqrt(edges[:-1] * edges[1:]) if (edges > 0).all() else (edges[:-1] + edges[1:]) / 2
    return centres, [idx == b for b in range(bins)], [f"{c:.3g}" for c in centres]


def _gain_label(key: str, controller: str) -> str:
    """An axis label for gain ``key``, saying so when ``controller`` does not take it (it then changes only
    the reference's run, the denominator)."""
    owners = SHARED_GAINS.get(key) or (key.split(".", 1)[0],)
    return key if controller in owners else f"{key} ({', '.join(o for o in owners)} only)"


def _gain_figure(plt, sweep, data, folder):
    from matplotlib.colors import LogNorm
    from matplotlib.ticker import NullFormatter

    keys = gain_keys(sweep)
    m = sweep.ratios[0]
    r = _column(data, f"ratio_{m}")
    ctrl = np.array(data["controller"])
    others = _others(sweep)
    fig, axes = plt.subplots(1, len(others), figsize=(5.2 * len(others), 4.4), squeeze=False)
    for ax, c in zip(axes[0], others):
        mine = (ctrl == c) & np.isfinite(r)
        xs = _column(data, keys[0])
        _, xmasks, xlabels = _levels(xs, sweep.grid.get(keys[0]))
        if len(keys) == 1:
            med = [np.median(r[mine & mk]) if (mine & mk).any() else np.nan for mk in xmasks]
            ax.plot(range(len(med)), med, "o-", color=color(c))
            ax.axhline(1.0, color=color(REFERENCE), ls="--", lw=1.0)
            ax.set_xticks(range(len(med)), xlabels)
            ax.set_xlabel(_gain_label(keys[0], c))
            ax.set_ylabel(f"median {_label(m)} ÷ computed torque's")
            ax.set_yscale("log")
            ax.grid(True, alpha=0.3)
            ax.set_title(controller_label(c), fontsize=10)
            continue
        ys = _column(data, keys[1])
        _, ymasks, ylabels = _levels(ys, sweep.grid.get(keys[1]))
        grid = np.array(
            [[np.median(r[mine & xm & ym]) if (mine & xm & ym).any() else np.nan for xm in xmasks] for ym in ymasks]
        )
        with np.errstate(divide="ignore", invalid="ignore"):
            lg = np.abs(np.log10(grid))
        span = 10 ** max(0.3, np.nanmax(lg)) if np.isfinite(lg).any() else 10.0
        im = ax.imshow(grid, origin="lower", cmap="RdBu_r", norm=LogNorm(1 / span, span), aspect="auto")
        for i in range(grid.shape[0]):
            for j in range(grid.shape[1]):
                dark = np.isfinite(lg[i, j]) and lg[i, j] > 0.6 * np.log10(span)
                ax.text(
                    j,
                    i,
                    "–" if not np.isfinite(grid[i, j]) else f"{grid[i, j]:.2g}",
                    ha="center",
                    va="center",
                    fontsize=9,
                    color="white" if dark else "black",
                )
        ax.set_xticks(range(len(xlabels)), xlabels)
        ax.set_yticks(range(len(ylabels)), ylabels)
        ax.set_xlabel(_gain_label(keys[0], c))
        ax.set_ylabel(_gain_label(keys[1], c))
        ax.set_title(f"{controller_label(c)}: median ratio", fontsize=10)
        bar = fig.colorbar(im, ax=ax, label="median ratio (blue: beats computed torque)")
        ticks = [t for t in (0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1, 2, 5, 10, 20, 50, 100) if 1 / span <= t <= span]
        bar.set_ticks(ticks, labels=[f"{t:g}" for t in ticks])
        bar.ax.yaxis.set_minor_formatter(NullFormatter())
    fig.suptitle(f"{sweep.title}: {_label(m)} ÷ computed torque's, over the swept gains", fontsize=11)
    return _save(fig, os.path.join(folder, FIGURES[2]))

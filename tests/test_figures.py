"""The study's figures (soarobot.study.figures): a reused figure draws as a new one, and the layout's shortcuts
leave every title where matplotlib's own placement puts it."""

import numpy as np
import pytest

from soarobot.study import figures

NAMES = [f"joint {k + 1}" for k in range(6)]


def _draw(path, t, data, log=False):
    """A study grid of ``data[:, k]`` against ``t``, with the study's legend and, with ``log``, its log axes."""
    plt = figures._pyplot()
    fig, axes = figures._grid(plt, "a title: tracking", "q (deg)", 6, NAMES)
    for k, ax in enumerate(axes):
        ax.plot(t, data[:, k], color="tab:blue", label="a")
        ax.plot(t, 0.5 * data[:, k], color="tab:red", ls="--", label="b")
        ax.axhline(1.0, color="k", ls="--")
        if log:
            ax.set_yscale("log")
            ax.set_ylim(0.5, 20.0)
            ax.set_yticks([1, 2, 5, 10])
            ax.set_yticklabels(["1", "2", "5", "10"])
            ax.minorticks_off()
    axes[0].legend(fontsize=7, loc="best")
    figures._save(fig, path, grid=axes)


def test_a_reused_figure_draws_as_a_new_one(tmp_path):
    """The study draws every grid of a process on one figure (figures._reused): after a figure with other
    data, a log axis, other limits and offset texts that lift the titles, the pixels are those of a new one."""
    import matplotlib.image as mpimg

    t = np.linspace(0.0, 10.0, 500)
    k = np.arange(6)
    plain = np.sin(t[:, None] + k) * (1.0 + k)
    offset = 2.3408e5 * (1.0 + 1e-4 * np.sin(t[:, None] + k))  # y offset texts above the axes, titles lifted
    figures._FIGURES.clear()
    _draw(tmp_path / "new.png", t, plain)
    figures._FIGURES.clear()
    _draw(tmp_path / "first.png", t[:300], offset[:300])
    _draw(tmp_path / "log.png", t, 1.0 + np.abs(plain), log=True)
    _draw(tmp_path / "reused.png", t, plain)
    new, reused = mpimg.imread(tmp_path / "new.png"), mpimg.imread(tmp_path / "reused.png")
    assert new.shape == reused.shape
    assert np.array_equal(new, reused)
    assert not np.array_equal(new, mpimg.imread(tmp_path / "first.png")[: new.shape[0]])  # a real redraw


@pytest.mark.parametrize("scale", [1.0, 1e-6, 2.3408e5])
def test_titles_stay_where_matplotlib_puts_them(scale):
    """_place_grid tells the draw which titles need no lift over a y offset text; the titles must come out
    where matplotlib's own placement (which measures every y axis again) puts them, lifted or not."""
    plt = figures._pyplot()
    names = [f"link {k + 1}, 234 kg (little excited), a long title" for k in range(6)]  # over the offset text
    t = np.linspace(0.0, 10.0, 200)
    titles = []
    for ours in (True, False):
        figures._FIGURES.clear()  # a new figure each time: the placement moves a lifted title at every draw
        fig, axes = figures._grid(plt, "a title: tracking", "q (deg)", 6, names)
        for k, ax in enumerate(axes):  # 1e-6 and 2.3408e5 put an offset text (1e−6, +2.34e5) above the axes
            ax.plot(t, scale * (1.0 + 1e-5 * np.sin(t + k)) if scale > 1 else scale * np.sin(t + k))
        fig.canvas.draw()
        assert figures._place_grid(fig, axes)
        if not ours:
            for ax in axes:
                ax._autotitlepos = None  # matplotlib's default: place the title at every draw
        fig.canvas.draw()
        titles.append([ax.title.get_window_extent(fig.canvas.get_renderer()).bounds for ax in axes])
        gaps = [b[1] - ax.bbox.y1 for b, ax in zip(titles[-1], axes)]  # title above the axes, px
        assert (min(gaps) > 15) if scale != 1.0 else (max(gaps) < 6)  # lifted over the offset text, or not
    assert np.allclose(titles[0], titles[1], atol=1e-9)
    figures._FIGURES.clear()


def test_write_png_writes_what_savefig_writes(tmp_path):
    """plots.write_png, the study's PNG writer: the pixels, mode, size and metadata of savefig's PNG."""
    from PIL import Image

    from soarobot.foundation.plots import write_png

    plt = figures._pyplot()
    fig, ax = plt.subplots(figsize=(3.1, 2.3), dpi=figures.DPI)
    t = np.linspace(0.0, 1.0, 200)
    ax.plot(t, np.sin(9 * t), color="tab:red", alpha=0.6)
    ax.set_title("a title, ‖p_d − p‖ (mm)")
    fig.savefig(tmp_path / "savefig.png", format="png", dpi=figures.DPI)
    with open(tmp_path / "ours.png", "wb") as f:
        write_png(fig, f)
    plt.close(fig)
    theirs, ours = Image.open(tmp_path / "savefig.png"), Image.open(tmp_path / "ours.png")
    assert (ours.mode, ours.size, ours.info) == (theirs.mode, theirs.size, theirs.info)
    assert np.array_equal(np.asarray(ours), np.asarray(theirs))
    assert len(np.unique(np.asarray(ours).reshape(-1, 4), axis=0)) > 10  # a real picture, antialiased


@pytest.mark.parametrize(
    "lo, hi, ticks",
    [
        (0.8, 1.25, [0.8, 0.9, 1, 1.1, 1.2]),
        (0.45, 1.25, [0.5, 0.7, 1]),
        (0.08, 12.0, [0.1, 0.2, 0.5, 1, 2, 5, 10]),
        (0.8, 2.1, [1, 1.5, 2]),
    ],
)
def test_mass_ratio_axes_get_three_ticks_or_more(lo, hi, ticks):
    """masses.png's log axes: the coarsest ladder with at least three ticks (its axes used to show only "1")."""
    assert figures.ratio_ticks(lo, hi) == ticks

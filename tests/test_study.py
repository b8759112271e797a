"""`soarobot study`: resuming, bad configurations and the figures' layout (the quick study's outcome is in
test_study_thesis.py)."""

import os

import pytest

from soarobot import SoarobotError
from soarobot.cli import main
from soarobot.study import DEFAULT_CONFIG, load_config, run_study


def test_resume_keeps_finished_runs_and_refuses_to_overwrite(tmp_path):
    config = load_config(quick=True, only=["sine-x2"])
    out = tmp_path / "s"
    run_study(config, out, jobs=1, figures=False, quiet=True)
    done = out / "sine-x2" / "craig" / "done.json"
    stamp = done.stat().st_mtime_ns
    os.remove(out / "sine-x2" / "slotine-li" / "done.json")  # as if interrupted during that run
    with pytest.raises(SoarobotError, match="not empty; pass --resume"):
        run_study(config, out, jobs=1, figures=False, quiet=True)
    summary = run_study(config, out, jobs=1, figures=False, quiet=True, resume=True)
    assert done.stat().st_mtime_ns == stamp  # not redone
    assert (out / "sine-x2" / "slotine-li" / "done.json").is_file()  # redone
    assert summary["scenarios"][0]["controllers"]["slotine-li"]["joint_rms_deg"] > 0


def test_config_errors_name_the_item(tmp_path):
    text = DEFAULT_CONFIG.read_text()
    cases = [
        (
            text.replace("mass_factor = 2.0", "mass_factor = -2.0"),
            "scenario 'sine-x2' mass_factor must be a finite number > 0",
        ),
        (text.replace("mass_factor = 2.0", "mass_factor = nan"), "mass_factor must be a finite number > 0"),
        (text.replace('trajectory = "ellipse"', 'trajectory = "circle"', 1), "unknown trajectory 'circle'"),
        (
            text.replace(
                'controllers = ["ctc", "craig-500", "craig-thesis", "craig", "slotine-li"]',
                'controllers = ["ctc", "lqr"]',
            ),
            "unknown controller 'lqr'",
        ),
        (
            text.replace("frequency = 0.25", "frequency = inf"),
            r"\[trajectory.joint-sine\] frequency has a value that is not finite",
        ),
        (text + "\n[oops]\n", r"unknown section\(s\) \['oops'\]"),
        (text.replace("[run]", "[run\n"), "not valid TOML"),
    ]
    for i, (bad, match) in enumerate(cases):
        p = tmp_path / f"bad{i}.toml"
        p.write_text(bad)
        with pytest.raises(SoarobotError, match=match):
            load_config(p)
    with pytest.raises(SoarobotError, match="no scenario 'nope'"):
        load_config(only=["nope"])
    assert main(["study", "--config", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "x")]) == 2


def test_a_refused_study_stops_the_pool_it_started(tmp_path, monkeypatch):
    """The workers start before the pre-flight check (they get ready meanwhile); when the check refuses the
    scenarios they are stopped, and nothing is written. The pool starts only when numba's cache holds the
    kernels: here it always does, so that the test always has a pool to stop. Checked on that pool's own
    processes, with the children this process had before (another test's) set aside."""
    import multiprocessing

    from soarobot.study import runner

    started = []
    start = runner._start_pool

    def recorded(workers, figures):
        pool = start(workers, figures)
        started.extend(pool._processes.values())
        return pool

    monkeypatch.setattr(runner, "_kernels_cached", lambda: True)
    monkeypatch.setattr(runner, "_start_pool", recorded)
    before = set(multiprocessing.active_children())
    text = DEFAULT_CONFIG.read_text().replace("Kv = 20.0", "Kv = 1e9", 1)  # computed torque's loop unstable
    p = tmp_path / "unstable.toml"
    p.write_text(text)
    with pytest.raises(SoarobotError, match="clearly unstable"):
        run_study(load_config(p, quick=True, only=["sine-x2"]), tmp_path / "out", jobs=2, quiet=True)
    assert len(started) == 2  # one per job, started before the check
    assert all(w.exitcode is not None for w in started), [(w.pid, w.exitcode) for w in started]
    assert set(multiprocessing.active_children()) - before == set()
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("n, scale", [(6, 1.0), (3, 1e-6), (6, 1e5), (2, 2.3408e2), (1, 1.0)])
def test_grid_margins_are_tight_layouts(n, scale):
    """The study lays its grid figures out by measuring them once (figures._place_grid); the margins must be
    the ones tight_layout computes, so that nothing is clipped, whatever the size of the tick labels (an
    offset text such as +2.3408e2 included)."""
    import numpy as np

    from soarobot.study import figures

    plt = figures._pyplot()
    layouts = []
    for place in (True, False):
        fig, axes = figures._grid(plt, "a title: tracking", "q (deg)", n, [f"joint_{k + 1}" for k in range(n)])
        t = np.linspace(0.0, 10.0, 200)
        for k, ax in enumerate(axes):
            ax.plot(t, scale * (1.0 + 0.001 * np.sin(t + k)) if scale == 2.3408e2 else scale * np.sin(t + k))
        axes[0].legend(["x"], fontsize=7)
        fig.canvas.draw()
        if place:
            assert figures._place_grid(fig, axes)
        else:
            fig.tight_layout()
        rows, cols = axes[0].get_subplotspec().get_gridspec().get_geometry()
        p = fig.subplotpars  # the spacing between rows (columns) only matters when there are two or more
        layouts.append(
            np.array([p.left, p.right, p.bottom, p.top, p.wspace if cols > 1 else 0.0, p.hspace if rows > 1 else 0.0])
        )
        plt.close(fig)
    assert np.abs(layouts[0] - layouts[1]).max() < 2e-3

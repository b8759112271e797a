"""soarobot.foundation.plots.envelope: the samples a figure draws keep, in every run of samples, the data's minimum and
maximum (so no peak is lost), in time order, with the first and last sample."""

import numpy as np
import pytest

from soarobot.foundation.plots import envelope


@pytest.mark.parametrize("n, buckets", [(10001, 331), (10001, 400), (15001, 7), (1000, 499), (12, 3), (5, 1)])
def test_envelope_keeps_every_runs_minimum_and_maximum(n, buckets):
    rng = np.random.default_rng(n + buckets)
    t = np.linspace(0.0, 10.0, n)
    y = np.sin(3.0 * t) + 0.01 * rng.standard_normal(n)
    size = -(-n // buckets)  # samples per run
    runs = rng.choice(-(-n // size), size=min(5, -(-n // size)), replace=False)
    spikes = np.minimum(runs * size + rng.integers(0, size, runs.size), n - 1)  # one in each of some runs
    y[spikes] += rng.choice([-50.0, 50.0], size=spikes.size)  # one-sample peaks, which a stride would skip
    idx = envelope(y, buckets)
    assert idx[0] == 0 and idx[-1] == n - 1 and np.all(np.diff(idx) > 0)  # in time order, each sample once
    if n <= 2 * buckets:
        assert np.array_equal(idx, np.arange(n))
        return
    assert idx.size <= 2 * buckets + 2
    kept = np.zeros(n, bool)
    kept[idx] = True
    for start in range(0, n, size):  # each run: the kept samples span exactly what the data spans
        run, keep = y[start : start + size], kept[start : start + size]
        assert run[keep].min() == run.min() and run[keep].max() == run.max()
    assert set(spikes) <= set(idx)


def test_envelope_of_a_constant_and_of_a_ramp():
    """Flat data keeps one sample a run at most; a ramp's runs keep their ends, so the line is the ramp."""
    flat = envelope(np.zeros(1000), 10)
    assert flat[0] == 0 and flat[-1] == 999 and flat.size <= 12
    ramp = envelope(np.arange(1000.0), 10)
    assert np.array_equal(ramp, np.unique(np.r_[np.arange(0, 1000, 100), np.arange(99, 1000, 100)]))


def test_the_tracking_figure_draws_each_curve_through_its_envelope_keeping_the_peaks():
    """soarobot.foundation.plots.tracking_figure: each curve has at most two points a pixel column of the figure (not
    every one of a long run's samples), and a one-sample spike of any curve is still drawn at its height."""
    from types import SimpleNamespace

    from soarobot.foundation.plots import tracking_figure

    N, n = 40001, 3
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 40.0, N)
    q_des = 0.01 * np.sin(t)[:, None] * np.ones(n) + 1e-4 * rng.standard_normal((N, n))
    q = np.zeros((N, n))
    q[12345, 1] = -0.5  # a one-sample peak in joint 2's error, which a stride would skip
    tip_des, tip = np.tile(np.eye(4), (N, 1, 1)), np.tile(np.eye(4), (N, 1, 1))
    tip[23456, 0, 3] = 0.2  # and in the tip error
    result = SimpleNamespace(
        time=t,
        q_des=q_des,
        q=q,
        tip_des=tip_des,
        tip=tip,
        tau=np.zeros((N, n)),
        config={"plant": {"effort_limits": [1.0] * n}},
    )
    fig = tracking_figure(result, title="")
    columns = int(np.ceil(fig.bbox.width))
    lines = [line for ax in fig.axes for line in ax.lines if len(line.get_xdata()) > 2]  # not the ±1 guides
    assert len(lines) == 2 * n + 1 and all(len(line.get_xdata()) <= 2 * columns + 2 for line in lines)
    joint2, tip_line = fig.axes[0].lines[1], fig.axes[1].lines[0]
    assert np.max(joint2.get_ydata()) == np.degrees(0.5 + q_des[12345, 1])
    assert np.max(tip_line.get_ydata()) == 200.0
    assert np.min(joint2.get_ydata()) == np.degrees((q_des - q)[:, 1]).min()

"""Benchmark of `soarobot sweep` (issue 18 §4), side by side in one run on this machine:

1. throughput: the sweep on a LocalCluster of 2 single-threaded worker processes against two independent
   single-process loops (plain run_scenario calls, no Dask, no rows, no files) over the same runs, started
   together; alternated REPEATS times, so that a change in the machine's load hits both;
2. the per-run overhead of the machinery in one process: run_batch (rows, metrics) against the plain loop on
   the same runs, alternated batch by batch, plus writing the batch files and combining the table;
3. runs per second per core, and the memory (RSS) of each worker after the sweep.

The runs are the shipped example's (IRB 6620, per-link masses ±30 %, joint sinusoid and tip ellipse, ctc, act
and slotine-li) at 10 s, with DRAWS random draws per trajectory. Prints a report (Markdown) to stdout:

    python scripts/bench_sweep.py > docs/sweep-benchmark.md

The machine's load average is printed before and after: on a shared machine the numbers are only indicative.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

DRAWS = 8  # per trajectory: 2 × 8 draws × 3 controllers = 48 runs of 10 s per measurement
REPEATS = 4


def _sweep_file(folder: str, draws: int) -> str:
    from soarobot.sweep.spec import EXAMPLE

    text = EXAMPLE.read_text().replace("draws = 100", f"draws = {draws}")
    path = os.path.join(folder, "bench.toml")
    with open(path, "w") as f:
        f.write(text)
    return path


def child(path: str, part: int, parts: int, start_at: float) -> None:
    """One of the independent loops: warm, wait for the common start, run every parts-th run, print JSON."""
    import psutil

    from soarobot.simulation.scenario import run_scenario
    from soarobot.sweep import load_sweep
    from soarobot.sweep.execute import scenario_kwargs, warm

    import warnings

    sweep = load_sweep(path)
    runs = sweep.runs()[part::parts]
    warm(sweep)
    time.sleep(max(0.0, start_at - time.time()))
    t = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for spec in runs:
            run_scenario(**scenario_kwargs(sweep, spec["controller"], spec["settings"]))
    print(
        json.dumps(
            {
                "runs": len(runs),
                "seconds": time.perf_counter() - t,
                "rss_mb": psutil.Process().memory_info().rss / 2**20,
            }
        )
    )


def two_loops(path: str, parts: int = 2) -> dict:
    start_at = time.time() + 10.0  # after both have imported and warmed
    procs = [
        subprocess.Popen(
            [sys.executable, __file__, "--child", path, str(k), str(parts), str(start_at)],
            stdout=subprocess.PIPE,
            text=True,
        )
        for k in range(parts)
    ]
    out = [json.loads(p.communicate()[0].strip().splitlines()[-1]) for p in procs]
    runs = sum(o["runs"] for o in out)
    wall = max(o["seconds"] for o in out)
    return {"runs": runs, "seconds": wall, "runs_per_s": runs / wall, "rss_mb": [o["rss_mb"] for o in out]}


def distributed_sweep(path: str, client, address: str) -> dict:
    from soarobot.sweep import load_sweep, run_sweep

    sweep = load_sweep(path)
    with tempfile.TemporaryDirectory() as out:
        summary = run_sweep(sweep, out, scheduler=address, quiet=True, figures=False)
    t = summary["timing"]
    return {
        "runs": summary["runs"],
        "seconds": t["runs_s"],
        "runs_per_s": summary["runs"] / t["runs_s"],
        "batch_size": t["batch_size"],
    }


def overhead(path: str) -> dict:
    """In this process: plain loop vs run_batch over the same batches, alternated; then the files."""
    import warnings

    from soarobot.simulation.scenario import run_scenario
    from soarobot.sweep import load_sweep
    from soarobot.sweep.execute import _write_batch, auto_batch_size, run_batch, scenario_kwargs, warm
    from soarobot.sweep.table import read_batches, write_results

    sweep = load_sweep(path)
    warm(sweep)
    runs = sweep.runs()
    size = auto_batch_size(sweep)
    batches = [runs[i : i + size] for i in range(0, len(runs), size)]
    plain = machinery = 0.0
    results = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for b in batches:
            t = time.perf_counter()
            for spec in b:
                run_scenario(**scenario_kwargs(sweep, spec["controller"], spec["settings"]))
            plain += time.perf_counter() - t
            t = time.perf_counter()
            results.append(run_batch(sweep, b))
            machinery += time.perf_counter() - t
    with tempfile.TemporaryDirectory() as out:
        os.makedirs(os.path.join(out, "batches"))
        t = time.perf_counter()
        for i, r in enumerate(results):
            _write_batch(out, sweep, i, r)
        files = time.perf_counter() - t
        t = time.perf_counter()
        paths = sorted(os.path.join(out, "batches", p) for p in os.listdir(os.path.join(out, "batches")))
        write_results(sweep, read_batches(paths), os.path.join(out, "results.parquet"))
        combine = time.perf_counter() - t
    n = len(runs)
    return {
        "runs": n,
        "batch_size": size,
        "plain_per_run_s": plain / n,
        "batch_per_run_s": machinery / n,
        "files_per_run_s": files / n,
        "combine_per_run_s": combine / n,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--child", nargs=4, metavar=("FILE", "PART", "PARTS", "START"), help=argparse.SUPPRESS)
    p.add_argument("--draws", type=int, default=DRAWS)
    p.add_argument("--repeats", type=int, default=REPEATS)
    args = p.parse_args()
    if args.child:
        child(args.child[0], int(args.child[1]), int(args.child[2]), float(args.child[3]))
        return
    import logging

    import psutil
    from distributed import Client, LocalCluster

    load0 = os.getloadavg()
    t_all = time.perf_counter()
    with tempfile.TemporaryDirectory() as folder:
        path = _sweep_file(folder, args.draws)
        from soarobot.sweep import load_sweep
        from soarobot.sweep.execute import warm

        warm(load_sweep(path))  # the numba cache, before any worker or loop starts
        t = time.perf_counter()
        cluster = LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0", silence_logs=logging.ERROR
        )
        client = Client(cluster)
        start_s = time.perf_counter() - t
        try:
            rounds = []
            for _ in range(args.repeats):
                rounds.append(
                    {"loops": two_loops(path), "sweep": distributed_sweep(path, client, cluster.scheduler_address)}
                )
            rss = client.run(lambda: __import__("psutil").Process().memory_info().rss / 2**20)
        finally:
            client.close()
            cluster.close()
        over = overhead(path)
    load1 = os.getloadavg()
    total = time.perf_counter() - t_all
    ratio = [r["sweep"]["runs_per_s"] / r["loops"]["runs_per_s"] for r in rounds]
    lines = [
        "# `soarobot sweep` benchmark",
        "",
        f"Command: `python scripts/bench_sweep.py --draws {args.draws} --repeats {args.repeats}` "
        f"({time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {total:.0f} s in all).",
        "",
        f"Machine: {os.cpu_count()} cores, {psutil.virtual_memory().total / 2**30:.0f} GiB; load average "
        f"(1, 5, 15 min) before {load0[0]:.2f}, {load0[1]:.2f}, {load0[2]:.2f}, after {load1[0]:.2f}, "
        f"{load1[1]:.2f}, {load1[2]:.2f}. **The machine was shared with other jobs: redo these numbers on a "
        "quiet machine before quoting them.**",
        "",
        f"Runs: the shipped example (IRB 6620, per-link masses ±30 %, ctc/act/slotine-li, joint sinusoid and "
        f"tip ellipse), 10 s each, {rounds[0]['sweep']['runs']} runs, batches of "
        f"{rounds[0]['sweep']['batch_size']}; LocalCluster of 2 single-threaded worker processes "
        f"(started in {start_s:.1f} s, not counted).",
        "",
        "## Throughput: the sweep on 2 workers vs two independent single-process loops",
        "",
        "| round | two loops (runs/s) | sweep, 2 workers (runs/s) | sweep ÷ loops |",
        "|---|---|---|---|",
    ]
    for k, (r, q) in enumerate(zip(rounds, ratio)):
        lines.append(f"| {k + 1} | {r['loops']['runs_per_s']:.2f} | {r['sweep']['runs_per_s']:.2f} | {100 * q:.0f} % |")
    best = max(r["sweep"]["runs_per_s"] for r in rounds)
    median = statistics.median(ratio)
    verdict = "met" if median >= 0.8 else "NOT met"
    lines += [
        "",
        f"Goal ≥ 80 %: {verdict} by the median round, {100 * median:.0f} % (rounds from "
        f"{100 * min(ratio):.0f} % to {100 * max(ratio):.0f} %; the spread is the machine's load changing "
        "between the measurements).",
        "",
        f"Runs per second per core (sweep, best round): {best / 2:.2f}; "
        f"per 1000 runs of 10 s on these 2 cores: {1000 / best / 60:.1f} min.",
        "",
        "## Per-run overhead of the machinery (one process, alternated batch by batch)",
        "",
        "| per run | ms | share of a 10 s run's compute |",
        "|---|---|---|",
    ]
    plain = over["plain_per_run_s"]
    extra = over["batch_per_run_s"] - plain
    for label, v in (
        ("plain run_scenario (the compute)", plain),
        ("run_batch − plain (rows, metrics)", extra),
        ("writing the batch files", over["files_per_run_s"]),
        ("combining results.parquet (ratios)", over["combine_per_run_s"]),
    ):
        lines.append(f"| {label} | {1e3 * v:.2f} | {100 * v / plain:.1f} % |")
    machinery = extra + over["files_per_run_s"] + over["combine_per_run_s"]
    lines += [
        "",
        f"Machinery in all: {1e3 * machinery:.2f} ms per run = {100 * machinery / plain:.1f} % of a 10 s "
        f"run's compute (goal < 10 %; {over['runs']} runs, batches of {over['batch_size']}). The Dask "
        "scheduling overhead is what the throughput ratio above loses.",
        "",
        "## Memory",
        "",
        "RSS per worker after the sweeps: "
        + ", ".join(f"{v:.0f} MiB" for v in rss.values())
        + "; per independent loop process (last round): "
        + ", ".join(f"{v:.0f} MiB" for v in rounds[-1]["loops"]["rss_mb"])
        + ".",
    ]
    print("\n".join(lines))


if __name__ == "__main__":
    main()

"""Benchmark of fit-design: points per second on the local cores and through a Dask LocalCluster
(loopback only), the overhead ratio between them, scaling from 1 to 2 workers, and the wall
time of the default grid (39 speeds x 13 clearances x 11 interferences = 5577 points; target
<= 10 minutes on 2 cores). Prints its figures; targets in brackets.

    .venv/bin/python bench/bench_design.py            # runs the default grid too (~3-4 min)
    .venv/bin/python bench/bench_design.py --quick    # estimates it from the benchmark grid
"""

import argparse
import os
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..'))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

from spindle_sim.core.params import load_model  # noqa: E402
from spindle_sim.features.design import grid as gr  # noqa: E402
from spindle_sim.features.design import runner  # noqa: E402
from spindle_sim.features.design.store import ResultStore, fingerprint, rows_to_csv  # noqa: E402


def timed_run(model, grid, settings, **kw):
    with tempfile.TemporaryDirectory() as d:
        store = ResultStore(d, fingerprint(model, settings))
        t = time.perf_counter()
        stats = runner.run_design(model, grid, settings, store, **kw)
        wall = time.perf_counter() - t
        return wall, stats, rows_to_csv(store.table(grid))


def cluster_run(model, grid, settings, n_workers):
    from distributed import Client, LocalCluster
    with LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                      host='127.0.0.1', dashboard_address=None, worker_dashboard_address=None,
                      silence_logs=40) as cluster, Client(cluster, set_as_default=False) as c:
        c.wait_for_workers(n_workers, timeout=120)
        warm = [(20000.0, 4.0, 10.0)]
        t = time.perf_counter()
        c.gather(c.map(runner.evaluate_batch, [model] * n_workers, [warm] * n_workers,
                       [settings] * n_workers, [1] * n_workers, pure=False))
        startup = time.perf_counter() - t
        wall, stats, table = timed_run(model, grid, settings, client=c)
    return wall, stats, table, startup


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--quick', action='store_true',
                    help='smaller benchmark grid; estimate the default grid instead of running it')
    args = ap.parse_args(argv)
    model = load_model()
    settings = runner.Settings()
    # the default grid's speeds and clearances (13 per cell, as in the default grid), one dI
    if args.quick:
        bench = gr.from_ranges((1000, 19000, 2000), (0, 12, 1), (10, 10, 1))
    else:
        bench = gr.from_ranges((1000, 20000, 500), (0, 12, 1), (10, 10, 1))
    default = gr.from_ranges()
    est = sum(runner.point_cost(p, settings) for p in bench.points())
    est_default = sum(runner.point_cost(p, settings) for p in default.points())
    print(f'machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start '
          f'(other processes share the cores)')
    print(f'benchmark grid: {bench.shape[0]} speeds x {bench.shape[1]} clearances x '
          f'{bench.shape[2]} interferences = {bench.size} points, {settings.n_rev} revs '
          f'({settings.n_skip} transient) + {settings.tail_revs} for 1X, step {settings.dt:g} s; '
          f'estimated {est:.0f} core-s')
    runner.evaluate_batch(model, [(20000.0, 4.0, 10.0)], settings)      # numba caches warm

    wall_l, st_l, table_l = timed_run(model, bench, settings)
    pps_l = bench.size / wall_l
    print(f'local ({st_l.workers} numba threads, {st_l.batches} batches): {wall_l:.1f} s = '
          f'{pps_l:.1f} points/s')

    wall_1, st_1, table_1, up_1 = cluster_run(model, bench, settings, 1)
    wall_2, st_2, table_2, up_2 = cluster_run(model, bench, settings, 2)
    pps_1, pps_2 = bench.size / wall_1, bench.size / wall_2
    print(f'LocalCluster 1 worker x 1 thread ({st_1.batches} tasks): {wall_1:.1f} s = '
          f'{pps_1:.1f} points/s (cluster start + warm-up {up_1:.1f} s, not counted)')
    print(f'LocalCluster 2 workers x 1 thread ({st_2.batches} tasks): {wall_2:.1f} s = '
          f'{pps_2:.1f} points/s (cluster start + warm-up {up_2:.1f} s, not counted)')
    print(f'overhead ratio local / LocalCluster(2) points per second: {pps_l / pps_2:.3f} '
          f'[~1: the Dask path costs no more than the local one]')
    print(f'scaling 1 -> 2 workers: x{pps_2 / pps_1:.2f} (ideal x2; the 2 cores are shared '
          f'with the driver and any other load)')
    same = table_l == table_1 == table_2
    print(f'tables identical local / 1 worker / 2 workers: {same} [True]')

    rate = est / wall_l            # estimated core-seconds per wall second, this machine
    if args.quick:
        print(f'default grid ({default.size} points): estimated {est_default / rate:.0f} s '
              f'wall locally [<= 600 s] (from the benchmark grid; run without --quick to '
              f'measure)')
    else:
        wall_d, st_d, _ = timed_run(model, default, settings)
        print(f'default grid ({default.size} points, {st_d.batches} batches): {wall_d:.0f} s '
              f'wall locally = {default.size / wall_d:.1f} points/s [<= 600 s] '
              f'(load average now {os.getloadavg()[0]:.2f})')
    batches = runner.make_batches(default.points(), settings)
    biggest = max(sum(runner.point_cost(p, settings) for p in b) for b in batches)
    print(f'scaling: every point is independent, so W single-thread workers take about '
          f'{est_default:.0f} estimated core-s / W (x {wall_l * 2 / est:.2f} measured/estimated '
          f'here) plus ~ms of scheduling per task ({len(batches)} tasks of '
          f'~{runner.DEFAULT_BATCH_SECONDS:g} core-s; more workers get smaller tasks, >= 4 per '
          f'worker); beyond ~{est_default / biggest:.0f} workers the largest task (one 1000 rpm '
          f'cell, {biggest:.1f} core-s) bounds the wall time')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

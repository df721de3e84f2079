"""Soak: the node at real_time_factor 1 for ``--minutes`` (default 10), its memory and CPU.

Samples the node's RSS and CPU time every 10 s (from /proc), and its /diagnostics (overruns,
divergences, level). Prints the RSS slope (least squares over the second half, MB/h; target
< 5 MB/h), the CPU share, the overruns and the worst level seen.

    .venv/bin/python bench/bench_soak.py [--minutes 10]
"""

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', str(os.getpid() % 100 + 1))

import numpy as np  # noqa: E402
import rclpy  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_node import cpu_seconds, started_node  # noqa: E402


def rss_mb(pid: int) -> float:
    with open(f'/proc/{pid}/status') as f:
        for line in f:
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024.0
    return float('nan')


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--minutes', type=float, default=10.0, help='soak time (10)')
    args = p.parse_args(argv)
    rclpy.init()
    samples = []
    try:
        with started_node('soak_probe', ('-p', "record_path:=''")) as (node, ex, probe, _):
            diags = probe.diags
            t0, c0 = time.monotonic(), cpu_seconds(node.pid)
            d0 = diags[-1][1]
            stop = t0 + 60 * args.minutes
            nxt = t0
            while time.monotonic() < stop:
                if time.monotonic() >= nxt:
                    samples.append((time.monotonic() - t0, rss_mb(node.pid)))
                    nxt += 10.0
                ex.spin_once(timeout_sec=0.1)
            t1, c1 = time.monotonic(), cpu_seconds(node.pid)
            d1 = diags[-1][1]
    finally:
        rclpy.try_shutdown()
    t, rss = np.array(samples).T
    half = t >= t[-1] / 2
    slope = np.polyfit(t[half], rss[half], 1)[0] * 3600.0
    worst = max(d['level'] for _, d in diags[-int(60 * args.minutes):])
    print(f'soak of {args.minutes:g} min at real_time_factor 1 (default settings)')
    print(f'  RSS {rss[0]:.0f} -> {rss[-1]:.0f} MB; slope over the second half {slope:+.1f} MB/h '
          f'(target < 5 MB/h: {"ok" if slope < 5 else "MISSED"})')
    print(f'  CPU {100 * (c1 - c0) / (t1 - t0):.1f} % of one core; overruns '
          f'{int(d1["overruns"]) - int(d0["overruns"])}; divergences {d1["divergences"]}; '
          f'worst /diagnostics level {worst}')
    return 0


if __name__ == '__main__':
    sys.exit(main())

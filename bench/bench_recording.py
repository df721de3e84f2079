"""Benchmark of recording (issue 5): the node's CPU with MCAP recording on, a 60 s headless
simulate-and-record at 100 kHz, and the analysis of that file. Prints its figures; targets in
brackets. ``--seconds`` shortens the node run (default 30 s)."""

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', str(os.getpid() % 100 + 1))
HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

import rclpy  # noqa: E402

from bench_node import run  # noqa: E402


def node_cpu_with_recording(folder: str, seconds: float) -> dict:
    """bench_node's measurement with ``record_path`` set."""
    r = run(None, 1.0, seconds, False, extra=('-p', f'record_path:={folder}{os.sep}'))
    d = r['last']
    return dict(r, dropped=int(d.get('recording_dropped', 0)),
                error=d.get('recording_error', ''),
                size=sum(f.stat().st_size for f in Path(folder).glob('*.mcap')))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--seconds', type=float, default=30.0)
    args = ap.parse_args()
    from spindle_sim.core.params import load_model
    from spindle_sim.engine.headless import record, values_for
    from spindle_sim.features.measured.compute import load
    with tempfile.TemporaryDirectory() as tmp:
        model = load_model()
        values = values_for(model, speed_rpm=10000.0, clearance_um=4.0, interference_um=10.0)
        record(model, values, os.path.join(tmp, 'warm.mcap'), 0.1)
        path = os.path.join(tmp, 'run60.mcap')
        t = time.perf_counter()
        out = record(model, values, path, 60.0)
        wall = time.perf_counter() - t
        print(f'headless simulate-and-record of 60 s at 100 kHz (10000 rpm, all topics): '
              f'{wall:.2f} s, {os.path.getsize(path) / 1e6:.0f} MB  [<= 10 s]')
        t = time.perf_counter()
        rec = load(path)
        print(f'analysis of that file (read, median filter, 1X/2X, ranges): '
              f'{time.perf_counter() - t:.2f} s for {rec.summary["samples"]} samples  [<= 5 s]')
        del out
        rclpy.init()
        try:
            folder = os.path.join(tmp, 'node')
            os.makedirs(folder)
            r = node_cpu_with_recording(folder, args.seconds)
        finally:
            rclpy.try_shutdown()
        print(f'node CPU at real_time_factor 1 with recording on: {100 * r["cpu"]:.1f} % of one '
              f'core over {r["wall"]:.0f} s, overruns {r["overruns"]}, dropped {r["dropped"]}, '
              f'{r["size"] / 1e6:.0f} MB written{", error " + r["error"] if r["error"] else ""}'
              f'  [<= 25 %]')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

"""Pacing of the streams as a subscriber in another process sees it: the wall-clock figures the
functional tests do not assert (test_node.py and test_replay.py count samples instead).

Prints
- the node's 1 kHz ``/vibrometer/displacement_decimated`` stream at real_time_factor 1, to a
  default-QoS subscriber: samples delivered against the stamps' count over ``--seconds``
  (target >= 99 %), and the 50th / 80th / 95th percentiles of the gaps between arrivals
  (target: 80th > 0.8 ms: paced in 2 ms slots, not sent in bursts of a 10 ms block);
- ``spindle_replay`` of a 20-block recording (10 ms of samples each) at --rate 2: the span
  between the first and the last block's arrival (original timing: ~95 ms; all at once: ~0).

    .venv/bin/python bench/bench_pacing.py [--seconds 5]
"""

import argparse
import contextlib
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# DDS stays on this machine; a domain of our own, before anything ROS starts.
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', str(os.getpid() % 100 + 1))

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from geometry_msgs.msg import Vector3Stamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from sensor_msgs.msg import PointCloud2  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(1, str(ROOT / 'test'))
from bench_node import node_command  # noqa: E402
from spindle_sim.ros import messages as msgs  # noqa: E402
from test_replay import BLOCKS, _recording  # noqa: E402  (test_replay's 20-block recording)


def spin_for(ex, seconds, until=lambda: False):
    end = time.monotonic() + seconds
    while time.monotonic() < end and not until():
        ex.spin_once(timeout_sec=0.01)


@contextlib.contextmanager
def context():
    """An rclpy context of our own, shut down at the end."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        yield ctx
    finally:
        rclpy.try_shutdown(context=ctx)


def decimated(seconds: float) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        err = open(Path(tmp) / 'node.err', 'w')
        proc = subprocess.Popen(node_command() + ['--ros-args', '-p', 'real_time_factor:=1.0'],
                                stdout=subprocess.DEVNULL, stderr=err, cwd=tmp)
        got = []
        try:
            with context() as ctx:
                node = rclpy.create_node('pacing_bench', context=ctx)
                node.create_subscription(Vector3Stamped, '/vibrometer/displacement_decimated',
                                         lambda m: got.append((time.monotonic(), msgs.time_ns(
                                             m.header.stamp))), 10)
                ex = SingleThreadedExecutor(context=ctx)
                ex.add_node(node)
                spin_for(ex, 60.0, lambda: len(got) > 200 or proc.poll() is not None)
                got.clear()
                spin_for(ex, seconds)
                node.destroy_node()
        finally:
            proc.send_signal(2)
            proc.wait(timeout=20)
    ns = np.array([g[1] for g in got])
    gaps = np.diff([g[0] for g in got]) * 1e3
    expected = int((ns[-1] - ns[0]) // 1_000_000 + 1) if ns.size else 0
    return {'samples': int(ns.size), 'expected': expected,
            'percentiles_ms': np.percentile(gaps, [50, 80, 95]) if gaps.size else [math.nan] * 3}


def replay_span() -> float:
    from spindle_sim.io.playback import open_source
    from spindle_sim.ros.replay import ReplayNode, qos_of
    arrival = []
    with tempfile.TemporaryDirectory() as tmp, context() as ctx:
        path = Path(tmp) / 'rec.mcap'
        _recording(path)
        src = open_source(str(path))
        sub = rclpy.create_node('replay_pacing_bench', context=ctx)
        sub.create_subscription(PointCloud2, '/vibrometer/displacement',
                                lambda m: arrival.append(time.monotonic()),
                                qos_of(src.topics['/vibrometer/displacement']))
        node = ReplayNode(src, rate=2.0, context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(sub)
        ex.add_node(node)
        spin_for(ex, 10.0, lambda: all(p.get_subscription_count() for p in node.pubs.values()))
        node.start()
        spin_for(ex, 10.0, lambda: len(arrival) >= BLOCKS and node.done.is_set())
        node.stop()
        node.destroy_node()
        sub.destroy_node()
    return (arrival[-1] - arrival[0]) if len(arrival) == BLOCKS else math.nan


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--seconds', type=float, default=5.0,
                   help='wall time the decimated stream is received (default 5)')
    args = p.parse_args(argv)
    d = decimated(args.seconds)
    q50, q80, q95 = d['percentiles_ms']
    share = 100.0 * d['samples'] / d['expected'] if d['expected'] else math.nan
    print(f'decimated stream, {args.seconds:g} s: {d["samples"]} of {d["expected"]} samples '
          f'({share:.2f} %, target >= 99 %); gaps between arrivals p50 {q50:.3f} ms, p80 '
          f'{q80:.3f} ms (target > 0.8), p95 {q95:.3f} ms; load {os.getloadavg()[0]:.1f}')
    span = replay_span()
    print(f'spindle_replay --rate 2, {BLOCKS} blocks of 10 ms: arrivals spread over '
          f'{span * 1e3:.1f} ms (original timing ~95 ms; target > 60 ms)')
    return 0


if __name__ == '__main__':
    sys.exit(main())

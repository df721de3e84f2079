"""Start-up benchmark: how long a fresh ``spindle_node`` takes to deliver its first block, and
what ``python -m spindle_sim.warmup`` costs once the cache is warm.

Prints, over ``--runs`` starts each (median, min, max):

* node start to first message: from starting ``spindle_node --ros-args -p record_path:=''`` (a
  subprocess) until this process's rclpy subscriber (qos_profile_sensor_data) receives its
  first ``vibrometer/displacement`` block, numba's cache warm (the warmup is run first);
* ``python -m spindle_sim.warmup`` on a warm cache (what ``make setup`` adds when nothing
  needs compiling);
* with ``--cold``, also one node start with an empty numba cache of its own (NUMBA_CACHE_DIR):
  what the first start after an install took before the warmup.

    .venv/bin/python bench/bench_startup.py [--runs 3] [--cold]

No targets: the figures depend on the machine (discovery alone can take ~2.7 s).
"""

import argparse
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# DDS stays on this machine; a domain of our own, before anything ROS starts.
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', str(os.getpid() % 100 + 1))

import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import qos_profile_sensor_data  # noqa: E402
from sensor_msgs.msg import PointCloud2  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from bench_node import node_command  # noqa: E402

TIMEOUT_S = 120.0


def child_env(**extra) -> dict:
    return dict(os.environ, PYTHONPATH=os.pathsep.join(
        filter(None, [str(ROOT), os.environ.get('PYTHONPATH')])), **extra)


def warmup_seconds(env) -> float:
    t0 = time.monotonic()
    subprocess.run([sys.executable, '-m', 'spindle_sim.warmup'], env=env, check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.monotonic() - t0


def first_message_seconds(env, log_path: Path) -> float:
    """Seconds from starting the node to the first displacement block received here."""
    node = rclpy.create_node('bench_startup_probe')
    got = []
    node.create_subscription(PointCloud2, '/vibrometer/displacement',
                             lambda m: got.append(time.monotonic()), qos_profile_sensor_data)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    with open(log_path, 'w') as err:
        t0 = time.monotonic()
        proc = subprocess.Popen(node_command() + ['--ros-args', '-p', "record_path:=''"],
                                env=env, stdout=subprocess.DEVNULL, stderr=err)
        try:
            while not got and time.monotonic() < t0 + TIMEOUT_S:
                ex.spin_once(timeout_sec=0.01)
                if proc.poll() is not None:
                    raise SystemExit(f'node exited: {log_path.read_text()[-2000:]}')
            if not got:
                raise SystemExit(f'no vibrometer/displacement within {TIMEOUT_S} s')
            return got[0] - t0
        finally:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            ex.shutdown(timeout_sec=1.0)
            node.destroy_node()


def summary(xs) -> str:
    return (f'median {statistics.median(xs):.2f} s (min {min(xs):.2f}, max {max(xs):.2f}, '
            f'{len(xs)} runs)')


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--runs', type=int, default=3, help='starts per figure')
    p.add_argument('--cold', action='store_true',
                   help='also one start with an empty numba cache (~15-40 s)')
    args = p.parse_args(argv)
    env = child_env()
    first = warmup_seconds(env)              # makes the cache warm (compiles if it was not)
    warm = [warmup_seconds(env) for _ in range(args.runs)]
    rclpy.init()
    try:
        with tempfile.TemporaryDirectory(prefix='bench_startup_') as d:
            starts = [first_message_seconds(env, Path(d) / f'node{i}.err')
                      for i in range(args.runs)]
            cold = (first_message_seconds(child_env(NUMBA_CACHE_DIR=str(Path(d) / 'numba')),
                                          Path(d) / 'cold.err') if args.cold else None)
    finally:
        rclpy.try_shutdown()
    print(f'spindle_sim start-up (ROS_DOMAIN_ID {os.environ["ROS_DOMAIN_ID"]}, '
          f'{os.cpu_count()} CPUs)')
    print(f'  first warmup of this run (compiles only if the cache was cold): {first:.2f} s')
    print(f'  python -m spindle_sim.warmup, warm cache:   {summary(warm)}')
    print(f'  node start to first displacement message, warm cache: {summary(starts)}')
    if cold is not None:
        print(f'  node start to first displacement message, empty cache: {cold:.2f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())

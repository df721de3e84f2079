"""Killed subscribers must not slow the node: real-time factor in the 20 s after SIGKILLing
five stalled subscribers (processes that subscribe to every topic and never spin).

Prints the real-time factor reached before and after the kill (from the node's /diagnostics,
simulated time over arrival time) and the overruns in between. Target after: >= 0.95.

    .venv/bin/python bench/bench_killed_subscribers.py [--subscribers 5] [--seconds 20]
"""

import argparse
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', str(os.getpid() % 100 + 1))

import rclpy  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_node import started_node  # noqa: E402

STALLED = r"""
import time, rclpy
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import PointCloud2
from geometry_msgs.msg import Vector3Stamped
from std_msgs.msg import Float64MultiArray
from rosgraph_msgs.msg import Clock
rclpy.init()
n = rclpy.create_node('stalled_%d')
n.create_subscription(PointCloud2, '/vibrometer/displacement', lambda m: None, 10)
n.create_subscription(Vector3Stamped, '/vibrometer/displacement_decimated', lambda m: None, 10)
n.create_subscription(Float64MultiArray, '/vibrometer/spectrum', lambda m: None, 10)
n.create_subscription(Clock, '/clock', lambda m: None, 10)
print('ready', flush=True)
time.sleep(3600)                          # never spins: its readers fill up and stall
"""


def rtf_between(diags, t0, t1):
    """(simulated s / wall s between the first and last report in [t0, t1], overruns)."""
    sel = [(a, d) for a, d in diags if t0 <= a <= t1]
    if len(sel) < 2:
        return float('nan'), 0
    (a0, d0), (a1, d1) = sel[0], sel[-1]
    return ((float(d1['sim_time_s']) - float(d0['sim_time_s'])) / (a1 - a0),
            int(d1['overruns']) - int(d0['overruns']))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--subscribers', type=int, default=5, help='stalled subscribers (5)')
    p.add_argument('--seconds', type=float, default=20.0, help='measured after the kill (20)')
    args = p.parse_args(argv)
    rclpy.init()
    stalled = []
    try:
        with started_node('killed_subscribers_probe', ('-p', "record_path:=''")) as (
                _, ex, probe, env):
            def spin(seconds):
                end = time.monotonic() + seconds
                while time.monotonic() < end:
                    ex.spin_once(timeout_sec=0.05)
            for k in range(args.subscribers):
                stalled.append(subprocess.Popen([sys.executable, '-c', STALLED % k], env=env,
                                                stdout=subprocess.PIPE,
                                                stderr=subprocess.DEVNULL, text=True))
            for s in stalled:
                s.stdout.readline()                  # 'ready': subscribed
            spin(8.0)                                # discovered, their readers full
            t_stall = time.monotonic()
            spin(5.0)
            before = rtf_between(probe.diags, t_stall, time.monotonic())
            for s in stalled:
                s.send_signal(signal.SIGKILL)
            t_kill = time.monotonic()
            spin(args.seconds)
            after = rtf_between(probe.diags, t_kill, time.monotonic())
    finally:
        for s in stalled:
            if s.poll() is None:
                s.kill()
        rclpy.try_shutdown()
    ok = after[0] >= 0.95
    print(f'{args.subscribers} stalled subscribers: real-time factor {before[0]:.3f} with them '
          f'alive, overruns {before[1]}')
    print(f'  in the {args.seconds:g} s after SIGKILL: real-time factor {after[0]:.3f} '
          f'(target >= 0.95: {"ok" if ok else "MISSED"}), overruns {after[1]}')
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""Benchmark of the spindle_sim node with its default settings, as a separate process.

Prints: CPU use of the node at real_time_factor 1 (target <= 10 % of one core), overruns over
``--seconds`` (default 60, target 0), the latency from a block's last sample to its delivery to a
subscriber in this (another) process, and the real-time factor reached at real_time_factor 0
while publishing (target >= 30).

    .venv/bin/python bench/bench_node.py [--seconds 60] [--fast-seconds 10]

Latency: the node publishes a block when the wall clock (CLOCK_MONOTONIC, shared by all
processes) reaches the time of its last sample, from the pacing anchor it reports on
/diagnostics (pacing_anchor_monotonic_s, pacing_anchor_sim_s); latency = arrival - that time.
"""

import argparse
import contextlib
import os
import signal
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
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import PointCloud2  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(1, str(ROOT / 'bench'))
from bench_engine_paced import wake_cost_us  # noqa: E402
from spindle_sim.ros import messages as msgs  # noqa: E402

CLK_TCK = os.sysconf('SC_CLK_TCK')


def node_command():
    exe = Path(sys.executable).parent / 'spindle_node'
    return [str(exe)] if exe.exists() else [sys.executable, '-m', 'spindle_sim.ros.node']


def busy_seconds() -> float:
    """CPU seconds spent by the whole machine (all cores, not idle), from /proc/stat."""
    with open('/proc/stat') as f:
        v = [int(x) for x in f.readline().split()[1:]]
    return (sum(v) - v[3] - v[4]) / CLK_TCK


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process (all its threads), s."""
    with open(f'/proc/{pid}/stat') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def thread_seconds(pid: int) -> dict:
    """{thread name: (utime + stime in s, voluntary context switches)} of every thread of a
    process (threads of the same name summed), from /proc/<pid>/task/*/stat and status: the
    switches count its wake-ups (sleeps, waits, GIL hand-overs)."""
    out = {}
    for tid in os.listdir(f'/proc/{pid}/task'):
        try:
            with open(f'/proc/{pid}/task/{tid}/stat') as f:
                text = f.read()
            with open(f'/proc/{pid}/task/{tid}/status') as f:
                vol = int(f.read().split('voluntary_ctxt_switches:')[1].split()[0])
        except (OSError, IndexError):       # the thread ended meanwhile
            continue
        name = text[text.index('(') + 1:text.rindex(')')]
        fields = text.rsplit(')', 1)[1].split()
        cpu, n = out.get(name, (0.0, 0))
        out[name] = (cpu + (int(fields[11]) + int(fields[12])) / CLK_TCK, n + vol)
    return out


def per_second(t0: dict, t1: dict, wall: float) -> dict:
    """{thread name: (share of a core, wake-ups a second)} between two thread_seconds."""
    return {k: ((v[0] - t0.get(k, (0.0, 0))[0]) / wall, (v[1] - t0.get(k, (0.0, 0))[1]) / wall)
            for k, v in t1.items()}


class Probe:
    """Subscriber side: blocks with their arrival time, /clock, /diagnostics."""

    def __init__(self, node, displacement: bool):
        self.arrivals, self.clock, self.diags = [], [], []
        if displacement:            # (not when fast: 1000s of messages a second would take
            #                           the CPU the node is being measured on)
            node.create_subscription(PointCloud2, '/vibrometer/displacement', self._cloud,
                                     QoSProfile(depth=50,
                                                reliability=ReliabilityPolicy.BEST_EFFORT))
            node.create_subscription(Clock, '/clock', self._clock, QoSProfile(
                depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        node.create_subscription(DiagnosticArray, '/diagnostics', self._diag, 10)

    def _cloud(self, m):
        now = time.monotonic()
        last_ns = msgs.time_ns(m.header.stamp) + round((m.width - 1) * 1e9 / 100e3)
        self.arrivals.append((now, last_ns))

    def _clock(self, m):
        self.clock.append((time.monotonic(), msgs.time_ns(m.clock)))

    def _diag(self, m):
        self.diags.append((time.monotonic(), msgs.diagnostic_values(m)))


@contextlib.contextmanager
def started_node(probe_name: str, ros_args=(), displacement: bool = False):
    """The node in a subprocess (``ros_args`` after ``--ros-args``) and a :class:`Probe` on it in
    this process; yields ``(process, executor, probe, env)`` once two /diagnostics have come
    (started and discovered), then stops the node (SIGINT) and the probe. ``rclpy.init`` is the
    caller's. The node's stderr goes to a file (a pipe nobody reads would fill up and stall it)."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        filter(None, [str(ROOT), os.environ.get('PYTHONPATH')])))
    with tempfile.TemporaryFile('w+') as err:
        proc = subprocess.Popen(node_command() + ['--ros-args', *ros_args], env=env,
                                stdout=subprocess.DEVNULL, stderr=err)
        node = rclpy.create_node(probe_name)
        probe = Probe(node, displacement)
        ex = SingleThreadedExecutor()
        ex.add_node(node)
        try:
            end = time.monotonic() + 60.0
            while time.monotonic() < end and len(probe.diags) < 2:
                ex.spin_once(timeout_sec=0.05)
                if proc.poll() is not None:
                    err.seek(0)
                    raise SystemExit(f'node exited: {err.read()[-2000:]}')
            if len(probe.diags) < 2:
                raise SystemExit('no /diagnostics from the node within 60 s')
            yield proc, ex, probe, env
        finally:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=30.0)
            except subprocess.TimeoutExpired:
                proc.kill()
            ex.shutdown(timeout_sec=1.0)
            node.destroy_node()


def run(args, rtf: float, seconds: float, displacement: bool, extra=()):
    """The node in a subprocess (``extra``: more --ros-args), measured over ``seconds``."""
    with started_node(f'bench_probe_{int(rtf)}', ('-p', f'real_time_factor:={rtf!r}', *extra),
                      displacement) as (proc, ex, probe, _):
        probe.arrivals.clear()
        c0, w0, b0, p0 = cpu_seconds(proc.pid), time.monotonic(), busy_seconds(), \
            time.process_time()
        t0 = thread_seconds(proc.pid)
        a0, d0 = probe.diags[-1]
        while time.monotonic() < w0 + seconds:
            ex.spin_once(timeout_sec=0.05)
        c1, w1, b1, p1 = cpu_seconds(proc.pid), time.monotonic(), busy_seconds(), \
            time.process_time()
        t1 = thread_seconds(proc.pid)
        a1, d1 = probe.diags[-1]
    out = dict(cpu=(c1 - c0) / (w1 - w0), wall=w1 - w0,
               overruns=int(d1['overruns']) - int(d0['overruns']),
               # simulated time between two /diagnostics messages over their arrival times
               rtf=(float(d1['sim_time_s']) - float(d0['sim_time_s'])) / (a1 - a0),
               others=((b1 - b0) - (c1 - c0) - (p1 - p0)) / (w1 - w0), last=d1,
               threads=per_second(t0, t1, w1 - w0))
    if displacement and 'pacing_anchor_monotonic_s' in d1:
        a_wall = float(d1['pacing_anchor_monotonic_s'])
        a_sim = float(d1['pacing_anchor_sim_s'])
        lat = np.array([arr - (a_wall + (ns * 1e-9 - a_sim) / rtf)
                        for arr, ns in probe.arrivals if ns * 1e-9 >= a_sim])
        out['latency'] = lat
    return out


def run_bare(seconds: float, rotor):
    """bench/bare_publisher.py (the node's messages, no simulation) in a subprocess, with the
    same probe attached, measured as :func:`run` measures the node."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        filter(None, [str(ROOT), os.environ.get('PYTHONPATH')])))
    cmd = [sys.executable, str(ROOT / 'bench' / 'bare_publisher.py')] + (
        ['--rotor', rotor] if rotor else [])
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                            text=True)
    node = rclpy.create_node('bench_probe_bare')
    probe = Probe(node, True)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    try:
        line = proc.stdout.readline()
        if not line.startswith('ready'):
            raise SystemExit(f'bare publisher did not start: {line!r}')
        end = time.monotonic() + 5.0                  # discovery
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        c0, w0, t0 = cpu_seconds(proc.pid), time.monotonic(), thread_seconds(proc.pid)
        while time.monotonic() < w0 + seconds:
            ex.spin_once(timeout_sec=0.05)
        c1, w1, t1 = cpu_seconds(proc.pid), time.monotonic(), thread_seconds(proc.pid)
        got = len(probe.arrivals)
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=30.0)
        except subprocess.TimeoutExpired:
            proc.kill()
        ex.shutdown(timeout_sec=1.0)
        node.destroy_node()
    return dict(cpu=(c1 - c0) / (w1 - w0), wall=w1 - w0, blocks=got,
                wakes=sum(v[1] for v in per_second(t0, t1, w1 - w0).values()))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--seconds', type=float, default=60.0,
                   help='measurement at real_time_factor 1 (CPU, overruns, latency)')
    p.add_argument('--fast-seconds', type=float, default=10.0,
                   help='measurement at real_time_factor 0 (real-time factor reached)')
    p.add_argument('--rotor', action='append', choices=('lumped', 'flexible'),
                   help='rotor_model of the node (repeat for both, measured one after the '
                   "other in this run); default: the node's default")
    p.add_argument('--bare', action='store_true',
                   help='also measure bench/bare_publisher.py: the same messages at the same '
                        'rates from a bare rclpy publisher, no simulation (the ROS floor)')
    args = p.parse_args(argv)
    rclpy.init()
    try:
        for rotor in args.rotor or [None]:
            extra = () if rotor is None else ('-p', f'rotor_model:={rotor}')
            paced = run(args, 1.0, args.seconds, displacement=True, extra=extra)
            fast = run(args, 0.0, args.fast_seconds, displacement=False, extra=extra)
            report(paced, fast, rotor or 'default')
            if args.bare:
                bare = run_bare(args.seconds, rotor)
                print(f'  bare rclpy publisher of the same messages  {100 * bare["cpu"]:6.1f} % '
                      f'of one core ({bare["blocks"]} blocks received over '
                      f'{bare["wall"]:.0f} s, {bare["wakes"]:.0f} wake-ups/s); the node costs '
                      f'{paced["cpu"] / bare["cpu"]:.2f}x that, '
                      f'{100 * (paced["cpu"] - bare["cpu"]):.1f} points above it')
            wake = wake_cost_us()
            wakes = sum(v[1] for v in paced['threads'].values())
            print(f'  one wake-up of a sleeping thread costs {wake:.0f} us of CPU here (a 1 ms '
                  f"sleep loop, now): the node's {wakes:.0f} a second are "
                  f'{wakes * wake * 1e-4:.1f} % of a core')
    finally:
        rclpy.try_shutdown()
    return 0


def report(paced, fast, rotor):
    lat = paced.get('latency', np.zeros(0)) * 1e3
    print(f'spindle_sim node, default settings, rotor_model {rotor} '
          f'(ROS_DOMAIN_ID {os.environ["ROS_DOMAIN_ID"]}, {os.cpu_count()} cores)')
    ok_cpu = paced['cpu'] <= 0.10
    ok_over = paced['overruns'] == 0
    ok_rtf = fast['rtf'] >= 30
    print(f'  CPU of the node at real_time_factor 1      {100 * paced["cpu"]:6.1f} % of one core'
          f'   (target <= 10 %: {"ok" if ok_cpu else "MISSED"}; over {paced["wall"]:.0f} s,'
          f' a subscriber to vibrometer/displacement attached)')
    print(f'  overruns over {paced["wall"]:.0f} s at real_time_factor 1   '
          f'{paced["overruns"]:6d}   (target 0: {"ok" if ok_over else "MISSED"})')
    if lat.size:
        print(f'  latency last sample -> subscriber          median {np.median(lat):.2f} ms, '
              f'p95 {np.percentile(lat, 95):.2f} ms, max {lat.max():.2f} ms '
              f'({lat.size} blocks, another process)')
    print(f'  real-time factor at real_time_factor 0     {fast["rtf"]:6.1f}   (target >= 30: '
          f'{"ok" if ok_rtf else "MISSED"}; {fast["cpu"] * 100:.0f} % CPU, publishing every '
          f'topic, over {fast["wall"]:.0f} s)')
    busy = sorted(((v, k) for k, v in paced['threads'].items() if v[0] >= 0.0005),
                  reverse=True)
    print('  per thread at real_time_factor 1: ' + ', '.join(
        f'{k} {100 * v[0]:.1f} % ({v[1]:.0f} wake-ups/s)' for v, k in busy))
    print(f'  other processes on the machine used {paced["others"]:.2f} / {fast["others"]:.2f} '
          'cores during the two runs (the probe in this process not counted)')


if __name__ == '__main__':
    sys.exit(main())

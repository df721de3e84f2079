"""The node as users' tools see it, from another process: default-QoS subscribers (rclpy's
default, reliable keep last 10) on every topic, QoS overrides from a params file, and the
decimated stream complete with a CPU hog beside the node.

These run the installed executable in a subprocess and subscribe from this process. They count
(samples received against the stamps' span) and wait with generous timeouts, never fixed
sleeps; the CPU-hog test is about the node's pacing, so it is meaningful on a loaded machine
too (the hog makes it so), but a machine so loaded that this test process itself cannot keep
up would fail it: rerun on a quiet machine before blaming the node.
"""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from geometry_msgs.msg import Vector3Stamped
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import ReliabilityPolicy

from spindle_sim.interface import SCENARIO_KEYS, TOPICS
from spindle_sim.ros import messages as msgs
from spindle_sim.ros.types import message_class

from test_node import node_command, run_node, sigint_and_wait, spin_until

HOG_SECONDS = 60               # a hog process ends by itself after this, whatever happens


def hogs(n):
    """``n`` busy processes (each a whole core's worth of work), ending by themselves."""
    code = (f'import time\nend = time.monotonic() + {HOG_SECONDS}\n'
            'while time.monotonic() < end:\n    sum(range(1000))\n')
    return [subprocess.Popen([sys.executable, '-c', code]) for _ in range(n)]


def stop_hogs(procs):
    for p in procs:
        if p.poll() is None:
            p.kill()
        p.wait()


class DefaultQosListener(Node):
    """One subscription per topic of the table, each with rclpy's default QoS (depth 10),
    counting messages and incompatible-QoS events."""

    def __init__(self, context):
        super().__init__('default_qos_listener', context=context)
        # (a scenario's topics publish only when one plays; subscribed to, not counted)
        self.counts = {t.key: 0 for t in TOPICS if t.key not in SCENARIO_KEYS}
        self.incompatible = []
        for t in TOPICS:
            cb = SubscriptionEventCallbacks(
                incompatible_qos=lambda e, k=t.key: self.incompatible.append((k, e)))
            self.create_subscription(message_class(t.type), t.absolute,
                                     lambda m, k=t.key: self._got(k), 10,
                                     event_callbacks=cb)

    def _got(self, key):
        if key in self.counts:
            self.counts[key] += 1


def test_default_qos_subscribers_get_every_topic(ctx, tmp_path):
    proc = run_node(node_command() + ['--ros-args', '-p', 'real_time_factor:=1.0'], tmp_path)
    lis = DefaultQosListener(ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(lis)
    try:
        spin_until(ex, lambda: proc.poll() is not None or min(lis.counts.values()) >= 2, 40.0,
                   'two messages on every topic with default QoS')
        assert proc.poll() is None, (tmp_path / 'node.err').read_text()
        assert not lis.incompatible, lis.incompatible
        for t in TOPICS:                  # REP 2003: every publisher offers reliable
            info = lis.get_publishers_info_by_topic(t.absolute)
            assert info and info[0].qos_profile.reliability == ReliabilityPolicy.RELIABLE, t
    finally:
        lis.destroy_node()
        ex.shutdown(timeout_sec=1.0)
        if proc.poll() is None:
            sigint_and_wait(proc, tmp_path)


def test_qos_overrides_from_a_params_file(ctx, tmp_path):
    params = tmp_path / 'qos.yaml'
    params.write_text('/**:\n  ros__parameters:\n    qos_overrides:\n'
                      '      /vibrometer/displacement:\n'
                      '        publisher: {reliability: best_effort, depth: 3}\n')
    proc = run_node(node_command() + ['--ros-args', '--params-file', str(params)], tmp_path)
    probe = Node('qos_probe', context=ctx)
    try:
        end = time.monotonic() + 40.0
        info = []
        while time.monotonic() < end and proc.poll() is None and not info:
            info = probe.get_publishers_info_by_topic('/vibrometer/displacement')
            time.sleep(0.1)
        assert proc.poll() is None, (tmp_path / 'node.err').read_text()
        assert info, 'no publisher of /vibrometer/displacement'
        q = info[0].qos_profile
        assert q.reliability == ReliabilityPolicy.BEST_EFFORT
        other = probe.get_publishers_info_by_topic('/vibrometer/displacement_decimated')
        assert other and other[0].qos_profile.reliability == ReliabilityPolicy.RELIABLE
    finally:
        probe.destroy_node()
        if proc.poll() is None:
            sigint_and_wait(proc, tmp_path)


@pytest.mark.parametrize('n_hogs', [1])
def test_decimated_stream_complete_with_a_cpu_hog(ctx, tmp_path, n_hogs):
    """Reliable keep last 10 in another process, a busy process beside the node: at least 99 %
    of the decimated samples arrive (README's claim), over 2000 of them counted (not a wall
    time: how fast they come is bench/bench_pacing.py's)."""
    proc = run_node(node_command() + ['--ros-args', '-p', 'real_time_factor:=1.0'], tmp_path)
    sub = Node('decimated_hog_check', context=ctx)
    got = []
    sub.create_subscription(Vector3Stamped, '/vibrometer/displacement_decimated',
                            lambda m: got.append(msgs.time_ns(m.header.stamp)), 10)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(sub)
    hog = []
    try:
        spin_until(ex, lambda: proc.poll() is not None or len(got) > 500, 40.0,
                   'the decimated stream')
        assert proc.poll() is None, (tmp_path / 'node.err').read_text()
        hog = hogs(n_hogs)
        end = time.monotonic() + 2.0             # the hog running before counting
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)
        got.clear()
        spin_until(ex, lambda: proc.poll() is not None or len(got) >= 2000, 50.0,
                   '2000 decimated samples beside the hog')    # a guard, not a speed bound
        assert proc.poll() is None, (tmp_path / 'node.err').read_text()
    finally:
        stop_hogs(hog)
        sub.destroy_node()
        ex.shutdown(timeout_sec=1.0)
        if proc.poll() is None:
            sigint_and_wait(proc, tmp_path)
    ns = np.array(got)
    assert ns.size >= 2000, ns.size          # the node kept running
    expected = (ns.max() - ns.min()) // 1_000_000 + 1
    assert np.unique(ns).size >= 0.99 * expected, (np.unique(ns).size, expected,
                                                   os.getloadavg())


STALLED = r"""
import time, rclpy
from geometry_msgs.msg import Vector3Stamped
rclpy.init()
n = rclpy.create_node('stalled_%d')
n.create_subscription(Vector3Stamped, '/vibrometer/displacement_decimated', lambda m: None, 10)
print('ready', flush=True)
time.sleep(120)                           # never spins: its reader fills up and stalls
"""


def test_killed_stalled_subscribers_do_not_stall_the_node(ctx, tmp_path):
    """Three subscribers of the 1 kHz stream that never read, SIGKILLed: the node goes on,
    its /diagnostics report 8 s more of simulated time published after the kill, rising from
    report to report. Counted in simulated time, not timed: the real-time factor after the
    kill (target >= 0.95) is bench/bench_killed_subscribers.py's figure."""
    from diagnostic_msgs.msg import DiagnosticArray
    proc = run_node(node_command() + ['--ros-args', '-p', 'real_time_factor:=1.0'], tmp_path)
    sub = Node('killed_subscribers_check', context=ctx)
    diags = []
    sub.create_subscription(DiagnosticArray, '/diagnostics', lambda m: diags.append(
        (time.monotonic(), msgs.diagnostic_values(m))), 10)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(sub)
    stalled = []

    def spin(seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
    try:
        spin_until(ex, lambda: proc.poll() is not None or len(diags) >= 2, 40.0,
                   'two /diagnostics')
        assert proc.poll() is None, (tmp_path / 'node.err').read_text()
        stalled = [subprocess.Popen([sys.executable, '-c', STALLED % k],
                                    stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                    text=True) for k in range(3)]
        for s in stalled:
            assert s.stdout.readline().strip() == 'ready'
        spin(6.0)                                    # discovered, their readers full
        for s in stalled:
            s.send_signal(signal.SIGKILL)
        n_kill = len(diags)
        sim_kill = float(diags[-1][1]['sim_time_s'])
        spin_until(ex, lambda: proc.poll() is not None or
                   float(diags[-1][1]['sim_time_s']) >= sim_kill + 8.0, 90.0,
                   '8 s of simulated time after the kill')    # a guard, not a speed bound
        assert proc.poll() is None, (tmp_path / 'node.err').read_text()
    finally:
        for s in stalled:
            if s.poll() is None:
                s.kill()
            s.wait()
        sub.destroy_node()
        ex.shutdown(timeout_sec=1.0)
        if proc.poll() is None:
            sigint_and_wait(proc, tmp_path)
    sim = [float(d['sim_time_s']) for _, d in diags[n_kill:]]
    assert sim[-1] >= sim_kill + 8.0 and np.all(np.diff(sim) > 0), sim

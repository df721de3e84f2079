"""The ROS 2 node: in-process with an rclpy executor, and the installed executable in a
subprocess (parameter services, SIGINT), plus the colcon path. Plain pytest, no launch_testing.

conftest.py keeps DDS on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) and gives each run
its own ROS_DOMAIN_ID; subprocesses inherit both.
"""

import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import (DescribeParameters, GetParameters, ListParameters,
                                 SetParameters)
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Float64MultiArray

from spindle_sim.core import analysis
from spindle_sim.core.params import load_model, validate_inputs
from spindle_sim.core.rotor import rotor_model
from spindle_sim.engine import messages as M
from spindle_sim.engine import settings as S
from spindle_sim.ros import messages as msgs
from spindle_sim.ros.params import descriptor
from spindle_sim.ros.node import SpindleSimNode

from bags import read_bag

ROOT = Path(__file__).resolve().parents[1]
FS = 100e3
NS = 10000                       # ns per sample at 100 kHz


class Listener(Node):
    """Subscribes to everything the node publishes and keeps it."""

    def __init__(self, context, name='listener'):
        super().__init__(name, context=context)
        deep_be = QoSProfile(depth=2000, reliability=ReliabilityPolicy.BEST_EFFORT)
        deep_rel = QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE)
        self.clouds, self.decimated, self.spectra, self.diags, self.clocks = [], [], [], [], []
        self.create_subscription(PointCloud2, '/vibrometer/displacement', self._cloud, deep_be)
        self.create_subscription(Vector3Stamped, '/vibrometer/displacement_decimated',
                                 self._decimated, deep_rel)
        self.create_subscription(Float64MultiArray, '/vibrometer/spectrum',
                                 self.spectra.append, deep_rel)
        self.create_subscription(DiagnosticArray, '/diagnostics', self._diag, deep_rel)
        self.create_subscription(Clock, '/clock', lambda m: self.clocks.append(
            msgs.time_ns(m.clock)), deep_be)

    def _cloud(self, m):
        # arrays, not message objects: thousands of live messages make the garbage collector
        # pause this process (and the in-process node with it)
        self.clouds.append((msgs.cloud_sample_ns(m), np.stack(msgs.cloud_to_arrays(m)[1:])))
        if len(self.clouds) == 1:
            self.first_cloud = m

    def _decimated(self, m):
        self.decimated.append((msgs.time_ns(m.header.stamp), m.vector.x, m.vector.y,
                               m.vector.z, m.header.frame_id))

    def _diag(self, m):
        self.diags.append(msgs.diagnostic_values(m))

    def samples(self):
        """(ns (N,), xy (2, N)) of every received cloud, in order."""
        ns = np.concatenate([c[0] for c in self.clouds])
        xy = np.concatenate([c[1] for c in self.clouds], axis=1)
        return ns, xy


def spin_until(executor, cond, timeout, what):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
        if cond():
            return
    raise AssertionError(f'timed out after {timeout} s waiting for {what}')


def start(ctx, overrides, listener=True):
    lis = Listener(ctx) if listener else None     # first: it sees the very first sample
    node = SpindleSimNode(context=ctx, parameter_overrides=[
        Parameter(k, value=v) for k, v in overrides.items()])
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    if lis:
        ex.add_node(lis)
    return node, lis, ex


def stop(node, lis, ex):
    node.shutdown()
    ex.shutdown(timeout_sec=1.0)
    node.destroy_node()
    if lis:
        lis.destroy_node()


# --- in-process --------------------------------------------------------------------------------
# Functional tests assert no wall-clock timing (overruns, real-time factor): the machines differ
# up to 4x in speed and the in-process node shares the GIL with its subscriber. Completeness and
# contiguity are checked on the node's own recording (lossless); bench/ measures the timing.
def recorded(path):
    """(ns (N,), xy (2, N)) of every recorded displacement sample, and the other topics'
    (log ns, message) lists, read with rosbags."""
    bag = read_bag(path)
    return bag.ns, bag.xy, bag.other


def test_streams_self_describing(ctx):
    node, lis, ex = start(ctx, {'real_time_factor': 1.0})
    try:
        spin_until(ex, lambda: len(lis.clouds) >= 50 and len(lis.diags) >= 2 and lis.spectra,
                   60.0, '50 blocks, 2 diagnostics and a spectrum')
    finally:
        stop(node, lis, ex)
    m = lis.first_cloud
    assert m.header.frame_id == 'spindle_shaft_end' and m.is_dense and m.height == 1
    assert m.width == 1000 and [f.name for f in m.fields] == ['x', 'y', 't']
    assert all(f.datatype == 8 for f in m.fields)          # FLOAT64
    for ns, xy in lis.clouds:                              # each block contiguous, on the grid
        assert ns[0] % NS == 0 and np.all(np.diff(ns) == NS)
        assert np.all(np.isfinite(xy)) and np.ptp(xy[0]) < 1e-4
    assert lis.clouds[0][0][0] == NS                       # the very first sample, t = 1 / fs
    starts = [c[0][0] for c in lis.clouds]
    assert np.all(np.diff(starts) > 0)
    dns = np.array([d[0] for d in lis.decimated])
    assert dns[0] == 1_000_000 and np.all(np.diff(dns) % 1_000_000 == 0) and np.all(dns > 0)
    assert all(d[3] == 0.0 and d[4] == 'spindle_shaft_end' for d in lis.decimated)
    f, amp = msgs.spectrum_from_msg(lis.spectra[0])
    size = S.SPEC['spectrum_size'].default
    assert f[1] == pytest.approx(FS / size) and amp.shape == (2, size // 2 + 1)
    assert lis.spectra[0].layout.dim[0].label == 'axis_xy'
    d = lis.diags[-1]
    for key in ('speed_rpm', 'clearance_um', 'interference_um', 'left_K_r_n_per_um',
                'right_K_b_n_per_um', 'amplitude_1x_x_um', 'amplitude_2x_y_um',
                'peak_to_peak_x_um', 'motion', 'real_time_factor', 'overruns',
                'overruns_last_interval', 'natural_frequency_1_hz', 'decimated_samples'):
        assert key in d, key
    assert 'nan' not in ' '.join(v for v in d.values() if isinstance(v, str)).split()
    # OK at the defaults, unless this (loaded, shared) machine made blocks late: then WARN
    # with the count, and nothing else
    assert d['level'] == 0 or (d['level'] == 1 and 'late' in d['message']
                               and ';' not in d['message']), d['message']
    assert float(d['speed_rpm']) == pytest.approx(6000.0)


def test_recording_is_complete_contiguous_and_spectra_are_of_its_samples(ctx, tmp_path):
    path = tmp_path / 'r.mcap'
    node, lis, ex = start(ctx, {'real_time_factor': 0.0, 'record_path': str(path)},
                          listener=False)
    try:
        end = time.monotonic() + 60.0
        while node.engine.stats['published_index'] < 200000 and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        assert node.engine.stats['published_index'] >= 200000
    finally:
        stop(node, lis, ex)
    ns, xy, other = recorded(path)
    assert ns[0] == NS and np.all(np.diff(ns) == NS) and ns.size % 1000 == 0
    clocks = [msgs.time_ns(c.clock) for _, c in other['/clock']]
    assert clocks == list(ns[999::1000])                  # one /clock per block, its last
    dec = other['/vibrometer/displacement_decimated']
    dns = np.array([msgs.time_ns(m.header.stamp) for _, m in dec])
    assert dns[0] == 1_000_000 and np.all(np.diff(dns) == 1_000_000)
    assert len(dns) >= ns.size // 100 - 60                # every 1 ms (FIR delay at the end)
    size = S.SPEC['spectrum_size'].default
    for t, sp in other['/vibrometer/spectrum'][:3]:
        _, amp = msgs.spectrum_from_msg(sp)
        e = int(t // NS)                                  # window ends at its last sample
        ref = analysis.amplitude_spectrum(xy[0, e - size:e] * 1e6, FS, 'hann')[1]
        np.testing.assert_allclose(amp[0], ref, rtol=0, atol=1e-12)


def test_node_and_headless_give_identical_samples(ctx, tmp_path):
    """The same settings and seed: the node recording at real_time_factor 0 and
    spindle-sim simulate --out write the same displacement samples, bit for bit."""
    from spindle_sim.cli import main
    path = tmp_path / 'node.mcap'
    over = {'real_time_factor': 0.0, 'record_path': str(path), 'speed_rpm': 9000.0,
            'clearance_um': 5.0, 'interference_um': 8.0, 'vibrometer.seed': 7}
    node, lis, ex = start(ctx, over, listener=False)
    try:
        end = time.monotonic() + 60.0
        while node.engine.stats['published_index'] < 150000 and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
    finally:
        stop(node, lis, ex)
    head = tmp_path / 'headless.mcap'
    params = tmp_path / 'params.yaml'
    params.write_text('/**:\n  ros__parameters:\n    vibrometer:\n      seed: 7\n')
    assert main(['simulate', '--speed-rpm', '9000', '--clearance-um', '5', '--interference-um',
                 '8', '--params-file', str(params), '--duration-s', '1.5', '--out', str(head),
                 '--json']) == 0
    ns_a, xy_a, _ = recorded(path)
    ns_b, xy_b, _ = recorded(head)
    n = min(ns_a.size, ns_b.size)
    assert n >= 150000
    assert np.array_equal(ns_a[:n], ns_b[:n])
    assert np.array_equal(xy_a[:, :n], xy_b[:, :n])      # bit for bit
    assert np.ptp(xy_a[0]) > 0


def test_spectrum_1x_matches_core_offline(ctx, model, tmp_path):
    """Ideal vibrometer, flat-top window: the 1X peak sits at speed/60 Hz with the amplitude
    the core computes offline, and the samples are the core's trajectory."""
    size = 32768
    path = tmp_path / 's.mcap'
    over = dict(S.IDEAL_VIBROMETER, real_time_factor=0.0, spectrum_window='flattop',
                spectrum_size=size, spectrum_rate_hz=5.0, record_path=str(path))
    node, lis, ex = start(ctx, over, listener=False)
    try:
        end = time.monotonic() + 60.0
        while node.engine.stats['published_index'] < 150000 and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        ref = node.engine.reference.copy()
    finally:
        stop(node, lis, ex)
    ns, xy, other = recorded(path)
    op = validate_inputs(6000.0, 4.0, 2.0)
    rotor = rotor_model(S.defaults()['rotor_model'])           # the node's default model
    system = rotor.build(model, op)
    states = np.empty((150000, rotor.n_state))
    y = rotor.equilibrium(system)
    system = rotor.prepare(system, y, 1e-5)     # as the node's worker: modes, internal step
    assert rotor.integrate(y, 1e-5, len(states), 0.0, op.speed, 0.0, system, states, 1,
                           rotor.new_history())[0] == 0
    probe = rotor.probe(states)
    idx = ns // NS - 1
    keep = idx < len(probe)
    err = np.max(np.abs(xy[:, keep].T + ref - probe[idx[keep]]))
    assert err < 1e-11
    tail = probe[-50000:]
    fits = [analysis.harmonic_fit(tail[:, j], FS, 100.0, [1.0])[1.0][0] for j in (0, 1)]
    t, sp = [x for x in other['/vibrometer/spectrum'] if x[0] <= 1.5e9][-1]
    f, amp = msgs.spectrum_from_msg(sp)
    assert f[1] == pytest.approx(FS / size)
    near = np.flatnonzero(np.abs(f - 100.0) <= 2 * f[1])       # 1X = 6000 rpm / 60
    for axis in (0, 1):
        k = near[int(np.argmax(amp[axis, near]))]
        assert amp[axis, k] > 3 * np.median(amp[axis])           # a peak, not the floor
        assert amp[axis, k] == pytest.approx(fits[axis] * 1e6, rel=5e-3)


def test_parameters_apply_while_running_and_rejections_name_the_range(ctx):
    node, lis, ex = start(ctx, {'real_time_factor': 0.0, 'spindle_acceleration_rpm_s':
                                20000.0})
    try:
        spin_until(ex, lambda: lis.clocks, 20.0, 'the first block')
        # rejected by rclpy (descriptor range, type, read-only) or by the core's validator
        r = node.set_parameters([Parameter('speed_rpm', value=30000.0)])[0]
        assert not r.successful and 'speed_rpm' in r.reason and '24000' in r.reason
        r = node.set_parameters([Parameter('publish_rate_hz', value=300.0)])[0]
        assert not r.successful and 'publish_rate_hz' in r.reason and 'whole' in r.reason
        r = node.set_parameters([Parameter('vibrometer.bandwidth_hz', value=60000.0)])[0]
        assert not r.successful and 'vibrometer.bandwidth_hz' in r.reason
        # the descriptor's maximum is what the validator allows (0.45 sample_rate_hz)
        (d,) = node.describe_parameters(['vibrometer.bandwidth_hz'])
        assert d.floating_point_range[0].to_value == 45000.0
        assert node.set_parameters([Parameter('vibrometer.bandwidth_hz',
                                              value=45000.0)])[0].successful
        r = node.set_parameters([Parameter('sample_rate_hz', value=50000.0)])[0]
        assert not r.successful and 'read-only' in r.reason
        r = node.set_parameters([Parameter('spectrum_window', value='hamming')])[0]
        assert not r.successful and 'flattop' in r.reason
        r = node.set_parameters([Parameter('speed_rpm', value=7000)])[0]   # int for a double
        assert not r.successful and 'type' in r.reason
        r = node.set_parameters([Parameter('speed_rpm', value=float('nan'))])[0]
        assert not r.successful
        r = node.set_parameters([Parameter('record_topics', value='x' * 100000)])[0]
        assert not r.successful and len(r.reason) < 1000
        assert node.get_parameter('speed_rpm').value == 6000.0
        # use_sim_time: false is accepted (ros2 param load of a dump), true is refused
        assert node.set_parameters([Parameter('use_sim_time', value=False)])[0].successful
        r = node.set_parameters([Parameter('use_sim_time', value=True)])[0]
        assert not r.successful and '/clock' in r.reason
        # accepted: speed ramps, stiffness follows, fits and unbalance change while running
        res = node.set_parameters([Parameter('speed_rpm', value=8000.0),
                                   Parameter('clearance_um', value=6.0),
                                   Parameter('unbalance_gmm', value=40.0)])
        assert all(r.successful for r in res)

        def settled():
            d = lis.diags[-1] if lis.diags else {}
            return (float(d.get('speed_rpm', 0)) == pytest.approx(8000.0) and
                    float(d.get('stiffness_at_rpm', 0)) == pytest.approx(8000.0) and
                    float(d.get('clearance_um', 0)) == 6.0 and
                    float(d.get('left_effective_clearance_um', 0)) > 5.0)
        spin_until(ex, settled, 30.0, 'the ramp to 8000 rpm and the retune')
        # the amplitude limit and a divergence show on /diagnostics; the node survives
        assert node.set_parameters([Parameter('amplitude_limit_um', value=0.01)])[0].successful
        spin_until(ex, lambda: 'above the limit' in lis.diags[-1]['message'], 10.0,
                   'an amplitude WARN')
        assert lis.diags[-1]['level'] >= 1
        node.engine.perturb(np.full(node.engine.rotor.n_state, np.nan))
        spin_until(ex, lambda: lis.diags[-1]['level'] == 2, 10.0, 'a divergence ERROR')
        assert 'diverged' in lis.diags[-1]['message']
        k = len(lis.diags)
        spin_until(ex, lambda: len(lis.diags) >= k + 2, 10.0, 'diagnostics after the reset')
        assert lis.diags[-1]['level'] <= 1
        assert 'diverged' not in lis.diags[-1]['message']
        assert int(lis.diags[-1]['divergences']) == 1
    finally:
        stop(node, lis, ex)


def test_malformed_parameter_types_are_rejected_and_the_node_goes_on(ctx):
    """A ParameterValue type 10, 99 or 255 on either set service: a rejection with the
    reason, no exception in the executor; the node keeps publishing and accepts good sets."""
    from rcl_interfaces.srv import SetParametersAtomically
    node, lis, ex = start(ctx, {'real_time_factor': 0.0})
    cli = lis.create_client(SetParameters, '/spindle_sim/set_parameters')
    atom = lis.create_client(SetParametersAtomically, '/spindle_sim/set_parameters_atomically')
    try:
        assert cli.wait_for_service(timeout_sec=10.0) and atom.wait_for_service(10.0)
        for t in (10, 99, 255):
            bad = ParameterMsg(name='speed_rpm', value=ParameterValue(type=t))
            res = call(ex, cli, SetParameters.Request(parameters=[
                bad, param_msg('clearance_um', 5.0)]))
            assert [r.successful for r in res.results] == [False, False]
            assert f'parameter type {t}' in res.results[0].reason
            res = call(ex, atom, SetParametersAtomically.Request(parameters=[bad]))
            assert not res.result.successful and 'speed_rpm' in res.result.reason
        assert node.get_parameter('clearance_um').value == 4.0
        res = call(ex, cli, SetParameters.Request(parameters=[param_msg('clearance_um', 5.0)]))
        assert res.results[0].successful
        n = len(lis.clocks)
        spin_until(ex, lambda: len(lis.clocks) > n + 20, 20.0, 'blocks after the requests')
        r = node.set_parameters([Parameter('record_path', value='/tmp/a\0b')])[0]
        assert not r.successful and 'NUL' in r.reason
    finally:
        stop(node, lis, ex)


def test_warns_near_a_critical_speed(ctx):
    node, lis, ex = start(ctx, {'real_time_factor': 0.0, 'spindle_acceleration_rpm_s':
                                100000.0})
    try:
        spin_until(ex, lambda: lis.diags, 20.0, 'diagnostics')
        first = float(lis.diags[-1]['natural_frequency_1_hz'])
        rpm = round(first * 60.0 / 10.0) * 10.0
        assert node.set_parameters([Parameter('speed_rpm', value=rpm)])[0].successful
        spin_until(ex, lambda: 'critical' in lis.diags[-1]['message'], 20.0,
                   f'a critical-speed WARN at {rpm} rpm')
        assert lis.diags[-1]['level'] >= 1
    finally:
        stop(node, lis, ex)


def test_descriptors_ranges_units_and_yaml_defaults():
    for spec in S.SPECS:
        d = descriptor(spec)
        if spec.unit and spec.unit != '1':
            assert f'[{spec.unit}]' in d.description, spec.name
        if spec.low is not None and spec.kind == 'double':
            assert d.floating_point_range[0].to_value == spec.high
        if spec.low is not None and spec.kind == 'integer':
            assert d.integer_range[0].to_value == spec.high
        if spec.choices:
            assert d.additional_constraints == 'one of: ' + ', '.join(spec.choices)
    assert S.SPEC['sample_rate_hz'].read_only
    from spindle_sim.engine.headless import params_file_values
    from_yaml = params_file_values(ROOT / 'config' / 'spindle_sim.yaml')
    assert from_yaml == S.defaults()
    assert all(type(from_yaml[k]) is type(v) for k, v in S.defaults().items())
    m = load_model()
    assert S.defaults()['unbalance_gmm'] == pytest.approx(m.unbalance * 1e6)
    assert S.defaults()['preload_n'] == m.preload


# --- the installed executable ------------------------------------------------------------------
def node_command():
    """The ``spindle_node`` console script next to this interpreter (pip install -e . / make
    setup), else ``python -m spindle_sim.ros.node``."""
    exe = Path(sys.executable).parent / 'spindle_node'
    if exe.exists():
        return [str(exe)]
    return [sys.executable, '-m', 'spindle_sim.ros.node']


def param_msg(name, value):
    if isinstance(value, float):
        pv = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    elif isinstance(value, bool):
        pv = ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=value)
    elif isinstance(value, int):
        pv = ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=value)
    else:
        pv = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    return ParameterMsg(name=name, value=pv)


def call(ex, client, request, timeout=10.0):
    fut = client.call_async(request)
    spin_until(ex, fut.done, timeout, f'{client.srv_name}')
    return fut.result()


def run_node(cmd, tmp_path, env=None):
    env = dict(os.environ if env is None else env)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env['PYTHONPATH'] = os.pathsep.join(filter(None, [str(ROOT), env.get('PYTHONPATH')]))
    out = open(tmp_path / 'node.out', 'w')
    err = open(tmp_path / 'node.err', 'w')
    return subprocess.Popen(cmd, stdout=out, stderr=err, env=env, cwd=tmp_path)


def sigint_and_wait(proc, tmp_path, timeout=10.0):
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    try:
        rc = proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        raise AssertionError(f'node did not exit within {timeout} s of SIGINT: '
                             + (tmp_path / 'node.err').read_text()[-2000:])
    elapsed = time.monotonic() - t0
    err = (tmp_path / 'node.err').read_text()
    assert rc == 0, err[-2000:]
    assert 'Traceback' not in err, err[-2000:]
    return elapsed


def test_installed_executable_parameter_services_and_sigint(ctx, tmp_path):
    cmd = node_command() + ['--ros-args', '--params-file', str(ROOT / 'config' /
                                                                'spindle_sim.yaml'),
                            '-p', 'speed_rpm:=5000.0', '-p', 'real_time_factor:=1.0']
    proc = run_node(cmd, tmp_path)
    lis = Listener(ctx, 'test_client')
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(lis)
    try:
        spin_until(ex, lambda: proc.poll() is not None or (lis.clocks and lis.clouds), 30.0,
                   'the first messages from the subprocess')
        assert proc.poll() is None, (tmp_path / 'node.err').read_text()
        setp = lis.create_client(SetParameters, '/spindle_sim/set_parameters')
        getp = lis.create_client(GetParameters, '/spindle_sim/get_parameters')
        desc = lis.create_client(DescribeParameters, '/spindle_sim/describe_parameters')
        lisp = lis.create_client(ListParameters, '/spindle_sim/list_parameters')
        assert setp.wait_for_service(timeout_sec=10.0)
        assert getp.wait_for_service(timeout_sec=10.0) and desc.wait_for_service(10.0)
        # the params file and -p both took effect
        got = call(ex, getp, GetParameters.Request(names=['speed_rpm', 'spectrum_size']))
        assert [got.values[0].double_value, got.values[1].integer_value] == [5000.0, 16384]
        # accepted and rejected, with the reason
        res = call(ex, setp, SetParameters.Request(parameters=[
            param_msg('speed_rpm', 7000.0), param_msg('speed_rpm', 30000.0),
            param_msg('clearance_um', -1.0), param_msg('vibrometer.noise_enabled', False)]))
        ok, high, neg, vib = res.results
        assert ok.successful and vib.successful
        assert not high.successful                       # rclpy's range check
        assert 'speed_rpm' in high.reason and '24000' in high.reason
        assert not neg.successful and 'clearance_um' in neg.reason
        got = call(ex, getp, GetParameters.Request(names=['speed_rpm']))
        assert got.values[0].double_value == 7000.0
        d = call(ex, desc, DescribeParameters.Request(names=['speed_rpm', 'sample_rate_hz']))
        speed, fs = d.descriptors
        assert '[rpm]' in speed.description and speed.floating_point_range[0].to_value == 24000
        assert fs.read_only
        # the subscriber recovers sample times from the messages alone: contiguous
        spin_until(ex, lambda: len(lis.clouds) >= 30, 15.0, '30 blocks')
        ns, _ = lis.samples()
        assert np.all(np.diff(ns) == NS)
        spin_until(ex, lambda: any(float(x.get('speed_rpm', 0)) == pytest.approx(7000.0)
                                   for x in lis.diags), 15.0, 'the ramp to 7000 rpm')
        # ros2 param dump, then ros2 param load of it: every parameter the node lists is
        # settable to its own value (read-only ones are refused by rclpy, as for any node)
        names = list(call(ex, lisp, ListParameters.Request()).result.names)
        assert 'use_sim_time' in names and set(S.SPEC) <= set(names)
        vals = call(ex, getp, GetParameters.Request(names=names)).values
        ro = [d.read_only for d in call(ex, desc, DescribeParameters.Request(
            names=names)).descriptors]
        res = call(ex, setp, SetParameters.Request(parameters=[
            ParameterMsg(name=n, value=v) for n, v, r in zip(names, vals, ro) if not r]))
        bad = [(n, r.reason) for n, r in zip([n for n, x in zip(names, ro) if not x],
                                             res.results) if not r.successful]
        assert not bad, bad
    finally:
        lis.destroy_node()
        ex.shutdown(timeout_sec=1.0)
        if proc.poll() is None:
            sigint_and_wait(proc, tmp_path)


def test_decimated_stream_reaches_a_default_qos_subscriber_whole(ctx, tmp_path):
    """Another process, reliable depth 10 (rclpy's default QoS): of 4000 samples of the 1 kHz
    stream counted, at least 99 % of those the stamps span arrive, each stamp once, in order.
    Counted in samples, not seconds: how evenly they are paced in wall time (2 ms slots, not
    bursts of a block) is bench/bench_pacing.py's figure."""
    proc = run_node(node_command() + ['--ros-args', '-p', 'real_time_factor:=1.0'], tmp_path)
    sub = Node('decimated_check', context=ctx)
    got = []
    sub.create_subscription(Vector3Stamped, '/vibrometer/displacement_decimated',
                            lambda m: got.append(msgs.time_ns(m.header.stamp)), 10)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(sub)
    try:
        spin_until(ex, lambda: proc.poll() is not None or len(got) > 200, 30.0,
                   'the decimated stream')
        assert proc.poll() is None, (tmp_path / 'node.err').read_text()
        got.clear()
        spin_until(ex, lambda: proc.poll() is not None or len(got) >= 4000, 120.0,
                   '4000 decimated samples')           # a guard, not a speed requirement
        assert proc.poll() is None, (tmp_path / 'node.err').read_text()
    finally:
        sub.destroy_node()
        ex.shutdown(timeout_sec=1.0)
        if proc.poll() is None:
            sigint_and_wait(proc, tmp_path)
    ns = np.array(got)
    assert ns.size >= 4000
    assert np.all(np.diff(ns) > 0)                  # in order, none twice
    expected = (ns[-1] - ns[0]) // 1_000_000 + 1
    assert ns.size >= 0.99 * expected, (ns.size, expected)


def test_sigint_at_any_moment_exits_0_without_traceback(tmp_path):
    """During start-up and while running, three times each (bench/bench_sigint.py: 20)."""
    for delay in (0.3, 0.3, 0.3, None, None, None):
        proc = run_node(node_command() + ['--ros-args', '-p', 'real_time_factor:=1.0'],
                        tmp_path)
        if delay is None:                           # running: its first line is out
            end = time.monotonic() + 30.0
            while 'spindle_sim running' not in (tmp_path / 'node.err').read_text() and \
                    time.monotonic() < end and proc.poll() is None:
                time.sleep(0.05)
        else:
            time.sleep(delay)
        sigint_and_wait(proc, tmp_path, timeout=10.0)


def test_bad_start_parameter_exits_with_the_reason(tmp_path):
    proc = run_node(node_command() + ['--ros-args', '-p', 'clearance_um:=40.0'], tmp_path)
    rc = proc.wait(timeout=30.0)
    err = (tmp_path / 'node.err').read_text()
    assert rc == 2
    assert 'clearance_um' in err and '40.0' in err and '30.0' in err, err
    assert 'Traceback' not in err


# --- colcon ------------------------------------------------------------------------------------
def colcon():
    found = shutil.which('colcon') or str(Path(sys.executable).parent / 'colcon')
    return found if Path(found).exists() else None


@pytest.mark.skipif(colcon() is None, reason='colcon is not installed (pip install '
                    'colcon-common-extensions into the venv to test the colcon path)')
def test_colcon_build_and_run(ctx, tmp_path):
    src = tmp_path / 'src' / 'spindle_sim'
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(
        '.venv', '.git', 'build', 'install', 'log', 'out', '__pycache__', '*.egg-info',
        '.pytest_cache', '.ruff_cache', 'test', 'bench'))
    venv = str(Path(sys.executable).parent.parent)
    env = dict(os.environ, AMENT_PREFIX_PATH=venv, VIRTUAL_ENV=venv,
               PATH=str(Path(sys.executable).parent) + os.pathsep + os.environ['PATH'])
    env.pop('PYTHONPATH', None)
    build = subprocess.run([colcon(), 'build', '--base-paths', 'src', '--build-base', 'build',
                            '--install-base', 'install', '--event-handlers', 'console_direct-'],
                           cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
    exe = tmp_path / 'install' / 'spindle_sim' / 'lib' / 'spindle_sim' / 'spindle_node'
    assert exe.exists()
    share = tmp_path / 'install' / 'spindle_sim' / 'share' / 'spindle_sim'
    assert (share / 'config' / 'spindle_sim.yaml').exists()
    assert (share / 'launch' / 'spindle_sim.launch.py').exists()
    script = (f'export AMENT_PREFIX_PATH={venv}; . {tmp_path}/install/setup.bash; '
              f'exec {exe} --ros-args -p real_time_factor:=1.0')
    proc = subprocess.Popen(['bash', '-c', script], cwd=tmp_path, env=env,
                            stdout=open(tmp_path / 'node.out', 'w'),
                            stderr=open(tmp_path / 'node.err', 'w'))
    lis = Listener(ctx, 'colcon_check')
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(lis)
    try:
        # a fresh install has no numba cache: its first start compiles the integrator (the
        # flexible rotor's exponential kernels: ~15 s alone, far more on a loaded machine)
        spin_until(ex, lambda: proc.poll() is not None or len(lis.clouds) >= 5, 120.0,
                   'messages from the colcon-built node')
        assert proc.poll() is None, (tmp_path / 'node.err').read_text()
    finally:
        lis.destroy_node()
        ex.shutdown(timeout_sec=1.0)
        if proc.poll() is None:
            sigint_and_wait(proc, tmp_path)


def test_engine_messages_are_exact_cdr_rclpy_reads():
    """Every builder of :mod:`spindle_sim.engine.messages` against rclpy's deserializer and
    the I/O layer's encoder."""
    from rclpy.serialization import deserialize_message

    from spindle_sim.io import cdr
    from spindle_sim.io.cdr import Vector3StampedPacker
    for frame in ('spindle_shaft_end', '', 'abc', 'x' * 13):
        b = Vector3StampedPacker(frame).pack(1_234_567_890_123, -1.25e-6, 3.5e-7)
        m = deserialize_message(b, Vector3Stamped)
        assert (m.header.stamp.sec, m.header.stamp.nanosec) == (1234, 567_890_123)
        assert m.header.frame_id == frame
        assert (m.vector.x, m.vector.y, m.vector.z) == (-1.25e-6, 3.5e-7, 0.0)
        packer = M.CloudPacker(frame, FS)
        for n in (3, 1000, 3):                          # a new size, and back
            xy = np.random.default_rng(n).normal(size=(2, n)) * 1e-6
            data = packer.pack(12345 * NS, xy)
            ref = cdr.encode('sensor_msgs/msg/PointCloud2', cdr.displacement_cloud(
                12345 * NS, xy[0], xy[1], frame_id=frame, sample_rate=FS))
            assert data == ref
            m = deserialize_message(data, PointCloud2)
            t, x, y = msgs.cloud_to_arrays(m)
            assert np.array_equal(x, xy[0]) and np.array_equal(y, xy[1])
            assert list(msgs.cloud_sample_ns(m)) == [12345 * NS + i * NS for i in range(n)]
    clock = M.SampleClock(FS)
    assert clock.ns(1) == NS and clock.ns(10 ** 9) == 10 ** 13
    odd = M.SampleClock(3e5)                           # not a whole number of ns per sample
    assert odd.ns(3) == 10000 and odd.ns(1) == 3333
    assert msgs.time_ns(deserialize_message(M.clock(5 * 10 ** 9 + 7), Clock).clock) == \
        5 * 10 ** 9 + 7
    amp = np.random.default_rng(0).random((2, 9))
    f, back = msgs.spectrum_from_msg(deserialize_message(M.spectrum(amp, 6.103515625),
                                                         Float64MultiArray))
    assert np.array_equal(back, amp) and f[2] == pytest.approx(12.20703125)
    assert math.isclose(f[-1], 8 * 6.103515625)
    d = msgs.diagnostic_values(deserialize_message(M.diagnostics(
        7, 'n', 'h', M.WARN, 'text', [('a', 1.5), ('b', math.nan), ('c', 'x'), ('d', 3)]),
        DiagnosticArray))
    assert d == {'a': '1.5', 'b': 'n/a', 'c': 'x', 'd': '3', 'level': 1, 'message': 'text'}


def test_interface_table_is_what_the_node_offers(ctx):
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    from spindle_sim.interface import TOPICS
    from spindle_sim.ros.node import offered
    node = SpindleSimNode(context=ctx, start=False)
    try:
        names = {t.key: node.pubs[t.key].topic_name for t in TOPICS}
        assert names == {t.key: t.absolute for t in TOPICS}
        assert names['displacement'] == '/vibrometer/displacement'
        assert names['events'] == '/scenario/events'
        for t in TOPICS:
            # REP 2003: the system default profile (reliable, volatile), overridable
            q = node.pubs[t.key].qos_profile
            assert q.reliability == ReliabilityPolicy.RELIABLE
            assert q.durability == (DurabilityPolicy.TRANSIENT_LOCAL if t.key == 'events'
                                    else DurabilityPolicy.VOLATILE)    # (events: latched)
            assert offered(q) == t.qos
            info = node.get_publishers_info_by_topic(names[t.key])
            assert info and info[0].topic_type == t.type
            assert f'qos_overrides.{names[t.key]}.publisher.reliability' in \
                node._parameters
    finally:
        node.shutdown()
        node.destroy_node()


def test_model_config_gives_the_model_and_its_unbalance_default(ctx, tmp_path):
    """The read-only model_config (e.g. calibrate's calibrated_model.yaml): the node runs that
    model, and its unbalance / preload are the defaults of unbalance_gmm / preload_n; a bad
    file stops the start with its name."""
    import yaml
    from spindle_sim.core.params import config_dir
    cfg = yaml.safe_load((config_dir() / 'spindle_model.yaml').read_text())
    cfg['spindle']['unbalance'] = 35e-6
    cfg['spindle']['unbalance_phase_deg'] = 40.0
    path = tmp_path / 'calibrated_model.yaml'
    path.write_text(yaml.safe_dump(cfg))
    node, lis, ex = start(ctx, {'model_config': str(path), 'real_time_factor': 0.0},
                          listener=False)
    try:
        assert node.get_parameter('unbalance_gmm').value == pytest.approx(35.0)
        assert node.engine.integ.model.unbalance == pytest.approx(35e-6)
        assert math.degrees(node.engine.integ.model.unbalance_phase) == pytest.approx(40.0)
        r = node.set_parameters([Parameter('model_config', value='')])[0]
        assert not r.successful                                   # read-only
    finally:
        stop(node, lis, ex)
    with pytest.raises((OSError, ValueError), match='nowhere.yaml'):
        SpindleSimNode(context=ctx, start=False, parameter_overrides=[
            Parameter('model_config', value=str(tmp_path / 'nowhere.yaml'))])



def test_the_executable_asks_for_udp_unless_told_otherwise():
    """Shared-memory sends wait on subscribers killed without leaving (see
    bench/bench_killed_subscribers.py): the node's main asks Fast DDS for UDP only before
    rclpy.init, and leaves a user's own choice alone."""
    from spindle_sim.ros.node import middleware_defaults
    env = {}
    assert middleware_defaults(env) == {'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4'}
    assert env == {'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4'}
    env = {'FASTDDS_BUILTIN_TRANSPORTS': 'DEFAULT'}
    assert middleware_defaults(env) == {} and env['FASTDDS_BUILTIN_TRANSPORTS'] == 'DEFAULT'


def test_use_sim_time_true_is_refused_at_start_up_as_by_param_set(ctx):
    with pytest.raises(ValueError, match='use_sim_time'):
        SpindleSimNode(context=ctx, start=False,
                       parameter_overrides=[Parameter('use_sim_time', value=True)])
    node = SpindleSimNode(context=ctx, start=False)
    try:
        r = node.set_parameters([Parameter('use_sim_time', value=True)])[0]
        assert not r.successful and 'use_sim_time' in r.reason
    finally:
        node.shutdown()
        node.destroy_node()

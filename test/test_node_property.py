"""Property-based (hypothesis): random parameter sets sent to a running in-process node.

Whatever is sent — values in range, out of range, non-finite, of the wrong type, several at
once — the node does not stop, answers every rejection with a reason, publishes no non-finite
value, and its displacement stream stays contiguous in its own sample counter (checked on its
own lossless recording, read back with rosbags). The recording parameters are left out of the
random sets: the recording is how the stream is observed.
"""

import math
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from spindle_sim.engine import settings as S
from spindle_sim.ros.node import SpindleSimNode

from bags import read_bag

SETTABLE = [s for s in S.SPECS if not s.read_only and s.group != 'recording']
WEIRD = st.sampled_from([math.nan, math.inf, -math.inf, -1.0, 0.0, 1e-300, 5e-324, 1e300,
                         -1e-300])


def _value(spec):
    """Values for one parameter: mostly valid ones, then edges, out of range, wrong types."""
    if spec.kind == 'double':
        good = st.floats(spec.low, spec.high, allow_nan=False)
        bad = st.one_of(WEIRD, st.floats(allow_nan=True), st.integers(-5, 5),
                        st.text(max_size=5))
    elif spec.kind == 'integer':
        good = st.integers(int(spec.low), int(spec.high))
        bad = st.one_of(st.integers(-2 ** 40, 2 ** 40), st.floats(allow_nan=True),
                        st.booleans())
    elif spec.kind == 'bool':
        good = st.booleans()
        bad = st.one_of(st.integers(-2, 2), st.text(max_size=3))
    else:
        good = st.sampled_from(spec.choices) if spec.choices else st.text(max_size=20)
        bad = st.one_of(st.text(max_size=50), st.floats(), st.booleans())
    return st.one_of(good, good, good, bad)


REQUEST = st.lists(st.sampled_from(SETTABLE), min_size=1, max_size=4, unique=True).flatmap(
    lambda specs: st.tuples(*[st.tuples(st.just(s.name), _value(s)) for s in specs]))


@pytest.fixture(scope='module')
def running(tmp_path_factory):
    """One node for every example (state carries over, as it would for a user), fast pacing,
    recording everything it publishes."""
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions
    ctx = Context()
    rclpy.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    path = tmp_path_factory.mktemp('prop') / 'stream.mcap'
    node = SpindleSimNode(context=ctx, parameter_overrides=[
        Parameter('real_time_factor', value=0.0), Parameter('record_path', value=str(path)),
        Parameter('spectrum_rate_hz', value=20.0)])
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    log = {'sent': 0, 'rejected': 0}
    yield node, ex, path, log
    node.shutdown()
    ex.shutdown(timeout_sec=1.0)
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)


@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture,
                                 HealthCheck.too_slow])
@given(request=REQUEST)
def test_random_parameter_sets_never_stop_the_node(running, request):
    node, ex, path, log = running
    params = []
    for name, value in request:
        try:
            params.append(Parameter(name, value=value))
        except (TypeError, ValueError):           # rclpy itself cannot even build it
            continue
    if not params:
        return
    before = node.engine.stats['published_index']
    results = node.set_parameters(params)
    log['sent'] += 1
    for p, r in zip(params, results):
        if not r.successful:
            log['rejected'] += 1
            assert r.reason and r.reason.strip(), (p.name, p.value)
    # the engine's threads are alive and, unless paced to a crawl, it goes on
    end = time.monotonic() + 0.05
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.01)
    assert node.engine.alive, 'an engine thread stopped'
    rtf = node.get_parameter('real_time_factor').value
    if rtf == 0.0 or rtf >= 0.5:
        end = time.monotonic() + 20.0
        while node.engine.stats['published_index'] <= before and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.02)
        assert node.engine.stats['published_index'] > before, 'no block published'


def test_the_stream_stayed_contiguous_and_finite(running):
    """After the random requests (this runs after them): back to defaults and fast, the stream
    goes on; the recording holds every sample once, in order, all finite."""
    node, ex, path, log = running
    assert log['sent'] >= 30 and log['rejected'] > 0        # it did try bad values
    node.set_parameters([Parameter('real_time_factor', value=0.0)])
    before = node.engine.stats['published_index']
    end = time.monotonic() + 30.0
    while node.engine.stats['published_index'] < before + 20 and time.monotonic() < end:
        ex.spin_once(timeout_sec=0.02)
    assert node.engine.stats['published_index'] >= before + 20
    node.set_parameters([Parameter('record_path', value='')])       # finalizes the file
    for _ in range(20):
        ex.spin_once(timeout_sec=0.01)
    bag = read_bag(path)
    fs = node.get_parameter('sample_rate_hz').value
    step = round(1e9 / fs)
    assert bag.ns.size > 10000
    assert np.all(np.diff(bag.ns) == step), 'a gap or a repeat in the sample counter'
    assert np.all(np.isfinite(bag.xy))
    for topic, msgs in bag.other.items():
        if topic == '/vibrometer/spectrum':
            for _, m in msgs:
                assert np.all(np.isfinite(np.asarray(m.data)))

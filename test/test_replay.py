"""spindle_replay: a recording and a measured CSV republished on the node's topics."""

import math
import time

import numpy as np
import pytest

from spindle_sim.io import cdr
from spindle_sim.io.mcap_writer import QOS_CLOCK, QOS_DEFAULT, BagWriter
from spindle_sim.io.playback import MeasuredSource, open_source

FS = 1e5
BLOCKS = 20


def _recording(path):
    t = np.arange(BLOCKS * 1000) / FS
    x = 2e-6 * np.cos(2 * math.pi * 166.667 * t)
    y = 1e-6 * np.sin(2 * math.pi * 166.667 * t)
    with BagWriter(str(path)) as w:
        w.add_topic('/vibrometer/displacement', 'sensor_msgs/msg/PointCloud2', QOS_DEFAULT)
        w.add_topic('/clock', 'rosgraph_msgs/msg/Clock', QOS_CLOCK)
        for b in range(BLOCKS):
            a = b * 1000
            stamp = int(round((a + 1) / FS * 1e9))
            w.write_msg('/vibrometer/displacement',
                        cdr.displacement_cloud(stamp, x[a:a + 1000], y[a:a + 1000],
                                               sample_rate=FS, frame_id='spindle_shaft_end'))
            w.write_msg('/clock', cdr.Clock(cdr.Time.from_ns(stamp + int(999 / FS * 1e9))))
    return x, y


def test_measured_csv_becomes_displacement_blocks(tmp_path):
    p = tmp_path / 'm.csv'
    t = np.arange(2500) / FS
    x = 5e-6 + 1e-6 * np.sin(2 * math.pi * 100 * t)
    with open(p, 'w') as f:
        f.write('"export"\n"Time[s]","CH1[um]"\n')
        for a, b in zip(t, x * 1e6):
            f.write(f'{a:.8f},{b:.9f}\n')
    src = open_source(str(p), block_samples=1000)
    assert isinstance(src, MeasuredSource)
    items = list(src.items())
    clouds = [cdr.decode('sensor_msgs/msg/PointCloud2', i.data) for i in items
              if i.topic == '/vibrometer/displacement']
    assert [c.width for c in clouds] == [1000, 1000, 500]
    got = np.concatenate([cdr.cloud_arrays(c)['x'] for c in clouds])
    np.testing.assert_allclose(got, x - x[0], atol=1e-15)      # zeroed at the first sample
    assert [i.topic for i in items[:2]] == ['/vibrometer/displacement', '/clock']


def test_replay_to_a_subscriber(tmp_path):
    rclpy = pytest.importorskip('rclpy')
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import PointCloud2

    from spindle_sim.ros.messages import cloud_to_arrays
    from spindle_sim.ros.replay import ReplayNode, qos_of

    path = tmp_path / 'rec.mcap'
    x, y = _recording(path)
    src = open_source(str(path))
    assert src.topics['/vibrometer/displacement'].reliability == 'reliable'
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        sub_node = rclpy.create_node('replay_test_sub', context=ctx)
        got, clocks, arrival = [], [], []
        sub_node.create_subscription(
            PointCloud2, '/vibrometer/displacement',
            lambda m: (got.append(m), arrival.append(time.monotonic())),
            qos_of(src.topics['/vibrometer/displacement']))
        sub_node.create_subscription(Clock, '/clock', lambda m: clocks.append(m),
                                     qos_of(src.topics['/clock']))
        node = ReplayNode(src, rate=2.0, context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(sub_node)
        ex.add_node(node)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and not all(
                p.get_subscription_count() for p in node.pubs.values()):
            ex.spin_once(timeout_sec=0.05)
        assert all(p.get_subscription_count() for p in node.pubs.values())
        node.start()
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and (len(got) < BLOCKS or not node.done.is_set()):
            ex.spin_once(timeout_sec=0.05)
        node.stop()
        assert len(got) == BLOCKS and node.published == 2 * BLOCKS
        assert len(clocks) >= 1                  # /clock is best effort, keep last 1
        xs = np.concatenate([cloud_to_arrays(m)[1] for m in got])
        np.testing.assert_array_equal(xs, x)
        # original timing at rate 2: 20 blocks 10 ms apart arrive over ~95 ms, not at once
        # (no upper bound: a slow machine may take longer)
        span = arrival[-1] - arrival[0]
        assert span > 0.06
        node.destroy_node()
        sub_node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def test_bad_inputs(tmp_path):
    with pytest.raises(ValueError, match='block_samples'):
        MeasuredSource(None, 0)
    with pytest.raises((ValueError, OSError)):
        open_source(str(tmp_path / 'missing.mcap'))

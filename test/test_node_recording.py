"""The node's MCAP recording: read back by two independent readers and compared with what was
published; rosbag2 schema and QoS; parameter changes; unwritable paths; a SIGKILLed recorder."""

import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml
from rclpy.parameter import Parameter

from spindle_sim.io.mcap_reader import BagReader, TruncatedMcapWarning
from spindle_sim.io.recover import recover
from test_node import NS, spin_until, start, stop

from bags import read_bag

from spindle_sim.interface import SCENARIO_KEYS, TOPICS as TABLE  # noqa: E402

# (without a scenario its topics are not recorded)
TOPICS = {t.absolute: t.type for t in TABLE if t.key not in SCENARIO_KEYS}


def _rosbags_samples(path):
    """(ns, x) of every displacement sample, per-topic counts and offered QoS (rosbags)."""
    bag = read_bag(path)
    return bag.ns, bag.xy[0], bag.counts, bag.qos


def _mcap_samples(path):
    """The same with the mcap library and mcap-ros2-support's decoder."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    xs, schemas, meta = [], {}, {}
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        for ch in summary.channels.values():
            schemas[ch.topic] = summary.schemas[ch.schema_id]
            meta[ch.topic] = ch.metadata
            assert ch.message_encoding == 'cdr'
        for schema, channel, message, decoded in reader.iter_decoded_messages(
                topics=['/vibrometer/displacement']):
            a = np.frombuffer(bytes(decoded.data), dtype=[('x', '<f8'), ('y', '<f8'),
                                                          ('t', '<f8')])
            xs.append(a['x'])
    return np.concatenate(xs), schemas, meta


def test_recording_matches_what_was_published(ctx, tmp_path):
    path = tmp_path / 'run.mcap'
    node, lis, ex = start(ctx, {'real_time_factor': 1.0, 'record_path': str(path)})
    try:
        spin_until(ex, lambda: lis.clocks and lis.clocks[-1] >= 1.5e9 and len(lis.diags) >= 1,
                   30.0, '1.5 s of simulated time')
    finally:
        stop(node, lis, ex)                       # finalizes the file
    got_ns, got_xy = lis.samples()
    ns, x, counts, qos = _rosbags_samples(path)
    # the recording is contiguous from the first sample and holds every published sample
    assert ns[0] == NS and np.all(np.diff(ns) == NS)
    idx = (got_ns // NS) - 1
    np.testing.assert_array_equal(x[idx], got_xy[0])          # bit for bit what was received
    assert set(counts) == set(TOPICS) and counts['/vibrometer/displacement'] == len(x) // 1000
    assert counts['/vibrometer/displacement_decimated'] >= 1000
    assert counts['/vibrometer/displacement_wideband'] >= 4000
    # the file's messages are in log-time order (a reader without the indexes sees them so)
    from mcap.reader import make_reader
    with open(path, 'rb') as f:
        times = [m.log_time for _, _, m in make_reader(f).iter_messages(log_time_order=False)]
    assert times == sorted(times)
    x2, schemas, meta = _mcap_samples(path)
    np.testing.assert_array_equal(x2, x)
    for topic, type_name in TOPICS.items():
        assert schemas[topic].name == type_name and schemas[topic].encoding == 'ros2msg'
        assert meta[topic]['topic_type_hash'].startswith('RIHS01_')
        prof = yaml.safe_load(meta[topic]['offered_qos_profiles'])
        assert prof[0]['history'] == 'keep_last' and 'liveliness_lease_duration' in prof[0]
    text = schemas['/vibrometer/displacement'].data.decode()
    assert '\n' + '=' * 80 + '\nMSG: std_msgs/Header\n' in text
    assert yaml.safe_load(meta['/vibrometer/displacement']['offered_qos_profiles'])[0][
        'reliability'] == 'reliable'                    # REP 2003: what the node offers
    assert yaml.safe_load(meta['/diagnostics']['offered_qos_profiles'])[0][
        'reliability'] == 'reliable'
    with BagReader(path) as r:
        assert r.bag_metadata()['message_count'] == sum(counts.values())


def test_record_path_change_finalizes_and_bad_path_is_an_error_not_a_stop(ctx, tmp_path):
    first = tmp_path / 'a.mcap'
    node, lis, ex = start(ctx, {'real_time_factor': 0.0, 'record_path': str(first),
                                'record_topics': 'vibrometer/displacement,/clock'})
    try:
        spin_until(ex, lambda: lis.clocks and lis.clocks[-1] >= 0.5e9, 30.0, 'samples')
        folder = tmp_path / 'more'
        assert node.set_parameters([Parameter('record_path', value=str(folder) + os.sep)])[
            0].successful
        with BagReader(first) as r:                     # finalized: summary present
            assert r.status.complete and set(r.topics) == {'/vibrometer/displacement', '/clock'}
        spin_until(ex, lambda: list(folder.glob('*.mcap')), 10.0, 'the second file')
        bad = node.set_parameters([Parameter('record_topics', value='vibrometer/nothing')])[0]
        assert not bad.successful and 'record_topics' in bad.reason
        # an unwritable path: ERROR on /diagnostics, the simulation goes on
        assert node.set_parameters([Parameter('record_path',
                                               value='/proc/not/writable/x.mcap')])[0].successful
        n = len(lis.clocks)
        spin_until(ex, lambda: any(d['level'] == 2 and 'record' in d['message']
                                   for d in lis.diags[-2:]), 10.0, 'an ERROR diagnostic')
        spin_until(ex, lambda: len(lis.clocks) > n + 10, 10.0, 'the simulation going on')
        # switching recording off clears the ERROR
        assert node.set_parameters([Parameter('record_path', value='')])[0].successful
        k = len(lis.diags)
        spin_until(ex, lambda: len(lis.diags) > k + 1, 10.0, 'diagnostics after')
        assert 'record' not in lis.diags[-1]['message'] and lis.diags[-1]['level'] < 2
        assert lis.diags[-1]['recording_error'] == ''
    finally:
        stop(node, lis, ex)
    second = next(folder.glob('*.mcap'))
    with BagReader(second) as r:
        assert r.status.complete


def test_sigkilled_recorder_loses_at_most_the_last_chunk(tmp_path):
    exe = Path(sys.executable).parent / 'spindle_node'
    if not exe.exists():
        pytest.skip('spindle_node is not installed in this environment (make setup)')
    path = tmp_path / 'killed.mcap'
    proc = subprocess.Popen([str(exe), '--ros-args', '-p', 'real_time_factor:=0.0',
                             '-p', f'record_path:={path}', '-p', 'record_topics:='
                             'vibrometer/displacement,clock'],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and (not path.exists() or
                                               path.stat().st_size < 4 * 768 * 1024):
            time.sleep(0.1)
        assert path.exists() and path.stat().st_size >= 4 * 768 * 1024
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    size = path.stat().st_size
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter('always')
        with BagReader(path) as r:
            msgs = list(r.messages('/vibrometer/displacement', raw=True))
            assert not r.status.complete and r.status.truncated
    assert any(issubclass(x.category, TruncatedMcapWarning) for x in w)
    # at most the chunk being filled is lost: < 768 KiB of ~24 kB blocks, ~0.3 s of data
    lost = size - sum(len(m.data) for m in msgs)
    assert len(msgs) >= 60 and lost < 2 * 768 * 1024
    out = tmp_path / 'recovered.mcap'
    res = recover(str(path), str(out))
    assert res.as_dict()['messages'] >= len(msgs)
    ns, x, counts, _ = _rosbags_samples(out)                  # complete and indexed now
    assert ns[0] == NS and np.all(np.diff(ns) == NS)
    assert counts['/vibrometer/displacement'] == len(msgs)

"""The rosbag2-style MCAP writer, reader and recovery, checked with mcap + mcap-ros2-support and
rosbags as independent readers."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
import warnings
from io import BytesIO
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk
from mcap.writer import CompressionType
from mcap.writer import Writer as PlainMcapWriter
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from spindle_sim.cli import main as spindle_sim_main
from spindle_sim.io import cdr, mcap_writer, msgdefs
from spindle_sim.io.mcap_reader import (BagReader, McapFormatError, TruncatedMcapWarning,
                                        iter_messages)
from spindle_sim.io.mcap_writer import (COMPRESSIONS, QOS_CLOCK, QOS_SENSOR_DATA, BagWriter,
                                        QosProfile, RecordingError)
from spindle_sim.io.recover import recover
from test_io_cdr import plain  # the comparison helper the I/O tests share

SHARE = Path(sys.prefix) / 'share'
QOS_KEYS = ['history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
            'liveliness', 'liveliness_lease_duration', 'avoid_ros_namespace_conventions']
V9_KEYS = ['version', 'storage_identifier', 'duration', 'starting_time', 'message_count',
           'topics_with_message_count', 'compression_format', 'compression_mode',
           'relative_file_paths', 'files', 'custom_data', 'ros_distro']
TOPICS = {
    '/spindle/displacement': ('sensor_msgs/msg/PointCloud2', QOS_SENSOR_DATA),
    '/spindle/displacement_1khz': ('geometry_msgs/msg/Vector3Stamped', None),
    '/spindle/spectrum': ('std_msgs/msg/Float64MultiArray', None),
    '/diagnostics': ('diagnostic_msgs/msg/DiagnosticArray', None),
    '/clock': ('rosgraph_msgs/msg/Clock', QOS_CLOCK),
}


def make_messages(blocks=40, seed=3):
    """(topic, log_ns, publish_ns, value) in write order, sim clock from 2 s."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(blocks):
        t = 2_000_000_000 + k * 10_000_000
        out.append(('/clock', t, t, cdr.Clock(cdr.Time.from_ns(t))))
        n = [100, 0, 37, 1, 99][k % 5]
        frame = ['probe', 'p', '', 'ab', 'abc'][k % 5]
        out.append(('/spindle/displacement', t, t - 1000, cdr.displacement_cloud(
            t, rng.normal(size=n) * 1e-6, rng.normal(size=n) * 1e-6, sample_rate=1e5,
            frame_id=frame)))
        for j in range(10):
            tj = t + j * 1_000_000
            out.append(('/spindle/displacement_1khz', tj, tj, cdr.Vector3Stamped(
                cdr.Header(cdr.Time.from_ns(tj), frame), cdr.Vector3(*rng.normal(size=3)))))
        if k % 4 == 0:
            out.append(('/spindle/spectrum', t, t, cdr.spectrum_array(
                rng.random([513, 0, 7][k // 4 % 3]), 'bin')))
            out.append(('/diagnostics', t, t, cdr.DiagnosticArray(
                cdr.Header(cdr.Time.from_ns(t), ''),
                [cdr.DiagnosticStatus(k % 4, 'spindle', 'ok' * (k % 3), 'sim',
                                      [cdr.KeyValue('rpm', str(12000 + k))])] * (k % 3))))
    return out


def write_bag(path, messages, **kw):
    with BagWriter(path, **kw) as w:
        for topic, (type_name, qos) in TOPICS.items():
            w.add_topic(topic, type_name, qos)
        for topic, log, pub, value in messages:
            w.write_msg(topic, value, log, pub)
    return path


def by_topic(items):
    out = {}
    for topic, value in items:
        out.setdefault(topic, []).append(plain(value))
    return out


@pytest.fixture(scope='module')
def messages():
    return make_messages()


@pytest.fixture(scope='module', params=['none', 'zstd', 'lz4'])
def bag(request, tmp_path_factory, messages):
    path = tmp_path_factory.mktemp('bag') / f'rec_{request.param}.mcap'
    write_bag(path, messages, compression=request.param, chunk_size=32 * 1024)
    return path, request.param


# --- message definitions -------------------------------------------------------------------------

def test_schema_text_layout_pointcloud2():
    text = msgdefs.message_definition('sensor_msgs/msg/PointCloud2')
    parts = text.split('\n' + '=' * 80 + '\n')
    assert parts[0] == (SHARE / 'sensor_msgs/msg/PointCloud2.msg').read_text()
    names = [p.split('\n', 1)[0] for p in parts[1:]]
    assert names == ['MSG: sensor_msgs/PointField', 'MSG: std_msgs/Header',
                     'MSG: builtin_interfaces/Time']
    for p, rel in zip(parts[1:], ['sensor_msgs/msg/PointField.msg', 'std_msgs/msg/Header.msg',
                                  'builtin_interfaces/msg/Time.msg']):
        assert p.split('\n', 1)[1] == (SHARE / rel).read_text()


@pytest.mark.parametrize('type_name, deps', [
    ('geometry_msgs/msg/Vector3Stamped',
     ['geometry_msgs/Vector3', 'std_msgs/Header', 'builtin_interfaces/Time']),
    ('std_msgs/msg/Float64MultiArray',
     ['std_msgs/MultiArrayLayout', 'std_msgs/MultiArrayDimension']),
    ('diagnostic_msgs/msg/DiagnosticArray', ['diagnostic_msgs/DiagnosticStatus',
                                             'diagnostic_msgs/KeyValue', 'std_msgs/Header',
                                             'builtin_interfaces/Time']),
    ('rosgraph_msgs/msg/Clock', ['builtin_interfaces/Time']),
])
def test_schema_dependency_order(type_name, deps):
    text = msgdefs.message_definition(type_name)
    assert [ln[5:] for ln in text.split('\n') if ln.startswith('MSG: ')] == deps
    assert text.count('=' * 80) == len(deps)


def test_schema_from_ament_prefix(tmp_path, monkeypatch):
    """Depth first, sorted, once each, unqualified names in the file's package."""
    pkg = tmp_path / 'share' / 'fake_msgs' / 'msg'
    pkg.mkdir(parents=True)
    (pkg / 'Root.msg').write_text('# root\nZed z\nstd_msgs/Header header\nAlpha[] a\n'
                                  'uint8 K=1\nstring s\n')
    (pkg / 'Alpha.msg').write_text('Zed z2\nfloat64 v\n')
    (pkg / 'Zed.msg').write_text('int32 q\n')
    (pkg / 'Root.json').write_text(json.dumps({'type_hashes': [
        {'type_name': 'fake_msgs/msg/Root', 'hash_string': 'RIHS01_' + 'ab' * 32}]}))
    monkeypatch.setenv('AMENT_PREFIX_PATH', f'{tmp_path}{os.pathsep}{sys.prefix}')
    text = msgdefs.message_definition('fake_msgs/msg/Root')
    sep = '\n' + '=' * 80 + '\n'
    assert text == ('# root\nZed z\nstd_msgs/Header header\nAlpha[] a\nuint8 K=1\nstring s\n'
                    + sep + 'MSG: fake_msgs/Alpha\nZed z2\nfloat64 v\n'
                    + sep + 'MSG: fake_msgs/Zed\nint32 q\n'
                    + sep + 'MSG: std_msgs/Header\n' + (SHARE / 'std_msgs/msg/Header.msg')
                    .read_text() + sep + 'MSG: builtin_interfaces/Time\n'
                    + (SHARE / 'builtin_interfaces/msg/Time.msg').read_text())
    assert msgdefs.type_hash('fake_msgs/msg/Root') == 'RIHS01_' + 'ab' * 32
    with pytest.raises(msgdefs.MessageDefinitionError, match='Nope'):
        msgdefs.message_definition('fake_msgs/msg/Nope')
    with pytest.raises(msgdefs.MessageDefinitionError):
        msgdefs.message_definition('not a type')


# --- reading back with the independent readers ---------------------------------------------------

def test_mcap_ros2_reads_every_sample(bag, messages):
    path, compression = bag
    got = []
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            assert message.sequence == 0
            got.append((channel.topic, decoded))
    assert by_topic(got) == by_topic((t, v) for t, _, _, v in messages)


def test_rosbags_reads_every_sample(bag, messages):
    path, _ = bag
    got = []
    with AnyReader([path]) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == {
            k: v[0] for k, v in TOPICS.items()}
        for conn, timestamp, raw in reader.messages():
            got.append((conn.topic, reader.deserialize(raw, conn.msgtype)))
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    assert by_topic(got) == by_topic((t, v) for t, _, _, v in messages)
    assert qos['/clock'][0].depth == 1 and qos['/clock'][0].reliability.name == 'BEST_EFFORT'
    assert qos['/diagnostics'][0].history.name == 'KEEP_LAST'
    assert qos['/diagnostics'][0].deadline.sec == 9223372036


def test_own_reader_log_time_order_and_values(bag, messages):
    path, _ = bag
    got = list(iter_messages(path))
    times = [t for _, _, t, _ in got]
    assert times == sorted(times)
    assert by_topic((t, v) for t, _, _, v in got) == by_topic((t, v) for t, _, _, v in messages)
    assert {ty for _, ty, _, _ in got} == {v[0] for v in TOPICS.values()}
    with BagReader(path) as r:
        only = [m for m in r.messages(['/clock'])]
        assert r.status.used_summary and r.status.complete and not r.status.truncated
    assert [m.log_time for m in only] == [log for t, log, _, _ in messages if t == '/clock']
    pub = {m.log_time: m.publish_time for m in BagReader(path).messages('/spindle/displacement')}
    assert pub == {log: p for t, log, p, _ in messages if t == '/spindle/displacement'}


def test_file_layout_is_rosbag2s(bag, messages):
    path, compression = bag
    with open(path, 'rb') as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        meta = list(reader.iter_metadata())
    assert header.profile == 'ros2'
    assert header.library.startswith('spindle_sim/')
    assert summary is not None and summary.statistics.message_count == len(messages)
    assert {c.compression for c in summary.chunk_indexes} == {
        {'none': '', 'zstd': 'zstd', 'lz4': 'lz4'}[compression]}
    assert len(summary.chunk_indexes) > 3
    assert all(c.message_index_length > 0 for c in summary.chunk_indexes)
    assert all(c.uncompressed_size < 32 * 1024 + 20_000 for c in summary.chunk_indexes)
    for ch in summary.channels.values():
        schema = summary.schemas[ch.schema_id]
        type_name = TOPICS[ch.topic][0]
        assert ch.message_encoding == 'cdr'
        assert schema.name == type_name and schema.encoding == 'ros2msg'
        text = schema.data.decode()
        assert text == msgdefs.message_definition(type_name)
        assert ('\n' + '=' * 80 + '\nMSG: ') in text
        doc = json.loads((SHARE / (type_name + '.json')).read_text())
        want_hash = next(h['hash_string'] for h in doc['type_hashes']
                         if h['type_name'] == type_name)
        assert ch.metadata['topic_type_hash'] == want_hash
        qos = yaml.safe_load(ch.metadata['offered_qos_profiles'])
        assert isinstance(qos, list) and len(qos) == 1
        assert list(qos[0]) == QOS_KEYS
        assert qos[0]['history'] == 'keep_last' and qos[0]['liveliness'] == 'automatic'
        assert qos[0]['reliability'] in ('reliable', 'best_effort')
        assert qos[0]['durability'] == 'volatile'
        assert qos[0]['deadline'] == {'sec': 9223372036, 'nsec': 854775807}
        assert qos[0]['avoid_ros_namespace_conventions'] is False
    assert [m.name for m in meta] == ['rosbag2']          # one, complete, at close
    last = yaml.safe_load(meta[-1].metadata['serialized_metadata'])
    for doc in (last,):
        assert list(doc) == V9_KEYS
        assert doc['version'] == 9 and doc['storage_identifier'] == 'mcap'
        assert doc['relative_file_paths'] == [path.name]
        assert doc['ros_distro']
    assert last['message_count'] == len(messages)
    times = [log for _, log, _, _ in messages]
    assert last['starting_time'] == {'nanoseconds_since_epoch': min(times)}
    assert last['duration'] == {'nanoseconds': max(times) - min(times)}
    assert last['files'] == [{'path': path.name, 'starting_time': last['starting_time'],
                              'duration': last['duration'], 'message_count': len(messages)}]
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in last['topics_with_message_count']}
    assert counts == {t: sum(1 for m in messages if m[0] == t) for t in TOPICS}
    tm = last['topics_with_message_count'][0]['topic_metadata']
    assert list(tm) == ['name', 'type', 'serialization_format', 'offered_qos_profiles',
                        'type_description_hash']
    assert list(tm['offered_qos_profiles'][0]) == QOS_KEYS
    assert BagReader(path).bag_metadata() == last


def test_qos_yaml_is_yaml_cpp_layout():
    text = mcap_writer.offered_qos_yaml([QosProfile(depth=7, durability='transient_local')])
    assert text == textwrap.dedent("""\
        - history: keep_last
          depth: 7
          reliability: reliable
          durability: transient_local
          deadline:
            sec: 9223372036
            nsec: 854775807
          lifespan:
            sec: 9223372036
            nsec: 854775807
          liveliness: automatic
          liveliness_lease_duration:
            sec: 9223372036
            nsec: 854775807
          avoid_ros_namespace_conventions: false""")
    assert mcap_writer.qos_from_yaml(text) == [QosProfile(depth=7, durability='transient_local')]
    v8 = ('- history: 1\n  depth: 5\n  reliability: 2\n  durability: 2\n  deadline: {sec: 0, '
          'nsec: 0}\n  lifespan: {sec: 0, nsec: 0}\n  liveliness: 1\n  liveliness_lease_duration:'
          ' {sec: 0, nsec: 0}\n  avoid_ros_namespace_conventions: false')
    assert mcap_writer.qos_from_yaml(v8)[0] == QosProfile(
        depth=5, reliability='best_effort', deadline=(0, 0), lifespan=(0, 0),
        liveliness_lease_duration=(0, 0))
    with pytest.raises(ValueError):
        QosProfile(reliability='sometimes')


def test_add_topic_takes_none_one_or_several_qos_profiles(tmp_path):
    path = tmp_path / 'qos.mcap'
    with BagWriter(path) as w:
        w.add_topic('/default', 'rosgraph_msgs/msg/Clock')
        w.add_topic('/one', 'rosgraph_msgs/msg/Clock', QOS_CLOCK)
        w.add_topic('/two', 'rosgraph_msgs/msg/Clock', (QOS_CLOCK, QosProfile(depth=3)))
        w.add_topic('/none', 'rosgraph_msgs/msg/Clock', [])
        for bad in (5, 0, '', 'reliable', [QOS_CLOCK, 'reliable'], {'depth': 3}):
            with pytest.raises(TypeError, match='qos must be a QosProfile'):
                w.add_topic('/bad', 'rosgraph_msgs/msg/Clock', bad)
        assert '/bad' not in w.topics
    with BagReader(path) as r:
        got = {c.topic: mcap_writer.qos_from_yaml(c.metadata['offered_qos_profiles'])
               for c in r.channels.values()}
    assert got == {'/default': [mcap_writer.QOS_DEFAULT], '/one': [QOS_CLOCK],
                   '/two': [QOS_CLOCK, QosProfile(depth=3)], '/none': []}


# --- writer behaviour ----------------------------------------------------------------------------

@pytest.mark.parametrize('compression', ['none', 'zstd'])
def test_write_many_writes_the_same_file_byte_for_byte(tmp_path, messages, compression):
    """The recorder's batch path and write() one message at a time: identical files, across
    several chunks, with log times going back and forth (the start and end statistics), in
    batches of every size."""
    encoded = [(topic, cdr.encode(None, value), log) for topic, log, _, value in messages] * 3
    encoded = [(t, d, n + (-1) ** i * 7) for i, (t, d, n) in enumerate(encoded)]
    # the last message is not the latest (the end times must be the maximum, not the last),
    # and one message's data is a memoryview
    t, d, _ = encoded[5]
    encoded[5] = (t, memoryview(d), encoded[5][2])
    encoded.append((t, d, 2_100_000_000))
    paths, counters = [], []
    for how in ('one', 'many'):
        (tmp_path / how).mkdir()
        path = tmp_path / how / 'rec.mcap'        # (the name is in the rosbag2 metadata)
        with BagWriter(path, compression=compression, chunk_size=16 * 1024) as w:
            for topic, (type_name, qos) in TOPICS.items():
                w.add_topic(topic, type_name, qos)
            if how == 'one':
                for topic, data, log in encoded:
                    w.write(topic, data, log)
            else:
                i, k = 0, 1
                while i < len(encoded):
                    w.write_many(encoded[i:i + k])
                    i, k = i + k, k % 37 + 1
            assert w.chunk_count > 3
            counters.append((w.message_count, w.flushed_count, w.chunk_count))
        paths.append(path)
    assert counters[0] == counters[1]
    assert paths[0].read_bytes() == paths[1].read_bytes()


def test_write_many_stops_at_a_bad_message(tmp_path):
    with BagWriter(tmp_path / 'a.mcap') as w:
        w.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
        data = cdr.encode(None, cdr.Clock(cdr.Time.from_ns(5)))
        with pytest.raises(ValueError, match="unknown topic '/nope'"):
            w.write_many([('/clock', data, 5), ('/nope', data, 6), ('/clock', data, 7)])
        assert w.message_count == 1
        with pytest.raises(ValueError, match=r'\[0, 2\*\*64\)'):
            w.write_many([('/clock', data, -1)])
        assert w.message_count == 1


def test_writer_api_errors(tmp_path):
    with BagWriter(tmp_path / 'a.mcap') as w:
        cid = w.add_topic('/x', 'geometry_msgs/msg/Vector3Stamped')
        assert w.add_topic('/x', 'geometry_msgs/Vector3Stamped') == cid
        with pytest.raises(ValueError):
            w.add_topic('/x', 'rosgraph_msgs/msg/Clock')
        with pytest.raises(ValueError):
            w.add_topic('relative', 'rosgraph_msgs/msg/Clock')
        with pytest.raises(ValueError, match='unknown topic'):
            w.write('/y', b'\x00\x01\x00\x00', 1)
        with pytest.raises(TypeError):
            w.write_msg('/x', cdr.Clock())
        with pytest.raises(TypeError):
            w.write('/x', 'not bytes', 1)
        w.write_msg('/x', cdr.Vector3Stamped())  # still usable after refused calls
        with pytest.raises(ValueError):
            w.write('/x', b'\x00\x01\x00\x00', -1)
    w.close()
    assert w.closed and w.error is None
    with pytest.raises(ValueError, match='closed'):
        w.write_msg('/x', cdr.Vector3Stamped())
    with pytest.raises(ValueError):
        BagWriter(tmp_path / 'b.mcap', compression='bz2')
    with pytest.raises(RecordingError, match='a.mcap') as err:
        BagWriter(tmp_path / 'a.mcap', overwrite=False)
    assert err.value.errno == 17  # EEXIST


def test_unwritable_path_names_the_file(tmp_path):
    target = tmp_path / 'no' / 'such' / 'dir' / 'x.mcap'
    with pytest.raises(RecordingError) as err:
        BagWriter(target)
    assert isinstance(err.value, OSError) and str(target) in str(err.value)


@pytest.mark.skipif(not os.path.exists('/dev/full'), reason='needs /dev/full')
def test_full_disk_at_open_names_the_file():
    with pytest.raises(RecordingError) as err:
        BagWriter('/dev/full')
    assert err.value.errno == 28 and '/dev/full' in str(err.value)


def test_disk_full_mid_recording(tmp_path, monkeypatch, messages):
    path = tmp_path / 'full.mcap'
    real = os.write
    budget = {'left': 40_000}

    def limited(fd, data):
        if budget['left'] <= 0:
            raise OSError(28, 'No space left on device')
        n = min(len(data), budget['left'])
        budget['left'] -= n
        return real(fd, data[:n])

    w = BagWriter(path, chunk_size=16 * 1024)
    for topic, (type_name, qos) in TOPICS.items():
        w.add_topic(topic, type_name, qos)
    monkeypatch.setattr(mcap_writer, '_os_write', limited)
    written = 0
    with pytest.raises(RecordingError) as err:
        for topic, log, pub, value in messages:
            w.write_msg(topic, value, log, pub)
            written += 1
    assert str(path) in str(err.value) and err.value.errno == 28
    assert w.error is not None
    kept = w.flushed_count
    assert 0 < kept <= written
    with pytest.raises(RecordingError, match='earlier error'):
        w.write_msg('/clock', cdr.Clock())
    w.close()  # never raises a second time
    w.close()
    monkeypatch.setattr(mcap_writer, '_os_write', real)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        got = list(iter_messages(path))
    assert any(issubclass(c.category, TruncatedMcapWarning) for c in caught)
    assert len(got) >= kept
    res = recover(path, tmp_path / 'fixed.mcap')
    assert res.messages == len(got) and res.source_truncated


def test_close_error_raised_once(tmp_path, monkeypatch):
    w = BagWriter(tmp_path / 'c.mcap')
    w.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
    w.write_msg('/clock', cdr.Clock(cdr.Time(1, 0)))

    def fail(fd, data):
        raise OSError(28, 'No space left on device')
    monkeypatch.setattr(mcap_writer, '_os_write', fail)
    with pytest.raises(RecordingError, match='c.mcap'):
        w.close()
    w.close()
    assert w.closed


# --- malformed input -----------------------------------------------------------------------------

def test_not_mcap_foreign_profile_unknown_encoding(tmp_path):
    junk = tmp_path / 'junk.mcap'
    junk.write_bytes(b'PK\x03\x04 definitely not mcap' * 10)
    with pytest.raises(McapFormatError, match=r'junk\.mcap at byte 0: not an MCAP'):
        list(iter_messages(junk))
    assert issubclass(McapFormatError, ValueError)

    foreign = tmp_path / 'foreign.mcap'
    with open(foreign, 'wb') as f:
        w = PlainMcapWriter(f)
        w.start(profile='ros1', library='x')
        w.finish()
    with pytest.raises(ValueError, match=r'foreign\.mcap at byte 8: profile is .ros1.'):
        list(iter_messages(foreign))

    for unfinished in (False, True):
        proto = tmp_path / f'proto{unfinished}.mcap'
        with open(proto, 'wb') as f:
            w = PlainMcapWriter(f, chunk_size=10)
            w.start(profile='ros2', library='x')
            sid = w.register_schema('foo.Bar', 'protobuf', b'\x00')
            cid = w.register_channel('/bar', 'protobuf', sid)
            w.add_message(cid, 1, b'abc', 1)
            w.finish()
        if unfinished:
            proto.write_bytes(proto.read_bytes()[:-200])
        with pytest.raises(ValueError, match=r'proto\w+\.mcap at byte \d+: schema .foo\.Bar. '
                                             r'has encoding .protobuf.'):
            list(iter_messages(proto))


# --- truncation and recovery ---------------------------------------------------------------------

def chunk_table(path):
    """(chunk end offset, messages in it) from the complete file, read with the mcap library."""
    out = []
    with open(path, 'rb') as f:
        summary = make_reader(f).get_summary()
        for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            f.seek(ci.chunk_start_offset + 9)
            chunk = Chunk.read(ReadDataStream(BytesIO(f.read(ci.chunk_length - 9))))
            n = sum(isinstance(r, Message) for r in breakup_chunk(chunk))
            out.append((ci.chunk_start_offset, ci.chunk_start_offset + ci.chunk_length, n))
    return out


@pytest.fixture(scope='module')
def small_chunks(tmp_path_factory, messages):
    path = tmp_path_factory.mktemp('trunc') / 'full.mcap'
    write_bag(path, messages, chunk_size=8 * 1024)
    return path


def cut_offsets(path):
    table = chunk_table(path)
    size = path.stat().st_size
    (s0, e0, _), (s1, e1, _), (_, e5, _) = table[0], table[1], table[5]
    return [0, 5, 8, 12, 30, s0 + 3, (s0 + e0) // 2, e0, e0 + 5, s1 + 9, e1, e5 + 1,
            (table[-1][0] + table[-1][1]) // 2, table[-1][1], table[-1][1] + 40,
            size - 200, size - 37, size - 1]


def test_truncated_files_read_partially_and_recover(tmp_path, small_chunks, messages):
    full = small_chunks
    data = full.read_bytes()
    table = chunk_table(full)
    expected_all = [(t, plain(v)) for t, _, _, v in messages]  # file order == write order
    assert sum(n for _, _, n in table) == len(messages) and len(table) > 8
    for cut in cut_offsets(full):
        part = tmp_path / f'cut_{cut}.mcap'
        part.write_bytes(data[:cut])
        complete = sum(n for _, end, n in table if end <= cut)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter('always')
            reader = BagReader(part)
            got = [(m.topic, plain(m.value)) for m in reader.messages()]
            reader.close()
        assert reader.status.truncated, cut
        assert reader.status.stopped_at is not None and reader.status.stopped_at <= cut
        warn = [c for c in caught if issubclass(c.category, TruncatedMcapWarning)]
        assert warn and f'byte {reader.status.stopped_at}' in str(warn[0].message)
        assert got == expected_all[:complete], cut

        fixed = tmp_path / f'fixed_{cut}.mcap'
        res = recover(part, fixed)
        assert res.messages == complete and res.source_truncated
        assert res.stopped_at == reader.status.stopped_at
        with BagReader(fixed) as r2:
            again = [(m.topic, plain(m.value)) for m in r2.messages()]
            assert r2.status.used_summary and not r2.status.truncated
        assert by_topic(again) == by_topic(expected_all[:complete])
        with open(fixed, 'rb') as f:
            summary = make_reader(f).get_summary()
            assert summary is not None and summary.statistics.message_count == complete
        with AnyReader([fixed]) as ar:
            n = sum(1 for _ in ar.messages())
        assert n == complete


def recover_cli(argv):
    """``spindle-sim mcap-recover ARGV``, in this process."""
    return spindle_sim_main(['mcap-recover', *argv])


def test_recover_complete_file_and_cli(tmp_path, small_chunks, messages, capsys):
    out = tmp_path / 'copy.mcap'
    res = recover(small_chunks, out, compression='zstd')
    assert res.messages == len(messages) and res.source_complete and not res.source_truncated
    assert res.topics == {t: sum(1 for m in messages if m[0] == t) for t in TOPICS}
    with open(out, 'rb') as f:
        summary = make_reader(f).get_summary()
        assert {c.compression for c in summary.chunk_indexes} == {'zstd'}
        orig = {c.topic: c.metadata for c in summary.channels.values()}
    with open(small_chunks, 'rb') as f:
        assert orig == {c.topic: c.metadata for c in
                        make_reader(f).get_summary().channels.values()}
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(small_chunks.read_bytes()[:50_000])
    assert recover_cli([str(cut), str(tmp_path / 'cli.mcap'), '--json']) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc['source_truncated'] and doc['messages'] > 0 and doc['stopped_at'] <= 50_000
    assert recover_cli([str(cut), str(tmp_path / 'cli2.mcap')]) == 0
    assert 'cut off at byte' in capsys.readouterr().out
    bad = tmp_path / 'bad.mcap'
    bad.write_text('hello')
    assert recover_cli([str(bad), str(tmp_path / 'x.mcap')]) == 1
    assert 'not an MCAP' in capsys.readouterr().err
    assert not (tmp_path / 'x.mcap').exists()
    with pytest.raises(ValueError, match='must not be the input'):
        recover(cut, cut)


CHILD = r"""
import sys, time
import numpy as np
from spindle_sim.io import cdr
from spindle_sim.io.mcap_writer import BagWriter
w = BagWriter(sys.argv[1], chunk_size=16 * 1024)
w.add_topic('/spindle/displacement', 'sensor_msgs/msg/PointCloud2')
w.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
flushed = 0
for k in range(100000):
    t = k * 10_000_000
    x = np.full(100, k * 1e-9)
    w.write_msg('/spindle/displacement', cdr.displacement_cloud(t, x, -x, sample_rate=1e4))
    w.write_msg('/clock', cdr.Clock(cdr.Time.from_ns(t)))
    if w.flushed_count != flushed:
        flushed = w.flushed_count
        print(flushed, flush=True)
    time.sleep(0.0005)
"""


def test_sigkilled_writer_is_recoverable(tmp_path):
    script = tmp_path / 'child.py'
    script.write_text(CHILD)
    path = tmp_path / 'killed.mcap'
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    proc = subprocess.Popen([sys.executable, str(script), str(path)], stdout=subprocess.PIPE,
                            text=True, env=env)
    reported = 0
    deadline = time.monotonic() + 60
    try:
        for line in proc.stdout:
            reported = int(line)
            if reported >= 200 or time.monotonic() > deadline:
                break
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        proc.stdout.close()
    assert proc.returncode == -signal.SIGKILL
    assert reported >= 200
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        got = list(iter_messages(path))
    assert any(issubclass(c.category, TruncatedMcapWarning) for c in caught)
    assert len(got) >= reported
    clouds = [v for topic, _, _, v in got if topic == '/spindle/displacement']
    for k, v in enumerate(clouds):  # a contiguous prefix, every sample intact
        assert v.header.stamp.to_ns() == k * 10_000_000
        np.testing.assert_array_equal(cdr.cloud_arrays(v)['x'], np.full(100, k * 1e-9))
    res = recover(path, tmp_path / 'saved.mcap')
    assert res.messages == len(got) and res.source_truncated
    with AnyReader([tmp_path / 'saved.mcap']) as ar:
        assert sum(1 for _ in ar.messages()) == len(got)


def test_other_types_decode_through_mcap_ros2(tmp_path):
    from mcap_ros2._dynamic import serialize_dynamic
    enc = serialize_dynamic('std_msgs/msg/String',
                            msgdefs.message_definition('std_msgs/msg/String'))
    path = tmp_path / 's.mcap'
    with BagWriter(path) as w:
        w.add_topic('/note', 'std_msgs/msg/String', QosProfile(durability='transient_local'))
        w.write('/note', enc['std_msgs/msg/String']({'data': 'spindle up'}), 5, 4)
    (topic, type_name, log, value), = iter_messages(path)
    assert (topic, type_name, log, value.data) == ('/note', 'std_msgs/msg/String', 5,
                                                  'spindle up')
    with AnyReader([path]) as ar:
        (conn, _, raw), = ar.messages()
        assert ar.deserialize(raw, conn.msgtype).data == 'spindle up'
        assert conn.ext.offered_qos_profiles[0].durability.name == 'TRANSIENT_LOCAL'


def test_damaged_chunk_in_finished_file(tmp_path, small_chunks):
    data = bytearray(small_chunks.read_bytes())
    start, end, _ = chunk_table(small_chunks)[3]
    data[(start + end) // 2] ^= 0xFF
    bad = tmp_path / 'damaged.mcap'
    bad.write_bytes(bytes(data))
    with pytest.raises(ValueError, match=rf'damaged\.mcap at byte {start}: chunk CRC mismatch'):
        list(iter_messages(bad))


def chunk_topics(path):
    """[(chunk start, chunk end, [(topic, plain value) of its messages])] in file order."""
    out = []
    with open(path, 'rb') as f:
        summary = make_reader(f).get_summary()
        topics = {c.id: c.topic for c in summary.channels.values()}
        types = {c.id: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            f.seek(ci.chunk_start_offset + 9)
            chunk = Chunk.read(ReadDataStream(BytesIO(f.read(ci.chunk_length - 9))))
            msgs = [(topics[r.channel_id], plain(cdr.decode(types[r.channel_id], r.data)))
                    for r in breakup_chunk(chunk) if isinstance(r, Message)]
            out.append((ci.chunk_start_offset, ci.chunk_start_offset + ci.chunk_length, msgs))
    return out


def counts_of(msgs):
    out = {}
    for topic, _ in msgs:
        out[topic] = out.get(topic, 0) + 1
    return out


@pytest.mark.parametrize('how', ['crc', 'zstd', 'records'])
def test_recovery_skips_a_damaged_chunk_and_goes_on(tmp_path, small_chunks, messages, how,
                                                    capsys):
    src = small_chunks
    if how == 'zstd':  # damage inside compressed data: the chunk does not decompress
        src = write_bag(tmp_path / 'z.mcap', messages, chunk_size=8 * 1024, compression='zstd')
    table = chunk_topics(src)
    data = bytearray(src.read_bytes())
    k = len(table) // 2
    start, end, lost = table[k]
    if how == 'records':  # a record length inside the chunk made nonsense (CRC recomputed off)
        data[start + 9 + 24:start + 9 + 28] = b'\x00\x00\x00\x00'  # uncompressed_crc = 0
        data[start + 9 + 28 + 4 + 8 + 1:start + 9 + 28 + 4 + 8 + 9] = b'\xff' * 8
    else:
        data[(start + end) // 2] ^= 0xFF
    bad = tmp_path / 'damaged.mcap'
    bad.write_bytes(bytes(data))
    out = tmp_path / 'fixed.mcap'
    assert recover_cli([str(bad), str(out), '--json']) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [s['offset'] for s in doc['skipped_chunks']] == [start]
    assert doc['skipped_chunks'][0]['topics'] == counts_of(lost)
    assert doc['skipped_messages'] == counts_of(lost)
    assert not doc['source_truncated'] and not doc['source_complete']
    kept = [m for i, (_, _, msgs) in enumerate(table) if i != k for m in msgs]
    assert doc['messages'] == len(kept) == len(messages) - len(lost) and lost
    with BagReader(out) as r:
        assert by_topic((m.topic, plain(m.value)) for m in r.messages()) == by_topic(kept)
    with AnyReader([out]) as ar:
        assert sum(1 for _ in ar.messages()) == len(kept)
    assert recover_cli([str(bad), str(tmp_path / 'again.mcap')]) == 0
    assert f'skipped the damaged chunk at byte {start}' in capsys.readouterr().out


def test_cut_file_with_a_damaged_chunk_recovers_the_rest(tmp_path, small_chunks):
    """The issue's case: a file cut at 60 % with one bad chunk before the cut."""
    table = chunk_topics(small_chunks)
    data = bytearray(small_chunks.read_bytes())
    cut = int(len(data) * 0.6)
    k = 2
    data[(table[k][0] + table[k][1]) // 2] ^= 0x55
    part = tmp_path / 'cut_damaged.mcap'
    part.write_bytes(bytes(data[:cut]))
    res = recover(part, tmp_path / 'fixed.mcap')
    kept = [m for i, (_, e, msgs) in enumerate(table) if i != k and e <= cut for m in msgs]
    assert res.messages == len(kept) and res.source_truncated and res.stopped_at <= cut
    assert [s['offset'] for s in res.skipped_chunks] == [table[k][0]]
    with BagReader(tmp_path / 'fixed.mcap') as r:
        assert by_topic((m.topic, plain(m.value)) for m in r.messages()) == by_topic(kept)


@pytest.mark.parametrize('type_name, value', __import__('test_io_cdr').CASES,
                         ids=__import__('test_io_cdr').IDS)
def test_every_type_round_trips_through_writer_and_both_libraries(tmp_path, type_name, value):
    path = tmp_path / 'one.mcap'
    with BagWriter(path) as w:
        w.add_topic('/t', type_name)
        w.write_msg('/t', value, 7, 6)
    with AnyReader([path]) as ar:
        (conn, stamp, raw), = ar.messages()
        assert conn.msgtype == type_name and stamp == 7
        assert plain(ar.deserialize(raw, conn.msgtype)) == plain(value)
    with open(path, 'rb') as f:
        (_, channel, message, decoded), = make_reader(
            f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()
        assert (channel.topic, message.log_time, message.publish_time) == ('/t', 7, 6)
        assert plain(decoded) == plain(value)
    (topic, name, log, back), = iter_messages(path)
    assert (topic, name, log) == ('/t', type_name, 7) and type(back) is type(value)
    assert plain(back) == plain(value)


@pytest.mark.parametrize('type_name', list(cdr.SUPPORTED_TYPES) + ['std_msgs/msg/String'])
def test_type_hash_is_the_librarys(type_name):
    """Our hash comes from the .json beside the .msg; rosbags computes it from the definition."""
    assert msgdefs.type_hash(type_name) == cdr.TYPESTORE.hash_rihs01(type_name)


@pytest.mark.parametrize('size', [0, 100])
def test_recover_nothing_to_recover_writes_nothing(tmp_path, small_chunks, size, capsys):
    """Issue 13: an empty or 100-byte input says so, exit 1, no output file."""
    src = tmp_path / f'in_{size}.mcap'
    src.write_bytes(small_chunks.read_bytes()[:size])
    out = tmp_path / 'out.mcap'
    assert recover_cli([str(src), str(out)]) == 1
    assert 'nothing to recover' in capsys.readouterr().err
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == [src.name]


def test_recover_never_overwrites_without_force(tmp_path, small_chunks, capsys):
    """Issue 13: an existing OUT is kept unless --force."""
    out = tmp_path / 'out.mcap'
    out.write_bytes(b'precious')
    assert recover_cli([str(small_chunks), str(out)]) == 1
    assert 'exists' in capsys.readouterr().err and out.read_bytes() == b'precious'
    with pytest.raises(FileExistsError):
        recover(small_chunks, out)
    assert recover_cli([str(small_chunks), str(out), '--force']) == 0
    with BagReader(out) as r:
        assert r.status.used_summary and sum(1 for _ in r.messages(raw=True)) > 0


def test_recover_cli_offers_the_writers_compressions(tmp_path, small_chunks):
    """The CLI spells the choices out (so --help imports no mcap); they are the writer's."""
    from spindle_sim.cli import _parser
    sub = next(a for a in _parser()._actions if a.dest == 'command').choices['mcap-recover']
    choices = next(a for a in sub._actions if a.dest == 'compression').choices
    assert sorted(choices) == sorted(COMPRESSIONS)
    assert recover_cli([str(small_chunks), str(tmp_path / 'z.mcap'), '--compression',
                        'lz4']) == 0
    with BagReader(tmp_path / 'z.mcap') as r:
        assert r.status.used_summary and sum(1 for _ in r.messages(raw=True)) > 0


@pytest.mark.parametrize('compression', ['none', 'zstd'])
def test_recovery_copies_undamaged_chunks_byte_identical(tmp_path, messages, compression):
    """Issue 12: an undamaged chunk is written as read (same compression, CRC, bytes), with its
    message indexes; the summary counts it; rosbags and mcap's readers read the result."""
    from bags import read_bag
    from mcap.reader import NonSeekingReader
    src = write_bag(tmp_path / 'src.mcap', messages, chunk_size=8 * 1024, compression=compression)
    table = chunk_topics(src)
    with open(src, 'rb') as f:
        src_index = {c.chunk_start_offset: c for c in make_reader(f).get_summary().chunk_indexes}
    data = bytearray(src.read_bytes())
    k = len(table) // 2
    data[(table[k][0] + table[k][1]) // 2] ^= 0xFF
    bad = tmp_path / 'bad.mcap'
    bad.write_bytes(bytes(data))
    out = tmp_path / 'out.mcap'
    res = recover(bad, out, compression=compression)
    kept = [m for i, (_, _, msgs) in enumerate(table) if i != k for m in msgs]
    assert res.messages == len(kept) and [s['offset'] for s in res.skipped_chunks] == [table[k][0]]
    assert res.chunks_copied == res.chunks_read == len(table) - 1

    fixed = out.read_bytes()
    with open(out, 'rb') as f:
        summary = make_reader(f).get_summary()
    chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    good = [src_index[s] for i, (s, _, _) in enumerate(table) if i != k]
    assert len(chunks) == len(good) and summary.statistics.chunk_count == len(good)
    for c, s in zip(chunks, good):  # the chunk record and its message indexes, byte for byte
        end, src_end = c.chunk_start_offset + c.chunk_length, s.chunk_start_offset + s.chunk_length
        assert fixed[c.chunk_start_offset:end] == data[s.chunk_start_offset:src_end]
        assert c.message_index_length == s.message_index_length
        assert fixed[end:end + c.message_index_length] == data[src_end:src_end
                                                               + s.message_index_length]
        assert (c.message_start_time, c.message_end_time, c.compression) == (
            s.message_start_time, s.message_end_time, s.compression)
    topics = {c.id: c.topic for c in summary.channels.values()}
    assert summary.statistics.message_count == len(kept)
    assert {topics[c]: n for c, n in summary.statistics.channel_message_counts.items()
            if n} == counts_of(kept)

    bag = read_bag(out)  # rosbags
    assert bag.counts == counts_of(kept)
    assert by_topic((t, v) for t, msgs in bag.other.items() for _, v in msgs) == by_topic(kept)
    for make in (make_reader, NonSeekingReader):  # mcap's
        with open(out, 'rb') as f:
            got = [(ch.topic, v) for _, ch, _, v in make(
                f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()]
        assert by_topic(got) == by_topic(kept)
    with BagReader(out) as r:
        assert by_topic((m.topic, plain(m.value)) for m in r.messages()) == by_topic(kept)
    assert BagReader(out).bag_metadata()['message_count'] == len(kept)


def test_recovery_rewrites_chunks_it_cannot_copy(tmp_path):
    """Once the output cannot keep the source's channel ids (here a second channel on a topic,
    merged into the first), chunks are taken apart and rewritten; every message is kept."""
    path = tmp_path / 'two.mcap'
    text = msgdefs.message_definition('rosgraph_msgs/msg/Clock').encode()
    with open(path, 'wb') as f:
        w = PlainMcapWriter(f, chunk_size=200, compression=CompressionType.NONE)
        w.start(profile='ros2')
        sid = w.register_schema('rosgraph_msgs/msg/Clock', 'ros2msg', text)
        chans = [w.register_channel('/a', 'cdr', sid)]
        for k in range(30):
            if k == 15:  # after some chunks
                chans += [w.register_channel(t, 'cdr', sid) for t in ('/a', '/c')]
            t = 1000 + k
            msg = cdr.encode(None, cdr.Clock(cdr.Time.from_ns(t)))
            w.add_message(chans[k % len(chans)], t, msg, t)
        w.finish()
    out = tmp_path / 'out.mcap'
    res = recover(path, out)
    assert res.messages == 30 and res.topics == {'/a': 25, '/c': 5}
    assert 0 < res.chunks_copied < res.chunks_read
    with AnyReader([out]) as ar:
        assert sorted(t for _, t, _ in ar.messages()) == list(range(1000, 1030))

    def chunk_records(p):
        with open(p, 'rb') as f:
            s = make_reader(f).get_summary()
        data = p.read_bytes()
        return s, {data[c.chunk_start_offset:c.chunk_start_offset + c.chunk_length]
                   for c in s.chunk_indexes}
    summary, got = chunk_records(out)
    _, source = chunk_records(path)
    assert got & source and got - source  # some copied (only /a in them), some rewritten
    assert summary.statistics.message_count == 30

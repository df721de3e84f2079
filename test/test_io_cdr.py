"""CDR encoders/decoders of spindle_sim.io.cdr against mcap-ros2-support's encoder and rclpy."""

import array
import dataclasses
import os
import subprocess
import sys

import numpy as np
import pytest
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

from spindle_sim.io import cdr
from spindle_sim.io.msgdefs import message_definition

RNG = np.random.default_rng(20240611)


def plain(o):
    """Messages of any of the three libraries as comparable dicts/lists/bytes."""
    if isinstance(o, np.ndarray):
        return bytes(o) if o.dtype == np.uint8 else [float(v) for v in o]
    if isinstance(o, (bytes, bytearray, memoryview)):
        return bytes(o)
    if isinstance(o, array.array):
        return o.tobytes() if o.typecode == 'B' else list(o)
    if dataclasses.is_dataclass(o):
        # (rosbags adds the message constants, upper case, as fields)
        return {f.name: plain(getattr(o, f.name)) for f in dataclasses.fields(o)
                if not f.name.startswith('__') and not f.name.isupper()}
    if isinstance(o, (list, tuple)):
        return [plain(v) for v in o]
    if hasattr(o, '__slots__') and not isinstance(o, (str, int, float, bool)):
        return {s: plain(getattr(o, s)) for s in o.__slots__}
    return o


def for_mcap_ros2(o):
    """Plain input for mcap-ros2-support's encoder (it wants lists, not numpy arrays)."""
    return plain(o)


def _hdr(sec, nsec, frame):
    return cdr.Header(cdr.Time(sec, nsec), frame)


def cases():
    out = []
    # PointCloud2: odd widths, empty, frame ids of every length mod 4
    for n, frame in [(7, 'p'), (1, 'ab'), (0, ''), (33, 'abc'), (1000, 'spindle_front_probe')]:
        x = RNG.normal(size=n) * 1e-6
        y = RNG.normal(size=n) * 1e-6
        out.append(('sensor_msgs/msg/PointCloud2',
                    cdr.displacement_cloud(5_000_000_123 + n, x, y, sample_rate=1e5,
                                           frame_id=frame)))
    # a cloud with mixed field types (a byte-sized field forces odd offsets)
    data = RNG.integers(0, 256, size=3 * 13, dtype=np.uint8)
    out.append(('sensor_msgs/msg/PointCloud2', cdr.PointCloud2(
        _hdr(1, 2, 'odd'), 1, 3,
        [cdr.PointField('i', 0, cdr.PointField.UINT8, 1), cdr.PointField('v', 1, 8, 1),
         cdr.PointField('w', 9, 7, 1)], True, 13, 39, data, False)))
    for frame in ['', 'a', 'ab', 'abc', 'abcd', 'probe_x']:
        out.append(('geometry_msgs/msg/Vector3Stamped', cdr.Vector3Stamped(
            _hdr(12, 999_999_999, frame), cdr.Vector3(*RNG.normal(size=3)))))
        out.append(('geometry_msgs/msg/PointStamped', cdr.PointStamped(
            _hdr(3, 4, frame), cdr.Point(*RNG.normal(size=3)))))
    for n in [0, 1, 2, 5, 513]:
        out.append(('std_msgs/msg/Float64MultiArray', cdr.spectrum_array(RNG.random(n), 'f')))
    out.append(('std_msgs/msg/Float64MultiArray', cdr.Float64MultiArray(
        cdr.MultiArrayLayout([cdr.MultiArrayDimension('samples', 3, 6),
                              cdr.MultiArrayDimension('xy', 2, 2)], 1), RNG.random(7))))
    out.append(('std_msgs/msg/Float64MultiArray', cdr.Float64MultiArray(
        cdr.MultiArrayLayout([cdr.MultiArrayDimension('abc', 0, 0)], 3), np.zeros(0))))
    out.append(('diagnostic_msgs/msg/DiagnosticArray', cdr.DiagnosticArray()))
    out.append(('diagnostic_msgs/msg/DiagnosticArray', cdr.DiagnosticArray(_hdr(7, 8, 'sim'), [
        cdr.DiagnosticStatus(cdr.DiagnosticStatus.WARN, 'spindle: bearing', 'hot', 'hw-1',
                             [cdr.KeyValue('T_C', '45.5'), cdr.KeyValue('rpm', ''),
                              cdr.KeyValue('x', 'µm ü')]),
        cdr.DiagnosticStatus(0, 'x', '', '', []),
        cdr.DiagnosticStatus(3, '', 'stale', 'abc', [cdr.KeyValue('', 'v')])])))
    for sec, nsec in [(0, 0), (17, 999_999_999), (2**31 - 1, 1)]:
        out.append(('rosgraph_msgs/msg/Clock', cdr.Clock(cdr.Time(sec, nsec))))
    return out


CASES = cases()
IDS = [f'{i}-{t.split("/")[-1]}' for i, (t, _) in enumerate(CASES)]
_ENCODERS = {}


def reference_encoder(type_name):
    if type_name not in _ENCODERS:
        _ENCODERS[type_name] = serialize_dynamic(type_name,
                                                 message_definition(type_name))[type_name]
    return _ENCODERS[type_name]


@pytest.mark.parametrize('type_name, value', CASES, ids=IDS)
def test_bytes_equal_mcap_ros2_encoder(type_name, value):
    ref = reference_encoder(type_name)(for_mcap_ros2(value))
    mine = cdr.encode(type_name, value)
    assert mine[:4] == b'\x00\x01\x00\x00'
    assert len(mine) == len(ref)
    assert mine == ref


@pytest.mark.parametrize('type_name, value', CASES, ids=IDS)
def test_round_trip_and_mcap_ros2_decoder(type_name, value):
    data = cdr.encode(type_name, value)
    back = cdr.decode(type_name, data)
    assert type(back) is type(value)
    assert plain(back) == plain(value)
    ref = generate_dynamic(type_name, message_definition(type_name))[type_name](data)
    assert plain(ref) == plain(value)


def test_supported_types_are_in_the_typestore():
    """The reader decodes a type of the Jazzy typestore with ``decode`` when supported."""
    assert set(cdr.SUPPORTED_TYPES) <= set(cdr.TYPESTORE.types)


def test_padding_is_zero_and_length_exact():
    # header (8) + frame 'a' (4 + 2) = offset 14 after the CDR header; Vector3 aligns to 16
    v = cdr.Vector3Stamped(_hdr(1, 2, 'a'), cdr.Vector3(1.0, 2.0, 3.0))
    data = cdr.encode(None, v)
    assert len(data) == 4 + 16 + 24
    assert data[4 + 14:4 + 16] == b'\x00\x00'
    assert np.frombuffer(data, '<f8', 3, 20).tolist() == [1.0, 2.0, 3.0]
    # Float64MultiArray: count at 8..12, doubles aligned to 16 (4 zero bytes), no trailing pad
    m = cdr.Float64MultiArray(data=[1.5])
    data = cdr.encode(None, m)
    assert data == (b'\x00\x01\x00\x00' + b'\x00' * 4 + b'\x00' * 4 + b'\x01\x00\x00\x00'
                    + b'\x00' * 4 + np.float64(1.5).tobytes())
    # empty sequence: no alignment padding after the count
    assert cdr.encode(None, cdr.Float64MultiArray()) == b'\x00\x01\x00\x00' + b'\x00' * 12


def test_displacement_cloud_layout_and_arrays():
    x = np.linspace(-1e-6, 1e-6, 11)
    y = -x
    msg = cdr.displacement_cloud(1_500_000_000, x, y, sample_rate=100_000.0, frame_id='p')
    assert (msg.height, msg.width, msg.point_step, msg.row_step) == (1, 11, 24, 264)
    assert [(f.name, f.offset, f.datatype, f.count) for f in msg.fields] == [
        ('x', 0, 8, 1), ('y', 8, 8, 1), ('t', 16, 8, 1)]
    assert msg.is_dense and not msg.is_bigendian
    assert msg.header.stamp == cdr.Time(1, 500_000_000)
    back = cdr.decode('sensor_msgs/msg/PointCloud2', cdr.encode(None, msg))
    arrs = cdr.cloud_arrays(back)
    np.testing.assert_array_equal(arrs['x'], x)
    np.testing.assert_array_equal(arrs['y'], y)
    np.testing.assert_allclose(arrs['t'], np.arange(11) / 1e5)
    with pytest.raises(ValueError):
        cdr.displacement_cloud(0, x, y[:-1], sample_rate=1e5)
    with pytest.raises(ValueError):
        cdr.displacement_cloud(0, x, y)


def test_large_arrays_use_buffers_not_python_loops():
    n = 1_000_000
    x = RNG.normal(size=n)
    msg = cdr.displacement_cloud(0, x, x, sample_rate=1e5)
    spec = cdr.spectrum_array(x)
    a = cdr.encode(None, msg)
    b = cdr.encode(None, spec)
    da = cdr.decode('sensor_msgs/msg/PointCloud2', a)
    db = cdr.decode('std_msgs/msg/Float64MultiArray', b)
    empty = cdr.encode(None, cdr.displacement_cloud(0, [], [], sample_rate=1e5))
    assert len(a) == len(empty) + 24 * n
    assert da.data.size == 24 * n and db.data.size == n
    # (their speed: bench/bench_io.py)


def test_decode_rejects_bad_payloads():
    good = cdr.encode(None, cdr.spectrum_array([1.0, 2.0, 3.0]))
    with pytest.raises(ValueError, match='Float64MultiArray: malformed CDR payload of 65 bytes'):
        cdr.decode('std_msgs/msg/Float64MultiArray', good[:-3])
    with pytest.raises(ValueError, match='encapsulation'):
        cdr.decode('std_msgs/msg/Float64MultiArray', b'\x00\x00\x00\x00' + good[4:])
    with pytest.raises(ValueError, match='malformed CDR payload: 16 trailing bytes'):
        cdr.decode('std_msgs/msg/Float64MultiArray', good + b'\x00' * 16)
    with pytest.raises(ValueError):
        cdr.decode('std_msgs/msg/Float64MultiArray', b'\x00\x01')
    with pytest.raises(ValueError, match='no CDR'):
        cdr.encode('std_msgs/msg/String', cdr.Clock())
    with pytest.raises(TypeError):
        cdr.encode('rosgraph_msgs/msg/Clock', cdr.Vector3Stamped())
    with pytest.raises(ValueError):
        cdr.Time.from_ns(2**31 * 1_000_000_000)


def test_time_from_ns():
    assert cdr.Time.from_ns(1_234_567_890_123) == cdr.Time(1234, 567_890_123)
    assert cdr.Time.from_ns(-1) == cdr.Time(-1, 999_999_999)
    assert cdr.Time(5, 7).to_ns() == 5_000_000_007


def test_io_layer_does_not_import_rclpy():
    code = ('import sys\n'
            'import spindle_sim.io, spindle_sim.io.cdr, spindle_sim.io.msgdefs\n'
            'import spindle_sim.io.mcap_writer, spindle_sim.io.mcap_reader\n'
            'import spindle_sim.io.recover, spindle_sim.io.csv_import\n'
            'bad = sorted(m for m in sys.modules if m.split(".")[0] in\n'
            '             ("rclpy", "rosbag2_py", "rosidl_runtime_py"))\n'
            'assert not bad, bad\n')
    env = dict(os.environ)
    subprocess.run([sys.executable, '-c', code], check=True, env=env, timeout=120)


ROS_TYPES = {
    'sensor_msgs/msg/PointCloud2': ('sensor_msgs.msg', 'PointCloud2'),
    'geometry_msgs/msg/Vector3Stamped': ('geometry_msgs.msg', 'Vector3Stamped'),
    'geometry_msgs/msg/PointStamped': ('geometry_msgs.msg', 'PointStamped'),
    'std_msgs/msg/Float64MultiArray': ('std_msgs.msg', 'Float64MultiArray'),
    'diagnostic_msgs/msg/DiagnosticArray': ('diagnostic_msgs.msg', 'DiagnosticArray'),
    'rosgraph_msgs/msg/Clock': ('rosgraph_msgs.msg', 'Clock'),
}


def ros_plain(o):
    """rclpy message objects as comparable dicts (field order by get_fields_and_field_types)."""
    if hasattr(o, 'get_fields_and_field_types'):
        return {k: ros_plain(getattr(o, k)) for k in o.get_fields_and_field_types()}
    if isinstance(o, (bytes, bytearray)):
        return list(o) if len(o) != 1 else o[0]
    if isinstance(o, np.ndarray):
        return [float(v) for v in o] if o.dtype != np.uint8 else [int(v) for v in o]
    if isinstance(o, array.array):
        return [float(v) for v in o] if o.typecode in 'fd' else [int(v) for v in o]
    if isinstance(o, (list, tuple)):
        return [ros_plain(v) for v in o]
    return o


def mine_as_ros_plain(o):
    p = plain(o)

    def fix(v):
        if isinstance(v, dict):
            return {k: fix(w) for k, w in v.items()}
        if isinstance(v, list):
            return [fix(w) for w in v]
        if isinstance(v, bytes):
            return list(v)
        return v
    return fix(p)


@pytest.mark.parametrize('type_name, value', CASES, ids=IDS)
def test_rclpy_cross_check(type_name, value):
    """rclpy reads our bytes as the same message; we read rclpy's bytes as the same message
    (rclpy's own bytes are not compared verbatim: its padding is uninitialised)."""
    serialization = pytest.importorskip('rclpy.serialization')
    import importlib
    mod, cls = ROS_TYPES[type_name]
    ros_cls = getattr(importlib.import_module(mod), cls)
    ours = cdr.encode(type_name, value)
    ros_msg = serialization.deserialize_message(ours, ros_cls)
    assert ros_plain(ros_msg) == mine_as_ros_plain(value)
    theirs = serialization.serialize_message(ros_msg)
    assert plain(cdr.decode(type_name, theirs)) == plain(value)


def test_the_batch_and_template_packers_give_the_encoders_bytes():
    """Vector3StampedPacker.pack_many (the decimated / wideband streams of a chunk at once),
    JointStatePacker (spindle/state) and clock_fast (/clock): the same bytes as one pack per
    message and as the generic encoder, for frames of every padding and stamps up to 2**31 s."""
    from spindle_sim.engine import messages as M
    from spindle_sim.interface import STATE_JOINTS
    from spindle_sim.io.cdr import Vector3StampedPacker
    rng = np.random.default_rng(7)
    for frame in ('', 'v', 'vibrometer', 'abcdefg', 'abcdefgh', 'base_link_9'):
        p = Vector3StampedPacker(frame)
        ns = np.concatenate([[0, 999_999_999, 10 ** 9, 2 ** 31 * 10 ** 9 - 1],
                             rng.integers(0, 10 ** 13, 60)])
        x, y = rng.standard_normal((2, ns.size)) * 1e-6
        assert p.pack_many(ns, x, y) == [p.pack(int(a), float(b), float(c))
                                         for a, b, c in zip(ns, x, y)]
        assert p.pack_many(np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0)) == []
        with pytest.raises(ValueError, match='stamps_ns'):
            p.pack_many(np.array([-1]), np.zeros(1), np.zeros(1))
        j = M.JointStatePacker(frame, STATE_JOINTS)
        for _ in range(20):
            pos, vel = rng.standard_normal((2, len(STATE_JOINTS))) * 10.0 ** rng.integers(-9, 4)
            t = int(rng.integers(0, 10 ** 13))
            assert j.pack(t, pos, vel) == M.joint_state(t, frame, STATE_JOINTS, pos, vel)
    for t in (0, 1, 10 ** 9 - 1, 10 ** 9, 1234567890123):
        assert M.clock_fast(t) == M.clock(t)
    clock = M.SampleClock(100e3)
    k = np.arange(10 ** 7, 10 ** 7 + 50)
    assert clock.ns_array(k).tolist() == [clock.ns(i) for i in k.tolist()]
    clock = M.SampleClock(30e3)                     # not a whole number of ns per sample
    assert clock.ns_array(k).tolist() == [clock.ns(i) for i in k.tolist()]

"""CDR of the message types the simulator records, through rosbags' typestore (ROS 2 Jazzy).

Encoding and decoding are rosbags' ``serialize_cdr`` / ``deserialize_cdr`` (little-endian plain
CDR, the bytes ROS 2 puts on the wire). What this module adds, because the library does not:

* message values with defaults: small dataclasses (``Time``, ``Header``, ``PointCloud2`` ...)
  made from the typestore's field definitions, every field defaulted (0, '', False, empty
  array or list, nested default), constants as class attributes, ``Time.from_ns``/``to_ns``;
  array payloads (``PointCloud2.data``, ``Float64MultiArray.data``) are numpy arrays;
* ``decode`` returns these dataclasses (rosbags returns its own classes) and refuses
  anything but little-endian plain CDR, with a ``ValueError`` that names the type;
* the simulator's builders: :func:`displacement_cloud`, :func:`spectrum_array`,
  :func:`cloud_arrays` (PointCloud2 fields as numpy views) and :class:`Vector3StampedPacker`,
  one ``struct.pack`` per message for the 1 kHz stream (rosbags takes 4x as long for it).
"""

from __future__ import annotations

import dataclasses
import struct
from typing import Any

import numpy as np
from rosbags.typesys import Stores, get_typestore

__all__ = [
    'CDR_HEADER', 'POINTFIELD_DTYPES', 'SUPPORTED_TYPES', 'TYPESTORE', 'Clock', 'DiagnosticArray',
    'DiagnosticStatus', 'Float64MultiArray', 'Header', 'JointState', 'KeyValue',
    'MultiArrayDimension', 'MultiArrayLayout', 'Point', 'Point32', 'Polygon', 'PolygonStamped',
    'PointCloud2', 'PointField', 'PointStamped', 'Time', 'Vector3',
    'Vector3Stamped', 'cloud_arrays', 'decode', 'deserialize', 'displacement_cloud', 'encode',
    'spectrum_array', 'type_name_of',
]

CDR_HEADER = b'\x00\x01\x00\x00'
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
_INT32_MIN, _INT32_MAX = -2**31, 2**31 - 1
_NUMPY = {'bool': np.bool_, 'byte': np.uint8, 'char': np.uint8, 'int8': np.int8,
          'uint8': np.uint8, 'int16': np.int16, 'uint16': np.uint16, 'int32': np.int32,
          'uint32': np.uint32, 'int64': np.int64, 'uint64': np.uint64, 'float32': np.float32,
          'float64': np.float64}
_CLASSES: dict[str, type] = {}


class _TimeMethods:
    @classmethod
    def from_ns(cls, ns: int) -> 'Time':
        sec, nsec = divmod(int(ns), 1_000_000_000)
        if not _INT32_MIN <= sec <= _INT32_MAX:
            raise ValueError(f'time {ns} ns does not fit builtin_interfaces/Time (int32 sec)')
        return cls(sec, nsec)

    def to_ns(self) -> int:
        return self.sec * 1_000_000_000 + self.nanosec


def _default(node: tuple) -> Any:
    kind, arg = node
    if kind == 1:  # BASE
        return dataclasses.field(default={'string': '', 'bool': False, 'float32': 0.0,
                                          'float64': 0.0}.get(arg[0], 0))
    if kind == 2:  # NAME
        return dataclasses.field(default_factory=_message_class(arg))
    (sub_kind, sub), _ = arg  # SEQUENCE / ARRAY of ...
    if sub_kind == 1 and sub[0] in _NUMPY:
        return dataclasses.field(default_factory=lambda: np.zeros(0, _NUMPY[sub[0]]))
    return dataclasses.field(default_factory=list)


def _message_class(name: str) -> type:
    """A dataclass for ``name`` with every field defaulted, made from the typestore."""
    if name not in _CLASSES:
        consts, fields = TYPESTORE.fielddefs[name]
        arrays = {f for f, (kind, arg) in fields if kind in (3, 4) and arg[0][0] == 1
                  and arg[0][1][0] in _NUMPY}
        ns: dict[str, Any] = {c: v for c, _, v in consts}
        ns['__msgtype__'] = name
        if arrays:  # sequences of numbers are numpy arrays (rosbags needs them so)
            def __post_init__(self, _arrays={f: _NUMPY[dict(fields)[f][1][0][1][0]]
                                             for f in arrays}):
                for f, dt in _arrays.items():
                    v = getattr(self, f)
                    if not isinstance(v, np.ndarray) or v.dtype != dt:
                        v = (np.frombuffer(v, dt) if isinstance(v, (bytes, bytearray, memoryview))
                             else np.asarray(v, dt))
                        setattr(self, f, v.reshape(-1))
            ns['__post_init__'] = __post_init__
        short = name.rsplit('/', 1)[1]
        _CLASSES[name] = dataclasses.make_dataclass(
            short, [(f, Any, _default(node)) for f, node in fields], namespace=ns,
            bases=(_TimeMethods,) if name == 'builtin_interfaces/msg/Time' else (),
            frozen=name == 'builtin_interfaces/msg/Time', eq=not arrays)
        _CLASSES[name].__module__ = __name__
        _CLASSES[name].__doc__ = f'{name} (defaults: zero, empty).'
    return _CLASSES[name]


Time = _message_class('builtin_interfaces/msg/Time')
Header = _message_class('std_msgs/msg/Header')
PointField = _message_class('sensor_msgs/msg/PointField')
PointCloud2 = _message_class('sensor_msgs/msg/PointCloud2')
Vector3 = _message_class('geometry_msgs/msg/Vector3')
Vector3Stamped = _message_class('geometry_msgs/msg/Vector3Stamped')
Point = _message_class('geometry_msgs/msg/Point')
PointStamped = _message_class('geometry_msgs/msg/PointStamped')
MultiArrayDimension = _message_class('std_msgs/msg/MultiArrayDimension')
MultiArrayLayout = _message_class('std_msgs/msg/MultiArrayLayout')
Float64MultiArray = _message_class('std_msgs/msg/Float64MultiArray')
KeyValue = _message_class('diagnostic_msgs/msg/KeyValue')
DiagnosticStatus = _message_class('diagnostic_msgs/msg/DiagnosticStatus')
DiagnosticArray = _message_class('diagnostic_msgs/msg/DiagnosticArray')
Clock = _message_class('rosgraph_msgs/msg/Clock')
Point32 = _message_class('geometry_msgs/msg/Point32')
Polygon = _message_class('geometry_msgs/msg/Polygon')
PolygonStamped = _message_class('geometry_msgs/msg/PolygonStamped')
JointState = _message_class('sensor_msgs/msg/JointState')
SUPPORTED_TYPES = ('sensor_msgs/msg/PointCloud2', 'geometry_msgs/msg/Vector3Stamped',
                   'geometry_msgs/msg/PointStamped', 'std_msgs/msg/Float64MultiArray',
                   'diagnostic_msgs/msg/DiagnosticArray', 'rosgraph_msgs/msg/Clock',
                   'geometry_msgs/msg/PolygonStamped', 'sensor_msgs/msg/JointState')


def _canon(type_name: str) -> str:
    parts = type_name.split('/')
    return f'{parts[0]}/msg/{parts[1]}' if len(parts) == 2 else type_name


def type_name_of(value: Any) -> str:
    """The ROS type name of a message value of this module."""
    name = getattr(type(value), '__msgtype__', None)
    if _CLASSES.get(name) is not type(value):
        raise TypeError(f'{type(value).__name__} is not a message type of {__name__}')
    return name


def _supported(type_name: str, what: str) -> str:
    name = _canon(type_name)
    if name not in SUPPORTED_TYPES:
        raise ValueError(f'no CDR {what} for {name!r} (have {", ".join(SUPPORTED_TYPES)})')
    return name


def encode(type_name: str | None, value: Any) -> bytes:
    """CDR bytes of ``value``; ``type_name`` None takes it from the value's class."""
    name = _supported(type_name, 'encoder') if type_name else type_name_of(value)
    if type(value) is not _CLASSES[name]:
        raise TypeError(f'{name} needs a {_CLASSES[name].__name__} value, got '
                        f'{type(value).__name__}')
    try:
        return bytes(TYPESTORE.serialize_cdr(value, name))
    except (struct.error, OverflowError, ValueError, TypeError) as exc:
        raise ValueError(f'{name}: value out of range for its CDR field: {exc}') from exc


def _ours(v: Any) -> Any:
    cls = _CLASSES.get(getattr(v, '__msgtype__', None))
    if cls is None:
        return [_ours(x) for x in v] if isinstance(v, list) else v
    return cls(*[_ours(getattr(v, f.name)) for f in dataclasses.fields(cls)])


def deserialize(type_name: str, data: Any) -> Any:
    """Decode CDR bytes of any type of the Jazzy typestore into rosbags' classes.

    Up to 7 trailing padding bytes are accepted (rclpy pads some messages to a multiple of 8,
    which rosbags' ``deserialize_cdr`` refuses beyond 3), so the library's per-type decoder is
    called directly; only little-endian plain CDR; ``ValueError`` naming the type otherwise.
    """
    name = _canon(type_name)
    if bytes(data[:2]) != b'\x00\x01' or len(data) < 4:
        raise ValueError(f'{name}: unsupported CDR encapsulation {bytes(data[:2]).hex()} '
                         '(only 0001, CDR little endian)')
    msgdef = TYPESTORE.get_msgdef(name)
    try:
        value, pos = msgdef.deserialize_cdr_le(memoryview(data)[4:], 0, msgdef.cls, TYPESTORE)
    except Exception as exc:  # struct.error, UnicodeDecodeError, IndexError ...
        raise ValueError(f'{name}: malformed CDR payload of {len(data)} bytes: {exc}') from None
    if len(data) - 4 - pos >= 8:
        raise ValueError(f'{name}: malformed CDR payload: {len(data) - 4 - pos} trailing bytes')
    return value


def decode(type_name: str, data: Any) -> Any:
    """Decode CDR bytes of a supported type into this module's dataclasses."""
    return _ours(deserialize(_supported(type_name, 'decoder'), data))


# --- helpers for the simulator's own messages ---------------------------------------------------

POINTFIELD_DTYPES = {1: 'i1', 2: 'u1', 3: 'i2', 4: 'u2', 5: 'i4', 6: 'u4', 7: 'f4', 8: 'f8'}


def displacement_cloud(stamp_ns: int, x: Any, y: Any, t: Any = None, *, frame_id: str = '',
                       sample_rate: float | None = None) -> PointCloud2:
    """A block of displacement samples as PointCloud2: height 1, width N, fields ``x``, ``y``
    (FLOAT64, m) and ``t`` (FLOAT64, s since ``header.stamp``), little endian, dense.

    ``t`` defaults to ``arange(N) / sample_rate``.
    """
    x = np.asarray(x, dtype=np.float64).reshape(-1)
    y = np.asarray(y, dtype=np.float64).reshape(-1)
    n = x.size
    if y.size != n:
        raise ValueError(f'x has {n} samples but y has {y.size}')
    if t is None:
        if not sample_rate or sample_rate <= 0:
            raise ValueError('give t or a positive sample_rate')
        t = np.arange(n, dtype=np.float64) / float(sample_rate)
    else:
        t = np.asarray(t, dtype=np.float64).reshape(-1)
        if t.size != n:
            raise ValueError(f'x has {n} samples but t has {t.size}')
    block = np.column_stack((x, y, t)).astype('<f8', copy=False)  # (C order: rows of x, y, t)
    return PointCloud2(
        header=Header(Time.from_ns(stamp_ns), frame_id), height=1, width=n,
        fields=[PointField(name, 8 * i, PointField.FLOAT64, 1) for i, name in enumerate('xyt')],
        is_bigendian=False, point_step=24, row_step=24 * n, data=block.reshape(-1).view(np.uint8),
        is_dense=True)


def cloud_arrays(msg: PointCloud2) -> dict[str, np.ndarray]:
    """The fields of a PointCloud2 as 1-D arrays (views where possible), keyed by name."""
    n = msg.width * msg.height
    names, formats, offsets = [], [], []
    order = '>' if msg.is_bigendian else '<'
    for f in msg.fields:
        if f.datatype not in POINTFIELD_DTYPES:
            raise ValueError(f'PointField {f.name!r} has unknown datatype {f.datatype}')
        names.append(f.name)
        fmt = order + POINTFIELD_DTYPES[f.datatype]
        formats.append((fmt, (f.count,)) if f.count != 1 else fmt)
        offsets.append(f.offset)
    dtype = np.dtype({'names': names, 'formats': formats, 'offsets': offsets,
                      'itemsize': msg.point_step})
    raw = np.asarray(msg.data, dtype=np.uint8).reshape(-1)
    if raw.size < n * msg.point_step:
        raise ValueError(f'PointCloud2 data has {raw.size} bytes, needs {n * msg.point_step}')
    rec = raw[:n * msg.point_step].view(dtype) if n else np.zeros(0, dtype)
    return {name: rec[name] for name in names}


def spectrum_array(values: Any, label: str = 'frequency_bin') -> Float64MultiArray:
    """A 1-D Float64MultiArray with one dimension labelled ``label``."""
    arr = np.ascontiguousarray(values, dtype=np.float64).reshape(-1)
    return Float64MultiArray(MultiArrayLayout([MultiArrayDimension(label, arr.size, arr.size)], 0),
                             arr)


class Vector3StampedPacker:
    """Exact CDR of ``geometry_msgs/Vector3Stamped`` for one frame_id, by one ``struct.pack``.

    Layout: encapsulation header (CDR_LE), int32 sec, uint32 nanosec, uint32 length + frame_id +
    NUL, zero padding to 8, float64 x, y, z. The decimated stream is 1000 of these a second.
    """

    def __init__(self, frame_id: str):
        name = frame_id.encode('utf-8') + b'\0'
        pad = -(12 + len(name)) % 8
        self._pack = struct.Struct(f'<4siII{len(name)}s{pad}x3d').pack
        self._name = name

    def pack(self, stamp_ns: int, x: float, y: float, z: float = 0.0) -> bytes:
        sec, nsec = divmod(int(stamp_ns), 10 ** 9)
        return self._pack(CDR_HEADER, sec, nsec, len(self._name), self._name, x, y, z)

    def pack_many(self, stamps_ns: np.ndarray, x: np.ndarray, y: np.ndarray) -> list:
        """:meth:`pack` of many messages at once (z = 0): the same bytes, each a ``bytes``, from
        one numpy record array (the 1 kHz and 4 kHz streams: ~10x cheaper per message)."""
        stamps = np.asarray(stamps_ns, dtype=np.int64)
        n = stamps.shape[0]
        name = self._name
        pad = -(12 + len(name)) % 8
        rec = np.dtype([('head', 'V4'), ('sec', '<i4'), ('nsec', '<u4'), ('len', '<u4'),
                        ('name', f'V{len(name)}'), ('pad', f'V{pad}' if pad else 'V0'),
                        ('xyz', '<f8', (3,))], align=False)
        if n and (int(stamps.min()) < 0 or int(stamps.max()) >= (_INT32_MAX + 1) * 10 ** 9):
            raise ValueError('stamps_ns must be in 0 to 2**31 s for pack_many')
        a = np.zeros(n, dtype=rec)
        a['head'] = np.void(CDR_HEADER)
        a['sec'] = stamps // 10 ** 9
        a['nsec'] = stamps % 10 ** 9
        a['len'] = len(name)
        a['name'] = np.void(name)
        a['xyz'][:, 0] = x
        a['xyz'][:, 1] = y
        raw = a.tobytes()
        size = rec.itemsize
        return [raw[i:i + size] for i in range(0, n * size, size)]

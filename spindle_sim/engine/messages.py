"""The engine's messages, built once as exact CDR bytes for every sink.

rclpy publishes ``bytes`` as an already serialized message, and MCAP stores the same bytes, so
one builder per topic serves the node, its recordings and the headless recorder alike (the
encoding itself is :mod:`spindle_sim.io.cdr`). Conventions (also in README):

* displacement (``sensor_msgs/PointCloud2``): height 1, width N (one point per sample), fields
  ``x``, ``y`` (FLOAT64, m, REP 103 axes of the probe's frame: x horizontal, y up, z along the
  shaft) and ``t`` (FLOAT64, s since ``header.stamp``); ``header.stamp`` is the simulated time
  of the block's first sample; little-endian, dense, point_step 24.
* spectrum (``std_msgs/Float64MultiArray``): amplitudes in um, two rows (x then y);
  ``layout.dim[0]`` is ``axis_xy`` (size 2), ``layout.dim[1]`` is ``bin_hz=<df>`` (size K):
  bin k is at k df Hz.
* diagnostics: one ``DiagnosticStatus``; values are strings, a number that is not available
  (NaN) reads ``n/a``.
"""

from __future__ import annotations

import math
import struct
from fractions import Fraction

import numpy as np

from ..io import cdr

SPECTRUM_LABEL = 'bin_hz='
OK, WARN, ERROR, STALE = 0, 1, 2, 3      # DiagnosticStatus levels
_STAMP = struct.Struct('<iI')


class SampleClock:
    """Simulated time of sample n (n = 1, 2, ...: the state after n sample periods), exact ns.

    Integer arithmetic on the sample index, so stamps never drift over long runs.
    """

    def __init__(self, sample_rate: float):
        self.sample_rate = float(sample_rate)
        self._ns = Fraction(10 ** 9) / Fraction(self.sample_rate)
        self._step = self._ns.numerator if self._ns.denominator == 1 else None

    def ns(self, n: int) -> int:
        """Nanoseconds of simulated time at sample index ``n`` (rounded to the nearest ns)."""
        if self._step is not None:
            return int(n) * self._step
        v = int(n) * self._ns
        return (2 * v.numerator + v.denominator) // (2 * v.denominator)

    def ns_array(self, n: np.ndarray) -> np.ndarray:
        """:meth:`ns` of many sample indices (int64)."""
        n = np.asarray(n, dtype=np.int64)
        if self._step is not None:
            return n * np.int64(self._step)
        return np.array([self.ns(k) for k in n.tolist()], dtype=np.int64)


class CloudPacker:
    """Exact CDR of a displacement block: a template per block size, stamp and samples
    written in place (the fields, steps and t column never change)."""

    def __init__(self, frame_id: str, sample_rate: float):
        self.frame_id = frame_id
        self.sample_rate = float(sample_rate)
        self._size = -1

    def _template(self, n: int) -> None:
        msg = cdr.displacement_cloud(0, np.zeros(n), np.zeros(n), frame_id=self.frame_id,
                                     sample_rate=self.sample_rate)
        self._bytes = bytearray(cdr.encode('sensor_msgs/msg/PointCloud2', msg))
        self._data = len(self._bytes) - 1 - 24 * n          # the data, then is_dense
        self._block = np.empty((n, 3), dtype='<f8')
        self._block[:, 2] = np.arange(n, dtype=np.float64) / self.sample_rate
        self._size = n

    def pack(self, stamp_ns: int, xy: np.ndarray) -> bytes:
        """``xy`` (2, N) m; sample i at stamp + i / sample_rate."""
        n = xy.shape[1]
        if n != self._size:
            self._template(n)
        self._block[:, 0] = xy[0]
        self._block[:, 1] = xy[1]
        buf = self._bytes
        _STAMP.pack_into(buf, 4, *divmod(int(stamp_ns), 10 ** 9))
        buf[self._data:self._data + 24 * n] = self._block.tobytes()
        return bytes(buf)


class PolygonPacker:
    """Exact CDR of a ``geometry_msgs/PolygonStamped`` curve (points x, y; z = 0, float32):
    a template per size, stamp and points written in place (a spectrum of 8193 bins would
    take ~0.1 s through the generic encoder)."""

    def __init__(self, frame_id: str):
        self.frame_id = frame_id
        self._size = -1

    def pack(self, stamp_ns: int, x: np.ndarray, y: np.ndarray) -> bytes:
        n = int(np.size(x))
        if n != self._size:
            msg = cdr.PolygonStamped(cdr.Header(cdr.Time(0, 0), self.frame_id), cdr.Polygon(
                [cdr.Point32(0.0, 0.0, 0.0) for _ in range(n)]))
            self._bytes = bytearray(cdr.encode('geometry_msgs/msg/PolygonStamped', msg))
            self._data = len(self._bytes) - 12 * n
            self._block = np.zeros((n, 3), dtype='<f4')
            self._size = n
        self._block[:, 0] = x
        self._block[:, 1] = y
        _STAMP.pack_into(self._bytes, 4, *divmod(int(stamp_ns), 10 ** 9))
        self._bytes[self._data:] = self._block.tobytes()
        return bytes(self._bytes)


class JointStatePacker:
    """Exact CDR of :func:`joint_state` for fixed names and frame: a template, stamp, positions
    and velocities written in place (``spindle/state``, 100 a second, ~15x cheaper than the
    generic encoder)."""

    def __init__(self, frame_id: str, names):
        self.frame_id = frame_id
        self.names = tuple(names)
        n = len(self.names)
        # distinct values, to find where the encoder puts the two arrays
        pos = 1.0 + np.arange(n) / 7.0
        vel = -2.0 - np.arange(n) / 11.0
        self._bytes = bytearray(joint_state(0, frame_id, self.names, pos, vel))
        raw = bytes(self._bytes)
        self._pos = raw.find(pos.astype('<f8').tobytes())
        self._vel = raw.find(vel.astype('<f8').tobytes())
        if self._pos < 0 or self._vel < 0:
            raise RuntimeError('JointState template: position / velocity not found')
        self._n = n

    def pack(self, stamp_ns: int, position, velocity) -> bytes:
        p = np.asarray(position, dtype='<f8')
        v = np.asarray(velocity, dtype='<f8')
        if p.shape != (self._n,) or v.shape != (self._n,):
            raise ValueError(f'position and velocity must have {self._n} values')
        buf = self._bytes
        _STAMP.pack_into(buf, 4, *divmod(int(stamp_ns), 10 ** 9))
        buf[self._pos:self._pos + 8 * self._n] = p.tobytes()
        buf[self._vel:self._vel + 8 * self._n] = v.tobytes()
        return bytes(buf)


_CLOCK = struct.Struct('<4siI')


def clock_fast(ns: int) -> bytes:
    """:func:`clock` by one ``struct.pack`` (rosgraph_msgs/Clock: the header and the stamp)."""
    return _CLOCK.pack(cdr.CDR_HEADER, *divmod(int(ns), 10 ** 9))


def joint_state(stamp_ns: int, frame_id: str, names, position, velocity) -> bytes:
    """``sensor_msgs/JointState`` (no effort)."""
    return cdr.encode('sensor_msgs/msg/JointState', cdr.JointState(
        header=cdr.Header(cdr.Time.from_ns(int(stamp_ns)), frame_id), name=list(names),
        position=np.asarray(position, dtype=np.float64),
        velocity=np.asarray(velocity, dtype=np.float64)))


def clock(ns: int) -> bytes:
    return cdr.encode('rosgraph_msgs/msg/Clock', cdr.Clock(cdr.Time.from_ns(int(ns))))


def spectrum(amp_um: np.ndarray, df: float) -> bytes:
    """(2, K) amplitudes in um (rows x, y) with the bin spacing ``df`` Hz in the layout."""
    amp = np.ascontiguousarray(amp_um, dtype=np.float64)
    k = amp.shape[1]
    layout = cdr.MultiArrayLayout(dim=[
        cdr.MultiArrayDimension('axis_xy', 2, 2 * k),
        cdr.MultiArrayDimension(f'{SPECTRUM_LABEL}{float(df)!r}', k, k)], data_offset=0)
    return cdr.encode('std_msgs/msg/Float64MultiArray',
                      cdr.Float64MultiArray(layout=layout, data=amp.ravel()))


def fmt(v) -> str:
    """A diagnostic value as text: numbers with 6 significant digits, NaN as 'n/a'."""
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v))
    if isinstance(v, (float, np.floating)):
        return 'n/a' if not math.isfinite(v) else f'{float(v):.6g}'
    if v is None:
        return 'n/a'
    return str(v)


def diagnostics(stamp_ns: int, name: str, hardware_id: str, level: int, message: str,
                values) -> bytes:
    """One DiagnosticStatus with ``values`` ((key, value) pairs, formatted by :func:`fmt`)."""
    status = cdr.DiagnosticStatus(level=int(level), name=name, message=message,
                                  hardware_id=hardware_id,
                                  values=[cdr.KeyValue(str(k), fmt(v)) for k, v in values])
    return cdr.encode('diagnostic_msgs/msg/DiagnosticArray', cdr.DiagnosticArray(
        header=cdr.Header(cdr.Time.from_ns(int(stamp_ns)), ''), status=[status]))


__all__ = ['SampleClock', 'CloudPacker', 'PolygonPacker', 'JointStatePacker', 'joint_state',
           'clock', 'clock_fast', 'spectrum',
           'diagnostics', 'fmt',
           'SPECTRUM_LABEL', 'OK', 'WARN', 'ERROR', 'STALE']

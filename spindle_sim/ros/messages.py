"""Reading the node's messages back from rclpy objects (what a subscriber receives).

The node publishes exact CDR built by :mod:`spindle_sim.engine.messages` (conventions there and
in README); these helpers turn received rclpy messages into arrays for tools and tests.
"""

from __future__ import annotations

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Float64MultiArray

from ..engine.messages import SPECTRUM_LABEL

FIELDS = ('x', 'y', 't')
POINT_STEP = 8 * len(FIELDS)
_DTYPE = np.dtype([(name, '<f8') for name in FIELDS])


def time_ns(stamp) -> int:
    """Nanoseconds of a ``builtin_interfaces/Time``."""
    return int(stamp.sec) * 10 ** 9 + int(stamp.nanosec)


def cloud_to_arrays(msg: PointCloud2):
    """(t_abs s, x m, y m) of a displacement cloud: t_abs = header.stamp + t, float seconds."""
    names = [f.name for f in msg.fields]
    if names[:3] != list(FIELDS) or msg.point_step != POINT_STEP:
        raise ValueError(f'not a spindle_sim displacement cloud: fields {names}, '
                         f'point_step {msg.point_step}')
    order = '>' if msg.is_bigendian else '<'
    arr = np.frombuffer(bytes(msg.data), dtype=np.dtype([(n, order + 'f8') for n in FIELDS]),
                        count=msg.width * msg.height)
    t0 = time_ns(msg.header.stamp) * 1e-9
    return t0 + arr['t'], arr['x'].copy(), arr['y'].copy()


def cloud_sample_ns(msg: PointCloud2) -> np.ndarray:
    """Per-sample simulated time in integer ns (stamp + round(t * 1e9))."""
    names = [f.name for f in msg.fields]
    if names[:3] != list(FIELDS):
        raise ValueError(f'not a spindle_sim displacement cloud: fields {names}')
    arr = np.frombuffer(bytes(msg.data), dtype=_DTYPE, count=msg.width * msg.height)
    return time_ns(msg.header.stamp) + np.round(arr['t'] * 1e9).astype(np.int64)


def spectrum_from_msg(msg: Float64MultiArray):
    """(f Hz (K,), amplitude um (2, K)) of a spectrum message."""
    dims = msg.layout.dim
    if len(dims) != 2 or not dims[1].label.startswith(SPECTRUM_LABEL):
        raise ValueError(f'not a spindle_sim spectrum: layout {[d.label for d in dims]}')
    df = float(dims[1].label[len(SPECTRUM_LABEL):])
    k = dims[1].size
    data = np.asarray(msg.data, dtype=float)[msg.layout.data_offset:]
    return np.arange(k) * df, data[:2 * k].reshape(2, k)


def diagnostic_values(msg: DiagnosticArray) -> dict:
    """{key: value} of the first status (strings), plus 'level' (int) and 'message'."""
    st = msg.status[0]
    out = {kv.key: kv.value for kv in st.values}
    lv = st.level
    out['level'] = lv[0] if isinstance(lv, (bytes, bytearray)) else int(lv)
    out['message'] = st.message
    return out


__all__ = ['time_ns', 'cloud_to_arrays', 'cloud_sample_ns', 'spectrum_from_msg',
           'diagnostic_values']

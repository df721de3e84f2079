"""Reading our recordings back with rosbags (another reader than ours), for the tests."""

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class Bag:
    ns: np.ndarray                      # (N,) simulated ns of every displacement sample
    xy: np.ndarray                      # (2, N) m
    log_ns: list                        # log time of each displacement message
    other: dict = field(default_factory=dict)     # topic -> [(log ns, decoded message)]
    counts: dict = field(default_factory=dict)    # topic -> messages
    qos: dict = field(default_factory=dict)       # topic -> offered_qos_profiles (YAML)
    types: dict = field(default_factory=dict)     # topic -> pkg/msg/Type


def read_bag(path) -> Bag:
    from rosbags.highlevel import AnyReader
    ns, xy, logs, bag = [], [], [], Bag(None, None, [])
    with AnyReader([Path(path)]) as r:
        for c in r.connections:
            bag.qos[c.topic] = c.ext.offered_qos_profiles
            bag.types[c.topic] = c.msgtype
        for conn, t, raw in r.messages():
            bag.counts[conn.topic] = bag.counts.get(conn.topic, 0) + 1
            m = r.deserialize(raw, conn.msgtype)
            if conn.topic == '/vibrometer/displacement':
                a = np.frombuffer(bytes(m.data), dtype=[('x', '<f8'), ('y', '<f8'),
                                                        ('t', '<f8')])
                t0 = m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec
                ns.append(t0 + np.round(a['t'] * 1e9).astype(np.int64))
                xy.append(np.stack([a['x'], a['y']]))
                logs.append(t)
            else:
                bag.other.setdefault(conn.topic, []).append((t, m))
    bag.ns = np.concatenate(ns) if ns else np.zeros(0, dtype=np.int64)
    bag.xy = np.concatenate(xy, axis=1) if xy else np.zeros((2, 0))
    bag.log_ns = logs
    return bag

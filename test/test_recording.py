"""Recording the engine's messages: the MCAP sink and the background sink the node uses."""

import errno
import os
import time
from pathlib import Path

import numpy as np
import pytest

from spindle_sim.engine import messages as M
from spindle_sim.engine.sinks import REORDER_NS, BackgroundSink, McapSink, resolve_path
from spindle_sim.interface import TOPICS, Qos
from spindle_sim.io.cdr import Vector3StampedPacker


def _messages():
    """One message of each topic, as the engine builds them (exact CDR)."""
    xy = np.arange(14, dtype=float).reshape(2, 7) * 1e-6
    return {'displacement': M.CloudPacker('spindle_shaft_end', 1e5).pack(3 * 10 ** 9 + 500, xy),
            'decimated': Vector3StampedPacker('spindle_shaft_end').pack(2 * 10 ** 9, 1.5e-6,
                                                                         -4e-6),
            'clock': M.clock(10 ** 9 + 10),
            'spectrum': M.spectrum(np.arange(6.0).reshape(2, 3), 6.1),
            'diagnostics': M.diagnostics(7, 'spindle_sim: spindle', 'sim', M.WARN,
                                         'near a critical speed', [('speed_rpm', 6000.0)])}


def test_background_sink_writes_a_bag_other_readers_read(tmp_path):
    from rosbags.highlevel import AnyReader
    msgs = _messages()
    rec = BackgroundSink(McapSink(resolve_path(str(tmp_path) + os.sep), overwrite=False,
                                  qos={'clock': Qos(1, 'best_effort')}))
    assert rec.path.startswith(str(tmp_path)) and rec.path.endswith('.mcap')
    for k in range(50):
        for j, (key, data) in enumerate(msgs.items()):
            # the node's threads write nearly in order: a few ms back and forth
            rec.write(key, data, 5_000_000 + 1_000_000 * k + (-1) ** j * 3_000_000)
    rec.close()
    assert rec.written == 250 and not rec.error and rec.dropped == 0
    names = {t.key: t.absolute for t in TOPICS if t.key in msgs}
    with AnyReader([Path(rec.path)]) as r:
        counts = {}
        for conn, ts, raw in r.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            key = next(k for k, n in names.items() if n == conn.topic)
            assert bytes(raw) == msgs[key]                   # stored as published
            r.deserialize(raw, conn.msgtype)                  # and rosbags decodes it
        assert counts == {names[k]: 50 for k in msgs}      # (nothing on the others)
        qos = {c.topic: str(c.ext.offered_qos_profiles).lower() for c in r.connections}
        assert 'best_effort' not in qos['/vibrometer/displacement']   # REP 2003: reliable
        assert 'best_effort' in qos['/clock']                          # as offered
    # in the file itself, the messages are in log-time order (a reader without indexes)
    from mcap.reader import make_reader
    with open(rec.path, 'rb') as f:
        times = [m.log_time for _, _, m in make_reader(f).iter_messages(log_time_order=False)]
    assert len(times) == 250 and times == sorted(times)


def test_background_sink_queues_and_counts_only_the_recorded_topics(tmp_path):
    class Inner:                                    # takes whatever it is handed
        names = {'clock': '/clock', 'decimated': '/d'}
        path, written, got = str(tmp_path / 'x'), 0, []

        def write(self, key, data, log_ns):     # (a sink's; the batch path is taken)
            raise AssertionError('write_many expected')

        def write_many(self, items):
            self.got += [k for k, _, _ in items]
            self.written += len(items)

        def close(self):
            pass
    msgs = _messages()
    inner = Inner()
    rec = BackgroundSink(inner)
    for k in range(30):
        for key, data in msgs.items():
            rec.write(key, data, 1_000_000 * (k + 1), wait=True)
    rec.close()
    assert not rec.error, rec.error
    assert sorted(set(inner.got)) == ['clock', 'decimated'] and len(inner.got) == 60
    assert (rec.written, rec.dropped, rec.error) == (60, 0, '')


def test_mcap_sink_records_only_its_topics_under_the_given_names(tmp_path):
    from spindle_sim.io.mcap_reader import BagReader
    path = tmp_path / 'a.mcap'
    with McapSink(str(path), ['clock'], names={'clock': '/ns/clock'}) as sink:
        sink.write('clock', M.clock(5), 5)
        sink.write('displacement', _messages()['displacement'], 5)      # not recorded
    with BagReader(path) as r:
        assert r.topics == {'/ns/clock': 'rosgraph_msgs/msg/Clock'}
    with pytest.raises(OSError):
        McapSink(str(path), overwrite=False)                        # never over a file


def test_unwritable_path_raises_and_write_error_stops_recording(tmp_path):
    with pytest.raises(OSError):
        McapSink('/proc/no/such/dir/x.mcap')
    inner = McapSink(str(tmp_path / 'r.mcap'), ['clock'])
    rec = BackgroundSink(inner)
    rec.write('clock', M.clock(1), 1)
    rec.write('clock', M.clock(2), 2 + REORDER_NS)  # the first is now older than the window
    deadline = time.monotonic() + 5
    while rec.written < 1 and time.monotonic() < deadline:
        time.sleep(0.01)

    def full(*a, **k):
        raise OSError(errno.ENOSPC, 'No space left on device')
    inner._bag.write = inner._bag.write_many = full     # the disk fills up
    rec.write('clock', M.clock(3), 3 + 2 * REORDER_NS)
    while rec.ok() and time.monotonic() < deadline:
        time.sleep(0.01)
    assert 'No space left' in rec.error and not rec.ok()
    rec.write('clock', M.clock(3), 3)               # ignored, no exception
    rec.close()
    assert rec.written == 1
    from spindle_sim.io.mcap_reader import iter_messages
    assert len(list(iter_messages(rec.path))) == 1  # what was written stays readable


def test_resolve_path(tmp_path):
    assert resolve_path(str(tmp_path / 'a.mcap')) == str(tmp_path / 'a.mcap')
    p = resolve_path(str(tmp_path / 'folder'))
    assert p.startswith(str(tmp_path / 'folder')) and p.endswith('.mcap')


def test_resolve_path_never_overwrites(tmp_path):
    p = tmp_path / 'r.mcap'
    p.write_bytes(b'x')
    q = resolve_path(str(p))
    assert q != str(p) and q.endswith('r_1.mcap')
    a = resolve_path(str(tmp_path / 'd') + os.sep)
    open(a, 'wb').close()
    assert resolve_path(str(tmp_path / 'd') + os.sep) != a

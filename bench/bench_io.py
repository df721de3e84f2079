"""Benchmark of the I/O layer: 100 kHz x/y displacement recorded as 10 ms PointCloud2 blocks.

Default: 60 s of data = 6000 messages x 1000 samples (x, y, t as float64: 24 kB each, 144 MB),
encoded with spindle_sim.io.cdr (rosbags) and written with BagWriter (rosbag2-style MCAP), then
read back and decoded to numpy arrays with spindle_sim.io.mcap_reader (mcap). ``--recover``
also times recover() of a copy cut at 90 % with one damaged chunk in the middle, into the same
compression (undamaged chunks copied whole; issue 12: <= 10 s for 100 MB). Prints the figures,
no asserts.

    .venv/bin/python bench/bench_io.py [--seconds 60] [--compression none|zstd|lz4] [--recover]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

from spindle_sim.io import cdr  # noqa: E402
from spindle_sim.io.mcap_reader import BagReader  # noqa: E402
from spindle_sim.io.mcap_writer import QOS_SENSOR_DATA, BagWriter  # noqa: E402
from spindle_sim.io.msgdefs import message_definition  # noqa: E402

FS = 100_000
BLOCK = 1000
TOPIC = '/spindle/displacement'
TYPE = 'sensor_msgs/msg/PointCloud2'


def signal(seconds: float) -> tuple[np.ndarray, np.ndarray]:
    n = int(round(seconds * FS))
    t = np.arange(n) / FS
    rng = np.random.default_rng(1)
    x = 2e-6 * np.sin(2 * np.pi * 200.0 * t) + 1e-8 * rng.standard_normal(n)
    y = 2e-6 * np.cos(2 * np.pi * 200.0 * t) + 1e-8 * rng.standard_normal(n)
    return x, y


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--seconds', type=float, default=60.0)
    ap.add_argument('--compression', default='none', choices=['none', 'zstd', 'lz4'])
    ap.add_argument('--recover', action='store_true', help='also time recover() of a cut copy')
    args = ap.parse_args(argv)
    x, y = signal(args.seconds)
    nmsg = x.size // BLOCK
    t_block = np.arange(BLOCK) / FS
    period_ns = BLOCK * 1_000_000_000 // FS
    print(f'{args.seconds:g} s of {FS / 1e3:g} kHz x/y: {nmsg} PointCloud2 messages x {BLOCK} '
          f'samples, compression {args.compression}')

    # encode only
    t0 = time.perf_counter()
    size = 0
    for k in range(nmsg):
        s = slice(k * BLOCK, (k + 1) * BLOCK)
        size += len(cdr.encode(TYPE, cdr.displacement_cloud(k * period_ns, x[s], y[s], t_block,
                                                            frame_id='probe')))
    enc = time.perf_counter() - t0
    mb = size / 1e6
    print(f'  encode only          {enc:7.3f} s  {mb / enc:8.1f} MB/s  '
          f'{1e6 * enc / nmsg:6.1f} us/msg  ({mb:.1f} MB of CDR)')

    # reference: mcap-ros2-support's dynamic encoder on a few messages
    from mcap_ros2._dynamic import serialize_dynamic
    ref = serialize_dynamic(TYPE, message_definition(TYPE))[TYPE]
    few = min(200, nmsg)
    msg0 = cdr.displacement_cloud(0, x[:BLOCK], y[:BLOCK], t_block, frame_id='probe')
    plain = {'header': {'stamp': {'sec': 0, 'nanosec': 0}, 'frame_id': 'probe'}, 'height': 1,
             'width': BLOCK, 'fields': [vars(f) for f in msg0.fields], 'is_bigendian': False,
             'point_step': 24, 'row_step': 24 * BLOCK, 'data': msg0.data.tobytes(),
             'is_dense': True}
    t0 = time.perf_counter()
    for _ in range(few):
        ref(plain)
    ref_us = 1e6 * (time.perf_counter() - t0) / few
    print(f'  (mcap-ros2-support encoder, bytes payload: {ref_us:.1f} us/msg)')

    with tempfile.TemporaryDirectory(prefix='bench_io_') as tmp:
        path = os.path.join(tmp, 'bench.mcap')
        t0 = time.perf_counter()
        with BagWriter(path, compression=args.compression) as w:
            w.add_topic(TOPIC, TYPE, QOS_SENSOR_DATA)
            for k in range(nmsg):
                s = slice(k * BLOCK, (k + 1) * BLOCK)
                w.write_msg(TOPIC, cdr.displacement_cloud(k * period_ns, x[s], y[s], t_block,
                                                          frame_id='probe'))
        wr = time.perf_counter() - t0
        fsize = os.path.getsize(path) / 1e6
        print(f'  encode + write       {wr:7.3f} s  {mb / wr:8.1f} MB/s  '
              f'{1e6 * wr / nmsg:6.1f} us/msg  (file {fsize:.1f} MB, {w.chunk_count} chunks)')
        print(f'  real-time factor     {args.seconds / wr:7.1f} x')

        t0 = time.perf_counter()
        n = 0
        total = 0.0
        with BagReader(path) as r:
            for m in r.messages(TOPIC):
                a = cdr.cloud_arrays(m.value)
                total += float(a['x'][0])
                n += a['x'].size
        rd = time.perf_counter() - t0
        assert n == nmsg * BLOCK
        print(f'  read + decode        {rd:7.3f} s  {mb / rd:8.1f} MB/s  '
              f'{1e6 * rd / nmsg:6.1f} us/msg  ({n} samples back as numpy arrays)')

        if args.recover:
            from spindle_sim.io.recover import recover
            cut = os.path.join(tmp, 'cut.mcap')
            with open(path, 'rb') as src:
                data = bytearray(src.read(int(os.path.getsize(path) * 0.9)))
            data[len(data) // 2] ^= 0xFF  # one damaged chunk in the middle
            with open(cut, 'wb') as dst:
                dst.write(data)
            t0 = time.perf_counter()
            res = recover(cut, os.path.join(tmp, 'fixed.mcap'), compression=args.compression)
            rc = time.perf_counter() - t0
            print(f'  recover (cut at 90%, one damaged chunk) {rc:7.3f} s for '
                  f'{len(data) / 1e6:.0f} MB: {res.messages} messages kept of {nmsg}, '
                  f'{len(res.skipped_chunks)} chunk skipped ({res.skipped_messages}), '
                  f'{res.chunks_copied} of {res.chunks_read} copied whole  [<= 10 s for 100 MB]')
    return 0


if __name__ == '__main__':
    sys.exit(main())

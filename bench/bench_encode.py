"""Encode cost of the messages the simulator records (issue 12: before/after moving the CDR
codec onto rosbags). Prints microseconds per message for ``cdr.encode`` of each type and for
the engine's builders (the node calls them at 100-1000 Hz); no asserts.

    .venv/bin/python bench/bench_encode.py [--repeat 3]
"""

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

from spindle_sim.engine import messages as M  # noqa: E402
from spindle_sim.io import cdr  # noqa: E402


def per_call(fn, n):
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return 1e6 * (time.perf_counter() - t0) / n


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--repeat', type=int, default=3)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    x = rng.normal(size=1000) * 1e-6
    cloud = cdr.displacement_cloud(5 * 10 ** 9, x, -x, sample_rate=1e5, frame_id='probe')
    v3 = cdr.Vector3Stamped(cdr.Header(cdr.Time(1, 2), 'spindle_shaft_end'),
                            cdr.Vector3(1.0, 2.0, 0.0))
    spec = cdr.spectrum_array(rng.random(2049))
    kvs = [cdr.KeyValue(f'k{i}', '1.5') for i in range(12)]
    diag = cdr.DiagnosticArray(cdr.Header(cdr.Time(1, 2), ''), [cdr.DiagnosticStatus(
        1, 'spindle_sim: spindle', 'ok', 'sim', kvs)])
    clock = cdr.Clock(cdr.Time(3, 4))
    packer = cdr.Vector3StampedPacker('spindle_shaft_end')
    cp = M.CloudPacker('spindle_shaft_end', 1e5)
    xy = np.vstack([x, -x])
    amp = rng.random((2, 1025))
    values = [(f'k{i}', 1.5) for i in range(12)]
    cases = [
        ('encode PointCloud2 (1000 points)', lambda: cdr.encode(None, cloud), 5000),
        ('encode Vector3Stamped', lambda: cdr.encode(None, v3), 20000),
        ('encode Float64MultiArray (2049)', lambda: cdr.encode(None, spec), 5000),
        ('encode DiagnosticArray (12 values)', lambda: cdr.encode(None, diag), 5000),
        ('encode Clock', lambda: cdr.encode(None, clock), 20000),
        ('decode PointCloud2 (1000 points)',
         lambda b=cdr.encode(None, cloud): cdr.decode('sensor_msgs/msg/PointCloud2', b), 5000),
        ('Vector3StampedPacker.pack (node, 1000/s)', lambda: packer.pack(123456789, 1.0, 2.0),
         50000),
        ('CloudPacker.pack (node, 100/s)', lambda: cp.pack(123456789, xy), 5000),
        ('messages.clock (node, 100/s)', lambda: M.clock(123456789), 20000),
        ('messages.spectrum (2 x 1025)', lambda: M.spectrum(amp, 6.1), 5000),
        ('messages.diagnostics (12 values)',
         lambda: M.diagnostics(7, 'n', 'h', 1, 'text', values), 5000),
    ]
    for name, fn, n in cases:
        fn()
        best = min(per_call(fn, n) for _ in range(args.repeat))
        print(f'  {name:44s} {best:8.2f} us')
    return 0


if __name__ == '__main__':
    sys.exit(main())

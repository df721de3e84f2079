"""CSV import of a recorder export (issue 12): ``import_csv`` of 200k rows of a HIOKI-style file
against ``np.loadtxt`` of the same numeric body; prints the times and their ratio (target
<= 2x), no asserts.

    .venv/bin/python bench/bench_csv.py [--rows 200000]
"""

import argparse
import os
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

from spindle_sim.io.csv_import import import_csv  # noqa: E402

HEAD = ('"File name","WAVE0001.CSV","V1.00"\n"Title comment","spindle run 3"\n'
        '"CH","CH1","CH2","CH3"\n"Range","500mV","500mV","2V"\n'
        '"Time","CH1[V]","CH2[V]","CH3[V]"\n')


def best(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--rows', type=int, default=200_000)
    ap.add_argument('--repeat', type=int, default=3)
    args = ap.parse_args()
    n = args.rows
    t = np.arange(n) / 1e5
    rng = np.random.default_rng(0)
    x, y = 0.06 * np.sin(2 * np.pi * 100 * t), 0.04 * np.cos(2 * np.pi * 100 * t)
    body = ''.join(f'{a:.9E},{b: .5E},{c: .5E},{d: .5E},\n'
                   for a, b, c, d in zip(t, x, y, rng.normal(size=n) * 0.01))
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, 'WAVE.CSV')
        with open(path, 'w') as f:
            f.write(HEAD + body)
        ref = best(lambda: np.loadtxt(path, delimiter=',', skiprows=5, usecols=(0, 1, 2)),
                   args.repeat)
        ours = best(lambda: import_csv(path, scale_um_per_v=50.0), args.repeat)
    print(f'CSV of {n} rows ({len(body) / 1e6:.1f} MB):'
          f' np.loadtxt {1e3 * ref:.0f} ms, import_csv {1e3 * ours:.0f} ms, '
          f'ratio {ours / ref:.2f}  [<= 2]')
    return 0


if __name__ == '__main__':
    sys.exit(main())

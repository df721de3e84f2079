"""Wall time of ``spindle-sim fig22`` with the flexible rotor's two integrators, in one run.

The default Fig. 22 run (20 speeds 1000-20000 rpm, the rig's fits, 0.4 s each through the engine
the node runs), once with ``--integrator rk4`` (before: the flexible rotor's integrator until
the exponential one) and once with the default (exponential), in process, alternated
``--repeat`` times; prints the wall times, their ratio and the largest difference of the two
curves (0-peak amplitude about the mean and 1X per direction, relative to the largest value).

BLAS runs on one thread, as in the ``spindle-sim`` program (:func:`spindle_sim.one_blas_thread`;
set OPENBLAS_NUM_THREADS to measure another choice).

    .venv/bin/python bench/bench_fig22.py [--repeat 1] [--count 20]
"""

import argparse
import contextlib
import io
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from spindle_sim import one_blas_thread  # noqa: E402

one_blas_thread()          # before numpy: BLAS on one thread, as the program runs
from spindle_sim.cli import main  # noqa: E402

KEYS = ('zero_peak_x_um', 'zero_peak_y_um', 'amplitude_1x_x_um', 'amplitude_1x_y_um')


def run(integrator, count):
    buf = io.StringIO()
    t = time.perf_counter()
    with contextlib.redirect_stdout(buf):
        code = main(['fig22', '--json', '--integrator', integrator, '--speed-rpm', '1000',
                     '20000', str(count)])
    wall = time.perf_counter() - t
    assert code == 0
    return wall, json.loads(buf.getvalue())['speeds']


def main_(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--repeat', type=int, default=1)
    p.add_argument('--count', type=int, default=20, help='speeds (20, as fig22)')
    a = p.parse_args(argv)
    run('auto', 2)                                   # imports, caches
    best = {'rk4': float('inf'), 'auto': float('inf')}
    rows = {}
    for _ in range(a.repeat):
        for integ in ('rk4', 'auto'):
            wall, rows[integ] = run(integ, a.count)
            best[integ] = min(best[integ], wall)
    top = max(max(r[k] for k in KEYS) for r in rows['rk4'])
    diff = max(abs(r[k] - s[k]) for r, s in zip(rows['rk4'], rows['auto']) for k in KEYS)
    print(f'spindle-sim fig22, {a.count} speeds, flexible rotor (best of {a.repeat})')
    print(f'  --integrator rk4 (before)          {best["rk4"]:7.1f} s')
    print(f'  default, exponential (after)       {best["auto"]:7.1f} s  '
          f'({best["rk4"] / best["auto"]:.2f}x faster)')
    print(f'  largest difference of the curves   {diff:.4f} um ({diff / top:.2e} of the largest '
          f'value, {top:.3f} um)')
    return 0


if __name__ == '__main__':
    sys.exit(main_())

"""Benchmark of scenarios with a bearing defect (issue 22): a 60 s scenario at 12000 rpm with an
outer-race defect from 1 s on, end to end (``spindle-sim simulate --scenario ... --out``, a
process each), against the same scenario without the defect, in one run, alternating. Prints
the wall times and their ratio [target: the defect does not make the run much slower, <= 1.3],
and the envelope analysis of the defect run (BPFO found) [BPFO within 1 %].
``--seconds`` shortens the scenario (default 60), ``--repeat`` the pairs (default 2),
``--integrator`` picks the flexible rotor's integrator (default: its own, exponential; given
twice, e.g. ``--integrator exponential --integrator rk4``, both in the same run, alternating,
with their ratio)."""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
CLI = [sys.executable, '-m', 'spindle_sim.cli']

SCENARIO = """\
name: bench-{what}
duration_s: {seconds}
parameters:
  speed_rpm: 12000.0
steps:
{steps}
"""
DEFECT = """  - at_s: 1.0
    defect: {bearing: 7009C, location: outer, depth_um: 5.0, width_mm: 1.0}
"""


def run(path: Path, out: Path, integrator: str = 'auto') -> float:
    t0 = time.perf_counter()
    subprocess.run(CLI + ['simulate', '--interference-um', '2', '--scenario', str(path),
                          '--out', str(out), '--force', '--integrator', integrator],
                   check=True, cwd=HERE.parent, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--seconds', type=float, default=60.0)
    ap.add_argument('--repeat', type=int, default=2)
    ap.add_argument('--integrator', action='append', choices=('auto', 'exponential', 'rk4'))
    args = ap.parse_args()
    integrators = args.integrator or ['auto']
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        paths = {}
        for what, steps in (('defect', DEFECT), ('plain', '  - at_s: 1.0\n    unbalance: '
                                                          '{add_gmm: 0.0}\n')):
            paths[what] = tmp / f'{what}.yaml'
            paths[what].write_text(SCENARIO.format(what=what, seconds=args.seconds,
                                                   steps=steps))
        times = {(i, w): [] for i in integrators for w in ('plain', 'defect')}
        for _ in range(args.repeat):
            for integ in integrators:
                for what in ('plain', 'defect'):
                    times[integ, what].append(run(paths[what], tmp / f'{what}-{integ}.mcap',
                                                  integ))
        best = {k: min(v) for k, v in times.items()}
        print(f'scenario of {args.seconds:g} s at 100 kHz, flexible rotor, end to end '
              f'(best of {args.repeat}):')
        for integ in integrators:
            name = 'exponential (default)' if integ == 'auto' else integ
            plain, defect = best[integ, 'plain'], best[integ, 'defect']
            print(f'  {name}: without the defect {plain:.2f} s '
                  f'({args.seconds / plain:.2f}x real time), with the outer-race defect '
                  f'{defect:.2f} s ({args.seconds / defect:.2f}x real time)')
            print(f'  {name}: ratio defect / plain: {defect / plain:.3f} [<= 1.3]')
        if len(integrators) > 1:
            a, b = integrators[:2]
            for what in ('plain', 'defect'):
                print(f'  {what}: {a} / {b} wall time {best[a, what] / best[b, what]:.3f}')
        # (the first integrator's recording)
        res = subprocess.run(CLI + ['analyze', str(tmp / f'defect-{integrators[0]}.mcap'),
                                    '--envelope',
                                    '--t-start-s', '2', '--duration-s', '8', '--json'],
                             check=True, cwd=HERE.parent, capture_output=True, text=True)
        out = json.loads(res.stdout)['files'][0]
        bpfo = out['defect_frequencies_hz']['BPFO 7009C']
        m = [x for x in out['matches'] if x['name'] == 'BPFO 7009C']
        if m:
            print(f'  envelope: BPFO {bpfo:.2f} Hz, found {m[0]["found_hz"]:.2f} Hz '
                  f'({m[0]["error_pct"]:+.3f} %, {m[0]["height_db"]:.1f} dB) [within 1 %]')
        else:
            print(f'  envelope: BPFO {bpfo:.2f} Hz NOT found [within 1 %]')
    return 0


if __name__ == '__main__':
    os.environ.setdefault('MPLBACKEND', 'Agg')
    sys.exit(main())

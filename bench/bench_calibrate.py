"""Wall time of the synthetic calibrations (test/test_calibrate_fits.py's and
test/test_calibrate.py's cases), and their scaling.

First, the two-parameter identification of the fits: records at C0 7 um, 35 g mm (3000, 5000,
7000 rpm; 9000 rpm, non-periodic, left out by the fit), ``calibrate --fit
clearance_um,unbalance_gmm`` with the global stage (Latin hypercube over the bounds, then local
least squares), 2 worker threads. Printed: its wall time as a multiple of one model run (one
record simulated and analysed, 1 thread, timed here in the same process; target <= 200 runs'
worth) and of one evaluation (every fitted record once), the model runs it made, the recovered
values.

Then:
Records of the node's vibrometer (noise on, seeded) from a model with unbalance 35 g mm, phase
40 deg, loss factor 0.02, 0.6 s each; ``spindle-sim calibrate`` of the three from the model's
defaults with the default (flexible) rotor, 5000 and 6000 rpm held out. Printed: wall time
(target <= 60 s), model runs, seconds per run, the recovered values, the hold-outs' prediction
errors (amplitudes in %, 1X phases in deg); then the same with 1 worker thread instead of 2,
with all 5 speeds fitted (none held out), and the first case again with ``--integrator rk4``
(the flexible rotor's integrator before the exponential one: before / after), as ratios to the
first run.

BLAS runs on one thread, as in the ``spindle-sim`` program (:func:`spindle_sim.one_blas_thread`;
set OPENBLAS_NUM_THREADS to measure another choice).

    .venv/bin/python bench/bench_calibrate.py [--fits-only]
"""

import contextlib
import io
import json
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from spindle_sim import one_blas_thread  # noqa: E402

one_blas_thread()          # before numpy: BLAS on one thread, as the program runs
from spindle_sim.cli import main  # noqa: E402
from spindle_sim.core.params import GMM, config_dir  # noqa: E402

FIT = 'unbalance_gmm,unbalance_phase_deg,damping_loss_factor'


def quiet(argv):
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(argv)
    assert code == 0, argv
    return buf.getvalue()


def calibrate(d, speeds, workers, holdout=(), integrator='auto'):
    t = time.perf_counter()
    hold = ['--holdout-speeds', *map(str, holdout)] if holdout else []
    out = json.loads(quiet(['calibrate', *[str(d / f'r{n}.mcap') for n in speeds + holdout],
                            '--fit', FIT, *hold, '--output',
                            str(d / f'out-{len(speeds)}-{workers}-{integrator}'), '--json',
                            '--no-progress', '--workers', str(workers),
                            '--integrator', integrator]))
    return time.perf_counter() - t, out


def holdout_lines(rows):
    """The hold-out prediction errors, per speed and feature, and the largest of each kind."""
    out = []
    for r in rows:
        err = (f'{r["error"]:+.3f} deg' if r['unit'] == 'deg' else
               f'{r["pct_error"]:+.3f} %')
        out.append(f'  held out {r["speed_rpm"]:g} rpm {r["feature"]} {r["axis"]}: measured '
                   f'{r["measured"]:.4g} {r["unit"]}, error {err}')
    amp = [r for r in rows if r['unit'] == 'um']
    big = [abs(r['pct_error']) for r in amp if r['measured'] > 0.1]
    small = [abs(r['pct_error']) for r in amp if r['measured'] <= 0.1]
    ph = [abs(r['error']) for r in rows if r['unit'] == 'deg']
    out.append(f'  hold-outs, largest errors: amplitudes above 0.1 um {max(big, default=0):.3f} %'
               f', below {max(small, default=0):.3f} %; 1X phases {max(ph, default=0):.3f} deg')
    return out


def one_run_seconds(d, path, repeats=3):
    """Seconds of one model run: one record's features simulated once (1 thread), the best of
    ``repeats`` (the machine is shared)."""
    from spindle_sim.features.calibrate import compute as C
    from spindle_sim.core.params import load_model, validate_inputs
    from spindle_sim.core.rotor import rotor_model
    from spindle_sim.engine import headless as H
    from spindle_sim.engine import settings as S
    m = load_model(d / 'truth.yaml')
    vib = S.vibrometer_config(H.values_for(m))
    rotor = rotor_model('flexible', m)
    sim = C.Simulator(rotor, rotor.station(None), vib, transient=0.3, workers=1)
    t = C.Target('one', validate_inputs(5000, 7, 10), {('amplitude_1x', 'x'): 1e-6,
                                                        ('amplitude_2x', 'x'): 1e-6},
                 duration=0.3)
    best = float('inf')
    for _ in range(repeats):
        t0 = time.perf_counter()
        sim.features(m, vib, [t])
        best = min(best, time.perf_counter() - t0)
    return best


def fits_identification(d) -> None:
    speeds = (3000, 5000, 7000, 9000)
    for n in speeds:
        quiet(['simulate', '--config', str(d / 'truth.yaml'), '--speed-rpm', str(n),
               '--clearance-um', '7', '--interference-um', '10', '--duration-s', '0.6',
               '--out', str(d / f'c7_{n}.mcap'), '--json'])
    run = one_run_seconds(d, d / 'c7_5000.mcap')
    t = time.perf_counter()
    out = json.loads(quiet(['calibrate', *[str(d / f'c7_{n}.mcap') for n in speeds], '--fit',
                            'clearance_um,unbalance_gmm', '--bounds', 'clearance_um=0:16',
                            '--output', str(d / 'fits'), '--json', '--no-progress',
                            '--workers', '2']))
    wall = time.perf_counter() - t
    f = {k: round(v['value'], 4) for k, v in out['fitted'].items()}
    per_eval = out['seconds_per_evaluation']
    print(f'two-parameter fit (clearance_um, unbalance_gmm; truth 7 um, 35 g mm), 2 workers: '
          f'{wall:.1f} s = {wall / run:.0f} model runs of {run:.3f} s (target <= 200: '
          f'{"ok" if wall / run <= 200 else "MISSED"}) = {wall / per_eval:.0f} evaluations of '
          f'{per_eval:.2f} s; {out["model_runs"]} evaluations made (global stage '
          f'{out["global_stage"]["samples"]}), {len(out["records"]) - len(out["left_out"])} '
          f'records fitted, {len(out["left_out"])} left out; verdict {out["verdict"]}; '
          f'fitted {f}')


def main_() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        cfg = yaml.safe_load((config_dir() / 'spindle_model.yaml').read_text())
        cfg['spindle']['unbalance'] = 35 * GMM
        (d / 'truth.yaml').write_text(yaml.safe_dump(cfg))
        fits_identification(d)
        if '--fits-only' in sys.argv:
            return 0
        cfg['spindle']['unbalance_phase_deg'] = 40.0
        cfg['damping']['inner_loss_factor'] = 0.02
        (d / 'truth.yaml').write_text(yaml.safe_dump(cfg))
        speeds = (4000, 7500, 9000, 5000, 6000)
        for n in speeds:
            quiet(['simulate', '--config', str(d / 'truth.yaml'), '--speed-rpm', str(n),
                   '--clearance-um', '4', '--interference-um', '10', '--duration-s', '0.6',
                   '--out', str(d / f'r{n}.mcap'), '--json'])
        runs = [(speeds[:3], 2, speeds[3:], 'auto'), (speeds[:3], 1, speeds[3:], 'auto'),
                (speeds, 2, (), 'auto'), (speeds[:3], 2, speeds[3:], 'rk4')]
        base = None
        for sp, w, held, integ in runs:
            wall, out = calibrate(d, sp, w, held, integ)
            base = base or wall
            f = {k: round(v['value'], 4) for k, v in out['fitted'].items()}
            print(f'{len(sp)} speeds, {w} worker(s), integrator {integ}: {wall:6.1f} s '
                  f'({wall / base:.2f} x the first), {out["model_runs"]} model runs of '
                  f'{out["seconds_per_evaluation"]:.2f} s; fitted {f}' + (
                      '   (target <= 60 s: ' f'{"ok" if wall <= 60 else "MISSED"})'
                      if wall == base else ''))
            if held and wall == base:
                print('\n'.join(holdout_lines(out['holdout'])))
    return 0


if __name__ == '__main__':
    sys.exit(main_())

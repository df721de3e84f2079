"""``spindle-sim calibrate``: fit unbalance, damping, temperatures, runout or the bearing fits to
measured records and critical speeds, predict the held-out ones, write a calibrated model (compute
in :mod:`spindle_sim.features.calibrate.compute`).

Exit status: 0 the model fits (or is fitted exactly, or the ranges give a set), 3 it does not fit
the data or a measured value is out of its reach (the output folder is written all the same), 2
bad input or a fit that cannot be done (no output), 1 a file error."""

from __future__ import annotations

import sys

from ...core import DEFAULT_ROTOR
from ...cli.flags import json_arg, rotor_args

PARAM_NAMES = ('unbalance_gmm', 'unbalance_phase_deg', 'damping_loss_factor',
               'pedestal_damping', 'temperature_scale', 'runout_um', 'clearance_um',
               'interference_um')   # calibration.PARAMS
FEATURE_NAMES = ('amplitude_1x', 'phase_1x', 'amplitude_2x', 'zero_peak', 'max_amplitude',
                 'p2p')
EXIT_DOES_NOT_FIT = 3               # calibration.EXIT_DOES_NOT_FIT


def add_parsers(sub) -> None:
    import argparse
    p = sub.add_parser(
        'calibrate', help='fit unbalance, damping, temperatures, runout or the fits to '
                          'measured data and critical speeds',
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description='Fit the parameters named in --fit to the features (1X amplitude and '
                    'phase, 2X, 0-peak, max amplitude, p-p;\nper direction and speed) of '
                    'measured records and to critical speeds (--critical-speeds-rpm),\nevery '
                    "other parameter fixed at the model's value: a global stage over the "
                    'bounds, then least squares;\npredict the records held out; write the '
                    'fitted values with confidence intervals, the residuals,\noverlays and a '
                    'calibrated model YAML into --output.',
        epilog='exit status: 0 the model fits (or is fitted exactly: as many features as '
               'parameters; or\n  critical ranges alone give a set of values), 3 the model '
               'does not fit the data (reduced\n  chi-square or the largest residual beyond '
               'the error model, a critical range missed) or a\n  measured value is out of '
               'its reach within the bounds: --output is written, no interval;\n  2 bad '
               'input or a fit that cannot be done; 1 a file error.')
    p.add_argument('files', nargs='*', metavar='MEASURED',
                   help='records analyze reads (our MCAP, CSV from a data recorder) or a CSV '
                        'table with speed_rpm and any of amplitude_1x_um, phase_1x_deg, '
                        'amplitude_2x_um, max_amplitude_um, p2p_um (suffix _x / _y for one '
                        'direction, none for the larger); optional with critical speeds')
    p.add_argument('--fit', required=True, metavar='NAME[,NAME...]',
                   help=f'parameters to fit: {", ".join(PARAM_NAMES)} (pedestal_damping: '
                        'beta_b in us; clearance_um radial, interference_um diametral, '
                        "bounded by the model file's tolerance classes)")
    p.add_argument('--bounds', action='append', default=[], metavar='NAME=LO:HI',
                   help='narrow the bounds of a fitted parameter (default: its validator '
                        "range; for the fits the model file's tolerance classes)")
    p.add_argument('--critical-speeds-rpm', nargs='+', default=(), metavar='[ORDER:]LO-HI',
                   help="critical speeds as ranges: the model's k-th crossing of the 1X line "
                        '(default order) or of the 2X line (2X:LO-HI) lies in LO-HI rpm; zero '
                        'residual inside, the distance outside scaled by the width')
    p.add_argument('--critical-speeds-from', metavar='CSV[:COLUMN]', default=None,
                   help='critical speeds located in an amplitude-vs-speed table (its local '
                        'maxima, +- half the speed spacing, as 1X crossings)')
    p.add_argument('--global-samples', type=int, default=None, metavar='N',
                   help='points of the global stage (Latin hypercube over the bounds, run in '
                        'parallel) before the least squares (default 4 + 4 per parameter; '
                        '0: none)')
    p.add_argument('--output', required=True, metavar='DIR',
                   help='folder for calibration.json, calibrated_model.yaml, '
                        'calibrated_params.yaml and the PNGs (written whole or not at all)')
    p.add_argument('--force', action='store_true', help='replace an existing --output folder')
    p.add_argument('--holdout-speeds', type=float, nargs='+', default=(), metavar='RPM',
                   help='records at these speeds are not fitted to but predicted')
    p.add_argument('--initial', action='append', default=[], metavar='NAME=VALUE',
                   help="start value of a fitted parameter (default: the model's)")
    p.add_argument('--features', default=None, metavar='NAME[,NAME...]',
                   help=f'features of records to fit ({", ".join(FEATURE_NAMES)}; default: '
                        'amplitude_1x, amplitude_2x, and phase_1x when unbalance_phase_deg is '
                        'fitted: max_amplitude and p2p carry the vibrometer noise in their '
                        'extremes); a table gives its own columns')
    p.add_argument('--speed-rpm', type=float, nargs='+', default=None, metavar='RPM',
                   help='speed of each record, or one for all (default: from the recording)')
    p.add_argument('--clearance-um', type=float, default=None, metavar='UM',
                   help='clearance fit of records that do not carry it (our MCAP does) and of '
                        "the Campbell diagram (default: the model file's, if it has one)")
    p.add_argument('--interference-um', type=float, default=None, metavar='UM',
                   help='interference fit of records that do not carry it (our MCAP does) and '
                        "of the Campbell diagram (default: the model file's, if it has one)")
    p.add_argument('--t-start-s', type=float, default=0.3, metavar='S',
                   help='transient skipped at the start of each record (0.3)')
    p.add_argument('--duration-s', type=float, default=None, metavar='S',
                   help='analysed length after it (default: to the end of the record)')
    p.add_argument('--filter-window', type=int, default=5,
                   help="median-averaging filter window, as analyze's (5)")
    p.add_argument('--config', metavar='YAML', default=None,
                   help='spindle model data the fit starts from (default: the packaged one)')
    p.add_argument('--params-file', metavar='YAML', default=None,
                   help="the node's parameters of the records (vibrometer settings, "
                        'unbalance_gmm, preload_n, temperature_scale: the start; model_config '
                        'when no --config)')
    p.add_argument('--workers', type=int, default=None,
                   help='records simulated in parallel threads per evaluation (default: cores)')
    p.add_argument('--scheduler', metavar='tcp://HOST:PORT', default=None,
                   help='a running Dask scheduler: one task per record and evaluation')
    p.add_argument('--max-evaluations', type=int, default=200,
                   help='model runs (every fitted record simulated once; the Jacobian '
                        'takes one per fitted parameter) allowed to the fit before giving up '
                        '(200); the progress bar counts them')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    rotor_args(p, DEFAULT_ROTOR)
    json_arg(p)
    p.set_defaults(func=cmd_calibrate)


def _names(text, allowed, flag):
    names = [n.strip() for n in str(text).split(',') if n.strip()]
    bad = [n for n in names if n not in allowed]
    if bad or not names:
        raise ValueError(f'{flag} {text!r}: allowed {", ".join(allowed)}')
    return names


def _initial(items):
    out = {}
    for it in items:
        name, sep, value = it.partition('=')
        if not sep or name not in PARAM_NAMES:
            raise ValueError(f'--initial {it!r}: give NAME=VALUE, NAME one of '
                             f'{", ".join(PARAM_NAMES)}')
        try:
            out[name] = float(value)
        except ValueError:
            raise ValueError(f'--initial {it!r}: {value!r} is not a number') from None
    return out


def _bounds(items, fit):
    out = {}
    for it in items:
        name, sep, rng = it.partition('=')
        lo, colon, hi = rng.partition(':')
        try:
            if not sep or not colon:
                raise ValueError
            out[name] = (float(lo), float(hi))
        except ValueError:
            raise ValueError(f'--bounds {it!r}: give NAME=LO:HI') from None
        if name not in fit:
            raise ValueError(f'--bounds {it!r}: {name} is not fitted (--fit {",".join(fit)})')
    return out


def _recorded(path):
    """(speed_rpm, clearance_um, interference_um) our recording wrote into /diagnostics."""
    from ...io.mcap_reader import iter_messages
    got = {}
    try:
        for _, _, _, msg in iter_messages(path, topics=['/diagnostics']):
            for status in msg.status:
                for kv in status.values:
                    if kv.key in ('speed_rpm', 'clearance_um', 'interference_um'):
                        got.setdefault(kv.key, float(kv.value))
            if len(got) == 3:
                break
    except (ValueError, OSError):
        return {}
    return got


def _is_table(path):
    if path.endswith('.mcap'):
        return False
    with open(path, encoding='utf-8', errors='replace') as f:
        head = f.readline()
    return 'speed_rpm' in [c.strip() for c in head.split(',')]


def _targets(args, fit, nominal=None):
    from pathlib import Path

    from . import compute as C
    from ...core.params import check_range, validate_inputs
    from ...io.csv_import import import_csv, import_mcap
    wanted = (_names(args.features, FEATURE_NAMES, '--features') if args.features else
              ['amplitude_1x', 'amplitude_2x'] + (['phase_1x'] if 'unbalance_phase_deg' in fit
                                                  else []))
    speeds = list(args.speed_rpm or [])
    if len(speeds) not in (0, 1, len(args.files)):
        raise ValueError(f'--speed-rpm: {len(speeds)} values for {len(args.files)} records')
    check_range('t_start_s', args.t_start_s, 0.0, 3600.0, 's')
    if args.duration_s is not None:
        check_range('duration_s', args.duration_s, 1e-3, 3600.0, 's')

    nominal = nominal or {}

    def op(n, c=None, i=None):
        c = args.clearance_um if c is None else c
        i = args.interference_um if i is None else i
        c = nominal.get('clearance_um') if c is None else c
        i = nominal.get('interference_um') if i is None else i
        missing = [f for f, v in (('--clearance-um', c), ('--interference-um', i)) if v is None]
        if missing:
            raise ValueError(f'the operating point needs {" and ".join(missing)} (neither the '
                             'record nor the model file carries it)')
        return validate_inputs(n, c, i)

    out = []
    for k, path in enumerate(args.files):
        if not Path(path).is_file():
            raise FileNotFoundError(2, 'no such file', path)
        given = speeds[k] if len(speeds) == len(args.files) else (speeds[0] if speeds else None)
        if _is_table(path):
            out += C.table_targets(path, lambda n: op(n), args.filter_window)
            continue
        rec = _recorded(path) if path.endswith('.mcap') else {}
        series = import_mcap(path) if path.endswith('.mcap') else import_csv(path)
        n = given if given is not None else rec.get('speed_rpm')
        if n is None:
            raise ValueError(f'{path}: no speed in the record: give --speed-rpm')
        o = op(n, rec.get('clearance_um'), rec.get('interference_um'))
        referenced = bool(rec) and abs(series.time[0] * series.sample_rate - 1.0) < 1e-6
        if 'phase_1x' in wanted and not referenced:
            raise ValueError(f"{path}: phase_1x needs a record whose time is the shaft angle's "
                             '(our MCAP from t = 0), or a table with phase_1x_deg_x / _y')
        out.append(C.record_target(path, series, o, referenced, args.t_start_s, args.duration_s,
                                   args.filter_window, wanted))
    for t in out:
        t.holdout = any(abs(t.speed_rpm - h) <= 0.5 for h in args.holdout_speeds)
    unknown = [h for h in args.holdout_speeds if not any(abs(t.speed_rpm - h) <= 0.5
                                                          for t in out)] if out else []
    if unknown:
        raise ValueError(f'--holdout-speeds {unknown[0]:g}: no record at that speed (records at '
                         + ', '.join(f'{t.speed_rpm:g}' for t in out) + ' rpm)')
    return out


def cmd_calibrate(args) -> int:
    import os
    import shutil
    import time
    from pathlib import Path

    from . import compute as C
    from ...core.params import check_range, load_model
    from ...engine import headless as H
    from ...engine import settings as S
    fit = _names(args.fit, PARAM_NAMES, '--fit')
    initial = _initial(args.initial)
    bounds = _bounds(args.bounds, fit)
    critical = C.parse_critical(args.critical_speeds_rpm)
    if args.critical_speeds_from:
        path, _, col = args.critical_speeds_from.partition(':')
        if not Path(path).is_file():
            raise FileNotFoundError(2, 'no such file', path)
        critical += C.table_peaks(path, col or None)
    if not args.files and not critical:
        raise ValueError('calibrate needs measured records (MEASURED...) or critical speeds '
                         '(--critical-speeds-rpm, --critical-speeds-from)')
    if args.global_samples is not None:
        check_range('global_samples', args.global_samples, 0, 1000, '')
    out_dir = Path(args.output)
    if out_dir.exists() and not args.force:
        raise ValueError(f'--output {out_dir}: exists; give --force to replace it')
    if args.workers is not None:
        check_range('workers', args.workers, 1, 256, '')
    from ..simulate.cli import _model_path
    base = load_model(_model_path(args))
    values = H.values_for(base, **(H.params_file_values(args.params_file)
                                    if args.params_file else {}))
    # the model that made the records, as the node builds it (S.model_for): the params file's
    # unbalance_gmm and preload_n; its temperature_scale is the fit's start value (relative to
    # the model file's temperatures), applied by the fit
    model = S.model_for(base, dict(values, temperature_scale=1.0))
    vib = S.vibrometer_config(values)
    from ...cli.flags import rotor_from
    rotor, station = rotor_from(args, model)
    nominal = C.nominal_fits(base)
    targets = _targets(args, fit, nominal) if args.files else []
    fits_at = {}
    for n, flag in (('clearance_um', args.clearance_um), ('interference_um',
                                                          args.interference_um)):
        v = flag if flag is not None else nominal[n]
        if v is None:
            vs = {round(getattr(t.op, n.split('_')[0]) / 1e-6, 6) for t in targets}
            v = vs.pop() if len(vs) == 1 else None
        if v is not None:
            from ...core.params import INPUT_RANGES
            fits_at[n] = check_range(n, v, *INPUT_RANGES[n][:2], 'um')
        elif critical and n not in fit:
            raise ValueError(f'critical speeds need --{n.replace("_", "-")} (the Campbell '
                             "diagram's; the model file gives none)")
    client = None
    if args.scheduler:
        from distributed import Client
        try:
            client = Client(args.scheduler, timeout=30, set_as_default=False)
        except (OSError, TimeoutError) as e:
            raise ValueError(f'--scheduler={args.scheduler}: cannot connect ({e})') from None
    sim = C.Simulator(rotor, station, vib, transient=args.t_start_s,
                      workers=args.workers or os.cpu_count() or 1, client=client)
    bar = None
    if not args.no_progress and not args.json and sys.stderr.isatty():
        from tqdm import tqdm
        bar = tqdm(total=args.max_evaluations, desc='calibrate', unit='run', file=sys.stderr)

    def progress(n, ssr):
        if bar:
            bar.update(1)
            bar.set_postfix_str(f'cost {0.5 * ssr:.4g}, {sim.seconds[-1]:.2f} s/run')
    t0 = time.perf_counter()
    try:
        res = C.calibrate(model, vib, targets, fit, initial, sim, progress,
                          args.max_evaluations, values['temperature_scale'], critical=critical,
                          bounds=bounds, global_samples=args.global_samples, fits_at=fits_at,
                          rotor=rotor)
    finally:
        if bar:
            bar.close()
        if client is not None:
            client.close()
    wall = time.perf_counter() - t0
    summary = _summary(res, targets, sim, wall, rotor, station, args)
    summary['fits_campbell'] = dict(fits_at, **res['fits_at'])
    tmp = out_dir.with_name(f'.{out_dir.name}.part-{os.getpid()}')
    try:
        tmp.mkdir(parents=True)
        _write(tmp, res, summary, targets, sim, args, rotor, station, out_dir)
        if out_dir.exists():
            shutil.rmtree(out_dir)
        os.replace(tmp, out_dir)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    summary['files'] = sorted(str(out_dir / f.name) for f in out_dir.iterdir())
    from ...cli.flags import finish
    finish(args, summary, _lines(summary))
    if not res['fit_ok']:
        if args.json:
            print(f'calibrate: {res["message"]}', file=sys.stderr)
        return EXIT_DOES_NOT_FIT
    return 0


def _summary(res, targets, sim, wall, rotor, station, args) -> dict:
    import math
    hold = res['holdout']
    worst = [abs(r['pct_error']) for r in hold if r['pct_error'] is not None]
    fa = res.get('fits_at', {})
    return {'rotor_model': rotor.name, 'probe_station': station, 'fit': list(res['fitted']),
            'verdict': res['verdict'], 'fit_ok': res['fit_ok'], 'message': res['message'],
            'exit_status': 0 if res['fit_ok'] else EXIT_DOES_NOT_FIT,
            'fitted': res['fitted'], 'identifiable': res['identifiable'],
            'warnings': res['warnings'], 'notes': res['notes'],
            'chi2_reduced': res['chi2_reduced'], 'chi2_limit': res['chi2_limit'],
            'max_abs_residual_sigma': res['max_abs_residual_sigma'],
            'unreachable': res['unreachable'], 'critical': res['critical'],
            'critical_holdout': res['critical_holdout'], 'crossings_rpm': res['crossings'],
            'global_stage': res['global'], 'left_out': res['left_out'],
            'model_motion': res['model_motion'],
            'correlation': res['correlation'], 'fixed': res['fixed'], 'start': res['start'],
            'records': [{'label': t.label, 'speed_rpm': t.speed_rpm,
                         'clearance_um': fa.get('clearance_um', t.op.clearance * 1e6),
                         'interference_um': fa.get('interference_um',
                                                   t.op.interference * 1e6),
                         'holdout': t.holdout, 'motion': t.motion,
                         'features': len(t.features)} for t in targets],
            'residuals': res['residuals'], 'holdout': hold,
            'holdout_max_abs_pct_error': max(worst) if worst else None,
            'evaluations': res['evaluations'], 'model_runs': sim.evaluations,
            'seconds_per_evaluation': (sum(sim.seconds) / len(sim.seconds)
                                       if sim.seconds else math.nan),
            'wall_s': wall, 'status': res['status']}


def _write(tmp, res, summary, targets, sim, args, rotor, station, final):
    import math

    import yaml

    from .. import plots
    from ...cli.output import dumps
    from ...core.params import config_dir
    from ..simulate.cli import _model_path
    base = _model_path(args) or str(config_dir() / 'spindle_model.yaml')
    with open(base, encoding='utf-8') as f:
        cfg = yaml.safe_load(f)
    m = res['model']
    cfg['spindle']['unbalance'] = float(m.unbalance)
    cfg['spindle']['unbalance_phase_deg'] = float(math.degrees(m.unbalance_phase))
    cfg['spindle']['preload'] = float(m.preload)
    cfg['damping']['inner_loss_factor'] = float(m.inner_loss_factor)
    cfg['damping']['outer_beta'] = float(m.outer_beta)
    for k in ('pedestal', 'outer_ring', 'inner_ring', 'ball', 'shaft'):
        cfg['temperatures'][k] = float(getattr(m.temperatures, k))
    if res.get('fits_at'):                  # the fitted fits: every command's default then
        cfg['fits'] = dict(cfg.get('fits') or {})
        cfg['fits'].update({k: float(v) for k, v in res['fits_at'].items()})
    fitted = ', '.join(f'{n} = {v["value"]:.6g}' for n, v in res['fitted'].items())
    head = (f'# spindle model calibrated by spindle-sim calibrate from {base}\n'
            f'# fitted: {fitted}\n# use: --config this file, or the node parameter '
            'model_config\n')
    (tmp / 'calibrated_model.yaml').write_text(head + yaml.safe_dump(cfg, sort_keys=False))
    params = {'model_config': str((final / 'calibrated_model.yaml').resolve()),
              'rotor_model': rotor.name, 'probe_station': station,
              'temperature_scale': 1.0,       # the calibrated model carries the scaled rises
              'vibrometer': {'runout_um': float(res['vibrometer'].runout * 1e6)}}
    (tmp / 'calibrated_params.yaml').write_text(
        '# ros2 run spindle_sim spindle_node --ros-args --params-file this file\n'
        + yaml.safe_dump({'spindle_sim': {'ros__parameters': params}}, sort_keys=False))
    (tmp / 'calibration.json').write_text(dumps(summary))
    if targets:
        fig = _amplitude_figure(summary, targets)
        plots.save(fig, tmp / 'amplitude_vs_speed.png')
    if res['critical']:
        fig = _campbell_figure(res, rotor, summary)
        plots.save(fig, tmp / 'campbell.png')
    fig = _spectra_figure(res, targets, sim)
    if fig is not None:
        plots.save(fig, tmp / 'spectra.png')


def _amplitude_figure(summary, targets):
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), layout='constrained')
    rows = summary['residuals'] + summary['holdout']
    for ax, feat in zip(axes, ('amplitude_1x', 'amplitude_2x')):
        for axis, style in (('x', 'o'), ('y', 's'), ('max', 'D')):
            sel = sorted((r for r in rows if r['feature'] == feat and r['axis'] == axis),
                         key=lambda r: r['speed_rpm'])
            if not sel:
                continue
            n = [r['speed_rpm'] for r in sel]
            ax.plot(n, [r['measured'] for r in sel], style, mfc='none', label=f'measured {axis}')
            ax.plot(n, [r['model'] for r in sel], style + '--', ms=3, label=f'calibrated {axis}')
        held = [t.speed_rpm for t in targets if t.holdout]
        for h in held:
            ax.axvline(h, color='0.7', lw=0.8)
        ax.set_xlabel('speed (rpm)' + (' (grey: held out)' if held else ''))
        ax.set_ylabel(f'{feat.replace("_", " ")} (um)')
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    return fig


def _campbell_figure(res, rotor, summary):
    import numpy as np

    from ...core.flexible.campbell import campbell, plot_campbell
    fa = dict(summary.get('fits_campbell') or {})
    c = campbell(rotor, res['model'], np.arange(500.0, 24001.0, 500.0),
                 fa.get('clearance_um', 6.0), fa.get('interference_um', 10.0), n_modes=4)
    fig = plot_campbell(c, title='calibrated: ' + ', '.join(
        f'{n} {v["value"]:.4g}' for n, v in res['fitted'].items()))
    ax = fig.axes[0]
    for r in res['critical']:
        ax.axvspan(r['low_rpm'], r['high_rpm'], color='tab:green' if r['met'] else 'tab:red',
                   alpha=0.15, zorder=0)
        if r['model_rpm'] is not None:
            ax.axvline(r['model_rpm'], color='k', lw=0.6, ls='--')
    return fig


def _spectra_figure(res, targets, sim):
    import matplotlib.pyplot as plt
    import numpy as np

    from ...core.analysis import amplitude_spectrum
    recs = [t for t in targets if t.series is not None][:4]
    if not recs:
        return None
    fig, axes = plt.subplots(len(recs), 1, figsize=(9, 2.6 * len(recs)), layout='constrained',
                             squeeze=False)
    for ax, t in zip(axes[:, 0], recs):
        _, xm, _ = t.series
        _, xs, _ = sim.series(res['model'], res['vibrometer'], t)
        for sig, label in ((xm, 'measured x'), (xs, 'calibrated x')):
            f, a = amplitude_spectrum(np.asarray(sig), t.sample_rate)
            ax.plot(f, a * 1e6, lw=0.8, label=label)
        ax.set_xlim(0, 6 * t.op.speed / (2 * np.pi))
        ax.set_title(f'{t.speed_rpm:g} rpm{" (held out)" if t.holdout else ""}', fontsize=9)
        ax.set_ylabel('um')
        ax.legend(fontsize=7)
    axes[-1, 0].set_xlabel('frequency (Hz)')
    return fig


def _lines(s) -> list:
    out = [f'{s["rotor_model"]} rotor at {s["probe_station"]}; {len(s["records"])} records, '
           f'{len(s["critical"])} critical speeds, {s["evaluations"]} evaluations, '
           f'{s["seconds_per_evaluation"]:.2f} s each, {s["wall_s"]:.1f} s in all',
           s['message']]
    for n, v in s['fitted'].items():
        ci = v['ci95']
        if 'feasible' in v:
            tail = f'  (every range met for {v["feasible"][0]:.4g} to {v["feasible"][1]:.4g})'
        elif ci:
            tail = f'  (95 %: {ci[0]:.6g} to {ci[1]:.6g})'
        elif s['verdict'] == 'exact' and v.get('determined', True):
            tail = '  NOT IDENTIFIABLE beyond an exact fit (no interval)'
        elif not v['identifiable']:
            tail = '  NOT IDENTIFIABLE'
        else:
            tail = '  (no interval: ' + s['verdict'] + ')'
        out.append(f'  {n:22s} {v["value"]:.6g}{tail}  [bounds {v["bounds"][0]:g} to '
                   f'{v["bounds"][1]:g}: {v["bounds_source"]}]')
    for r in s['critical'] + s['critical_holdout']:
        got = 'none' if r['model_rpm'] is None else f'{r["model_rpm"]:.0f} rpm'
        out.append(f'  critical {r["name"]} {r["low_rpm"]:g}-{r["high_rpm"]:g} rpm: model '
                   f'{got} ({"met" if r["met"] else "MISSED"})')
    if s['crossings_rpm']:
        out.append('  crossings: ' + '; '.join(
            f'{o} at ' + ', '.join(f'{v:.0f}' for v in vs) + ' rpm'
            for o, vs in s['crossings_rpm'].items()))
    out += [f'  warning: {w}' for w in s['warnings']]
    out += [f'  note: {w}' for w in s['notes']]
    for r in s['holdout']:
        pct = '' if r['pct_error'] is None else f' ({r["pct_error"]:+.1f} %)'
        out.append(f'  held out {r["speed_rpm"]:g} rpm {r["feature"]} {r["axis"]}: measured '
                   f'{r["measured"]:.4g}, predicted {r["model"]:.4g} {r["unit"]}{pct}')
    out += [f'wrote {f}' for f in s.get('files', [])]
    return out

"""``spindle-sim calibrate``: fit unbalance, damping, temperatures or runout to measured records,
predict the held-out ones, write a calibrated model (compute in :mod:`spindle_sim.calibration`)."""

from __future__ import annotations

import sys

from ..core import DEFAULT_ROTOR
from ._common import json_arg, rotor_args

PARAM_NAMES = ('unbalance_gmm', 'unbalance_phase_deg', 'damping_loss_factor',
               'pedestal_damping', 'temperature_scale', 'runout_um')   # calibration.PARAMS
FEATURE_NAMES = ('amplitude_1x', 'phase_1x', 'amplitude_2x', 'max_amplitude', 'p2p')


def add_parsers(sub) -> None:
    p = sub.add_parser(
        'calibrate', help='fit unbalance, damping, temperatures or runout to measured data',
        description='Fit the parameters named in --fit to the features (1X amplitude and '
                    'phase, 2X, max amplitude, p-p; per direction and speed) of measured '
                    "records, every other parameter fixed at the model's value; predict the "
                    'records held out; write the fitted values with confidence intervals, the '
                    'residuals, overlays and a calibrated model YAML into --output.')
    p.add_argument('files', nargs='+', metavar='MEASURED',
                   help='records analyze reads (our MCAP, CSV from a data recorder) or a CSV '
                        'table with speed_rpm and any of amplitude_1x_um, phase_1x_deg, '
                        'amplitude_2x_um, max_amplitude_um, p2p_um (suffix _x / _y for one '
                        'direction, none for the larger)')
    p.add_argument('--fit', required=True, metavar='NAME[,NAME...]',
                   help=f'parameters to fit: {", ".join(PARAM_NAMES)} (pedestal_damping: '
                        'beta_b in us)')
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
                   help='clearance fit of records that do not carry it (our MCAP does)')
    p.add_argument('--interference-um', type=float, default=None, metavar='UM',
                   help='interference fit of records that do not carry it (our MCAP does)')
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


def _recorded(path):
    """(speed_rpm, clearance_um, interference_um) our recording wrote into /diagnostics."""
    from ..io.mcap_reader import iter_messages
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


def _targets(args, fit):
    from pathlib import Path

    from .. import calibration as C
    from ..core.params import check_range, validate_inputs
    from ..io.csv_import import import_csv, import_mcap
    wanted = (_names(args.features, FEATURE_NAMES, '--features') if args.features else
              ['amplitude_1x', 'amplitude_2x'] + (['phase_1x'] if 'unbalance_phase_deg' in fit
                                                  else []))
    speeds = list(args.speed_rpm or [])
    if len(speeds) not in (0, 1, len(args.files)):
        raise ValueError(f'--speed-rpm: {len(speeds)} values for {len(args.files)} records')
    check_range('t_start_s', args.t_start_s, 0.0, 3600.0, 's')
    if args.duration_s is not None:
        check_range('duration_s', args.duration_s, 1e-3, 3600.0, 's')

    def op(n, c=None, i=None):
        c = args.clearance_um if c is None else c
        i = args.interference_um if i is None else i
        missing = [f for f, v in (('--clearance-um', c), ('--interference-um', i)) if v is None]
        if missing:
            raise ValueError(f'the operating point needs {" and ".join(missing)} (the record '
                             'does not carry it)')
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
                                                          for t in out)]
    if unknown:
        raise ValueError(f'--holdout-speeds {unknown[0]:g}: no record at that speed (records at '
                         + ', '.join(f'{t.speed_rpm:g}' for t in out) + ' rpm)')
    return out


def cmd_calibrate(args) -> int:
    import os
    import shutil
    import time
    from pathlib import Path

    from .. import calibration as C
    from ..core.params import check_range, load_model
    from ..engine import headless as H
    from ..engine import settings as S
    fit = _names(args.fit, PARAM_NAMES, '--fit')
    initial = _initial(args.initial)
    out_dir = Path(args.output)
    if out_dir.exists() and not args.force:
        raise ValueError(f'--output {out_dir}: exists; give --force to replace it')
    if args.workers is not None:
        check_range('workers', args.workers, 1, 256, '')
    from .dynamics import _model_path
    base = load_model(_model_path(args))
    values = H.values_for(base, **(H.params_file_values(args.params_file)
                                    if args.params_file else {}))
    # the model that made the records, as the node builds it (S.model_for): the params file's
    # unbalance_gmm and preload_n; its temperature_scale is the fit's start value (relative to
    # the model file's temperatures), applied by the fit
    model = S.model_for(base, dict(values, temperature_scale=1.0))
    vib = S.vibrometer_config(values)
    from ._common import rotor_from
    rotor, station = rotor_from(args, model)
    targets = _targets(args, fit)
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
                          args.max_evaluations, values['temperature_scale'])
    finally:
        if bar:
            bar.close()
        if client is not None:
            client.close()
    wall = time.perf_counter() - t0
    summary = _summary(res, targets, sim, wall, rotor, station, args)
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
    from ._common import finish
    return finish(args, summary, _lines(summary))


def _summary(res, targets, sim, wall, rotor, station, args) -> dict:
    import math
    hold = res['holdout']
    worst = [abs(r['pct_error']) for r in hold if r['pct_error'] is not None]
    return {'rotor_model': rotor.name, 'probe_station': station, 'fit': list(res['fitted']),
            'fitted': res['fitted'], 'identifiable': res['identifiable'],
            'warnings': res['warnings'],
            'correlation': res['correlation'], 'fixed': res['fixed'], 'start': res['start'],
            'records': [{'label': t.label, 'speed_rpm': t.speed_rpm,
                         'clearance_um': t.op.clearance * 1e6,
                         'interference_um': t.op.interference * 1e6, 'holdout': t.holdout,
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
    from ..clitools import dumps
    from ..core.params import config_dir
    from .dynamics import _model_path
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
    fig = _amplitude_figure(summary, targets)
    plots.save(fig, tmp / 'amplitude_vs_speed.png')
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


def _spectra_figure(res, targets, sim):
    import matplotlib.pyplot as plt
    import numpy as np

    from ..core.analysis import amplitude_spectrum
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
           f'{s["evaluations"]} evaluations, {s["seconds_per_evaluation"]:.2f} s each, '
           f'{s["wall_s"]:.1f} s in all']
    for n, v in s['fitted'].items():
        ci = v['ci95']
        out.append(f'  {n:22s} {v["value"]:.6g}' + (
            f'  (95 %: {ci[0]:.6g} to {ci[1]:.6g})' if ci else '  NOT IDENTIFIABLE'))
    out += [f'  warning: {w}' for w in s['warnings']]
    for r in s['holdout']:
        pct = '' if r['pct_error'] is None else f' ({r["pct_error"]:+.1f} %)'
        out.append(f'  held out {r["speed_rpm"]:g} rpm {r["feature"]} {r["axis"]}: measured '
                   f'{r["measured"]:.4g}, predicted {r["model"]:.4g} {r["unit"]}{pct}')
    out += [f'wrote {f}' for f in s.get('files', [])]
    return out

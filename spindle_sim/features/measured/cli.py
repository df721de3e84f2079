"""Recorded and measured data: ``spindle-sim analyze`` and ``compare``."""

from __future__ import annotations

import math

from ...cli.flags import finish, json_arg


def add_parsers(sub) -> None:
    p = sub.add_parser('analyze', help='analyse recorded or measured vibrometer data',
                       description='MCAP (our recordings, or a measured Float64MultiArray / '
                                   'Vector3Stamped / PointStamped topic) or CSV exports: '
                                   'median-averaging filter, fluctuation range, spectra with '
                                   '1X/2X, orbits; several files: max amplitude against speed '
                                   '(paper Figs. 21, 22).')
    p.add_argument('files', nargs='+', metavar='FILE',
                   help='.mcap recordings or .csv exports')
    _measured_args(p)
    _monitoring_args(p)
    p.set_defaults(func=cmd_analyze)
    p = sub.add_parser('compare', help='compare simulation with measured data',
                       description='Pairs SIM MEASURED [SIM MEASURED ...]: absolute and '
                                   'percentage errors of range, amplitude and harmonics, '
                                   'overlay figures (paper Figs. 21, 22).')
    p.add_argument('files', nargs='+', metavar='SIM MEASURED',
                   help='pairs of files: a simulation, then the measurement it is compared with')
    _measured_args(p)
    p.set_defaults(func=cmd_compare)


def _measured_args(p):
    json_arg(p)
    p.add_argument('--speed-rpm', type=float, nargs='+', default=None, metavar='RPM',
                   help='speed of each file, or one for all (default: from the recording, '
                        'else the 1X line)')
    p.add_argument('--filter-window', type=int, default=5,
                   help='median-averaging filter window, samples (odd; 1 = off; default 5)')
    p.add_argument('--t-start-s', type=float, default=None, metavar='S',
                   help='skip this much of each file (default 0)')
    p.add_argument('--duration-s', type=float, default=None, metavar='S',
                   help='use this much of each file (default: to its end)')
    p.add_argument('--topic', default=None,
                   help='MCAP topic of the displacement (MCAP files only; default: found)')
    p.add_argument('--unit', default=None, help='displacement unit if the file does not say '
                                                '(m, mm, um, nm, V or mV with --scale-um-per-v)')
    p.add_argument('--scale-um-per-v', type=float, default=None, metavar='UM_PER_V',
                   help='vibrometer scale for a displacement recorded in volts')
    p.add_argument('--time-column', default=None, metavar='NAME|INDEX',
                   help='CSV column of the time (default: found from the header)')
    p.add_argument('--x-column', default=None, metavar='NAME|INDEX',
                   help='CSV column of the x displacement (default: found from the header)')
    p.add_argument('--y-column', default=None, metavar='NAME|INDEX',
                   help='CSV column of the y displacement (default: found from the header)')
    p.add_argument('--output', metavar='PNG', default=None,
                   help='draw the overlay (one file or pair) or amplitude against speed here')


def _monitoring_args(p):
    g = p.add_argument_group('condition monitoring (docs/scenarios.md)')
    g.add_argument('--envelope', action='store_true',
                   help="envelope analysis: band-pass around a structural resonance, Hilbert "
                        "envelope, envelope spectrum; the defect frequencies of the model's "
                        'bearings (BPFO, BPFI, BSF, FTF of 7009C, 7008C) marked, matches named')
    g.add_argument('--runup', action='store_true',
                   help='order tracking of a run-up / coast-down recording: 1X / 2X amplitude '
                        'and phase against speed (--output: Bode plot), critical speeds as '
                        'calibrate --critical-speeds-rpm ranges')
    g.add_argument('--band', default=None, metavar='LO-HI',
                   help='with --envelope: band-pass band in Hz (default: around the model '
                        'resonance above 3x the highest defect frequency with the most power)')
    g.add_argument('--band-width-hz', type=float, default=4000.0, metavar='HZ',
                   help='with --envelope: width of the automatic band (default 4000; '
                        'harmonics are checked up to the band width)')
    g.add_argument('--harmonics', type=int, default=3,
                   help='with --envelope: harmonics of each defect frequency checked (default 3)')
    g.add_argument('--tolerance-pct', type=float, default=1.0, metavar='PCT',
                   help='with --envelope: a line this close to a defect frequency matches '
                        '(default 1)')
    g.add_argument('--threshold-db', type=float, default=15.0, metavar='DB',
                   help='with --envelope: height over the local floor a match needs '
                        '(default 15: noise lines reach ~11 dB)')
    g.add_argument('--axis', choices=('x', 'y'), default=None,
                   help='channel analysed (default: y for --envelope, the load direction; x for '
                        '--runup)')
    g.add_argument('--revolutions', type=float, default=20.0,
                   help='with --runup: shaft revolutions per order-tracking point (default 20)')
    g.add_argument('--waterfall', metavar='PNG', default=None,
                   help='with --runup: draw the waterfall (spectra against speed) here')


def _band(text):
    from ...core.params import check_range
    try:
        lo, hi = (float(v) for v in str(text).split('-'))
    except ValueError:
        raise ValueError(f'--band={text!r}: give LO-HI in Hz, e.g. 5000-7000') from None
    check_range('band low', lo, 1.0, math.inf, 'Hz')
    check_range('band high', hi, lo + 1.0, math.inf, 'Hz')
    return lo, hi


def _monitoring(args, recs) -> int:
    from . import monitoring as mon
    from .. import plots
    from ...core.params import check_range, load_model
    if args.envelope and args.runup:
        raise ValueError('--envelope and --runup: one analysis at a time')
    if args.waterfall and not args.runup:
        raise ValueError('--waterfall applies only with --runup')
    model = load_model()
    out = {'files': []}
    lines = []
    for r in recs:
        if args.envelope:
            check_range('harmonics', args.harmonics, 1, 20, '')
            tol = check_range('tolerance_pct', args.tolerance_pct, 0.01, 10.0, '%') / 100
            res = mon.envelope_analysis(
                r, model, _band(args.band) if args.band else None,
                check_range('band_width_hz', args.band_width_hz, 10.0, 1e5, 'Hz'),
                args.axis or 'y', int(args.harmonics), tol, args.threshold_db)
            lines.append(f'{r.path}: envelope of {res["axis"]} at {res["speed_rpm"]:.0f} rpm, '
                         f'band {res["band_hz"][0]:.0f}-{res["band_hz"][1]:.0f} Hz '
                         f'({res["band_choice"]}), resolution {res["resolution_hz"]:.2f} Hz')
            if not res['matches']:
                lines.append(f'  no defect frequency matched (none {res["threshold_db"]:g} dB '
                             f'over the floor within {res["tolerance_pct"]:g} %)')
            for mm in res['matches'][:8]:
                lines.append(f'  {mm["name"]} x{mm["harmonic"]}: expected '
                             f'{mm["expected_hz"]:.2f} Hz, found {mm["found_hz"]:.2f} Hz '
                             f'({mm["error_pct"]:+.2f} %), {mm["height_db"]:.1f} dB over floor')
            if args.output:
                res['output'] = plots.save(mon.envelope_figure(res), args.output)
        else:
            res = mon.runup_analysis(r, model, args.axis or 'x',
                                     check_range('revolutions', args.revolutions, 1.0, 1e4, ''))
            lo, hi = res['speed_range_rpm']
            lines.append(f'{r.path}: {res["direction"]} {lo:.0f}-{hi:.0f} rpm, '
                         f'{res["windows"]} order-tracking points of '
                         f'{res["revolutions_per_window"]:g} revolutions ({res["axis"]})')
            for c in res['critical_speeds']:
                lines.append(f'  1X peak at {c["speed_rpm"]:.0f} rpm, '
                             f'{c["amplitude"] * 1e6:.3f} um, half power {c["lo_rpm"]:.0f}-'
                             f'{c["hi_rpm"]:.0f} rpm, phase change '
                             f'{c.get("phase_change_deg", float("nan")):.0f} deg')
            lines.append('  critical speeds: ' + (
                f'--critical-speeds-rpm {res["critical_speeds_rpm"]}'
                if res['critical_speeds'] else 'none found (no 1X peak)'))
            if args.output:
                res['output'] = plots.save(mon.bode_figure(res), args.output)
            if args.waterfall:
                res['waterfall'] = plots.save(mon.waterfall_figure(r, res), args.waterfall)
        lines += [f'  wrote {res[k]}' for k in ('output', 'waterfall') if k in res]
        out['files'].append(mon.strip(res))
    return finish(args, out, lines)


def _load_all(args, paths):
    from .compute import load
    speeds = args.speed_rpm or [None] * len(paths)
    if len(speeds) == 1 and len(paths) > 1:
        speeds = speeds * len(paths)
    if len(speeds) != len(paths):
        raise ValueError(f'--speed-rpm: {len(speeds)} values for {len(paths)} files')
    from ...core.params import check_range
    for n in speeds:
        if n is not None:
            check_range('speed_rpm', n)
    if args.t_start_s is not None:
        check_range('t_start_s', args.t_start_s, 0.0, math.inf, 's')
    if args.duration_s is not None:
        check_range('duration_s', args.duration_s, 1e-6, math.inf, 's')
    opts = {k: getattr(args, k) for k in ('unit', 'scale_um_per_v', 'time_column', 'x_column',
                                          'y_column', 'topic') if getattr(args, k) is not None}
    csv_opts = {k: v for k, v in opts.items() if k != 'topic'}
    out = []
    for path, n in zip(paths, speeds):
        o = dict(csv_opts, topic=opts['topic']) if str(path).endswith('.mcap') and 'topic' in \
            opts else csv_opts
        out.append(load(path, speed_rpm=n, filter_window=args.filter_window,
                        t_start=args.t_start_s, duration=args.duration_s, csv_options=o))
    return out


def cmd_analyze(args) -> int:
    from .. import plots
    from .compute import amplitude_vs_speed_figure, overlay_figure, record_json
    recs = _load_all(args, args.files)
    if args.envelope or args.runup:
        return _monitoring(args, recs)
    for flag, given in (('--band', args.band), ('--waterfall', args.waterfall)):
        if given:
            raise ValueError(f'{flag} applies only with --envelope / --runup')
    out = {'files': [record_json(r) for r in recs]}
    if args.output:
        fig = (overlay_figure(recs, [r.path for r in recs], 'recorded / measured')
               if len(recs) == 1 else amplitude_vs_speed_figure({'runs': recs}))
        out['output'] = plots.save(fig, args.output)
    lines = []
    for r in out['files']:
        lines.append(f'{r["file"]}: {r["speed_rpm"]:.1f} rpm ({r["speed_source"]}), '
                     f'{r["samples"]} samples at {r["sample_rate_hz"]:g} Hz')
        for axis in ('x', 'y'):
            a = r[axis]
            if a:
                lines.append(f'  {axis}: 0-peak {a["zero_peak_um"]:.3f} um, p-p '
                             f'{a["range_um"]:.3f} um, 1X '
                             f'{a["harmonics_um"]["1X"]:.3f} um, 2X {a["harmonics_um"]["2X"]:.3f}'
                             ' um')
        lines += [f'  note: {n}' for n in r['notes']]
    return finish(args, out, lines + ([f'wrote {out["output"]}'] if 'output' in out else []))


def cmd_compare(args) -> int:
    from .. import plots
    from .compute import (amplitude_vs_speed_figure, compare, errors_json, overlay_figure,
                          record_json)
    if len(args.files) % 2:
        raise ValueError(f'compare takes pairs SIM MEASURED, got {len(args.files)} files')
    recs = _load_all(args, args.files)
    pairs = list(zip(recs[0::2], recs[1::2]))
    out = {'pairs': []}
    for sim, meas in pairs:
        out['pairs'].append({'sim': record_json(sim), 'measured': record_json(meas),
                             'errors': errors_json(compare(sim, meas))})
    worst = [p['errors']['max_abs_pct_error'] for p in out['pairs']
             if p['errors']['max_abs_pct_error'] is not None]
    out['max_abs_pct_error'] = max(worst) if worst else None
    if args.output:
        fig = (overlay_figure([pairs[0][0], pairs[0][1]], ['simulation', 'measured'],
                              'simulation vs measurement') if len(pairs) == 1 else
               amplitude_vs_speed_figure({'simulation': [p[0] for p in pairs],
                                          'measured': [p[1] for p in pairs]}))
        out['output'] = plots.save(fig, args.output)
    lines = []
    for p in out['pairs']:
        e = p['errors']
        lines.append(f'{p["sim"]["file"]} vs {p["measured"]["file"]} at '
                     f'{p["measured"]["speed_rpm"]:.1f} rpm:')
        for k, v in e.items():
            if isinstance(v, dict) and k != 'rotation_frequency':
                pct = 'n/a' if v['pct_error'] is None else f'{v["pct_error"]:+.1f} %'
                lines.append(f'  {k:14s} sim {v["sim_um"]:9.3f} um  measured '
                             f'{v["measured_um"]:9.3f} um  error {v["abs_error_um"]:+9.3f} um '
                             f'({pct})')
    return finish(args, out, lines + ([f'wrote {out["output"]}'] if 'output' in out else []))

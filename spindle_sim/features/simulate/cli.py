"""Dynamics subcommands: simulate, spectrum, orbit, poincare, bifurcation, fitmap."""

from __future__ import annotations

import sys

from ...core import DEFAULT_ROTOR, SWEEP_ROTOR
from ...cli.flags import (check_threads, finish, model_args, model_from, op_args, out_args,
                          progress, rotor_args, rotor_from, run_args, sweep_args, um, write_data)


def add_parsers(sub) -> None:
    for name, func, hlp in (
            ('simulate', cmd_simulate, 'integrate one operating point; time series'),
            ('spectrum', cmd_spectrum, 'amplitude spectrum with 1X/2X read off exactly'),
            ('orbit', cmd_orbit, 'axis orbit, peak-to-peak, maximum amplitude')):
        p = sub.add_parser(name, help=hlp, description=hlp + ' (paper Sec. 3.2-3.3).')
        model_args(p)
        op_args(p)
        run_args(p)
        out_args(p)
        rotor_args(p, DEFAULT_ROTOR)
        if name == 'simulate':
            p.add_argument('--out', metavar='MCAP', default=None,
                           help="record the node's topics to this MCAP (rosbag2 format) "
                                'instead, headless, no ROS runtime needed (not with '
                                '--transient-s, --data or --output)')
            p.add_argument('--compression', choices=('none', 'zstd', 'lz4'), default=None,
                           help='chunk compression of the --out recording (default none)')
            p.add_argument('--params-file', metavar='YAML', default=None,
                           help="the node's parameters (a ros__parameters file such as "
                                'config/spindle_sim.yaml: vibrometer, seed, spectrum, ...); '
                                'the operating-point flags still apply')
            p.add_argument('--force', action='store_true',
                           help='with --out: replace an existing file (never done otherwise)')
            p.add_argument('--ideal-vibrometer', action='store_true',
                           help='with --out: record the true displacement (no runout, noise, '
                                'filter)')
            p.add_argument('--scenario', metavar='YAML', default=None,
                           help='with --out: play this scenario (config/scenarios/, '
                                'docs/scenarios.md) as the node does with scenario_file; its '
                                "parameters replace the flags' values, the run lasts its "
                                'duration_s unless --duration-s is given')
            p.set_defaults(duration_s=None)
        if name == 'spectrum':
            p.add_argument('--window', choices=('hann', 'flattop', 'boxcar'), default='hann',
                           help='FFT window (default hann)')
            p.add_argument('--fmax-hz', type=float, default=None, metavar='HZ',
                           help='with --output: highest frequency drawn (default 1000)')
        p.set_defaults(func=func)
    p = sub.add_parser('poincare', help='phase trajectory, Poincare section, motion class',
                       description='Once-per-revolution section after the transient and its '
                                   'motion class (paper Fig. 10).')
    model_args(p)
    op_args(p)
    sweep_args(p, parallel=False)
    out_args(p)
    rotor_args(p, SWEEP_ROTOR)
    p.set_defaults(func=cmd_poincare)
    p = sub.add_parser('bifurcation', help='bifurcation diagram against speed (Figs. 9, 11)',
                       description='Poincare points after the transient for each speed, '
                                   'parallel over speeds; every speed starts from its own '
                                   'static equilibrium (or bore centre with --start centre).')
    model_args(p)
    op_args(p, speed=False)
    p.add_argument('--speed-min-rpm', type=float, default=1000.0, metavar='RPM',
                   help='lowest speed (default 1000)')
    p.add_argument('--speed-max-rpm', type=float, default=20000.0, metavar='RPM',
                   help='highest speed (default 20000)')
    p.add_argument('--speeds', type=int, default=400,
                   help='number of speeds, evenly spaced from min to max (400)')
    sweep_args(p)
    out_args(p)
    rotor_args(p, SWEEP_ROTOR)
    p.set_defaults(func=cmd_bifurcation)
    p = sub.add_parser('fitmap', help='maximum amplitude against clearance and interference '
                                      '(Figs. 17-19)',
                       description='Every combination of the given speeds, clearances, '
                                   'interferences and unbalances, in parallel.')
    model_args(p)
    op_args(p, multi=True)
    sweep_args(p)
    out_args(p)
    rotor_args(p, SWEEP_ROTOR)
    p.set_defaults(func=cmd_fitmap)


def _steady(args):
    """``spectrum`` / ``orbit``: the operating point run as ``simulate`` runs it (the engine's
    one way, :mod:`spindle_sim.engine.point`), every probe sample after the transient kept.
    (values, summary, transient)."""
    from ...core.params import load_model, validate_run
    from ...engine import headless as H
    transient = validate_run(args.duration_s, args.transient_s, args.step_s, args.speed_rpm)
    model = load_model(args.config)
    values = _engine_values(args, model)
    s = H.steady(model, values, args.duration_s, transient, keep_probe=True)
    return values, s, transient


def _summary_json(args, values, s, transient):
    """The --json of one analysed point (simulate, spectrum, orbit)."""
    out = {'speed_rpm': values['speed_rpm'], 'clearance_um': values['clearance_um'],
           'interference_um': values['interference_um'],
           'rotation_frequency_hz': s['rotation_frequency'], 'start': args.start,
           'duration_s': args.duration_s, 'transient_s': transient,
           'rotor_model': values['rotor_model'], 'probe_station': s['probe_station']}
    out.update(_summary_fields(s))
    out['divergences'] = s['divergences']
    return out


def _summary_fields(s):
    """Orbit, harmonics, natural frequencies, equilibrium, supports of a summary (SI) in the
    units of --json."""
    out = {}
    for k in ('p2p_x', 'p2p_y', 'amplitude_x', 'amplitude_y', 'max_abs_x', 'max_abs_y',
              'min_x', 'max_x', 'min_y', 'max_y', 'mean_x', 'mean_y', 'range'):
        out[k + '_um'] = um(s[k])
    for a in 'xy':                  # 0-peak about the mean, as a vibrometer sees it
        out[f'zero_peak_{a}_um'] = um(max(s[f'max_{a}'] - s[f'mean_{a}'],
                                          s[f'mean_{a}'] - s[f'min_{a}']))
    for axis in ('x', 'y'):
        h = s['harmonics_' + axis]
        out[f'harmonics_{axis}_um'] = {f'{o:g}X': um(a) for o, a in h.items()}
    out['natural_frequencies_hz'] = s['natural_frequencies']
    names = s.get('dof_names', ('x_r', 'y_r', 'x_bL', 'y_bL', 'x_bR', 'y_bR'))
    out['equilibrium_um'] = dict(zip(names, map(um, s['equilibrium'])))
    out['support'] = [{'side': v['side'], 'bearing': v['bearing'],
                       'K_r_n_per_m': v['K_r'], 'K_b_n_per_m': v['K_b'],
                       'C_r_ns_per_m': v['C_r'], 'C_b_ns_per_m': v['C_b'],
                       'effective_clearance_um': um(v['clearance'])} for v in s['support']]
    return out


def _refuse(args, why, **flags):
    """ValueError for the first of ``flags`` (attribute -> flag) that was given: it would be
    ignored."""
    for attr, flag in flags.items():
        if getattr(args, attr) not in (None, False):
            raise ValueError(f'{flag} {why}')


def _model_path(args):
    """--config, else the model_config of --params-file, else None (the packaged model)."""
    if args.config or not getattr(args, 'params_file', None):
        return args.config
    from ...engine import headless as H
    return H.params_file_values(args.params_file).get('model_config') or None


def _engine_values(args, model):
    """The node's parameter values for this run: --params-file (a ros__parameters YAML such as
    config/spindle_sim.yaml), then the operating-point flags; validated as the node does."""
    from ...engine import headless as H
    params_file = getattr(args, 'params_file', None)
    base = H.params_file_values(params_file) if params_file else {}
    base.update(speed_rpm=float(args.speed_rpm), clearance_um=float(args.clearance_um),
                interference_um=float(args.interference_um), start=args.start,
                rotor_model=args.rotor, probe_station=args.probe_station or '')
    if args.integrator != 'auto':            # (else a --params-file's integrator stands)
        base['integrator'] = args.integrator
    if args.unbalance_gmm is not None:
        base['unbalance_gmm'] = float(args.unbalance_gmm)
    if args.preload_n is not None:
        base['preload_n'] = float(args.preload_n)
    if getattr(args, 'compression', None):
        base['record_compression'] = args.compression
    return H.values_for(model, step_s=args.step_s,
                        ideal_vibrometer=getattr(args, 'ideal_vibrometer', False),
                        analysis=not getattr(args, 'out', None), **base)


def cmd_simulate(args) -> int:
    """Through the engine the node runs, chunk by chunk: memory does not grow with the
    duration; --data is written as it goes."""
    from ...core.params import load_model, validate_run
    from ...engine import headless as H
    if args.out:
        return _simulate_to_mcap(args)
    _refuse(args, 'applies only with --out', compression='--compression',
            ideal_vibrometer='--ideal-vibrometer', force='--force', scenario='--scenario')
    if args.duration_s is None:
        args.duration_s = 1.0
    transient = validate_run(args.duration_s, args.transient_s, args.step_s, args.speed_rpm)
    model = load_model(_model_path(args))
    values = _engine_values(args, model)
    bar, update = progress(100, sys.stderr.isatty() and not args.json, 'simulating')
    try:
        s = H.steady(model, values, args.duration_s, transient, data=args.data,
                     plot_points=20000 if args.output else 0,
                     progress=(lambda f: update(int(100 * f))) if bar else None)
    finally:
        if bar:
            bar.close()
    op_rpm, c, i = values['speed_rpm'], values['clearance_um'], values['interference_um']
    out = _summary_json(args, values, s, transient)
    if s['data']:
        out['data'] = s['data']
    if args.output:
        from .. import plots
        t, xy = s['plot']
        st = s['probe_station']
        fig = plots.plot_time_series(t, {f'x at {st}': xy[:, 0], f'y at {st}': xy[:, 1]},
                                     title=f'{op_rpm:g} rpm, C0 {c:g} um, dI {i:g} um')
        out['output'] = plots.save(fig, args.output)
    return finish(args, out, [
        f'{op_rpm:g} rpm  C0 {c:g} um  dI {i:g} um',
        f'x: p-p {out["p2p_x_um"]:.3f} um  1X {out["harmonics_x_um"]["1X"]:.3f} um',
        f'y: p-p {out["p2p_y_um"]:.3f} um  1X {out["harmonics_y_um"]["1X"]:.3f} um  '
        f'min {out["min_y_um"]:.3f} um',
        'lowest natural frequencies (Hz): '
        + ', '.join(f'{f:.1f}' for f in out['natural_frequencies_hz'][:3])]
        + [f'wrote {out[k]}' for k in ('data', 'output') if k in out])


def _simulate_to_mcap(args) -> int:
    from ...core.params import load_model, validate_run
    from ...engine import headless as H
    validate_run(1.0 if args.duration_s is None else args.duration_s, args.transient_s,
                 args.step_s)
    _refuse(args, 'does not apply to an --out recording (it is not analysed here)',
            transient_s='--transient-s', data='--data', output='--output')
    model = load_model(_model_path(args))
    values = _engine_values(args, model)
    scenario = None
    if args.scenario:
        scenario, values = H.with_scenario(model, values, args.scenario)
    if args.duration_s is None:
        args.duration_s = scenario.duration_s if scenario else 1.0
    validate_run(args.duration_s, None, args.step_s)
    bar, update = progress(100, sys.stderr.isatty() and not args.json, 'recording')
    try:
        out = H.record(model, values, args.out, args.duration_s,
                       compression=values['record_compression'], overwrite=args.force,
                       progress=(lambda f: update(int(100 * f))) if bar else None,
                       scenario=scenario)
    finally:
        if bar:
            bar.close()
    if out['stopped_by']:                    # SIGINT / SIGTERM: the file is finalized
        import signal
        print(f'spindle-sim simulate: stopped by {signal.Signals(out["stopped_by"]).name} '
              f'after {out["simulated_s"]:g} s; wrote {out["path"]} (complete, indexed)',
              file=sys.stderr)
        if args.json:
            finish(args, out, [])
        return 128 + out['stopped_by']
    out.update(speed_rpm=values['speed_rpm'], clearance_um=values['clearance_um'],
               interference_um=values['interference_um'],
               ideal_vibrometer=args.ideal_vibrometer, rotor_model=values['rotor_model'])
    if scenario is not None:
        out['scenario'] = {'name': scenario.name, 'path': scenario.path,
                           'steps': scenario.n_steps, 'actions': len(scenario.actions),
                           'parameters': scenario.parameters}
    return finish(args, out, [
        f'wrote {out["path"]}: {out["simulated_s"]:g} s simulated in {out["wall_s"]:.2f} s '
        f'({out["real_time_factor"]:.1f}x real time), '
        + ', '.join(f'{n} {t}' for t, n in out['messages'].items())])


def cmd_spectrum(args) -> int:
    import numpy as np

    from .. import plots
    from ...core.analysis import amplitude_spectrum
    from ...core.params import check_range
    if not args.output:
        _refuse(args, 'applies only with --output', fmax_hz='--fmax-hz')
    fmax = 1000.0 if args.fmax_hz is None else check_range('fmax_hz', args.fmax_hz, 1.0, 1e6,
                                                           'Hz')
    values, s, transient = _steady(args)
    fs = values['sample_rate_hz']
    f, ax_ = amplitude_spectrum(s['probe'][:, 0], fs, args.window)
    _, ay = amplitude_spectrum(s['probe'][:, 1], fs, args.window)
    st = s['probe_station']
    out = _summary_json(args, values, s, transient)
    out.update(window=args.window, resolution_hz=float(f[1]))
    for axis, a in (('x', ax_), ('y', ay)):
        i = int(np.argmax(a[1:])) + 1
        out[f'peak_{axis}'] = {'frequency_hz': float(f[i]), 'amplitude_um': um(a[i])}
    if args.data:
        out['data'] = write_data(args.data, {'f_hz': f, 'amp_x_m': ax_, 'amp_y_m': ay})
    if args.output:
        fig = plots.plot_spectrum(f, {f'x at {st}': ax_, f'y at {st}': ay},
                                  f_rot=s['rotation_frequency'], fmax=fmax,
                                  title=f'{values["speed_rpm"]:g} rpm spectrum, '
                                        f'{values["rotor_model"]} rotor')
        out['output'] = plots.save(fig, args.output)
    hx, hy = out['harmonics_x_um'], out['harmonics_y_um']
    return finish(args, out, [
        f'rotation {out["rotation_frequency_hz"]:.2f} Hz; window {args.window}, '
        f'resolution {out["resolution_hz"]:.3f} Hz',
        '   '.join(f'{k}: x {hx[k]:.3f} y {hy[k]:.3f} um' for k in hx)]
        + [f'wrote {out[k]}' for k in ('data', 'output') if k in out])


def cmd_orbit(args) -> int:
    from .. import plots
    values, s, transient = _steady(args)
    out = _summary_json(args, values, s, transient)
    x, y = s['probe'][:, 0], s['probe'][:, 1]
    if args.data:
        out['data'] = write_data(args.data, {'x_m': x, 'y_m': y})
    if args.output:
        fig = plots.plot_orbits({s['probe_station']: (x, y)},
                                title=f'axis orbit, {values["speed_rpm"]:g} rpm, '
                                      f'{values["rotor_model"]} rotor')
        out['output'] = plots.save(fig, args.output)
    return finish(args, out, [
        f'orbit range {out["range_um"]:.3f} um (p-p x {out["p2p_x_um"]:.3f}, '
        f'y {out["p2p_y_um"]:.3f}); centre ({out["mean_x_um"]:.3f}, {out["mean_y_um"]:.3f}) um']
        + [f'wrote {out[k]}' for k in ('data', 'output') if k in out])



def _sweep_json(result, extra=None):
    """One row per case; max_abs / p2p at the probe (x, y), and for the lumped model also under
    their coordinate names (x_r, y_r) as before; zero_peak (0-peak about the mean) at the
    probe."""
    rows = []
    names = result.dof_names[result.probe_index:result.probe_index + 2]
    size = {a: (result.max_amplitude(a), result.peak_to_peak(a)) for a in 'xy'}
    zero_peak = {a: result.zero_peak(a) for a in 'xy'}
    for i, op in enumerate(result.ops):
        m = result.motions[i]
        row = {'speed_rpm': round(op.speed_rpm, 6), 'clearance_um': um(op.clearance),
               'interference_um': um(op.interference),
               'status': int(result.status[i]),
               'motion': m.kind if m else 'diverged', 'unsure': bool(m.unsure) if m else True,
               'period': m.period if m else None, 'rotor_model': result.rotor_model,
               'probe_station': result.probe_station}
        for axis, d in zip('xy', names):
            amplitude, p2p = size[axis]
            for key in (axis, d) if d in ('x_r', 'y_r') else (axis,):
                row[f'max_abs_{key}_um'] = um(amplitude[i])
                row[f'p2p_{key}_um'] = um(p2p[i])
            row[f'zero_peak_{axis}_um'] = um(zero_peak[axis][i])
        if extra:
            row.update(extra(i))
        rows.append(row)
    return rows


def _check_step(args):
    from ...core.params import RUN_RANGES, check_range
    check_range('step_s', args.step_s, *RUN_RANGES['step_s'])


def _run_sweep(args, model, ops, desc):
    from ...core.analysis import sweep
    _check_step(args)
    check_threads(args)
    rotor, station = rotor_from(args, model)
    bar, update = progress(len(ops), not args.no_progress and len(ops) > 1
                            and sys.stderr.isatty() and not args.json, desc)
    try:
        return sweep(model, ops, n_rev=args.revs, n_skip=args.transient_revs, start=args.start,
                     dt=args.step_s, threads=args.threads,
                     chunk=max(1, len(ops) // 20) if bar else 0, progress=update,
                     rotor=rotor, station=station)
    finally:
        if bar:
            bar.close()


def cmd_poincare(args) -> int:
    import numpy as np

    from .. import plots
    from ...core.analysis import sweep
    from ...core.params import validate_inputs
    _check_step(args)
    model = model_from(args)
    op = validate_inputs(args.speed_rpm, args.clearance_um, args.interference_um)
    rotor, station = rotor_from(args, model)
    res = sweep(model, [op], n_rev=args.revs, n_skip=args.transient_revs, start=args.start,
                dt=args.step_s, threads=1, rotor=rotor, station=station)
    pts = res.sections[0]
    xy, v = rotor.probe(pts, station), rotor.probe_velocity(pts, station)
    row = _sweep_json(res)[0]
    row['points_um'] = [[um(a), um(b)] for a, b in xy]
    row['points_shown'] = len(pts)
    if args.data:
        row['data'] = write_data(args.data, {'x_m': xy[:, 0], 'y_m': xy[:, 1],
                                              'vx_m_s': v[:, 0], 'vy_m_s': v[:, 1]})
    if args.output:
        from ...core.analysis import steady_run
        period = 2 * np.pi / op.speed
        run = steady_run(model, op, duration=min(0.5, 40 * period) + 20 * period,
                         transient=min(0.5, 40 * period), dt=args.step_s, start=args.start,
                         rotor=rotor, station=station)
        st = run.trajectory.states[run.steady]
        sx, sv = rotor.probe(st, station), rotor.probe_velocity(st, station)
        fig = plots.plot_phase_poincare(sx[:, 0], sv[:, 0], xy[:, 0], v[:, 0],
                                        title=f'{op.speed_rpm:g} rpm at {station}: '
                                              f'{row["motion"]}')
        row['output'] = plots.save(fig, args.output)
    return finish(args, row, [f'{op.speed_rpm:g} rpm: {row["motion"]}'
                               + (' (unsure)' if row['unsure'] else '')]
                   + [f'wrote {row[k]}' for k in ('data', 'output') if k in row])


def cmd_bifurcation(args) -> int:
    from dataclasses import replace

    import numpy as np

    from .. import plots
    from ...core.params import RPM, validate_inputs
    model = model_from(args)
    op = validate_inputs(args.speed_min_rpm, args.clearance_um, args.interference_um)
    validate_inputs(args.speed_max_rpm, args.clearance_um, args.interference_um)
    if not (args.speed_min_rpm > 0 and args.speed_max_rpm > args.speed_min_rpm
            and args.speeds >= 2):
        raise ValueError(f'speed range {args.speed_min_rpm:g} to {args.speed_max_rpm:g} rpm '
                         f'with {args.speeds} speeds: need 0 < min < max and speeds >= 2')
    speeds = np.linspace(args.speed_min_rpm, args.speed_max_rpm, args.speeds)
    ops = [replace(op, speed=float(n) * RPM) for n in speeds]
    res = _run_sweep(args, model, ops, 'bifurcation')
    rows = _sweep_json(res)
    out = {'clearance_um': args.clearance_um, 'interference_um': args.interference_um,
           'start': args.start, 'sweep': 'independent starts per speed', 'revs': args.revs,
           'transient_revs': args.transient_revs, 'rotor_model': res.rotor_model,
           'probe_station': res.probe_station, 'speeds': rows}
    jx = res.probe_index
    if args.data:
        out['data'] = write_data(args.data, {
            'speed_rpm': np.repeat(speeds, res.sections.shape[1]),
            'x_m': res.sections[:, :, jx].ravel(), 'y_m': res.sections[:, :, jx + 1].ravel()})
    if args.output:
        import matplotlib.pyplot as plt
        fig, axes = plt.subplots(2, 1, figsize=(9, 7), layout='constrained', sharex=True)
        plots.plot_bifurcation(speeds, res.sections[:, :, jx + 1], ax=axes[0],
                               title=f'C0 {args.clearance_um:g} um, dI {args.interference_um:g} '
                                     f'um, start {args.start}, y at {res.probe_station}')
        plots.plot_curves(speeds, {'x': res.max_amplitude('x') * 1e6,
                                   'y': res.max_amplitude('y') * 1e6},
                          xlabel='speed (rpm)', ylabel='max |displacement| (um)', ax=axes[1],
                          marker=None)
        out['output'] = plots.save(fig, args.output)
    lines = [f'{r["speed_rpm"]:8.1f} rpm  {r["motion"]:24s}{" (unsure)" if r["unsure"] else ""}'
             f'  max|y| {r["max_abs_y_um"]:.3f} um' for r in rows]
    return finish(args, out, lines + [f'wrote {out[k]}' for k in ('data', 'output')
                                       if k in out])


def cmd_fitmap(args) -> int:
    import itertools

    import numpy as np

    from .. import plots
    from ...core.params import load_model, validate_inputs, with_inputs
    base = load_model(args.config)
    unbalances = args.unbalance_gmm or [base.unbalance * 1e6]
    rows, results = [], {}
    cases = list(itertools.product(args.speed_rpm, args.clearance_um, args.interference_um))
    for n, c, i in cases:
        validate_inputs(n, c, i)
    for u in unbalances:
        model = with_inputs(base, unbalance_gmm=u, preload_n=args.preload_n)
        ops = [validate_inputs(n, c, i) for n, c, i in cases]
        res = _run_sweep(args, model, ops, f'fitmap {u:g} g mm')
        results[u] = res
        rows += _sweep_json(res, extra=lambda k, u=u: {'unbalance_gmm': u})
    out = {'start': args.start, 'revs': args.revs, 'transient_revs': args.transient_revs,
           'cases': rows}
    if args.data:
        out['data'] = write_data(args.data, {k: np.array([r[k] for r in rows]) for k in (
            'speed_rpm', 'clearance_um', 'interference_um', 'unbalance_gmm', 'max_abs_x_um',
            'max_abs_y_um', 'p2p_x_um', 'p2p_y_um', 'zero_peak_x_um', 'zero_peak_y_um')})
    if args.output:
        import matplotlib.pyplot as plt
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), layout='constrained')
        n0 = args.speed_rpm[0]
        sel = [r for r in rows if r['speed_rpm'] == n0]
        by_c = {}
        by_i = {}
        for r in sel:
            tag = f'{r["unbalance_gmm"]:g} g mm'
            by_c.setdefault((r['clearance_um'], tag), []).append(r)
            by_i.setdefault((r['interference_um'], tag), []).append(r)
        for (c, tag), rs in sorted(by_c.items()):
            xs = [r['interference_um'] for r in rs]
            for d, style in (('x', '--'), ('y', '-')):
                axes[0].plot(xs, [r[f'max_abs_{d}_um'] for r in rs], style, marker='o', ms=3,
                             label=f'C0 {c:g} um {d} {tag}')
        for (i, tag), rs in sorted(by_i.items()):
            xs = [r['clearance_um'] for r in rs]
            for d, style in (('x', '--'), ('y', '-')):
                axes[1].plot(xs, [r[f'max_abs_{d}_um'] for r in rs], style, marker='o', ms=3,
                             label=f'dI {i:g} um {d} {tag}')
        for ax, xl in ((axes[0], 'interference fit (um)'), (axes[1], 'clearance fit C0 (um)')):
            ax.set_xlabel(xl)
            ax.set_ylabel('max |displacement| (um)')
            ax.set_title(f'{n0:g} rpm')
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=6)
        out['output'] = plots.save(fig, args.output)
    lines = [f'{r["speed_rpm"]:8.1f} rpm C0 {r["clearance_um"]:5.2f} '
             f'dI {r["interference_um"]:5.2f} U {r["unbalance_gmm"]:g}: '
             f'max|x| {r["max_abs_x_um"]:.3f} '
             f'max|y| {r["max_abs_y_um"]:.3f} um  {r["motion"]}' for r in rows]
    return finish(args, out, lines + [f'wrote {out[k]}' for k in ('data', 'output')
                                       if k in out])

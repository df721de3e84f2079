"""Subcommands over one operating point: simulate, spectrum, orbit (the sweeps, poincare,
bifurcation and fitmap, are :mod:`spindle_sim.features.sweeps`)."""

from __future__ import annotations

import sys

from ...core import DEFAULT_ROTOR
from ...cli.flags import (finish, model_args, op_args, out_args, progress,
                          rotor_args, run_args, um, write_data)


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

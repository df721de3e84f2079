"""Sweep subcommands: poincare, bifurcation, fitmap (once-per-revolution sections over
operating points, :func:`spindle_sim.core.analysis.sweep`)."""

from __future__ import annotations

import sys

from ...core import SWEEP_ROTOR
from ...cli.flags import (check_threads, finish, model_args, model_from, op_args, out_args,
                          progress, rotor_args, rotor_from, sweep_args, um, write_data)


def add_parsers(sub) -> None:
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
        from .compute import phase_trajectory
        sx, sv = phase_trajectory(model, op, rotor, station, dt=args.step_s, start=args.start)
        fig = plots.plot_phase_poincare(sx[:, 0], sv[:, 0], xy[:, 0], v[:, 0],
                                        title=f'{op.speed_rpm:g} rpm at {station}: '
                                              f'{row["motion"]}')
        row['output'] = plots.save(fig, args.output)
    return finish(args, row, [f'{op.speed_rpm:g} rpm: {row["motion"]}'
                               + (' (unsure)' if row['unsure'] else '')]
                   + [f'wrote {row[k]}' for k in ('data', 'output') if k in row])


def cmd_bifurcation(args) -> int:
    import numpy as np

    from .compute import bifurcation_speeds
    model = model_from(args)
    speeds, ops = bifurcation_speeds(args.speed_min_rpm, args.speed_max_rpm, args.speeds,
                                     args.clearance_um, args.interference_um)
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
        from .. import plots
        from .plots import bifurcation_figure
        fig = bifurcation_figure(
            speeds, res.sections[:, :, jx + 1], res.max_amplitude('x') * 1e6,
            res.max_amplitude('y') * 1e6,
            title=f'C0 {args.clearance_um:g} um, dI {args.interference_um:g} '
                  f'um, start {args.start}, y at {res.probe_station}')
        out['output'] = plots.save(fig, args.output)
    lines = [f'{r["speed_rpm"]:8.1f} rpm  {r["motion"]:24s}{" (unsure)" if r["unsure"] else ""}'
             f'  max|y| {r["max_abs_y_um"]:.3f} um' for r in rows]
    return finish(args, out, lines + [f'wrote {out[k]}' for k in ('data', 'output')
                                       if k in out])


def cmd_fitmap(args) -> int:
    import numpy as np

    from ...core.params import load_model, with_inputs
    from .compute import fitmap_cases
    base = load_model(args.config)
    unbalances = args.unbalance_gmm or [base.unbalance * 1e6]
    rows = []
    ops = fitmap_cases(args.speed_rpm, args.clearance_um, args.interference_um)
    for u in unbalances:
        model = with_inputs(base, unbalance_gmm=u, preload_n=args.preload_n)
        res = _run_sweep(args, model, ops, f'fitmap {u:g} g mm')
        rows += _sweep_json(res, extra=lambda k, u=u: {'unbalance_gmm': u})
    out = {'start': args.start, 'revs': args.revs, 'transient_revs': args.transient_revs,
           'cases': rows}
    if args.data:
        out['data'] = write_data(args.data, {k: np.array([r[k] for r in rows]) for k in (
            'speed_rpm', 'clearance_um', 'interference_um', 'unbalance_gmm', 'max_abs_x_um',
            'max_abs_y_um', 'p2p_x_um', 'p2p_y_um', 'zero_peak_x_um', 'zero_peak_y_um')})
    if args.output:
        from .. import plots
        from .plots import fitmap_figure
        out['output'] = plots.save(fitmap_figure(rows, args.speed_rpm[0]), args.output)
    lines = [f'{r["speed_rpm"]:8.1f} rpm C0 {r["clearance_um"]:5.2f} '
             f'dI {r["interference_um"]:5.2f} U {r["unbalance_gmm"]:g}: '
             f'max|x| {r["max_abs_x_um"]:.3f} '
             f'max|y| {r["max_abs_y_um"]:.3f} um  {r["motion"]}' for r in rows]
    return finish(args, out, lines + [f'wrote {out[k]}' for k in ('data', 'output')
                                       if k in out])

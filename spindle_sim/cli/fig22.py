"""``spindle-sim fig22``: amplitude and 1X at the probe against speed (the paper's Fig. 22 run).

The test rig's conditions (paper Sec. 4): clearance 6 um, interference 10 um, 1000-20000 rpm,
the vibrometer on the shaft end. For each speed the engine (the node's) runs the chosen rotor
model from its static equilibrium and analyses the probe's true motion after the transient:
0-peak amplitude (half the peak-to-peak) and 1X per direction. The rig's two critical-speed
ranges (6000-8000 and 12000-14000 rpm) are shaded on the figure.
"""

from __future__ import annotations

import sys

from ._common import (RIG_RANGES_RPM, finish, integrator_arg, model_args, progress, rig_args,
                      rig_speeds)


def add_parsers(sub) -> None:
    s = sub.add_parser(
        'fig22', help='amplitude and 1X at the shaft end against speed (paper Fig. 22)',
        description="One steady run per speed at the test rig's fits through the engine the "
                    "node runs: 0-peak amplitude and 1X of the probe's motion per direction, "
                    "one row per speed, the rig's critical ranges shaded on the figure.")
    model_args(s)
    s.add_argument('--rotor', choices=('lumped', 'flexible'), default='flexible',
                   help='rotor model (default flexible: the one with a shaft end)')
    s.add_argument('--probe-station', metavar='STATION', default=None,
                   help="where the vibrometer looks (default: the model's own, flexible: "
                        'shaft_end)')
    integrator_arg(s)
    rig_args(s, 20)
    s.add_argument('--duration-s', type=float, default=0.4, metavar='S',
                   help='simulated time per speed (default 0.4)')
    s.add_argument('--transient-s', type=float, default=0.2, metavar='S',
                   help='discarded before the analysis (default 0.2)')
    s.add_argument('--output', metavar='PNG', default=None, help='draw the figure to this PNG')
    s.set_defaults(func=cmd_fig22)


def cmd_fig22(args) -> int:
    from ..core.params import check_range, load_model, validate_run
    from ..engine import headless as H

    speeds = rig_speeds(args)
    check_range('speed_rpm', float(speeds.min()), 1.0, 24000.0, 'rpm')
    model = load_model(args.config)
    transient = validate_run(args.duration_s, args.transient_s, 1e-5, float(speeds.min()))
    rows = []
    bar, update = progress(len(speeds), sys.stderr.isatty() and not args.json, 'fig22')
    try:
        for k, n in enumerate(speeds):
            values = H.values_for(model, speed_rpm=float(n), clearance_um=args.clearance_um,
                                  interference_um=args.interference_um,
                                  rotor_model=args.rotor, integrator=args.integrator,
                                  probe_station=args.probe_station or '')
            s = H.steady(model, values, args.duration_s, transient)
            rows.append({'speed_rpm': float(n), 'probe_station': s['probe_station'],
                         'amplitude_x_um': s['amplitude_x'] * 1e6,
                         'amplitude_y_um': s['amplitude_y'] * 1e6,
                         'max_amplitude_um': max(s['amplitude_x'], s['amplitude_y']) * 1e6,
                         'amplitude_1x_x_um': s['harmonics_x'][1.0] * 1e6,
                         'amplitude_1x_y_um': s['harmonics_y'][1.0] * 1e6,
                         'divergences': s['divergences']})
            update(k + 1)
    finally:
        if bar:
            bar.close()
    out = {'rotor_model': args.rotor, 'integrator': args.integrator,
           'clearance_um': args.clearance_um,
           'interference_um': args.interference_um, 'duration_s': args.duration_s,
           'transient_s': transient, 'rig_critical_ranges_rpm': [list(r) for r in RIG_RANGES_RPM],
           'speeds': rows}
    if args.output:
        from .. import plots
        fig = plots.plot_curves(
            speeds, {'max amplitude (0-peak)': [r['max_amplitude_um'] for r in rows],
                     '1X x': [r['amplitude_1x_x_um'] for r in rows],
                     '1X y': [r['amplitude_1x_y_um'] for r in rows]},
            xlabel='speed (rpm)', ylabel=f'at {rows[0]["probe_station"]} (um)',
            title=f'{args.rotor} rotor, C0 {args.clearance_um:g} um, dI '
                  f'{args.interference_um:g} um (paper Fig. 22 conditions)')
        for lo, hi in RIG_RANGES_RPM:
            fig.axes[0].axvspan(lo, hi, alpha=0.12, color='tab:red')
        out['output'] = plots.save(fig, args.output)
    return finish(args, out, [
        f'{r["speed_rpm"]:8.0f} rpm  max {r["max_amplitude_um"]:8.3f} um  1X x '
        f'{r["amplitude_1x_x_um"]:7.3f}  y {r["amplitude_1x_y_um"]:7.3f} um' for r in rows]
        + ([f'wrote {out["output"]}'] if 'output' in out else []))

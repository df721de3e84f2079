"""``spindle-sim fig22``: amplitude and 1X at the probe against speed (the paper's Fig. 22 run).

The test rig's conditions (paper Sec. 4): clearance 6 um, interference 10 um (or the fits of
``--config``'s model file: config/ht170_rig.yaml, a calibrated model), 1000-20000 rpm, the
vibrometer on the shaft end. For each speed the engine (the node's) runs the chosen rotor model
from its static equilibrium and analyses the probe's true motion after the transient, per
direction, as a vibrometer (which has no absolute zero) sees it: ``zero_peak_*_um``, the largest
distance from the mean; ``p2p_*_um``, peak to peak; and, which only a simulation knows,
``max_abs_*_um``, the largest distance from the bore centre; with the 1X amplitude. The figure
draws the first two; the rig's two critical-speed ranges (6000-8000 and 12000-14000 rpm) are
shaded.
"""

from __future__ import annotations

import sys

from ...cli.flags import (RIG_RANGES_RPM, finish, integrator_arg, model_args, progress, rig_args,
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


def vibrometer_amplitudes(s: dict) -> dict:
    """Per direction, in um, from an orbit summary (SI; min, max, mean, max_abs): the 0-peak
    amplitude about the mean, peak-to-peak, the largest distance from the bore centre."""
    out = {}
    for a in 'xy':
        lo, hi, mean = s[f'min_{a}'], s[f'max_{a}'], s[f'mean_{a}']
        out[f'zero_peak_{a}_um'] = max(hi - mean, mean - lo) * 1e6
    for a in 'xy':
        out[f'p2p_{a}_um'] = (s[f'max_{a}'] - s[f'min_{a}']) * 1e6
    for a in 'xy':
        out[f'max_abs_{a}_um'] = s[f'max_abs_{a}'] * 1e6
    return out


def cmd_fig22(args) -> int:
    from ...core.params import check_range, load_model, validate_run
    from ...engine import headless as H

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
            row = {'speed_rpm': float(n), 'probe_station': s['probe_station']}
            row.update(vibrometer_amplitudes(s))
            row.update({'amplitude_1x_x_um': s['harmonics_x'][1.0] * 1e6,
                        'amplitude_1x_y_um': s['harmonics_y'][1.0] * 1e6,
                        'divergences': s['divergences']})
            rows.append(row)
            update(k + 1)
    finally:
        if bar:
            bar.close()
    out = {'rotor_model': args.rotor, 'integrator': args.integrator,
           'clearance_um': args.clearance_um, 'interference_um': args.interference_um,
           'fits_from': getattr(args, 'fits_source', None), 'duration_s': args.duration_s,
           'transient_s': transient, 'rig_critical_ranges_rpm': [list(r) for r in RIG_RANGES_RPM],
           'speeds': rows}
    if args.output:
        from .. import plots
        fig = plots.plot_curves(
            speeds, {f'{k} {a}': [r[f'{key}_{a}_um'] for r in rows]
                     for key, k in (('zero_peak', '0-peak about the mean'),
                                    ('p2p', 'peak-to-peak')) for a in 'xy'},
            xlabel='speed (rpm)', ylabel=f'at {rows[0]["probe_station"]} (um)',
            title=f'{args.rotor} rotor, C0 {args.clearance_um:.3g} um, dI '
                  f'{args.interference_um:.3g} um (paper Fig. 22 conditions)')
        for lo, hi in RIG_RANGES_RPM:
            fig.axes[0].axvspan(lo, hi, alpha=0.12, color='tab:red')
        out['output'] = plots.save(fig, args.output)
    return finish(args, out, [
        f'{r["speed_rpm"]:8.0f} rpm  0-peak x {r["zero_peak_x_um"]:7.3f} y '
        f'{r["zero_peak_y_um"]:7.3f}  p-p x {r["p2p_x_um"]:7.3f} y {r["p2p_y_um"]:7.3f}  1X x '
        f'{r["amplitude_1x_x_um"]:7.3f} y {r["amplitude_1x_y_um"]:7.3f} um' for r in rows]
        + ([f'wrote {out["output"]}'] if 'output' in out else []))

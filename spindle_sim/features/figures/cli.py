"""``spindle-sim figures``, ``campbell`` and ``fig22``: the paper-figure analogues and the
paper-vs-model table, the Campbell diagram, and the paper's Fig. 22 run.

``fig22``: the test rig's conditions (paper Sec. 4): clearance 6 um, interference 10 um (or the
fits of ``--config``'s model file: config/ht170_rig.yaml, a calibrated model), 1000-20000 rpm,
the vibrometer on the shaft end. For each speed the engine (the node's) runs the chosen rotor
model from its static equilibrium and analyses the probe's true motion after the transient, per
direction, as a vibrometer (which has no absolute zero) sees it: ``zero_peak_*_um``, the largest
distance from the mean; ``p2p_*_um``, peak to peak; and, which only a simulation knows,
``max_abs_*_um``, the largest distance from the bore centre; with the 1X amplitude
(:func:`.compute.fig22_rows`). The figure draws the first two; the rig's two critical-speed
ranges (6000-8000 and 12000-14000 rpm) are shaded.
"""

from __future__ import annotations

import sys

from ...core import DEFAULT_ROTOR
from ...cli.flags import (RIG_RANGES_RPM, check_threads, command, finish, integrator_arg,
                          output_arg, progress, rig_args, rig_speeds, threads_arg)


def add_parsers(sub) -> None:
    p = command(sub, 'figures', cmd_figures,
                help='every paper-figure analogue (Figs. 3, 6, 9-19)')
    p.add_argument('outdir', help='folder for the PNGs and summary.json')
    p.add_argument('--quick', action='store_true', help='coarser sweeps (a minute, not ten)')
    p.add_argument('--rotor', choices=('lumped', 'flexible'), default='lumped',
                   help="rotor model (default lumped: the paper's own model, whose figures "
                        'these are; flexible: the same analyses at the shaft end)')
    threads_arg(p)

    p = command(sub, 'campbell', cmd_campbell,
                help='Campbell diagram: forward/backward whirl vs speed, critical speeds')
    p.add_argument('--rotor', choices=('lumped', 'flexible'), default=DEFAULT_ROTOR,
                   help=f"rotor model (default {DEFAULT_ROTOR}, the node's)")
    rig_args(p, 39)
    p.add_argument('--modes', type=int, default=6,
                   help='forward and backward whirl lines to keep (default 6)')
    output_arg(p, 'draw the diagram to this PNG')

    p = command(sub, 'fig22', cmd_fig22,
                help='amplitude and 1X at the shaft end against speed (paper Fig. 22)')
    p.add_argument('--rotor', choices=('lumped', 'flexible'), default='flexible',
                   help='rotor model (default flexible: the one with a shaft end)')
    p.add_argument('--probe-station', metavar='STATION', default=None,
                   help="where the vibrometer looks (default: the model's own, flexible: "
                        'shaft_end)')
    integrator_arg(p)
    rig_args(p, 20)
    p.add_argument('--duration-s', type=float, default=0.4, metavar='S',
                   help='simulated time per speed (default 0.4)')
    p.add_argument('--transient-s', type=float, default=0.2, metavar='S',
                   help='discarded before the analysis (default 0.2)')
    output_arg(p)


def cmd_figures(args) -> int:
    """Regenerate the analogues of the paper's Figs. 3, 6 and 9-19 into OUTDIR, with
    summary.json: the paper's numbers next to ours."""
    from ...cli.output import dumps
    from ...core.params import load_model
    from . import plots
    from .compute import FigureSet
    check_threads(args)
    model = load_model(args.config)
    log = (lambda msg: None) if args.json else (lambda msg: print(msg, file=sys.stderr))
    figures = FigureSet(model, args.outdir, quick=args.quick, progress=log,
                        threads=args.threads, rotor=args.rotor)
    summary = figures.run(draw=plots.draw)
    path = figures.out / 'summary.json'
    path.write_text(dumps(summary))        # strict JSON: NaN / inf as null
    summary['files'].append(str(path))
    if args.json:
        return finish(args, summary, [])
    else:
        for row in summary['paper_vs_model']:
            ours = row['ours']
            ours = f'{ours:.3f}' if isinstance(ours, float) else ours
            print(f'{row["quantity"]:70s} paper {row["paper"]!s:>10s}  ours {ours!s:>12s} '
                  f'{row["unit"]}')
        print('\n'.join(f'wrote {f}' for f in summary['files']))
    return 0


def cmd_campbell(args) -> int:
    """Forward and backward whirl frequencies against speed, linearised about the static
    equilibrium at each speed (bore-contact tangent stiffness included), the 1X and 2X lines
    and the critical speeds where they cross."""
    from ...core.flexible.campbell import campbell
    from ...core.params import load_model
    from ...core.rotor import rotor_model

    speeds = rig_speeds(args)
    if not 1 <= args.modes <= 40:
        raise ValueError(f'modes={args.modes} is outside the allowed range 1 to 40')
    model = load_model(args.config)
    rotor = rotor_model(args.rotor, model)
    res = campbell(rotor, model, speeds, args.clearance_um, args.interference_um, args.modes)
    out = dict(rotor=args.rotor, clearance_um=args.clearance_um,
               interference_um=args.interference_um, speed_rpm=res['speed_rpm'].tolist(),
               forward_hz=res['forward_hz'].tolist(), backward_hz=res['backward_hz'].tolist(),
               critical=res['critical'], rig_critical_ranges_rpm=[list(r) for r in RIG_RANGES_RPM])
    if args.output:
        from .plots import plot_campbell
        fig = plot_campbell(res, title=f'Campbell diagram, {args.rotor} rotor, C0 '
                                       f'{args.clearance_um:g} um, I {args.interference_um:g} um')
        fig.savefig(args.output, dpi=120)
        out['output'] = args.output
    lines = [f'{c["whirl"]:8s} mode {c["mode"]} x {c["order"]:g}: {c["speed_rpm"]:8.0f} rpm '
             f'({c["frequency_hz"]:.1f} Hz)' for c in res['critical']]
    return finish(args, out, ['critical speeds (rig: 6000-8000 and 12000-14000 rpm):'] + lines)


def cmd_fig22(args) -> int:
    """One steady run per speed at the test rig's fits through the engine the node runs: 0-peak
    amplitude and 1X of the probe's motion per direction, one row per speed, the rig's critical
    ranges shaded on the figure."""
    from ...core.params import check_range, load_model, validate_run
    from .compute import fig22_rows

    speeds = rig_speeds(args)
    check_range('speed_rpm', float(speeds.min()), 1.0, 24000.0, 'rpm')
    model = load_model(args.config)
    transient = validate_run(args.duration_s, args.transient_s, 1e-5, float(speeds.min()))
    bar, update = progress(len(speeds), sys.stderr.isatty() and not args.json, 'fig22')
    try:
        rows = fig22_rows(model, speeds, args.clearance_um, args.interference_um, args.rotor,
                          args.integrator, args.probe_station or '', args.duration_s, transient,
                          update)
    finally:
        if bar:
            bar.close()
    out = {'rotor_model': args.rotor, 'integrator': args.integrator,
           'clearance_um': args.clearance_um, 'interference_um': args.interference_um,
           'fits_from': getattr(args, 'fits_source', None), 'duration_s': args.duration_s,
           'transient_s': transient, 'rig_critical_ranges_rpm': [list(r) for r in RIG_RANGES_RPM],
           'speeds': rows}
    if args.output:
        from .. import plots as base
        from .plots import fig22_figure
        fig = fig22_figure(speeds, rows, RIG_RANGES_RPM,
                           title=f'{args.rotor} rotor, C0 {args.clearance_um:.3g} um, dI '
                                 f'{args.interference_um:.3g} um (paper Fig. 22 conditions)')
        out['output'] = base.save(fig, args.output)
    return finish(args, out, [
        f'{r["speed_rpm"]:8.0f} rpm  0-peak x {r["zero_peak_x_um"]:7.3f} y '
        f'{r["zero_peak_y_um"]:7.3f}  p-p x {r["p2p_x_um"]:7.3f} y {r["p2p_y_um"]:7.3f}  1X x '
        f'{r["amplitude_1x_x_um"]:7.3f} y {r["amplitude_1x_y_um"]:7.3f} um' for r in rows]
        + ([f'wrote {out["output"]}'] if 'output' in out else []))

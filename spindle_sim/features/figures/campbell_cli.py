"""``spindle-sim campbell``: whirl frequencies against speed and the critical speeds."""

from __future__ import annotations

from ...core import DEFAULT_ROTOR
from ...cli.flags import RIG_RANGES_RPM, finish, model_args, rig_args, rig_speeds


def add_parsers(sub) -> None:
    s = sub.add_parser(
        'campbell', help='Campbell diagram: forward/backward whirl vs speed, critical speeds',
        description='Forward and backward whirl frequencies against speed, linearised about '
                    'the static equilibrium at each speed (bore-contact tangent stiffness '
                    'included), the 1X and 2X lines and the critical speeds where they cross.')
    model_args(s)
    s.add_argument('--rotor', choices=('lumped', 'flexible'), default=DEFAULT_ROTOR,
                   help=f"rotor model (default {DEFAULT_ROTOR}, the node's)")
    rig_args(s, 39)
    s.add_argument('--modes', type=int, default=6,
                   help='forward and backward whirl lines to keep (default 6)')
    s.add_argument('--output', metavar='PNG', default=None, help='draw the diagram to this PNG')
    s.set_defaults(func=cmd_campbell)


def cmd_campbell(args) -> int:
    from ...core.flexible.campbell import campbell, plot_campbell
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
        fig = plot_campbell(res, title=f'Campbell diagram, {args.rotor} rotor, C0 '
                                       f'{args.clearance_um:g} um, I {args.interference_um:g} um')
        fig.savefig(args.output, dpi=120)
        out['output'] = args.output
    lines = [f'{c["whirl"]:8s} mode {c["mode"]} x {c["order"]:g}: {c["speed_rpm"]:8.0f} rpm '
             f'({c["frequency_hz"]:.1f} Hz)' for c in res['critical']]
    return finish(args, out, ['critical speeds (rig: 6000-8000 and 12000-14000 rpm):'] + lines)

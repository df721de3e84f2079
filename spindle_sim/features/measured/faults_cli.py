"""``spindle-sim bearing-frequencies``: the defect frequencies of the model's bearings."""

from __future__ import annotations

import math

from ...cli.flags import finish, json_arg

KEYS = ('FTF', 'BPFO', 'BPFI', 'BSF')


def add_parsers(sub) -> None:
    p = sub.add_parser(
        'bearing-frequencies', help='BPFO, BPFI, BSF, FTF of a bearing at a speed and preload',
        description="Characteristic defect frequencies of one of the model's bearings with "
                    "the contact angles Jones' model computes at the speed, preload and fit "
                    '(outer raceway control), and the textbook values at the nominal angle.')
    p.add_argument('--config', metavar='YAML', default=None,
                   help='spindle model data (default: the packaged config/spindle_model.yaml)')
    json_arg(p)
    p.add_argument('--bearing', required=True, metavar='NAME',
                   help="the model's bearing: 7009C (front) or 7008C (rear), or front / rear")
    p.add_argument('--speed-rpm', type=float, required=True, metavar='RPM', help='shaft speed')
    p.add_argument('--preload-n', type=float, default=None, metavar='N',
                   help="axial preload (default: the model file's, 450 N)")
    p.add_argument('--interference-um', type=float, default=2.0, metavar='UM',
                   help="inner-ring interference fit (default 2, the node's default)")
    p.set_defaults(func=cmd_bearing_frequencies)


def frequencies_json(model, bearing: str, speed_rpm: float, interference_um: float) -> dict:
    from ...core import bearing_faults as bf
    from ...core.params import RPM, UM, check_range
    check_range('speed_rpm', speed_rpm)
    check_range('interference_um', interference_um)
    side = bf.side_of_bearing(model, bearing)
    k = bf.bearing_kinematics(model, side, speed_rpm * RPM, interference_um * UM)
    b = model.bearing(side)
    nominal = bf.textbook_frequencies(b.pitch_d, b.ball_d, b.n_balls, b.contact_angle,
                                      speed_rpm / 60.0)
    return {'bearing': k.bearing, 'position': 'front' if side == 'left' else 'rear',
            'speed_rpm': speed_rpm, 'shaft_hz': speed_rpm / 60.0,
            'preload_n': model.preload, 'interference_um': interference_um,
            'n_balls': b.n_balls, 'ball_d_mm': b.ball_d * 1e3, 'pitch_d_mm': b.pitch_d * 1e3,
            'contact_angle_inner_deg': math.degrees(k.contact_angle_inner),
            'contact_angle_outer_deg': math.degrees(k.contact_angle_outer),
            'nominal_contact_angle_deg': math.degrees(b.contact_angle),
            'frequencies_hz': {key: k.frequencies[key] for key in KEYS},
            'orders': {key: k.orders[key] for key in KEYS},
            'textbook_nominal_hz': {key: nominal[key] for key in KEYS}}


def cmd_bearing_frequencies(args) -> int:
    from ...core.params import load_model, with_inputs
    model = with_inputs(load_model(args.config), preload_n=args.preload_n)
    out = frequencies_json(model, args.bearing, args.speed_rpm, args.interference_um)
    lines = [f'{out["bearing"]} ({out["position"]}) at {out["speed_rpm"]:g} rpm, preload '
             f'{out["preload_n"]:g} N: contact angle inner '
             f'{out["contact_angle_inner_deg"]:.2f} deg, outer '
             f'{out["contact_angle_outer_deg"]:.2f} deg (nominal '
             f'{out["nominal_contact_angle_deg"]:g} deg)']
    for key in KEYS:
        lines.append(f'  {key:4s} {out["frequencies_hz"][key]:10.2f} Hz  '
                     f'({out["orders"][key]:.4f} X; textbook at nominal angle '
                     f'{out["textbook_nominal_hz"][key]:.2f} Hz)')
    return finish(args, out, lines)

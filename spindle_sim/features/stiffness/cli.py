"""``spindle-sim stiffness``: support stiffness against clearance and interference fits."""

from __future__ import annotations

from ...cli.flags import finish, model_args

FIG3_MARKS = [(0.0, 161.91e6, 'paper 161.91'), (10.0, 64.87e6, 'paper 64.87')]
FIG6_MARKS = [(2.0, 222.3e6, 'paper 222.3'), (20.0, 245.14e6, 'paper 245.14')]


def add_parsers(sub) -> None:
    s = sub.add_parser(
        'stiffness', help='support stiffness against clearance and interference (Figs. 3, 6)',
        description="One bearing's outer-ring stiffness against clearance fit (paper Fig. 3) "
                    'and inner-ring stiffness against interference fit (Fig. 6), one curve '
                    'per speed; stiffness in N/m in --json, kN/mm on the plots.')
    model_args(s)
    s.add_argument('--bearing', default='both',
                   help='7009C (front), 7008C (rear) or both (default)')
    s.add_argument('--speed-rpm', type=float, nargs='+',
                   default=[0.0, 5000.0, 10000.0, 15000.0, 20000.0], metavar='RPM',
                   help='speeds, one curve each (default 0 5000 10000 15000 20000)')
    s.add_argument('--clearance-um', type=float, nargs='+',
                   default=[float(c) for c in range(0, 13)], metavar='UM',
                   help='outer-ring clearance fits C_0 to evaluate (default 0..12)')
    s.add_argument('--interference-um', type=float, nargs='+',
                   default=[float(i) for i in range(2, 23, 2)], metavar='UM',
                   help='inner-ring interference fits to evaluate (default 2..22)')
    s.add_argument('--output', metavar='PNG', default=None,
                   help='draw the Fig. 3 / Fig. 6 analogues to this PNG')
    s.set_defaults(func=cmd_stiffness)


def cmd_stiffness(args) -> int:
    import numpy as np

    from ...core.params import RPM, UM, load_model, validate_inputs
    from ...core.clearance import outer_ring_state
    from ...core.interference import inner_ring_stiffness_table
    from ...core.stiffness import side_of

    model = load_model(args.config)
    names = [model.front.name, model.rear.name] if args.bearing == 'both' else [args.bearing]
    sides = [side_of(model, b) for b in names]
    for n in args.speed_rpm:
        for c in args.clearance_um:
            for i in args.interference_um:
                validate_inputs(n, c, i)
    speeds = np.array(args.speed_rpm) * RPM
    result = {'outer_ring': [], 'inner_ring': [], 'combination': model.combination}
    curves = {}
    for name, side in zip(names, sides):
        k_in = inner_ring_stiffness_table(model, side, np.array(args.interference_um) * UM,
                                          speeds)
        for a, n in enumerate(args.speed_rpm):
            for c in args.clearance_um:
                st = outer_ring_state(model, side, c * UM, n * RPM)
                result['outer_ring'].append({
                    'bearing': name, 'speed_rpm': n, 'clearance_um': c,
                    'effective_clearance_um': st.clearance / UM,
                    'load_n': st.load, 'stiffness_n_per_m': st.stiffness,
                    'support_stiffness_n_per_m': model.combine(st.stiffness)})
            for b, i in enumerate(args.interference_um):
                result['inner_ring'].append({
                    'bearing': name, 'speed_rpm': n, 'interference_um': i,
                    'stiffness_n_per_m': float(k_in[a, b]),
                    'support_stiffness_n_per_m': model.combine(float(k_in[a, b]))})
        curves[name] = k_in
    if args.output:
        result['output'] = _draw_stiffness(model, names, sides, args, curves)
    if args.json:
        return finish(args, result, [])
    else:
        print(f'{"bearing":8s} {"rpm":>7s} {"C0 um":>6s} {"k_b kN/mm":>10s}')
        for r in result['outer_ring']:
            print(f'{r["bearing"]:8s} {r["speed_rpm"]:7.0f} {r["clearance_um"]:6.2f} '
                  f'{r["stiffness_n_per_m"] / 1e6:10.2f}')
        print(f'{"bearing":8s} {"rpm":>7s} {"dI um":>6s} {"k_r kN/mm":>10s}')
        for r in result['inner_ring']:
            print(f'{r["bearing"]:8s} {r["speed_rpm"]:7.0f} {r["interference_um"]:6.2f} '
                  f'{r["stiffness_n_per_m"] / 1e6:10.2f}')
        if args.output:
            print(f'wrote {result["output"]}')
    return 0


def _draw_stiffness(model, names, sides, args, curves_in) -> str:
    import matplotlib.pyplot as plt
    import numpy as np

    from .. import plots
    from ...core.clearance import outer_ring_state
    from ...core.interference import inner_ring_stiffness_table
    from ...core.params import RPM, UM

    fig, axes = plt.subplots(len(names), 2, figsize=(11, 4.2 * len(names)), layout='constrained',
                             squeeze=False)
    c_fine = np.linspace(min(args.clearance_um), max(args.clearance_um), 49)
    i_fine = np.linspace(min(args.interference_um), max(args.interference_um), 21)
    for row, (name, side) in enumerate(zip(names, sides)):
        outer = {n: [outer_ring_state(model, side, c * UM, n * RPM).stiffness for c in c_fine]
                 for n in args.speed_rpm}
        k_in = inner_ring_stiffness_table(model, side, i_fine * UM, np.array(args.speed_rpm) * RPM)
        inner = {n: k_in[a] for a, n in enumerate(args.speed_rpm)}
        first = row == 0 and name == model.front.name
        plots.plot_stiffness_curves(c_fine, outer, xlabel='clearance fit C_0 (um)',
                                    title=f'{name} outer ring (Fig. 3)',
                                    marks=FIG3_MARKS if first else None, ax=axes[row, 0])
        plots.plot_stiffness_curves(i_fine, inner, xlabel='interference fit (um)',
                                    title=f'{name} inner ring (Fig. 6)',
                                    marks=FIG6_MARKS if first else None, ax=axes[row, 1])
    return plots.save(fig, args.output)

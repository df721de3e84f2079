"""Shared flags and helpers of the ``spindle-sim`` subcommands.

Only argparse and the standard library at import time: building the parser must stay fast, so
numpy, the core and everything heavy are imported inside the functions that run a command.
"""

from __future__ import annotations

import argparse
import sys

from ..core.params import DEFAULTS      # (stdlib only: the one table of defaults)


def _d(name: str):
    """The commands' default of ``name`` (the table says why it differs from the node's)."""
    return DEFAULTS[name].command


def _step_text() -> str:
    return f'{_d("step_s"):.0e}'.replace('e-0', 'e-')      # 1e-5


def command(sub, name: str, func, help: str, description: str | None = None,
            config: bool = True, **kw) -> argparse.ArgumentParser:
    """Register subcommand ``name``, run by ``func``: its one-line ``help``, its description
    (default: ``func``'s docstring, which argparse re-wraps), and --config / --json
    (``config``) or --json alone."""
    p = sub.add_parser(name, help=help, description=description or func.__doc__, **kw)
    (model_args if config else json_arg)(p)
    p.set_defaults(func=func)
    return p


def model_args(p: argparse.ArgumentParser) -> None:
    p.add_argument('--config', metavar='YAML', default=None,
                   help='spindle model data (default: the packaged config/spindle_model.yaml)')
    json_arg(p)


def json_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument('--json', action='store_true',
                   help='print a JSON summary on stdout (strict JSON: NaN and inf as null)')


def op_args(p, multi=False, speed=True):
    """Operating point flags; ``speed=False`` for commands that take their speeds elsewhere."""
    nargs = '+' if multi else None
    more = ' (one or more)' if multi else ''
    if speed:
        n0 = _d('speed_rpm')
        p.add_argument('--speed-rpm', type=float, default=[n0] if multi else n0,
                       nargs=nargs, metavar='RPM', help=f'spindle speed{more} (default {n0:g})')
    c0, i0 = _d('clearance_um'), _d('interference_um')
    p.add_argument('--clearance-um', type=float, default=None, nargs=nargs,
                   metavar='UM', help=f'outer-ring clearance fit C_0{more} (default: the '
                                      f"model file's fits, else {c0:g})")
    p.add_argument('--interference-um', type=float, default=None,
                   nargs=nargs, metavar='UM',
                   help=f"inner-ring interference fit{more} (default: the model file's fits, "
                        f'else {i0:g})')
    p.set_defaults(_fits_default=(c0, i0, multi))
    p.add_argument('--unbalance-gmm', type=float, default=None, nargs=nargs, metavar='GMM',
                   help=f'rotor unbalance{more} (default from config: '
                        f'{_d("unbalance_gmm"):g} g mm)')
    p.add_argument('--preload-n', type=float, default=None, metavar='N',
                   help=f'axial preload (default from config: {_d("preload_n"):g} N)')


def rotor_args(p, default: str) -> None:
    """--rotor and --probe-station (``default``: the command's rotor model)."""
    other = {'flexible': 'lumped', 'lumped': 'flexible'}[default]
    what = {'flexible': 'the flexible FE rotor with tilt, probe at the shaft end',
            'lumped': "the paper's lumped 6-DOF rotor, probe at the rotor centre"}
    p.add_argument('--rotor', choices=('lumped', 'flexible'), default=default,
                   help=f'rotor model: {what[default]} (default), or {other}: {what[other]}')
    integrator_arg(p)
    p.add_argument('--probe-station', metavar='STATION', default=None,
                   help="where the vibrometer looks (default: the model's own; lumped: "
                        'rotor_centre; flexible: shaft_end, front_bearing, motor_rotor, '
                        'rear_bearing)')


def integrator_arg(p) -> None:
    p.add_argument('--integrator', choices=('auto', 'exponential', 'rk4'),
                   default=_d('integrator'),
                   help="time integrator: auto (the rotor model's default: flexible "
                        'exponential, lumped rk4), exponential (exponential Adams, 4th order, '
                        'in modal coordinates; flexible only) or rk4 (classical RK4, the '
                        'reference)')


def rotor_from(args, model=None):
    """(RotorModel for ``model``, station) of --rotor / --probe-station, ValueError naming the
    allowed."""
    from ..core.rotor import rotor_model
    rotor = rotor_model(args.rotor, model, getattr(args, 'integrator', 'auto'))
    return rotor, rotor.station(args.probe_station)


def run_args(p, duration=_d('duration_s'), transient=_d('transient_s')):
    p.add_argument('--duration-s', type=float, default=duration, metavar='S',
                   help=f'simulated time, up to 3600 s (default {duration:g})')
    p.add_argument('--transient-s', type=float, default=None, metavar='S',
                   help=f'time discarded before the analysis (default {transient:g} s, at '
                        'most half the duration)')
    p.add_argument('--step-s', type=float, default=_d('step_s'), metavar='S',
                   help='sample period (1 / sample rate), 1e-6 to 1e-3 s, each sample '
                        'integrated in the fewest RK4 steps (at most 16) the rotor allows: a '
                        'step that needs more is refused, naming the largest allowed; '
                        'simulate --out also needs a sample rate that is a whole multiple of '
                        'publish_rate_hz and decimated_rate_hz, and vibrometer.bandwidth_hz '
                        f'below 0.45 of it (default {_step_text()})')
    start_arg(p)


def start_arg(p):
    p.add_argument('--start', choices=('equilibrium', 'centre'), default=_d('start'),
                   help='initial state: static equilibrium (default) or every mass at its bore '
                        'centre')


def sweep_args(p, revs=300, skip=200, parallel=True):
    """Per-case flags of the Poincare commands; ``parallel`` adds --threads / --no-progress."""
    p.add_argument('--revs', type=int, default=revs, help=f'revolutions per case ({revs})')
    p.add_argument('--transient-revs', type=int, default=skip,
                   help=f'revolutions discarded before the section ({skip})')
    p.add_argument('--step-s', type=float, default=_d('step_s'), metavar='S',
                   help="RK4 step, 1e-6 to 1e-3 s, refused where the rotor's stiffest mode "
                        f'or its damping cannot take it at the lowest or highest speed '
                        f'({_step_text()})')
    start_arg(p)
    if parallel:
        threads_arg(p)
        p.add_argument('--no-progress', action='store_true', help='no progress bar')


def threads_arg(p):
    p.add_argument('--threads', type=int, default=None,
                   help='worker threads (default: all cores)')


def output_arg(p, help: str = 'draw the figure to this PNG') -> None:
    p.add_argument('--output', metavar='PNG', default=None, help=help)


def out_args(p, data=True):
    output_arg(p)
    if data:
        p.add_argument('--data', metavar='FILE', default=None,
                       help='write the data as .csv or .npz')


def model_from(args):
    from ..core.params import load_model, with_inputs
    model = load_model(args.config)
    unb = getattr(args, 'unbalance_gmm', None)
    if isinstance(unb, list):
        unb = unb[0]
    return with_inputs(model, unbalance_gmm=unb, preload_n=getattr(args, 'preload_n', None))


def um(v):
    v = float(v)
    return None if v != v else round(v * 1e6, 6)      # NaN (a diverged case) -> null


def write_data(path, columns: dict):
    """Columns {name: 1-D array} to .csv, .npy or .npz (:class:`~spindle_sim.io.columns.
    ColumnWriter`, the format ``simulate --data`` streams)."""
    from ..io.columns import ColumnWriter
    names = list(columns)
    w = ColumnWriter(path, names, len(columns[names[0]]))
    w.write([columns[n] for n in names])
    return w.close()


def finish(args, out, text_lines):
    if args.json:
        from .output import print_json
        print_json(out)
    else:
        print('\n'.join(text_lines))
    return 0


def progress(total, enabled, desc):
    if not enabled:
        return None, lambda n: None
    from tqdm import tqdm
    bar = tqdm(total=total, desc=desc, unit='case', file=sys.stderr)
    state = {'n': 0}

    def update(n):
        bar.update(n - state['n'])
        state['n'] = n
    return bar, update


def check_threads(args):
    if args.threads is not None:
        import numba

        from ..core.params import check_range
        check_range('threads', args.threads, 1, numba.config.NUMBA_NUM_THREADS, '')


RIG_RANGES_RPM = ((6000.0, 8000.0), (12000.0, 14000.0))     # the rig's critical ranges (Fig. 22)


def rig_args(p, count: int) -> None:
    """A speed grid and the test rig's fits (paper Sec. 4: C_0 6 um, interference 10 um)."""
    p.add_argument('--speed-rpm', type=float, nargs=3, default=[1000.0, 20000.0, float(count)],
                   metavar=('FIRST', 'LAST', 'COUNT'),
                   help=f'speed grid: first, last rpm and number of speeds (default 1000 20000 '
                        f'{count})')
    c0, i0 = _d('rig_clearance_um'), _d('rig_interference_um')
    p.add_argument('--clearance-um', type=float, default=None,
                   help="outer-ring clearance fit C_0, um (default: the model file's fits, else "
                        f'{c0:g}: the rig, paper Sec. 4)')
    p.add_argument('--interference-um', type=float, default=None,
                   help="inner-ring interference fit, um (default: the model file's fits, else "
                        f'{i0:g}: the rig)')
    p.set_defaults(_fits_default=(c0, i0, False))


def resolve_fits(args) -> None:
    """Fill --clearance-um / --interference-um left unset: the model file's nominal fits when it
    carries them (``fits`` of the rig's file or of a calibrated model), else the command's
    default. A flag always wins."""
    d = getattr(args, '_fits_default', None)
    if d is None or (args.clearance_um is not None and args.interference_um is not None):
        return
    c0, i0, multi = d
    path = getattr(args, 'config', None)
    if not path and getattr(args, 'params_file', None):
        from ..features.simulate.cli import _model_path
        path = _model_path(args)
    fits = None
    if path:
        from ..core.params import load_model
        fits = load_model(path).fits
    if fits is not None and fits.clearance is not None:
        c0 = fits.clearance * 1e6
    if fits is not None and fits.interference is not None:
        i0 = fits.interference * 1e6
    src = 'the model file' if fits is not None else 'the default'
    args.fits_source = {
        'clearance_um': 'flag' if args.clearance_um is not None else
        (src if fits is not None and fits.clearance is not None else 'the default'),
        'interference_um': 'flag' if args.interference_um is not None else
        (src if fits is not None and fits.interference is not None else 'the default')}
    if args.clearance_um is None:
        args.clearance_um = [c0] if multi else c0
    if args.interference_um is None:
        args.interference_um = [i0] if multi else i0


def rig_speeds(args):
    """The speeds (rpm) of --speed-rpm, each validated with the fits."""
    import numpy as np

    from ..core.params import validate_inputs
    first, last, count = args.speed_rpm
    if not (count >= 2 and count == int(count)):
        raise ValueError(f'speed count={count:g} must be a whole number >= 2')
    speeds = np.linspace(first, last, int(count))
    for n in speeds:
        validate_inputs(n, args.clearance_um, args.interference_um)
    return speeds

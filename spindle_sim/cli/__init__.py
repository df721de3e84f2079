"""The ``spindle-sim`` command line: subcommands over the core; ``main(argv) -> int``.

Flags carry their units (``--speed-rpm``, ``--clearance-um``) and are shared across subcommands;
every subcommand has ``--json`` for scripts (strict JSON: NaN / inf as null) and, where it
draws, ``--output file.png``. Inputs go through :func:`spindle_sim.core.params.validate_inputs`,
the validator the ROS node uses too, and the run times through
:func:`spindle_sim.core.params.validate_run`.

Building the parser imports only argparse and the subcommand modules' registration code
(each feature's ``cli`` module): numpy, scipy, numba, dask and matplotlib are imported by the
command that needs them, so ``--help`` is quick.
"""

from __future__ import annotations

import argparse
import sys

from ..features.calibrate import cli as calibrate
from ..features.figures import cli as figures
from ..features.simulate import cli as dynamics
from ..features.measured import cli as measured
from ..features.recover import cli as recover
from ..features.stiffness import cli as stiffness
from ..features.sweeps import cli as sweeps

PROG = 'spindle-sim'


def _parser() -> argparse.ArgumentParser:
    from .output import version_text
    from ..features.design.cli import add_parser as add_fit_design
    parser = argparse.ArgumentParser(
        prog=PROG,
        description='Motorized-spindle rotor-bearing simulator with bearing-fit stiffness models.')
    parser.add_argument('--version', action='version', version=version_text(PROG),
                        help='print the version and exit')
    sub = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')
    stiffness.add_parsers(sub)
    dynamics.add_parsers(sub)
    sweeps.add_parsers(sub)
    figures.add_parsers(sub)            # figures, campbell, fig22
    measured.add_parsers(sub)           # analyze, compare, bearing-frequencies
    calibrate.add_parsers(sub)
    add_fit_design(sub)
    recover.add_parsers(sub, PROG)
    return parser


def main(argv=None) -> int:
    """The command line on ``argv`` (default: this program's arguments; run as a program, it
    runs BLAS on one thread, :func:`spindle_sim.one_blas_thread`); the exit code."""
    if argv is None:
        from .. import one_blas_thread
        one_blas_thread()
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = _parser()
    args = parser.parse_args(argv)
    from .output import error_text
    try:
        from .flags import resolve_fits
        resolve_fits(args)
        return args.func(args)
    except ValueError as e:
        print(f'{PROG} {args.command}: error: {error_text(e)}', file=sys.stderr)
        return 2
    except OSError as e:                   # unwritable output, missing file, full disk
        print(f'{PROG} {args.command}: error: {error_text(e)}', file=sys.stderr)
        return 1


__all__ = ['main']

"""``spindle-sim figures``: every paper-figure analogue and the paper-vs-model table."""

from __future__ import annotations

import sys

from ...cli.flags import check_threads, finish, model_args, threads_arg


def add_parsers(sub) -> None:
    p = sub.add_parser('figures', help='every paper-figure analogue (Figs. 3, 6, 9-19)',
                       description="Regenerate the analogues of the paper's Figs. 3, 6 and "
                                   "9-19 into OUTDIR, with summary.json: the paper's numbers "
                                   'next to ours.')
    model_args(p)
    p.add_argument('outdir', help='folder for the PNGs and summary.json')
    p.add_argument('--quick', action='store_true', help='coarser sweeps (a minute, not ten)')
    p.add_argument('--rotor', choices=('lumped', 'flexible'), default='lumped',
                   help="rotor model (default lumped: the paper's own model, whose figures "
                        'these are; flexible: the same analyses at the shaft end)')
    threads_arg(p)
    p.set_defaults(func=cmd_figures)


def cmd_figures(args) -> int:
    from ...core.params import load_model
    from .compute import FigureSet
    check_threads(args)
    model = load_model(args.config)
    log = (lambda msg: None) if args.json else (lambda msg: print(msg, file=sys.stderr))
    summary = FigureSet(model, args.outdir, quick=args.quick, progress=log,
                        threads=args.threads, rotor=args.rotor).run()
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

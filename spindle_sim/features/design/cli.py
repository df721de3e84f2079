"""``spindle-sim fit-design``: the model over a grid of fits and speeds, maps, a recommended
window. ``add_parser(subparsers)`` registers the subcommand; its ``func(args)`` returns an exit
code and raises ValueError for bad input (``spindle_sim.cli.main`` prints it, exit 2).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from ...cli.flags import rotor_args
from ...core import SWEEP_ROTOR
from . import grid as gr

# recommend.METRICS and runner.DEFAULT_BATCH_SECONDS, spelt out so that building the parser
# imports neither numpy nor numba (test_cli_hygiene checks they agree)
METRICS = ('max_x', 'max_y', 'max_xy', 'p2p', '1x')
DEFAULT_BATCH_SECONDS = 4.0

DESCRIPTION = """\
Evaluate the rotor-bearing model over clearance fit C0 x interference fit dI x speed (defaults:
C0 0-12 um step 1, dI 2-22 um step 2, 1000-20000 rpm step 500), each point from its own static
equilibrium: maximum amplitude |x_r|, |y_r|, peak-to-peak, 1X amplitude and motion class after
the transient. Writes into --output: fit_design.csv (the table), summary.json, heat maps per
speed band, amplitude against clearance / interference (paper Figs. 17-18), sensitivity, motion
map and the recommended fit window. Runs on the local cores, or on a running Dask cluster with
--scheduler tcp://host:port (same batches, same numbers). Resumable: rerun the same command and
the finished points in --output are kept."""


def add_parser(subparsers):
    """Register ``fit-design`` on an argparse subparsers object; returns the parser."""
    p = subparsers.add_parser(
        'fit-design', help='amplitude maps over the fits and a recommended fit window',
        description=DESCRIPTION)
    p.add_argument('--config', metavar='YAML', default=None,
                   help='spindle model data (default: the packaged config/spindle_model.yaml)')
    p.add_argument('--json', action='store_true',
                   help='print the JSON summary on stdout (strict JSON: NaN and inf as null)')
    g = p.add_argument_group('grid (START STOP STEP, stop included)')
    g.add_argument('--speed-rpm', type=float, nargs=3, metavar=('START', 'STOP', 'STEP'),
                   default=list(gr.DEFAULT_SPEED_RPM), help='speeds (1000 20000 500)')
    g.add_argument('--clearance-um', type=float, nargs=3, metavar=('START', 'STOP', 'STEP'),
                   default=list(gr.DEFAULT_CLEARANCE_UM), help='clearance fits C0 (0 12 1)')
    g.add_argument('--interference-um', type=float, nargs=3,
                   metavar=('START', 'STOP', 'STEP'), default=list(gr.DEFAULT_INTERFERENCE_UM),
                   help='interference fits (2 22 2)')
    g.add_argument('--unbalance-gmm', type=float, default=None, metavar='GMM',
                   help='rotor unbalance (default from config: 20 g mm)')
    g.add_argument('--preload-n', type=float, default=None, metavar='N',
                   help='axial preload (default from config: 450 N)')
    s = p.add_argument_group('per point')
    s.add_argument('--revs', type=int, default=300, help='revolutions per point (300)')
    s.add_argument('--transient-revs', type=int, default=200,
                   help='revolutions discarded before the analysis (200)')
    s.add_argument('--tail-revs', type=int, default=8,
                   help='revolutions recorded after them for the 1X fit, rounded up to a '
                        'multiple of the motion period (8)')
    s.add_argument('--step-s', type=float, default=1e-5, metavar='S', help='RK4 step (1e-5)')
    s.add_argument('--start', choices=('equilibrium', 'centre'), default='equilibrium',
                   help='initial state: static equilibrium (default) or every mass at its bore '
                        'centre')
    r = p.add_argument_group('where it runs')
    r.add_argument('--scheduler', metavar='tcp://HOST:PORT', default=None,
                   help='address of a running Dask scheduler (default: the local cores)')
    r.add_argument('--threads', type=int, default=None,
                   help='numba threads per batch (default: all cores locally, 1 per task on a '
                        'cluster)')
    r.add_argument('--batch-seconds', type=float, default=DEFAULT_BATCH_SECONDS, metavar='S',
                   help=f'estimated single-core seconds per batch ({DEFAULT_BATCH_SECONDS:g})')
    r.add_argument('--output', metavar='DIR', default='fit-design',
                   help='results folder: resumable points, table, summary, PNGs (fit-design)')
    r.add_argument('--fresh', action='store_true',
                   help='discard the finished points in --output and start again')
    r.add_argument('--no-progress', action='store_true', help='no progress bar')
    r.add_argument('--no-plots', action='store_true', help='table and summary only')
    w = p.add_argument_group('recommendation')
    w.add_argument('--metric', choices=METRICS, default='max_x',
                   help='amplitude the window is chosen on (max_x: maximum |x_r|, as the paper)')
    w.add_argument('--window-clearance-um', type=float, default=2.0, metavar='UM',
                   help="width of the clearance window (2, as the paper's 4-6 um)")
    w.add_argument('--window-interference-um', type=float, default=4.0, metavar='UM',
                   help='width of the interference window (4)')
    w.add_argument('--tolerance', type=float, default=0.10,
                   help='windows within this fraction of the lowest worst-case amplitude '
                        'compete on sensitivity (0.10)')
    w.add_argument('--min-clearance-um', type=float, default=0.0, metavar='UM',
                   help='lowest clearance a window may start at (0)')
    w.add_argument('--bands', type=int, default=4, help='speed bands of the heat maps (4)')
    rotor_args(p, SWEEP_ROTOR)
    p.set_defaults(func=cmd_fit_design)
    return p


def _settings(args):
    from .runner import Settings
    return Settings(n_rev=args.revs, n_skip=args.transient_revs, start=args.start,
                    dt=float(args.step_s), tail_revs=args.tail_revs, rotor=args.rotor,
                    probe_station=args.probe_station or '', integrator=args.integrator)


def _progress(total, initial, enabled):
    if not enabled:
        return None, None
    from tqdm import tqdm
    bar = tqdm(total=total, initial=initial, desc='fit-design', unit='pt', file=sys.stderr,
               smoothing=0.1)
    return bar, bar.update


def _count_done(grid, store) -> int:
    done = store.load()
    return sum(1 for p in grid.points() if gr.point_key(p) in done)


def cmd_fit_design(args) -> int:
    from ...cli.output import dumps
    from ...core.params import check_range, load_model, with_inputs
    from . import recommend as rc
    from .runner import run_design
    from .store import ResultStore, fingerprint
    model = with_inputs(load_model(args.config), unbalance_gmm=args.unbalance_gmm,
                        preload_n=args.preload_n)
    grid = gr.from_ranges(args.speed_rpm, args.clearance_um, args.interference_um)
    gr.check_model_domain(model, grid)
    settings = _settings(args)
    if args.threads is not None:
        check_range('threads', args.threads, 1, 4096, '')
    check_range('bands', args.bands, 1, 100, '')
    check_range('batch_seconds', args.batch_seconds, 1e-3, 86400.0, 's')
    rc.recommend_args_check(args.window_clearance_um, args.window_interference_um,
                            args.tolerance, args.min_clearance_um)
    out = Path(args.output)
    store = ResultStore(out, fingerprint(model, settings), fresh=args.fresh)
    reused = _count_done(grid, store)
    bar, update = _progress(grid.size, reused, not args.no_progress and not args.json)
    t0 = time.perf_counter()
    try:
        stats = run_design(model, grid, settings, store, scheduler=args.scheduler,
                           threads=args.threads, batch_seconds=args.batch_seconds,
                           progress=update)
    except KeyboardInterrupt:
        done = _count_done(grid, store)
        print(f'spindle-sim fit-design: interrupted; {done} of {grid.size} points are saved '
              f'in {out}: run the same command again to resume', file=sys.stderr)
        return 130
    finally:
        if bar:
            bar.close()
    summary = summarize(grid, store, settings, stats, args, out)
    summary['wall_s'] = time.perf_counter() - t0
    text = dumps(summary)                        # strict JSON: NaN / inf as null
    (out / 'summary.json').write_text(text, encoding='utf-8')
    if args.json:
        print(text)
        return 0
    for line in text_lines(summary):
        print(line)
    return 0


def summarize(grid, store, settings, stats, args, out) -> dict:
    """Table, maps, recommendation and PNGs of a finished run; the JSON summary."""
    from . import recommend as rc
    from .store import write_table
    rows = store.table(grid)
    files = [write_table(out / 'fit_design.csv', rows)]
    maps = rc.build_maps(grid, rows)
    rec = rc.recommend(maps, metric=args.metric, window_clearance_um=args.window_clearance_um,
                       window_interference_um=args.window_interference_um,
                       tolerance=args.tolerance, min_clearance_um=args.min_clearance_um)
    if not args.no_plots:
        from .plots import draw_all
        files += draw_all(maps, rec, out, metric=args.metric, bands=args.bands)
    return {
        'grid': {**grid.as_dict(), 'points': grid.size, 'shape': list(grid.shape)},
        'settings': settings.as_dict(),
        'one_x_method': ('least-squares 1X fit (analysis.harmonic_fit) over tail_revs more '
                         'revolutions continued from the last section state, rounded up to '
                         'a multiple of the motion period'),
        'run': stats.as_dict(),
        'motion_counts': rc.motion_counts(maps),
        'sensitivity': rc.fit_sensitivity(maps, args.metric),
        'recommendation': rec,
        'paper': {'clearance_window_um': list(rc.PAPER_WINDOW_UM),
                  'statement': 'the influence of clearance fit on vibration is smaller when '
                               'the clearance fit of the outer ring is about 4-6 um'},
        'output': str(out),
        'files': files,
    }


def _w(d) -> str:
    return (f'C0 {d["clearance_um"][0]:g}-{d["clearance_um"][1]:g} um, dI '
            f'{d["interference_um"][0]:g}-{d["interference_um"][1]:g} um: worst case '
            f'{d["worst_case_amplitude_um"]:.3f} um at {d["worst_case_speed_rpm"]:g} rpm, '
            f'sensitivity {d["sensitivity_um"]:.3f} um (mean over speeds '
            f'{d["mean_sensitivity_um"]:.3f}), period-1 '
            f'{100 * d["period1_fraction"]:.0f} %')


def text_lines(summary) -> list:
    run, rec = summary['run'], summary['recommendation']
    g = summary['grid']
    lines = [f'grid {g["shape"][0]} speeds x {g["shape"][1]} clearances x {g["shape"][2]} '
             f'interferences = {g["points"]} points; computed {run["computed"]}, reused '
             f'{run["reused"]}, {run["wall_s"]:.1f} s ({run["where"]})',
             'motion: ' + ', '.join(f'{k} {v}' for k, v in summary['motion_counts'].items()),
             f'criterion: {rec["criterion"]}',
             f'recommended:      {_w(rec["recommended"])}',
             f'lowest worst case: {_w(rec["lowest_worst_case"])}',
             f'least sensitive:  {_w(rec["least_sensitive"])}',
             f'least sensitive on average over speeds: '
             f'{_w(rec["least_sensitive_on_average"])}']
    if 'paper_window' in rec:
        lines.append(f'paper 4-6 um:     {_w(rec["paper_window"])}')
    s = summary['sensitivity']
    if s['clearance_to_interference_ratio']:
        lines.append(f'mean |d{rec["metric"]}/dC0| / |d{rec["metric"]}/ddI| = '
                     f'{s["clearance_to_interference_ratio"]:.1f}')
    lines += [f'wrote {f}' for f in summary['files']]
    return lines


__all__ = ['add_parser', 'cmd_fit_design', 'summarize']

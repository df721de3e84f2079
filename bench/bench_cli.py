"""Benchmark of the command line's start-up: ``spindle-sim --help`` against ``python -c pass``.

Each command runs as a fresh subprocess of this interpreter (same venv), ``--runs`` times
alternately; prints the median wall time of each, their difference and their ratio. The
checkout's code is imported: the commands run in this folder's parent, which also goes first on
PYTHONPATH. Prints the figures; asserts nothing about time (issue 9's target: <= 0.5 s).

    .venv/bin/python bench/bench_cli.py [--runs 5] [--command 'fit-design --help']
"""

from __future__ import annotations

import argparse
import os
import shlex
import statistics
import subprocess
import sys
import time

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..')


def wall(argv: list[str], env: dict) -> float:
    t0 = time.perf_counter()
    subprocess.run(argv, env=env, cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--runs', type=int, default=5, help='runs of each command (5)')
    ap.add_argument('--command', default='--help',
                    help="spindle-sim arguments to time (default '--help')")
    args = ap.parse_args()
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join([os.path.abspath(ROOT)]
                                        + [p for p in [env.get('PYTHONPATH')] if p])
    cli = [sys.executable, '-m', 'spindle_sim.cli', *shlex.split(args.command)]
    base = [sys.executable, '-c', 'pass']
    wall(cli, env)                                   # warm the page cache and __pycache__
    t_cli, t_base = [], []
    for _ in range(args.runs):
        t_base.append(wall(base, env))
        t_cli.append(wall(cli, env))
    m_cli, m_base = statistics.median(t_cli), statistics.median(t_base)
    print(f'python -c pass                : median {m_base:.3f} s of {args.runs} '
          f'(min {min(t_base):.3f}, max {max(t_base):.3f})')
    print(f'spindle-sim {args.command:18s}: median {m_cli:.3f} s of {args.runs} '
          f'(min {min(t_cli):.3f}, max {max(t_cli):.3f})'
          + ('  [target <= 0.5 s]' if args.command == '--help' else ''))
    print(f'difference {m_cli - m_base:.3f} s; ratio {m_cli / m_base:.1f}x the bare interpreter')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

"""SIGINT stops of the node in a row: every one must exit 0, without a traceback.

Half of the stops come during start-up (a random moment 0.2-1 s after the process starts:
imports, model, node, stiffness), half while it runs (a random moment in the second after its
"running" line). Prints the count of clean exits and the time to exit.

    .venv/bin/python bench/bench_sigint.py [--stops 20]
"""

import argparse
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', str(os.getpid() % 100 + 1))

ROOT = Path(__file__).resolve().parents[1]


def node_command():
    exe = Path(sys.executable).parent / 'spindle_node'
    return [str(exe)] if exe.exists() else [sys.executable, '-m', 'spindle_sim.ros.node']


def one(running: bool, rng) -> tuple:
    """(exit code, traceback seen, seconds from SIGINT to exit)."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        filter(None, [str(ROOT), os.environ.get('PYTHONPATH')])))
    with tempfile.TemporaryFile('w+') as err:
        proc = subprocess.Popen(node_command() + ['--ros-args', '-p', 'real_time_factor:=1.0'],
                                env=env, stdout=subprocess.DEVNULL, stderr=err)
        if running:
            end = time.monotonic() + 60.0
            while time.monotonic() < end and proc.poll() is None:
                err.seek(0)
                if 'spindle_sim running' in err.read():
                    break
                time.sleep(0.05)
            time.sleep(rng.uniform(0.0, 1.0))
        else:
            # from 0.2 s: the interpreter's own first ~0.1 s (site import, the ROS wheels'
            # re-exec) runs before any code of ours and dies of a SIGINT whatever we do
            time.sleep(rng.uniform(0.2, 1.0))
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        try:
            rc = proc.wait(timeout=30.0)
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGUSR1)         # faulthandler: where it hangs
            time.sleep(1.0)
            proc.kill()
            rc = 'timeout'
        dt = time.monotonic() - t0
        err.seek(0)
        text = err.read()
        if rc != 0 or 'Traceback' in text:
            print(f'--- stop {"running" if running else "during start-up"}: exit {rc}\n'
                  f'{text[-4000:]}', file=sys.stderr)
    return rc, 'Traceback' in text, dt


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--stops', type=int, default=20, help='SIGINT stops in a row (20)')
    p.add_argument('--seed', type=int, default=0, help='seed of the moments chosen (0)')
    args = p.parse_args(argv)
    rng = random.Random(args.seed)
    results = [one(k % 2 == 1, rng) for k in range(args.stops)]
    clean = sum(1 for rc, tb, _ in results if rc == 0 and not tb)
    times = sorted(dt for _, _, dt in results)
    print(f'spindle_node SIGINT stops: {clean}/{len(results)} exited 0 without a traceback '
          f'(target {len(results)}/{len(results)}: '
          f'{"ok" if clean == len(results) else "MISSED"}); exit codes '
          f'{sorted({str(rc) for rc, _, _ in results})}')
    print(f'  time from SIGINT to exit: median {times[len(times) // 2]:.2f} s, max '
          f'{times[-1]:.2f} s (half during start-up, half running)')
    return 0 if clean == len(results) else 1


if __name__ == '__main__':
    sys.exit(main())

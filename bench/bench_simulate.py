"""``spindle-sim simulate --duration-s 60``: wall time and peak memory against the bare kernel.

In one run, on this machine: (1) the compiled RK4 kernel alone integrating the same 60 s at the
same operating point (no output kept), (2) ``spindle-sim simulate`` (the engine: analysis
chunk by chunk), (3) the same with ``--data run.npy`` (every state written as it goes) and
(4) ``simulate --out run.mcap`` (the node's recording). Each CLI run is a fresh process; its
peak RSS is the child's own ru_maxrss (os.wait4). Targets: (2) at least half the
kernel's speed (time ratio <= 2), peak RSS < 200 MB for any duration. Then, as speeds relative
to the bare (lumped) kernel: ``simulate`` of the flexible default (target >= 0.35), the same
with ``--integrator rk4`` (before the exponential integrator), and ``--rotor lumped`` (target
>= 0.5).

    .venv/bin/python bench/bench_simulate.py [--duration-s 60] [--ratios [--baseline DIR]]

``--ratios`` runs only what the two speed ratios need (the bare kernel, ``simulate`` of the
flexible default and ``simulate --rotor lumped``, one run each) and prints them, as wall-time and
as CPU-time ratios (the CPU ratio is the steadier one on a loaded machine), with each command's
fixed cost (the same command for 0.05 s). ``--baseline DIR`` also runs them on another
checkout's code (e.g. a worktree of main), alternately, in the same run (the venv is shared).
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

OP = ['--speed-rpm', '10000', '--clearance-um', '4', '--interference-um', '10']
KERNEL_CPU = None              # CPU s of the last kernel_seconds (its thread's)


def kernel_seconds(duration: float) -> float:
    import numpy as np

    from spindle_sim.core import dynamics as dyn
    from spindle_sim.core.params import load_model, validate_inputs
    system = dyn.build_system(load_model(), validate_inputs(10000, 4, 10))
    global KERNEL_CPU
    y = np.concatenate([dyn.static_equilibrium(system), np.zeros(dyn.NDOF)])
    out = np.empty((0, dyn.NSTATE))
    dyn.rk4_block(y.copy(), 1e-5, 10, 0.0, system.speed, 0.0, *system.kernel_args, out, 0)
    t0, c0 = time.perf_counter(), time.thread_time()
    dyn.rk4_block(y, 1e-5, int(round(duration / 1e-5)), 0.0, system.speed, 0.0,
                  *system.kernel_args, out, 0)
    KERNEL_CPU = time.thread_time() - c0
    return time.perf_counter() - t0


def cli(args, cpu=False, root=ROOT) -> tuple:
    """(wall s, peak RSS MB) of one ``spindle-sim`` run in a fresh process; with ``cpu``,
    (wall s, peak RSS MB, CPU s of the child: user + system)."""
    exe = Path(sys.executable).parent / 'spindle-sim'
    cmd = [str(exe)] if exe.exists() else [sys.executable, '-m', 'spindle_sim.cli']
    env = dict(os.environ, PYTHONPATH=str(root))
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd + args, env=env, stdout=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)           # this child's own rusage
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode:
        raise SystemExit(f'{" ".join(args)}: exit {proc.returncode}')
    if cpu:
        return wall, usage.ru_maxrss / 1024.0, usage.ru_utime + usage.ru_stime
    return wall, usage.ru_maxrss / 1024.0


def ratios(d: float, baseline=None) -> int:
    """The two speed ratios of issue 20 from one run: the bare lumped kernel, then
    ``simulate`` (flexible default) and ``simulate --rotor lumped`` end to end; with
    ``baseline`` (another checkout), the same commands on its code too, alternately."""
    roots = [('this checkout', ROOT)] + ([('baseline ' + str(baseline), baseline)]
                                         if baseline else [])
    kern = kernel_seconds(d)
    runs = []
    for name, extra, target in (('flexible, exponential (default)', [], 0.35),
                                ('--rotor lumped', ['--rotor', 'lumped'], 0.5)):
        for label, root in roots:
            start = cli(['simulate', *OP, '--duration-s', '0.05', '--json', *extra], cpu=True,
                        root=root)
            full = cli(['simulate', *OP, '--duration-s', str(d), '--json', *extra], cpu=True,
                       root=root)
            runs.append((name, label, full, start, target))
    print(f'spindle-sim simulate --duration-s {d:g} at 10000 rpm, 100 kHz, end to end, fresh '
          f'process ({os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f})')
    print(f'  bare lumped RK4 kernel (in process)      {kern:6.2f} s wall, '
          f'{KERNEL_CPU:6.2f} s CPU')
    for name, label, (wall, rss, cpu), (swall, _, scpu), target in runs:
        sp = kern / wall
        print(f'  {name} ({label})')
        print(f'    {wall:6.2f} s wall, {cpu:6.2f} s CPU (0.05 s run: {swall:5.2f} s wall, '
              f'{scpu:5.2f} s CPU), peak RSS {rss:4.0f} MB')
        print(f'    speed relative to the kernel: {sp:5.3f} wall (target >= {target:g}: '
              f'{"ok" if sp >= target else "MISSED"}), {KERNEL_CPU / cpu:5.3f} CPU')
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--duration-s', type=float, default=60.0, help='simulated time (60)')
    p.add_argument('--ratios', action='store_true',
                   help='only the two speed ratios to the bare kernel (flexible, lumped)')
    p.add_argument('--baseline', metavar='DIR', default=None,
                   help='with --ratios: also run the commands on the code of this checkout '
                        '(e.g. a worktree of main), in the same run')
    a = p.parse_args(argv)
    d = a.duration_s
    if a.ratios:
        return ratios(d, a.baseline)
    with tempfile.TemporaryDirectory() as tmp:
        startup, _ = cli(['simulate', *OP, '--duration-s', '0.05', '--json'])
        kern = kernel_seconds(d)
        plain, rss_plain = cli(['simulate', *OP, '--duration-s', str(d), '--json'])
        data, rss_data = cli(['simulate', *OP, '--duration-s', str(d), '--json', '--data',
                              os.path.join(tmp, 'run.npy')])
        size = os.path.getsize(os.path.join(tmp, 'run.npy')) / 1e6
        rec, rss_rec = cli(['simulate', *OP, '--duration-s', str(d), '--json', '--out',
                            os.path.join(tmp, 'run.mcap')])
    print(f'spindle-sim simulate, {d:g} s at 10000 rpm, 100 kHz ({os.cpu_count()} cores)')
    print(f'  bare RK4 kernel (in process)          {kern:7.2f} s  ({d / kern:5.1f}x real time)')
    print(f'  process start + 0.05 s (fixed cost)   {startup:7.2f} s')
    ratio = plain / kern
    print(f'  simulate (engine, analysis)           {plain:7.2f} s  ratio to the kernel '
          f'{ratio:4.2f} (target <= 2: {"ok" if ratio <= 2 else "MISSED"}; without the fixed '
          f'start {(plain - startup) / kern:4.2f}), peak RSS {rss_plain:5.0f} MB')
    print(f'  simulate --data run.npy               {data:7.2f} s  ratio {data / kern:4.2f}, '
          f'peak RSS {rss_data:5.0f} MB, file {size:.0f} MB')
    print(f'  simulate --out run.mcap               {rec:7.2f} s  ratio {rec / kern:4.2f}, '
          f'peak RSS {rss_rec:5.0f} MB')
    ok = max(rss_plain, rss_data, rss_rec) < 200
    print(f'  peak RSS target < 200 MB: {"ok" if ok else "MISSED"}')
    rk4, _ = cli(['simulate', *OP, '--duration-s', str(d), '--json', '--integrator', 'rk4'])
    lumped, _ = cli(['simulate', *OP, '--duration-s', str(d), '--json', '--rotor', 'lumped'])
    print('  speed relative to the bare lumped kernel (end to end, fresh process):')
    for name, wall, target in (('flexible, exponential (default)', plain, 0.35),
                               ('flexible, --integrator rk4 (before)', rk4, None),
                               ('--rotor lumped', lumped, 0.5)):
        sp = kern / wall
        t = '' if target is None else (f'   (target >= {target:g}: '
                                       f'{"ok" if sp >= target else "MISSED"})')
        print(f'    {name:38s} {wall:7.2f} s  {sp:5.3f}{t}')
    return 0


if __name__ == '__main__':
    sys.exit(main())

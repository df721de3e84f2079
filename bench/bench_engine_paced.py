"""Where the node's CPU goes without ROS: the engine at real time into a sink that discards.

The node's own threads (integrate, publish, decimated, the retune worker) run as in the node,
paced at ``real_time_factor`` 1, but every message goes to a sink that drops it: what is left is
the simulation's cost (kernel, vibrometer, decimators, packing, pacing) without the middleware's.
Prints, over ``--seconds``:

- CPU per thread (``/proc/self/task/*/schedstat``: the scheduler's own run time, in ns) and the
  wake-ups per second of each (voluntary context switches: sleeps, waits, GIL hand-overs);
- what one wake-up of a sleeping thread costs on this machine (a ``time.sleep(0.001)`` loop,
  measured in this run): wake-ups x that cost is the share of the CPU that is pacing, whatever
  the code does when awake;
- the same work as fast as possible in one thread (``Simulation.run``), as % of a core at the
  default sample rate: the compute floor of the node.

``--baseline DIR`` also runs another checkout's engine (e.g. a worktree of main) alternately in
the same run, ``--rounds`` times each, each in a fresh process.

    .venv/bin/python bench/bench_engine_paced.py [--seconds 20] [--rounds 2] [--baseline DIR]
"""

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def task_stats() -> dict:
    """{thread name: (run ns, voluntary switches)} of this process's threads (same names
    summed)."""
    out = {}
    for tid in os.listdir('/proc/self/task'):
        try:
            with open(f'/proc/self/task/{tid}/stat') as f:
                text = f.read()
            with open(f'/proc/self/task/{tid}/schedstat') as f:
                run_ns = int(f.read().split()[0])
            with open(f'/proc/self/task/{tid}/status') as f:
                vol = int(f.read().split('voluntary_ctxt_switches:')[1].split()[0])
        except (OSError, IndexError):
            continue
        name = text[text.index('(') + 1:text.rindex(')')]
        a, b = out.get(name, (0, 0))
        out[name] = (a + run_ns, b + vol)
    return out


def wake_cost_us(seconds: float = 2.0) -> float:
    """CPU (us) one wake-up from a 1 ms sleep costs this thread, measured now."""
    with open('/proc/thread-self/schedstat') as f:
        r0 = int(f.read().split()[0])
    n = 0
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        time.sleep(0.001)
        n += 1
    with open('/proc/thread-self/schedstat') as f:
        r1 = int(f.read().split()[0])
    return (r1 - r0) / n / 1e3


def child(seconds: float) -> dict:
    """In a fresh process: the paced engine, then the same work as fast as possible."""
    sys.path.insert(0, os.environ['BENCH_ROOT'])
    import spindle_sim
    from spindle_sim.core.params import load_model
    from spindle_sim.engine import settings as S
    from spindle_sim.engine.pipeline import Simulation

    class Log:
        def __getattr__(self, name):
            return lambda *a, **k: None

    class Discard:
        def write(self, key, data, log_ns):
            pass

        def ok(self):
            return True

    from spindle_sim.engine import pipeline
    for k, v in json.loads(os.environ.get('BENCH_PATCH', '{}')).items():
        setattr(pipeline, k, v)                     # experiments: module constants
    model = load_model()
    values = dict(S.defaults(), **S.model_defaults(model))
    fs = values['sample_rate_hz']
    sim = Simulation(dict(values, real_time_factor=1.0), model, Discard(), Log())
    sim.start()
    time.sleep(3.0)                                 # first retune, queues filled
    s0, w0 = task_stats(), time.monotonic()
    time.sleep(seconds)
    s1, w1 = task_stats(), time.monotonic()
    snap = sim.snapshot()
    sim.stop()
    wall = w1 - w0
    threads = {k: ((s1[k][0] - s0.get(k, (0, 0))[0]) / 1e9 / wall,
                   (s1[k][1] - s0.get(k, (0, 0))[1]) / wall) for k in s1}
    with open('/proc/thread-self/comm') as f:       # this thread slept (the probe)
        threads.pop(f.read().strip(), None)
    fast = Simulation(dict(values, real_time_factor=0.0), model, Discard(), Log())
    fast.run(int(fs))                               # warm
    c0 = time.thread_time()
    fast.run(int(5 * fs))
    compute = (time.thread_time() - c0) / 5.0
    return dict(root=str(Path(spindle_sim.__file__).parents[1]), threads=threads,
                overruns=int(snap.get('overruns', 0)), compute=compute,
                wake_us=wake_cost_us())


def run_child(root: Path, seconds: float) -> dict:
    env = dict(os.environ, BENCH_ROOT=str(root), PYTHONPATH=str(root))
    out = subprocess.run([sys.executable, __file__, '--child', str(seconds)], env=env,
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def show(label: str, r: dict) -> None:
    th = r['threads']
    total = sum(v[0] for v in th.values())
    wakes = sum(v[1] for v in th.values())
    busy = sorted(((v, k) for k, v in th.items() if v[0] >= 0.0005 or v[1] >= 5),
                  reverse=True)
    print(f'{label}: {100 * total:5.1f} % of one core at real time, {wakes:6.0f} wake-ups/s '
          f'(x {r["wake_us"]:.0f} us = {wakes * r["wake_us"] * 1e-4:.1f} % of a core), '
          f'overruns {r["overruns"]}; as fast as possible {100 * r["compute"]:.1f} %')
    print('    ' + ', '.join(f'{k} {100 * v[0]:.1f} % / {v[1]:.0f} wake-ups/s' for v, k in busy))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--seconds', type=float, default=20.0)
    p.add_argument('--rounds', type=int, default=1)
    p.add_argument('--baseline', type=Path, help="another checkout's root to compare with")
    p.add_argument('--child', type=float, help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.child is not None:
        print(json.dumps(child(a.child)))
        return 0
    roots = [('this', ROOT)] + ([('baseline', a.baseline.resolve())] if a.baseline else [])
    print(f'engine at real time into a discarding sink, default settings, {a.seconds:g} s '
          f'per run, {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}')
    for i in range(a.rounds):
        for label, root in roots:
            show(f'  {label} (round {i + 1})', run_child(root, a.seconds))
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""Steps per second: lumped RK4, flexible RK4 and flexible exponential integrators, in one run.

Same operating point (10000 rpm, C 4 um, I 10 um; ``--speed-rpm`` for others), same step
(1e-5 s, 100 kHz), from the static equilibrium, compiled kernels warmed first, candidates
alternated, best of ``--repeat`` (thread CPU time). Two output patterns:

* ``kernel``: one call of 400000 steps keeping every 100th state (the kernel's own speed;
  with a history, as the engine runs it: the flexible exponential takes its 20 us internal
  step where that is checked safe);
* ``engine``: calls of 1000 steps (one published block) keeping every state, the multistep
  history carried from call to call as the engine carries it (what the node and ``simulate``
  pay per sample: the exponential integrator then also expands every modal state to the 36
  physical coordinates).

Prints the rates, the flexible exponential kernel's speed-up on today's flexible RK4 kernel
(target >= 5), and each flexible integrator's real-time factor at 100 kHz.
"""

import argparse
import math
import time

import numpy as np

from spindle_sim.core.flexible import exponential as ex
from spindle_sim.core.params import RPM, UM, OperatingPoint, load_model
from spindle_sim.core.rotor import rotor_model

STEPS = 400_000
BLOCK = 1000
DT = 1e-5


def candidate(name, integrator, model, op):
    rotor = rotor_model(name, model, integrator)
    system = rotor.build(model, op)
    rest = rotor.equilibrium(system)
    system = rotor.prepare(system, rest, DT)
    out = np.empty((STEPS // 100, rotor.n_state))
    block = np.ones((BLOCK, rotor.n_state))
    rotor.integrate(rest.copy(), DT, 1000, 0.0, op.speed, 0.0, system, out, 100)   # load

    def kernel():
        y = rest.copy()
        t = time.thread_time()
        status, done = rotor.integrate(y, DT, STEPS, 0.0, op.speed, 0.0, system, out, 100,
                                       rotor.new_history())
        el = time.thread_time() - t
        assert status == 0, status
        return done / el

    def engine():
        y = rest.copy()
        hist = rotor.new_history()
        phase = 0.0
        calls = STEPS // BLOCK
        t = time.thread_time()
        for _ in range(calls):
            status, _ = rotor.integrate(y, DT, BLOCK, phase, op.speed, 0.0, system, block, 1,
                                        hist)
            phase = (phase + op.speed * BLOCK * DT) % (2 * math.pi)
        el = time.thread_time() - t
        assert status == 0, status
        if isinstance(hist, ex.History):
            assert hist.meta[0] == 4          # the history was carried, not restarted
        return calls * BLOCK / el

    return kernel, engine


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--speed-rpm', type=float, default=10000.0)
    p.add_argument('--repeat', type=int, default=3)
    a = p.parse_args(argv)
    model = load_model()
    op = OperatingPoint(speed=a.speed_rpm * RPM, clearance=4 * UM, interference=10 * UM)
    names = {'lumped rk4': ('lumped', 'rk4'), 'flexible rk4': ('flexible', 'rk4'),
             'flexible exponential': ('flexible', 'exponential')}
    cands = {k: candidate(*v, model, op) for k, v in names.items()}
    best = {(k, w): 0.0 for k in cands for w in ('kernel', 'engine')}
    for _ in range(a.repeat):
        for k, (kern, eng) in cands.items():
            best[k, 'kernel'] = max(best[k, 'kernel'], kern())
            best[k, 'engine'] = max(best[k, 'engine'], eng())
    print(f'{a.speed_rpm:g} rpm, step {DT:g} s, best of {a.repeat} (thread CPU time)')
    for k in cands:
        print(f'  {k:22s} kernel {best[k, "kernel"]:11.0f} steps/s   engine blocks '
              f'{best[k, "engine"]:11.0f} samples/s ({best[k, "engine"] * DT:5.1f}x real time)')
    for w in ('kernel', 'engine'):
        r = best['flexible exponential', w] / best['flexible rk4', w]
        lump = best['lumped rk4', w] / best['flexible exponential', w]
        target = ' (target >= 5)' if w == 'kernel' else ''
        print(f'  {w}: flexible exponential / flexible rk4 = {r:.2f}x{target}; '
              f'flexible exponential cost per step = {lump:.2f}x lumped')


if __name__ == '__main__':
    main()

"""Steps per second of one trajectory, lumped and flexible rotor models, in one run (ratio).

Same operating point (10000 rpm, C 4 um, I 10 um), same step (1e-5 s, 100 kHz), from the static
equilibrium, compiled kernels warmed first. Prints both rates, the cost ratio per step and the
flexible model's real-time factor at 100 kHz.
"""

import time

import numpy as np

from spindle_sim.core.params import RPM, UM, OperatingPoint, load_model
from spindle_sim.core.rotor import rotor_model

STEPS = 400_000
DT = 1e-5


def rate(name, model, op):
    rotor = rotor_model(name)
    system = rotor.build(model, op)
    rest = rotor.equilibrium(system)
    out = np.empty((STEPS // 100, rotor.n_state))
    y = rest.copy()
    rotor.integrate(y, DT, 1000, 0.0, op.speed, 0.0, system, out, 100)      # compile / load
    y = rest.copy()
    t = time.perf_counter()
    status, done = rotor.integrate(y, DT, STEPS, 0.0, op.speed, 0.0, system, out, 100)
    el = time.perf_counter() - t
    assert status == 0, status
    return done / el


def main():
    model = load_model()
    op = OperatingPoint(speed=10000 * RPM, clearance=4 * UM, interference=10 * UM)
    lumped = rate('lumped', model, op)
    flexible = rate('flexible', model, op)
    print(f'lumped:   {lumped:12.0f} steps/s')
    print(f'flexible: {flexible:12.0f} steps/s ({flexible * DT:.1f}x real time at 100 kHz)')
    print(f'flexible cost per step = {lumped / flexible:.2f} x lumped (target <= 5)')


if __name__ == '__main__':
    main()

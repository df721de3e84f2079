"""The sweeps' own computations (no argparse, no matplotlib): the operating points of a
bifurcation or fit map and the phase trajectory drawn under a Poincare section. The sweep itself
is :func:`spindle_sim.core.analysis.sweep`."""

from __future__ import annotations

import itertools
from dataclasses import replace


def bifurcation_speeds(speed_min_rpm, speed_max_rpm, n_speeds, clearance_um, interference_um):
    """The validated speeds (rpm, evenly spaced) and their operating points of a bifurcation
    diagram at one fit; refuses a range that is not ``0 < min < max`` with ``n_speeds >= 2``."""
    import numpy as np

    from ...core.params import RPM, validate_inputs
    op = validate_inputs(speed_min_rpm, clearance_um, interference_um)
    validate_inputs(speed_max_rpm, clearance_um, interference_um)
    if not (speed_min_rpm > 0 and speed_max_rpm > speed_min_rpm and n_speeds >= 2):
        raise ValueError(f'speed range {speed_min_rpm:g} to {speed_max_rpm:g} rpm '
                         f'with {n_speeds} speeds: need 0 < min < max and speeds >= 2')
    speeds = np.linspace(speed_min_rpm, speed_max_rpm, n_speeds)
    return speeds, [replace(op, speed=float(n) * RPM) for n in speeds]


def fitmap_cases(speeds_rpm, clearances_um, interferences_um):
    """Every (speed, clearance, interference) combination, each validated, in the order of
    :func:`itertools.product`; returns the validated operating points."""
    from ...core.params import validate_inputs
    cases = list(itertools.product(speeds_rpm, clearances_um, interferences_um))
    return [validate_inputs(n, c, i) for n, c, i in cases]


def phase_trajectory(model, op, rotor, station, *, dt, start):
    """The probe's displacement and velocity (SI, columns x, y) over 20 revolutions after a
    transient of min(0.5 s, 40 revolutions): the phase trajectory under a Poincare section,
    run through the engine (:func:`spindle_sim.engine.point.run_point`: its step rule, samples
    of ``dt`` s, from ``start``)."""
    import numpy as np

    from ...engine.point import run_point
    period = 2 * np.pi / op.speed
    transient = min(0.5, 40 * period)
    skip = int(round(transient / dt))
    samples = skip + int(round(20 * period / dt))
    states, _ = run_point(rotor, model, op, 1.0 / dt, samples, start=start)
    st = states[skip:]
    return rotor.probe(st, station), rotor.probe_velocity(st, station)

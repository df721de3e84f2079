"""Fill numba's cache at set-up: ``python -m spindle_sim.warmup`` (``make setup`` runs it).

The integrator and its helpers are numba kernels compiled with ``cache=True``: the first call
after an install compiles them (24-38 s on a small machine), every later process loads them from
the cache under the package's ``__pycache__`` in about a second. This module makes that first
call at set-up, through tiny real runs of every path that uses a cached kernel, so that the
node's first start reaches its first block in seconds:

* the core: ``build_system`` (support tables), ``static_equilibrium`` and the linearisation,
  ``simulate`` (the RK4 block of the CLI's ``simulate``, ``spectrum``, ``orbit``);
* the engine (:mod:`spindle_sim.engine`), which the node, ``spindle-sim simulate`` and
  ``simulate --out`` all run: a recording, an analysis and a speed ramp with retunes;
* the kernels with the external force input of bearing defects (both rotor models): the same
  kernels as without it (``force`` an optional argument), which numba compiles once for
  ``force=None`` (the runs above) and once for a force array (a defect; here);
* the sweeps (``analysis.sweep``/``dynamics.run_cases``: ``bifurcation``, ``fitmap``,
  ``poincare``) and the fit-design 1X tails;
* the flexible rotor's kernels outside the engine: its Poincare runs (``fig22``, ``calibrate``,
  flexible sweeps) and its blocks, with the exponential integrator (its default) and RK4;

The vibrometer model (``core/vibrometer.py``) runs its chain fused in one compiled pass from its
second block on (``warm_core`` runs two). The same kernel with other argument types would
compile again, so every call here goes through the
public entry points with the argument types their callers use.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

PREFIX = 'spindle_sim.warmup:'


def _log(msg: str) -> None:
    print(f'{PREFIX} {msg}', file=sys.stderr, flush=True)


def warm_core(model, op) -> None:
    from .core import dynamics as dyn
    system = dyn.build_system(model, op)              # support tables (_fill_table)
    y_eq = dyn.static_equilibrium(system)             # rhs_exact_at, support_force
    dyn.natural_frequencies(system, y_eq)
    dyn.simulate(system, 0.002)                       # rk4_block
    import numpy as np

    from .core.vibrometer import Vibrometer, VibrometerConfig
    vib = Vibrometer(VibrometerConfig())
    t = np.arange(1000) * 1e-5
    for _ in range(2):                                # the second block: the fused chain
        vib.process(1e-6 * np.sin(1e3 * t), 1e-6 * np.cos(1e3 * t), 1e3 * t)


def warm_engine(model) -> None:
    """The engine as the node, ``simulate`` and ``simulate --out`` run it (one code path for
    all three: a recording, an analysis, and a speed ramp with its retunes)."""
    from .engine import headless as H
    values = H.values_for(model, speed_rpm=10000.0, clearance_um=4.0, interference_um=10.0)
    with tempfile.TemporaryDirectory(prefix='spindle_sim_warmup_') as d:
        H.record(model, values, str(Path(d) / 'warmup.mcap'), 0.01)
    H.steady(model, values, 0.02, 0.0)
    from .engine.integrator import Integrator
    integ = Integrator(values, model, H.rotor_model(), H.StderrLog(False))
    integ.apply({'speed_rpm': 12000.0, 'spindle_acceleration_rpm_s': 100000.0})
    for _ in range(3):
        integ.chunk(2, sync=True)


def warm_defects(model, op) -> None:
    """The kernels' specialisation for a force array (a bearing defect of a scenario), both
    rotor models, the flexible one with both integrators: otherwise the first defect of a
    running node would compile it (the unforced runs compiled the one for None)."""
    import numpy as np

    from .core.rotor import rotor_model
    for name, integrator in (('flexible', 'exponential'), ('flexible', 'rk4'),
                             ('lumped', 'auto')):
        rotor = rotor_model(name, model, integrator)
        system = rotor.build(model, op)
        y = rotor.equilibrium(system)
        system = rotor.prepare(system, y)
        out = np.empty((2, rotor.n_state))
        rotor.integrate(y, 1e-5, 2, 0.0, system.speed, 0.0, system, out, 1,
                        rotor.new_history(), force=np.zeros((2, 4)))


def warm_sweeps(model) -> None:
    # analysis.sweep -> dynamics.run_cases (_poincare_cases, poincare_run), then the design
    # runner's tails (_tail_cases); two cases of few revolutions
    from .features.design.runner import Settings, evaluate_batch
    evaluate_batch(model, [(10000.0, 2.0, 10.0), (10000.0, 6.0, 10.0)],
                   Settings(n_rev=22, n_skip=2, tail_revs=1, samples_per_rev=16))


def warm_flexible(model, op) -> None:
    """The flexible rotor's Poincare runs and blocks, exponential and RK4 (the engine warms
    the exponential block as the node runs it)."""
    from .core.rotor import rotor_model
    for integrator in ('exponential', 'rk4'):
        rotor = rotor_model('flexible', model, integrator)
        system = rotor.build(model, op)
        rest = rotor.equilibrium(system)
        system = rotor.prepare(system, rest)
        rotor.run_cases([system], [rest], 3, 1, 1e-5, threads=1)
        rotor.simulate(system, 0.001, 1e-5)


def warm() -> list[str]:
    """Run every path; returns the names of those run."""
    from .core.params import load_model, validate_inputs
    model = load_model()
    op = validate_inputs(10000, 4, 10)
    done = []
    for name, run in (('core', lambda: warm_core(model, op)),
                      ('engine (node, simulate, recorder)', lambda: warm_engine(model)),
                      ('defect forces', lambda: warm_defects(model, op)),
                      ('sweeps', lambda: warm_sweeps(model)),
                      ('flexible rotor', lambda: warm_flexible(model, op))):
        run()
        done.append(name)
    return done


def main(argv=None) -> int:
    t0 = time.perf_counter()
    _log('compiling the integrator (numba), first start only, up to ~30 s; '
         'later starts load it from the cache')
    done = warm()
    _log(f'ready in {time.perf_counter() - t0:.1f} s ({", ".join(done)})')
    return 0


if __name__ == '__main__':
    sys.exit(main())

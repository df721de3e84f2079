"""Fill numba's cache at set-up: ``python -m spindle_sim.warmup`` (``make setup`` runs it).

The integrator and its helpers are numba kernels compiled with ``cache=True``: the first call
after an install compiles them (24-38 s on a small machine), every later process loads them from
the cache under the package's ``__pycache__`` in about a second. This module makes that first
call at set-up, through tiny real runs of every path that uses a cached kernel, so that the
node's first start reaches its first block in seconds:

* the core: ``build_system`` (support tables), ``static_equilibrium`` and the linearisation,
  ``simulate`` (the RK4 block of the CLI's ``simulate``, ``spectrum``, ``orbit``);
* the headless recorder (``spindle-sim simulate --out``);
* the sweeps (``analysis.sweep``/``dynamics.run_cases``: ``bifurcation``, ``fitmap``,
  ``poincare``) and the fit-design 1X tails;
* the node's integrator (its GIL-releasing RK4 block, stiffness worker), only where rclpy is
  installed (without it there is no node to warm).

The vibrometer model (``core/vibrometer.py``) is numpy/scipy, nothing to compile. The same
kernel with other argument types would compile again, so every call here goes through the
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


def warm_headless(model, op) -> None:
    from .headless import HeadlessSettings, record
    with tempfile.TemporaryDirectory(prefix='spindle_sim_warmup_') as d:
        record(model, op, str(Path(d) / 'warmup.mcap'), HeadlessSettings(duration=0.01))


def warm_sweeps(model) -> None:
    # analysis.sweep -> dynamics.run_cases (_poincare_cases, poincare_run), then the design
    # runner's tails (_tail_cases); two cases of few revolutions
    from .design.runner import Settings, evaluate_batch
    evaluate_batch(model, [(10000.0, 2.0, 10.0), (10000.0, 6.0, 10.0)],
                   Settings(n_rev=22, n_skip=2, tail_revs=1, samples_per_rev=16))


def warm_node(model) -> bool:
    """The node's integrator as the node runs it; False if the node cannot be imported."""
    try:
        from .ros import params as P
        from .ros.node import SpindleSimulation
    except ImportError as e:              # no rclpy: no node to warm
        _log(f'node skipped ({e})')
        return False

    class Quiet:
        def __getattr__(self, name):
            return lambda *a, **k: True

    # the constructor builds the system (stiffness worker) and calls the RK4 block once
    sim = SpindleSimulation(P.defaults(), model, Quiet(), Quiet())
    sim._integrate_block(sim.block)                   # one block as the integrate thread does
    return True


def warm() -> list[str]:
    """Run every path; returns the names of those run."""
    from .core.params import load_model, validate_inputs
    model = load_model()
    op = validate_inputs(10000, 4, 10)
    done = []
    for name, run in (('core', lambda: warm_core(model, op)),
                      ('headless recorder', lambda: warm_headless(model, op)),
                      ('sweeps', lambda: warm_sweeps(model)),
                      ('node', lambda: warm_node(model))):
        if run() is not False:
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

"""Fit design: the rotor-bearing model over a grid of bearing fits and speeds, amplitude maps,
sensitivities and a recommended fit window (``spindle-sim fit-design``).

=============  ==================================================================
module         responsibility
=============  ==================================================================
``grid``       the speed x clearance x interference grid, validated (flag names)
``runner``     per-point evaluation in batches (``analysis.sweep`` + a 1X tail),
               local or on a Dask cluster, the same code path
``store``      resumable results folder: batches written atomically, fingerprint
``recommend``  maps, sensitivity to each fit, the recommended window (criterion)
``plots``      heat maps, Figs. 17-18 analogues, sensitivity, motion map (Agg)
``cli``        ``add_parser(subparsers)``: the ``fit-design`` subcommand
=============  ==================================================================

Typical use from Python::

    from spindle_sim.core.params import load_model
    from spindle_sim.features.design import (ResultStore, Settings, fingerprint, from_ranges,
                                             run_design)
    model, settings = load_model(), Settings()
    grid = from_ranges((1000, 20000, 500), (0, 12, 1), (2, 22, 2))
    store = ResultStore('fit-design', fingerprint(model, settings))
    run_design(model, grid, settings, store)            # or scheduler='tcp://host:8786'
    rows = store.table(grid)

The window itself: ``spindle_sim.features.design.recommend.recommend(build_maps(grid, rows))``.
Dask is imported only when a scheduler or client is given; matplotlib only by ``plots``.
"""

# The names below load their module on first use (PEP 562), so that
# ``spindle_sim.features.design.cli`` (which spindle-sim imports to build its parser) does not
# pull in numba through the runner.
_EXPORTS = {
    'Grid': 'grid', 'from_ranges': 'grid',
    'build_maps': 'recommend', 'fit_sensitivity': 'recommend',
    'RunStats': 'runner', 'Settings': 'runner', 'evaluate_batch': 'runner',
    'make_batches': 'runner', 'run_design': 'runner',
    'ResultStore': 'store', 'fingerprint': 'store', 'read_rows': 'store', 'rows_to_csv': 'store',
    'write_table': 'store',
}

__all__ = ['Grid', 'from_ranges', 'Settings', 'RunStats', 'evaluate_batch', 'make_batches',
           'run_design', 'ResultStore', 'fingerprint', 'read_rows', 'rows_to_csv', 'write_table',
           'build_maps', 'fit_sensitivity']


def __getattr__(name):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
    import importlib
    value = getattr(importlib.import_module(f'.{module}', __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))

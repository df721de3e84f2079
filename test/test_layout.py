"""The package's layout rules (issue 21; the package docstring states them), each checker also
run on a planted violation so that the rule can fail:

- a compute module (any module under features/ not named cli.py or plots.py) imports neither
  argparse nor matplotlib: not at the top, not inside a function, not through one of our
  modules that does (a feature's cli / plots, spindle_sim.features.plots, spindle_sim.cli);
- no module at the package root but __init__.py, interface.py and warmup.py;
- no two modules whose names differ only by a suffix (calibrate / calibration, measure /
  measured, replay / replay_source);
- ros is the only importer of rclpy and the ROS message packages.

The core's and the engine's imports are test_core_imports.py's.
"""

from __future__ import annotations

import textwrap

from layout_rules import (PACKAGE_DIR, banned_in_source, compute_modules, edge_modules,
                          loaded_by, loose_root_modules, source_of, suffix_pairs, walk)

GUI = ('argparse', 'matplotlib')


def _edges():
    """Our modules a compute module may not import: the features' cli and plots modules (and
    spindle_sim.features.plots), the spindle_sim.cli package."""
    return tuple(edge_modules()) + ('spindle_sim.cli',)


# --- compute modules: no argparse, no matplotlib ------------------------------------------
def test_every_feature_has_its_compute_modules_listed():
    mods = compute_modules()
    for m in ('spindle_sim.features.figures.compute', 'spindle_sim.features.measured.compute',
              'spindle_sim.features.measured.monitoring', 'spindle_sim.features.calibrate.compute',
              'spindle_sim.features.design.runner'):
        assert m in mods
    assert not [m for m in mods if m.endswith(('.cli', '.plots'))]
    assert 'spindle_sim.features.plots' in edge_modules()


def test_no_compute_module_imports_argparse_or_matplotlib_in_its_source():
    bad = {m: banned_in_source(source_of(m), m, GUI, _edges()) for m in compute_modules()}
    assert {m: b for m, b in bad.items() if b} == {}


def test_no_compute_module_loads_argparse_or_matplotlib_when_imported():
    """At run time: none of our modules imports argparse or matplotlib while the compute
    modules are imported, and matplotlib is not loaded at all (argparse is: scipy loads it
    through numpy.testing, which is not ours)."""
    mods = [m for m in compute_modules() if not m.endswith('__main__')]
    r = loaded_by(mods, GUI)
    assert r['importers'] == []
    assert 'matplotlib' not in r['loaded_after']


def test_the_source_check_sees_imports_inside_functions_and_through_our_modules(tmp_path):
    f = tmp_path / 'compute.py'
    f.write_text(textwrap.dedent("""
        import numpy as np

        def draw():
            import matplotlib.pyplot as plt
            from .. import plots
            from ...cli.flags import finish
            from . import cli
            return plt, plots, finish, cli, np
    """))
    got = banned_in_source(f, 'spindle_sim.features.figures.compute', GUI, _edges())
    assert {'matplotlib.pyplot', 'spindle_sim.cli.flags', 'spindle_sim.features.figures.cli',
            'spindle_sim.features.plots'} <= set(got)
    assert not [g for g in got if g.startswith('numpy')]
    f.write_text('import numpy\nfrom ..plotting import x\n')
    assert banned_in_source(f, 'spindle_sim.features.figures.compute', GUI, _edges()) == []


def test_the_run_time_check_sees_a_planted_import(tmp_path):
    """A fake package whose compute module imports matplotlib through its plots module and
    argparse inside a function it calls: both importers are named."""
    pkg = tmp_path / 'fakepkg'
    pkg.mkdir()
    (pkg / '__init__.py').write_text('')
    (pkg / 'plots.py').write_text('import matplotlib\n')
    (pkg / 'compute.py').write_text('from . import plots\n\ndef f():\n    import argparse\n'
                                    '    return argparse\n\nf()\n')
    (pkg / 'clean.py').write_text('import json\n')
    r = loaded_by(['fakepkg.clean'], GUI, ours=('fakepkg',), path=tmp_path)
    assert r['importers'] == [] and 'matplotlib' not in r['loaded_after']
    r = loaded_by(['fakepkg.clean', 'fakepkg.compute'], GUI, ours=('fakepkg',), path=tmp_path)
    assert ('fakepkg.plots', 'matplotlib') in r['importers']
    assert ('fakepkg.compute', 'argparse') in r['importers']
    assert r['loaded_after']['matplotlib'] == 'fakepkg.compute'


# --- ros alone imports rclpy -------------------------------------------------------------
ROS = ('rclpy', 'rosidl_runtime_py', 'sensor_msgs', 'std_msgs', 'geometry_msgs', 'rosgraph_msgs',
       'diagnostic_msgs', 'rcl_interfaces')


def test_only_ros_imports_rclpy_or_ros_messages():
    outside = [m for m in walk() if not m.startswith('spindle_sim.ros')]
    bad = {m: banned_in_source(source_of(m), m, ROS) for m in outside}
    assert {m: b for m, b in bad.items() if b} == {}
    # the check can fail: it sees ros.types' rclpy
    assert 'rclpy.qos' in banned_in_source(source_of('spindle_sim.ros.types'),
                                           'spindle_sim.ros.types', ROS)


# --- the package root ---------------------------------------------------------------------
def test_nothing_loose_at_the_package_root():
    assert loose_root_modules() == []


def test_the_root_check_finds_a_loose_module(tmp_path):
    for name in ('__init__', 'interface', 'warmup', 'figures'):
        (tmp_path / f'{name}.py').write_text('')
    (tmp_path / 'core').mkdir()
    (tmp_path / 'core' / '__init__.py').write_text('')
    assert loose_root_modules(tmp_path) == ['figures']


# --- no near-synonym module names ---------------------------------------------------------
def test_no_two_module_names_differ_only_by_a_suffix():
    names = [m.rsplit('.', 1)[-1] for m in walk()]
    assert len(names) > 60                            # the whole package, subpackages too
    assert suffix_pairs(names) == []


def test_the_suffix_check_finds_near_synonyms():
    assert suffix_pairs(['calibrate', 'calibration', 'measure', 'measured', 'replay',
                         'replay_source', 'figure', 'figures', 'campbell', 'campbell_cli']) == [
        ('calibrate', 'calibration'), ('campbell', 'campbell_cli'), ('figure', 'figures'),
        ('measure', 'measured'), ('replay', 'replay_source')]
    assert suffix_pairs(['recover', 'replay', 'playback', 'cli', 'plots', 'params',
                         '__init__', '__main__', 'fe', 'core']) == []


def test_walk_lists_subpackages_without_importing_them(tmp_path):
    (tmp_path / 'a').mkdir()
    (tmp_path / 'a' / '__init__.py').write_text('raise RuntimeError("imported")\n')
    (tmp_path / 'a' / 'b.py').write_text('')
    (tmp_path / 'c.py').write_text('')
    assert walk('pkg', tmp_path) == ['pkg', 'pkg.a', 'pkg.a.b', 'pkg.c']
    assert PACKAGE_DIR.name == 'spindle_sim'

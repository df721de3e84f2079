"""The one table of defaults (core.params.DEFAULTS): the node's specs and the command line's
flags read it, and wherever the two differ the table says why."""

import pytest

from spindle_sim.cli import _parser
from spindle_sim.core import DEFAULT_ROTOR, SWEEP_ROTOR
from spindle_sim.core.params import DEFAULTS
from spindle_sim.engine import settings as S


def test_every_difference_has_a_reason():
    for name, d in DEFAULTS.items():
        differs = d.cli is not None and d.cli != d.node
        assert bool(d.why) == differs, name       # a reason exactly where they differ


@pytest.mark.parametrize('name', ['speed_rpm', 'clearance_um', 'interference_um',
                                  'unbalance_gmm', 'preload_n', 'start', 'integrator',
                                  'rotor_model'])
def test_node_specs_read_the_table(name):
    assert S.SPEC[name].default == DEFAULTS[name].node
    assert type(S.SPEC[name].default) is type(DEFAULTS[name].node)


def test_sample_rate_is_one_over_the_step():
    assert S.SPEC['sample_rate_hz'].default == 100000.0 == round(1 / DEFAULTS['step_s'].node, 6)


def _args(*argv):
    return _parser().parse_args(list(argv))


def test_command_flags_read_the_table():
    a = _args('simulate')
    assert a.speed_rpm == DEFAULTS['speed_rpm'].command == 10000.0
    assert a._fits_default[:2] == (DEFAULTS['clearance_um'].command,
                                   DEFAULTS['interference_um'].command) == (4.0, 10.0)
    assert a.step_s == DEFAULTS['step_s'].command
    assert a.transient_s is None and a.start == DEFAULTS['start'].command
    assert a.rotor == DEFAULT_ROTOR == 'flexible'
    assert _args('spectrum').duration_s == DEFAULTS['duration_s'].command
    assert _args('fig22')._fits_default[:2] == (6.0, 10.0) == (
        DEFAULTS['rig_clearance_um'].command, DEFAULTS['rig_interference_um'].command)
    for cmd in ('poincare', 'bifurcation', 'fitmap', 'fit-design'):
        assert _args(cmd).rotor == SWEEP_ROTOR == 'lumped', cmd


def test_rotor_model_default_is_the_sweeps_one():
    from spindle_sim.core.rotor import rotor_model
    assert rotor_model().name == SWEEP_ROTOR
    assert 'rotor_model()' in DEFAULTS['sweep_rotor_model'].why

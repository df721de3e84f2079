"""Every accepted change is applied: each parameter that retunes the flexible rotor swept over its
range (low, high, middle) through the validator the node's on-set callback runs; a value it
accepts must end up in the engine's system (no "retune failed, keeping the previous system"),
a value it refuses is named in the reason. The node's post-set callback hands accepted changes
to :meth:`Simulation.apply`, which is what this drives, as fast as possible (in line retunes).
"""

import math

import pytest

from spindle_sim.core.params import GMM, RPM
from spindle_sim.engine import headless as H
from spindle_sim.engine import settings as S
from spindle_sim.engine.pipeline import Simulation

from fakes import Collect, Log

SWEPT = [s for s in S.SPECS if s.group in ('dynamics', 'unbalance', 'speed')]


def settle(sim, most_blocks=4000):
    """Integrate block by block until the engine has reached every target."""
    integ = sim.integ
    for _ in range(most_blocks):
        integ.chunk(1, sync=True)
        if not integ.ramping and integ.worker.idle:
            return
    raise AssertionError('the engine did not reach its targets')


@pytest.fixture(scope='module')
def sim(model):
    values = H.values_for(model, rotor_model='flexible', spindle_acceleration_rpm_s=100000.0,
                          speed_rpm=6000.0)
    return Simulation(values, model, Collect(), Log())


@pytest.mark.parametrize('spec', SWEPT, ids=[s.name for s in SWEPT])
def test_every_accepted_change_is_applied_on_the_flexible_rotor(sim, model, spec):
    assert sim.rotor.name == 'flexible'
    integ = sim.integ
    for value in (spec.low, spec.high, 0.5 * (spec.low + spec.high)):
        value = type(spec.default)(value)
        candidate = dict(integ.values, **{spec.name: value})
        try:
            S.validate(candidate, [spec.name], model, speed_now_rpm=integ.speed_rpm)
        except ValueError as e:
            assert spec.name in str(e), str(e)              # refused, by name
            continue
        before = integ.system
        sim.apply({spec.name: value})
        settle(sim)
        assert integ.build_error == '', (spec.name, value, integ.build_error)
        assert integ.values[spec.name] == value
        if spec.name in integ.applied:                      # the fits: built with the value
            assert integ.applied[spec.name] == value
        if spec.name == 'speed_rpm':
            assert integ.omega == pytest.approx(value * RPM)
            assert integ.info['system_rpm'] == pytest.approx(value)
        if spec.name == 'unbalance_gmm':
            assert integ.model.unbalance == pytest.approx(value * GMM)
        if spec.group == 'dynamics' or (spec.name == 'speed_rpm' and value != 0):
            assert integ.system is not before
        assert integ.divergences == 0 or math.isfinite(integ.y[0])

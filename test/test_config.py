"""The engine's configuration: frozen, SI, made once from validated parameters
(engine.settings.configure), and what the stiffness worker builds from."""

import dataclasses

import pytest

from spindle_sim.core.params import GMM, RPM, UM
from spindle_sim.core.rotor import rotor_model
from spindle_sim.engine import headless as H
from spindle_sim.engine import settings as S
from spindle_sim.engine.integrator import Integrator
from spindle_sim.engine.worker import BuildRequest, StiffnessWorker


def _values(model, **kw):
    return H.values_for(model, rotor_model='lumped', **kw)


def test_configure_converts_once_and_is_frozen(model):
    v = _values(model, speed_rpm=8000.0, clearance_um=6.0, interference_um=12.0,
                unbalance_gmm=35.0, spindle_acceleration_rpm_s=500.0)
    c = S.configure(v, model)
    assert c.op.speed == 8000.0 * RPM and c.op.clearance == 6.0 * UM
    assert c.op.interference == 12.0 * UM and c.model.unbalance == 35.0 * GMM
    assert c.acceleration == 500.0 * RPM and c.block == 1000 and c.sample_rate == 1e5
    assert c.vibrometer == S.vibrometer_config(v)
    assert c['clearance_um'] == 6.0                  # the parameters as set, for diagnostics
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.op = None
    with pytest.raises(TypeError):
        c.values['clearance_um'] = 8.0
    d = c.changed({'clearance_um': 8.0}, model)
    assert d.op.clearance == 8.0 * UM and c.op.clearance == 6.0 * UM   # a new one


def test_the_worker_builds_from_the_si_config(model):
    """What the worker builds follows Config.op and Config.model, not parameter names."""
    c = S.configure(_values(model, speed_rpm=10000.0, clearance_um=4.0), model)
    rotor = rotor_model('lumped', model)
    worker = StiffnessWorker(rotor, model, 1e-5)
    a = worker.build(BuildRequest(c, c.op.speed, True, None))
    wider = dataclasses.replace(c, op=dataclasses.replace(c.op, clearance=8.0 * UM))
    b = worker.build(BuildRequest(wider, c.op.speed, True, None))
    assert a.error is None and b.error is None
    assert b.supports['left']['clearance'] > a.supports['left']['clearance'] + 3.9 * UM


def test_a_change_becomes_a_new_config_at_a_block_boundary(model):
    integ = Integrator(_values(model, speed_rpm=6000.0), model, rotor_model('lumped', model),
                       H.StderrLog(False))
    first = integ.config
    assert isinstance(first, S.Config)
    integ.apply({'unbalance_gmm': 40.0, 'spindle_acceleration_rpm_s': 9000.0})
    assert integ.config is first                     # queued, not applied yet
    integ.chunk(1, sync=True)
    assert integ.config is not first and integ.model.unbalance == 40.0 * GMM
    assert integ.accel == 9000.0 * RPM and integ.values['unbalance_gmm'] == 40.0
    assert first.model.unbalance == 20.0 * GMM       # the old one unchanged

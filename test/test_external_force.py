"""The external bearing force input of both rotor models' integrators."""

from dataclasses import replace

import numpy as np
import pytest

from spindle_sim.core.params import load_model, validate_inputs
from spindle_sim.core.rotor import rotor_model

MODEL = load_model()


def _run(rotor, system, rest, n, force=None):
    dt = 1e-5
    sub = rotor.substeps(system, rest, dt, 8)
    y = rest.copy()
    out = np.empty((n, rotor.n_state))
    st, _ = rotor.integrate(y, dt / sub, n * sub, 0.0, 0.0, 0.0, system, out, sub, force=force)
    assert st == 0
    return out


@pytest.mark.parametrize('name', ['lumped', 'flexible'])
def test_force_input(name):
    rotor = rotor_model(name, MODEL)
    system = rotor.build(MODEL, validate_inputs(0.0, 4.0, 2.0))
    rest = rotor.equilibrium(system)
    n = 20000
    free = _run(rotor, system, rest, n)
    # zero force: the same samples as the unforced kernel
    assert np.array_equal(_run(rotor, system, rest, n, np.zeros((n, 4))), free)
    force = np.zeros((n, 4))
    force[:, 0] = 10.0                          # 10 N on the shaft at the front bearing, x
    pushed = _run(rotor, system, rest, n, force)
    d = pushed[-1] - free[-1]
    if name == 'lumped':
        # the front inner-ring spring carries the pair: rotor - ring moves by F / K_rL
        assert d[0] - d[2] == pytest.approx(10.0 / system.get('K_rL'), rel=0.02)
        assert abs(d[1]) < 1e-2 * abs(d[0])        # (the bore contact couples x, y)
    else:
        # the pair is the constant load Bd f: the same as shifting the gravity term by it
        shifted = replace(system, bg=system.bg + system.Bd @ np.array([10.0, 0.0, 0.0, 0.0]))
        np.testing.assert_allclose(_run(rotor, shifted, rest, n), pushed, rtol=0,
                                   atol=1e-12)
        i = rotor.dof_names.index('x_front_bearing')
        assert d[i] > 0
    # a force held per sample: rows act for their own sample only
    pulse = np.zeros((n, 4))
    pulse[100, 1] = -500.0
    hit = _run(rotor, system, rest, n, pulse)
    assert np.array_equal(hit[:100], free[:100])
    assert not np.array_equal(hit[100], free[100])

"""The nonlinear flexible rotor (rotor model 'flexible'): reduction, statics, engine, lumped."""

import math
import numpy as np
import pytest
from scipy.linalg import eig

from spindle_sim.core.flexible import fe
from spindle_sim.core.flexible import model as fm
from spindle_sim.core.params import RPM, UM, OperatingPoint, load_model
from spindle_sim.core.rotor import rotor_model
from spindle_sim.core.stiffness import SIDES, support_stiffness


@pytest.fixture(scope='module')
def model():
    return load_model()


@pytest.fixture(scope='module')
def rotor():
    return rotor_model('flexible')


def _op(rpm, c=4.0, i=10.0):
    return OperatingPoint(speed=rpm * RPM, clearance=c * UM, interference=i * UM)


def _full_modes(full, ring_tangent, speed):
    """Undamped modes (Hz) of the unreduced linear system plus the contact tangent."""
    K = full.K.copy()
    K[np.ix_(full.ring, full.ring)] += ring_tangent
    n = K.shape[0]
    A = np.block([[np.zeros((n, n)), np.eye(n)],
                  [-np.linalg.solve(full.M, K), -np.linalg.solve(full.M, speed * full.G)]])
    lam = eig(A, right=False)
    return np.sort(lam.imag[lam.imag > 1e-6]) / (2 * math.pi)


@pytest.mark.parametrize('rpm', [0.0, 20000.0])
def test_reduced_eigenfrequencies_match_the_full_fe_model_below_the_cutoff(model, rotor, rpm):
    op = _op(max(rpm, 1.0))
    system = rotor.build(model, op)
    rest = rotor.equilibrium(system)[:system.n]
    w = rpm * RPM
    lam = np.linalg.eigvals(fm.state_matrix(system, rest, speed=w, damping=False))
    reduced = np.sort(lam.imag[lam.imag > 1e-6]) / (2 * math.pi)
    sup = tuple(support_stiffness(model, s, op) for s in SIDES)
    full = fm.full_system(model, rotor.geometry, sup, w)
    r = system.n - 4
    tangent = fm.contact_tangent(system, rest)[r:, r:]
    exact = _full_modes(full, tangent, w)
    below = exact[exact < system.cutoff_hz]
    assert len(below) >= 6
    assert reduced[:len(below)] == pytest.approx(below, rel=5e-3)
    # the cutoff matters: with no static corrections and fewer modes it fails
    assert system.n_modes >= 4 and system.n_corrections >= 2


def test_static_deflection_under_gravity_is_exact(model, rotor):
    """The reduced equilibrium puts the shaft where the full FE model does for the same rings."""
    op = _op(10000.0)
    system = rotor.build(model, op)
    rest = rotor.equilibrium(system)[:system.n]
    sup = tuple(support_stiffness(model, s, op) for s in SIDES)
    full = fm.full_system(model, rotor.geometry, sup, op.speed)
    s, b = full.shaft, full.ring
    ub = rest[-4:]
    qs = np.linalg.solve(full.K[np.ix_(s, s)], full.f_g[s] - full.K[np.ix_(s, b)] @ ub)
    m = full.rotor.mesh
    for i, (name, z) in enumerate(rotor.geometry.stations.items()):
        node = m.node_at(z)
        exact = qs[[full.rotor.dof(node, fe.X), full.rotor.dof(node, fe.Y)]]
        assert rotor.probe(rest[None, :], name)[0] == pytest.approx(exact, rel=1e-9, abs=1e-15)
    # and it is a deflection, not a translation: the shaft sags between its supports
    assert np.ptp(rest[[1, 3, 5, 7]]) > 1e-9


def test_rings_carry_the_rotor_weight_through_the_lumped_models_contact_law(model, rotor):
    """At rest the bores carry rotor and rings, vertically only, and each ring sits where the
    lumped model's (shared) contact law puts a ring under that load."""
    from spindle_sim.core.clearance import contact_law, solve_displacement
    op = _op(10000.0)
    system = rotor.build(model, op)
    rest = rotor.equilibrium(system)[:system.n]
    f = fm.bore_forces(system, rest)[-4:]
    W = model.rotor_mass * model.gravity
    rings = (model.outer_ring_mass_left + model.outer_ring_mass_right) * model.gravity
    assert f[1] + f[3] == pytest.approx(W + rings, rel=1e-6)
    assert abs(f[0]) + abs(f[2]) < 1e-6 * W
    k, n, gc, hc, nb, series = contact_law(model)
    assert not series
    for j, c in ((1, system.clearances[0]), (3, system.clearances[1])):
        r = solve_displacement(f[j] / nb, c, k, n, gc, hc)     # one ring of the pair's load
        assert -rest[system.n - 4 + j] == pytest.approx(r, rel=1e-6)


def test_the_engine_runs_the_flexible_rotor(model, rotor):
    from spindle_sim.engine.headless import steady, values_for
    values = values_for(model, speed_rpm=10000.0, clearance_um=4.0, interference_um=10.0)
    out = steady(model, values, 0.2, 0.05, rotor=rotor)
    orbit = out['orbit'] if 'orbit' in out else out
    assert out is not None and orbit
    text = repr(out)
    assert 'nan' not in text.lower()


def test_simulation_with_the_flexible_rotor_streams_without_divergence(model, rotor):
    from spindle_sim.engine import settings as S
    from spindle_sim.engine.simulation import Simulation

    from fakes import Collect, Log
    log, sink = Log(), Collect()
    sim = Simulation(dict(S.defaults(), real_time_factor=0.0), model, sink, log, rotor=rotor)
    sim.run(20000)
    assert sim.integ.divergences == 0, log.errors[:2]
    assert sink.counts.get('displacement', 0) > 0
    assert sim.integ.station == 'shaft_end'


def test_probe_stations_and_unknown_station(rotor):
    assert rotor.stations[0] == 'shaft_end'
    assert 'front_bearing' in rotor.stations
    with pytest.raises(ValueError, match='allowed'):
        rotor.station('tail')


def test_compiled_rhs_matches_the_linear_algebra(model, rotor):
    """The kernel's acceleration is M^-1 (f_g + F_bore - K z - (C + w G) v)."""
    system = rotor.build(model, _op(8000.0))
    rng = np.random.default_rng(1)
    z = rotor.equilibrium(system)[:system.n] + rng.normal(0, 2e-7, system.n)
    v = rng.normal(0, 1e-4, system.n)
    w = 8000 * RPM
    system = rotor.with_unbalance(system, 0.0)
    dy = fm.kr.rhs_at(np.concatenate([z, v]), 0.0, w, 0.0, system)
    acc = np.linalg.solve(system.M, system.f_g + fm.bore_forces(system, z) - system.K @ z
                          - (system.C + w * system.G) @ v)
    assert dy[system.n:] == pytest.approx(acc, rel=1e-5, abs=1e-6 * np.max(np.abs(acc)))

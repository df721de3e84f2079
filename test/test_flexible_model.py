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
    from spindle_sim.engine.pipeline import Simulation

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


def test_folded_gyroscopic_operator_matches_the_per_stage_one(model, rotor):
    """At constant speed the kernel folds w G into the damping columns once; any alpha != 0
    adds it at each stage instead. A negligible alpha (1e-300: the same speeds, angles and
    unbalance force to the last bit) takes the unfolded path, so both must run alike. (The RK4
    kernel's operator: the exponential integrator takes G from its modal form.)"""
    from dataclasses import replace

    from spindle_sim.core.params import GMM
    rotor = rotor_model('flexible', integrator='rk4')
    op = _op(12000.0)
    system = rotor.with_unbalance(rotor.build(model, op), 30 * GMM)
    rest = rotor.equilibrium(system)
    steps, dt = 2000, 2e-6
    rotor.check_step(system, rest, dt)
    n = system.n

    def run(alpha, s=system):
        y = rest.copy()
        out = np.empty((steps, rotor.n_state))
        assert rotor.integrate(y, dt, steps, 0.0, op.speed, alpha, s, out, 1)[0] == 0
        return out

    def error(a, b):
        """Largest difference of positions and of velocities, relative to their motion."""
        d, m = np.abs(a - b), np.abs(b - rest)
        return max(d[:, :n].max() / m[:, :n].max(), d[:, n:].max() / m[:, n:].max())

    folded, staged = run(0.0), run(1e-300)
    assert error(folded, staged) < 1e-12
    # the gyroscopic term matters over this run (so a wrong fold could not pass)
    assert error(run(1e-300, replace(system, AG_T=0.0 * system.AG_T)), staged) > 1e-3


def _rigid_translating(model):
    """(model, FlexibleRotor) where the flexible rotor can only translate as the lumped one does:
    a shaft 100 x stiffer, symmetric about its centre, one disk there, both bearing pairs' rows at
    the same two stations symmetric about the centre (so no support force makes a moment), the
    unbalance and the probe at the centre. Gravity and unbalance then cannot tilt it."""
    from dataclasses import replace

    from spindle_sim.core.flexible.geometry import Geometry
    stiff = replace(model, shaft_material=replace(model.shaft_material,
                                                   E=100 * model.shaft_material.E))
    zc = 0.15
    geo = Geometry(
        sections=((0.0, 0.3, 0.05, 0.026),), max_element_length=0.01,
        bearings={'left': (zc - 0.02, zc + 0.02), 'right': (zc - 0.02, zc + 0.02)},
        disks=(dict(name='rotor', z=zc, width=0.1, outer_d=0.074, inner_d=0.05,
                    mass='rest'),),
        total_rotor_mass=model.rotor_mass,
        stations={'centre': zc, 'end': 0.0}, unbalance_planes=((zc, 1.0, 0.0),),
        cutoff_hz=5000.0)
    return stiff, fm.FlexibleRotor(geo, stiff)


def test_rigid_translating_rotor_is_the_lumped_model(model):
    """The lumped model as the special case of the flexible one: same rest, same natural
    frequencies among the flexible model's, same nonlinear response at the centre."""
    stiff, flex = _rigid_translating(model)
    lumped = rotor_model('lumped')
    op = _op(10000.0, c=4.0, i=10.0)
    sf, sl = flex.build(stiff, op), lumped.build(stiff, op)
    rf, rl = flex.equilibrium(sf), lumped.equilibrium(sl)
    n = sf.n
    # rest: rotor centre and both rings where the lumped model puts them
    assert flex.probe(rf[None, :], 'centre')[0] == pytest.approx(rl[:2], rel=2e-3, abs=1e-10)
    assert rf[n - 4:n] == pytest.approx(rl[2:6], rel=2e-3, abs=1e-10)
    # every lumped natural frequency is one of the flexible model's (which adds tilt and bending)
    fl = lumped.natural_frequencies(sl, rl)
    ff = flex.natural_frequencies(sf, rf)
    for f in fl:
        assert np.min(np.abs(ff - f)) <= 5e-3 * f, (f, ff)
    # the nonlinear response under unbalance, 30 ms from rest, at the rotor centre (a step the
    # stiff shaft's static-correction coordinates, ~95 kHz, can take)
    steps, dt = 15000, 2e-6
    flex.check_step(sf, rf, dt)
    of, ol = np.empty((steps, flex.n_state)), np.empty((steps, lumped.n_state))
    yf, yl = rf.copy(), rl.copy()
    assert flex.integrate(yf, dt, steps, 0.0, op.speed, 0.0, sf, of, 1)[0] == 0
    assert lumped.integrate(yl, dt, steps, 0.0, op.speed, 0.0, sl, ol, 1)[0] == 0
    pf, pl = flex.probe(of, 'centre'), lumped.probe(ol)
    motion = np.ptp(pl, axis=0)
    assert motion.min() > 1e-8                      # it does move (so this can fail)
    assert np.max(np.abs(pf - pl), axis=0) == pytest.approx(0.0, abs=2e-3 * motion.max())
    # and a real spindle is not this special case: its shaft end moves differently
    real = rotor_model('flexible')
    s = real.build(model, op)
    y = real.equilibrium(s)
    o = np.empty((steps, real.n_state))
    assert real.integrate(y, dt, steps, 0.0, op.speed, 0.0, s, o, 1)[0] == 0
    assert np.max(np.abs(real.probe(o) - pl)) > 0.05 * motion.max()

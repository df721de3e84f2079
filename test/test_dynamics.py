"""Rotor-bearing dynamics: compiled vs reference right-hand side, RK4 against solve_ivp,
equilibrium, block continuity, step refusal, divergence."""

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from spindle_sim.core import dynamics as dy
from spindle_sim.core.params import validate_inputs


@pytest.fixture(scope='module')
def system(model):
    return dy.build_system(model, validate_inputs(10000, 4, 10))


@pytest.fixture(scope='module')
def y_eq(system):
    return dy.static_equilibrium(system)


def _random_states(system, rng, n=20):
    c = system.get('cs_L')
    for _ in range(n):
        y = np.zeros(12)
        ang = rng.uniform(0, 2 * math.pi, 3)
        rad = c + rng.uniform(-0.5e-6, 0.6e-6, 3)          # in and out of contact
        y[0:6:2] = rad * np.cos(ang)
        y[1:6:2] = rad * np.sin(ang)
        y[6:] = rng.normal(0, 1e-3, 6)
        yield y


def test_index_constants_match_p_names(system):
    """I_<NAME> is the place of entry <name> in P_NAMES (and in P), one constant per entry,
    plain ints (numba freezes those as compile-time constants)."""
    consts = {k: v for k, v in vars(dy).items() if k.startswith('I_')}
    assert consts == {'I_' + name.upper(): i for i, name in enumerate(dy.P_NAMES)}
    assert all(type(v) is int for v in consts.values())
    assert dy.P == {name: i for i, name in enumerate(dy.P_NAMES)}
    assert len(system.params) == len(dy.P_NAMES)
    for name in dy.P_NAMES:
        assert system.params[consts['I_' + name.upper()]] == system.get(name)


def test_compiled_table_fill_is_assembles(system):
    """fill_tables (the parallel runs' own tables) gives assemble's tables, bit for bit."""
    tab_l, tab_r = np.empty_like(system.tab_l), np.empty_like(system.tab_r)
    dy.fill_tables(system.params, system.gc, system.hc, tab_l, tab_r)
    assert np.array_equal(tab_l, system.tab_l) and np.array_equal(tab_r, system.tab_r)


def test_compiled_rhs_matches_reference(system):
    rng = np.random.default_rng(1)
    out = np.empty(12)
    w = system.speed
    for y in _random_states(system, rng):
        t = rng.uniform(0, 0.01)
        dy.rhs_at(y, w * t + 0.3 + 0.5 * 50.0 * t * t, w + 50.0 * t, 50.0,
                  *system.kernel_args, out)
        ref = dy.rhs_reference(t, y, system, w, phase0=0.3, alpha=50.0)
        scale = np.abs(ref[6:]).max()
        assert np.allclose(out[:6], ref[:6], rtol=0, atol=1e-15)
        assert np.allclose(out[6:], ref[6:], rtol=0, atol=1e-7 * scale)


def test_static_equilibrium_balances_gravity(model, system, y_eq):
    out = np.empty(12)
    dy.rhs_at(np.concatenate([y_eq, np.zeros(6)]), 0.0, 0.0, 0.0, *system.kernel_args, out)
    assert np.max(np.abs(out[6:])) < 1e-6
    # rings rest on the bottom of their bores: sag = clearance + a fraction of a micrometre
    for j, side in ((3, 'cs_L'), (5, 'cs_R')):
        assert -system.get(side) - 1e-6 < y_eq[j] < -system.get(side)
    assert y_eq[1] < min(y_eq[3], y_eq[5])           # rotor hangs below its rings
    assert np.all(y_eq[0:6:2] == pytest.approx(0.0, abs=1e-12))


def test_rk4_converges_to_solve_ivp(system, y_eq):
    """20 ms from equilibrium with unbalance: RK4 at 1e-5 s vs LSODA at rtol 1e-10."""
    y0 = np.concatenate([y_eq, np.zeros(6)])
    w = system.speed
    buf = np.empty(12)

    def f(t, y):
        dy.rhs_at(y, w * t, w, 0.0, *system.kernel_args, buf)
        return buf.copy()

    T = 0.02
    ref = solve_ivp(f, (0, T), y0, method='LSODA', rtol=1e-10, atol=1e-16).y[:, -1]
    errs = []
    for dt in (4e-5, 2e-5, 1e-5):
        y = y0.copy()
        n = int(round(T / dt))
        status, done = dy.rk4_block(y, dt, n, 0.0, w, 0.0, *system.kernel_args,
                                    np.empty((1, 12)), 0)
        assert status == 0 and done == n
        errs.append(np.max(np.abs(y[:6] - ref[:6])))
    assert errs[-1] < 1e-9                              # < 1 nm at the default step
    assert errs[0] / errs[1] > 4 and errs[1] / errs[2] > 4   # converging, 4th order-ish


def test_blocks_concatenate_exactly(system, y_eq):
    """Two blocks continue the unbalance angle: same result as one block (node relies on it)."""
    y0 = np.concatenate([y_eq, np.zeros(6)])
    w, dt = system.speed, 1e-5
    a = y0.copy()
    out_a = np.empty((2000, 12))
    dy.rk4_block(a, dt, 2000, 0.0, w, 0.0, *system.kernel_args, out_a, 1)
    b = y0.copy()
    out_b = np.empty((1000, 12))
    dy.rk4_block(b, dt, 1000, 0.0, w, 0.0, *system.kernel_args, out_b, 1)
    first = out_b.copy()
    dy.rk4_block(b, dt, 1000, w * 1000 * dt, w, 0.0, *system.kernel_args, out_b, 1)
    np.testing.assert_allclose(np.vstack([first, out_b]), out_a, rtol=0, atol=1e-15)


def test_nogil_block_is_the_block(system, y_eq):
    """rk4_block_nogil releases the GIL and integrates exactly as rk4_block (ramp, stride)."""
    assert dy.rk4_block_nogil.targetoptions.get('nogil') is True
    a = np.concatenate([y_eq, np.zeros(6)])
    b = a.copy()
    out_a, out_b = np.empty((100, 12)), np.empty((100, 12))
    ra = dy.rk4_block(a, 1e-5, 1000, 0.2, system.speed, 40.0, *system.kernel_args, out_a, 10)
    rb = dy.rk4_block_nogil(b, 1e-5, 1000, 0.2, system.speed, 40.0, *system.kernel_args, out_b,
                            10)
    assert ra == rb == (dy.STATUS_OK, 1000)
    assert np.array_equal(a, b) and np.array_equal(out_a, out_b)


def test_ramp_keeps_phase_continuous(system, y_eq):
    """A ramp with alpha over one block equals the same ramp in two blocks."""
    y0 = np.concatenate([y_eq, np.zeros(6)])
    w, dt, alpha = system.speed, 1e-5, 200.0
    a = y0.copy()
    dy.rk4_block(a, dt, 2000, 0.1, w, alpha, *system.kernel_args, np.empty((1, 12)), 0)
    b = y0.copy()
    dy.rk4_block(b, dt, 1000, 0.1, w, alpha, *system.kernel_args, np.empty((1, 12)), 0)
    t = 1000 * dt
    dy.rk4_block(b, dt, 1000, 0.1 + w * t + 0.5 * alpha * t * t, w + alpha * t, alpha,
                 *system.kernel_args, np.empty((1, 12)), 0)
    np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-14)


def test_simulate_returns_every_step(system):
    tr = dy.simulate(system, 0.01)
    assert tr.states.shape == (1000, 12) and tr.sample_rate == pytest.approx(1e5)
    assert tr.t[0] == pytest.approx(1e-5) and tr.t[-1] == pytest.approx(0.01)
    tr2 = dy.simulate(system, 0.01, stride=10)
    np.testing.assert_allclose(tr2.states, tr.states[9::10], atol=1e-15)


def test_centre_start_falls_by_the_clearance(system):
    tr = dy.simulate(system, 0.02, start='centre')
    yb = tr.position('y_bL')
    assert yb.min() < -system.get('cs_L')          # it fell onto the bore and beyond
    assert tr.states[0, 3] > -1e-7                 # from the centre


def test_too_large_step_is_refused(system):
    with pytest.raises(ValueError, match=r'step_s=0.0005 is too large.*allowed step up to'):
        dy.simulate(system, 0.01, dt=5e-4)


def test_max_stable_step_is_a_real_limit(system, y_eq):
    limit = dy.max_stable_step(system, y_eq)
    assert 1e-5 * dy.STEP_SAFETY < limit < 1e-3
    assert dy.rk4_stability_factor(system, y_eq, 1.05 * limit) > 1.0


def test_divergence_names_time_and_state(model):
    wild = replace(model, unbalance=1.0)            # 1 kg m: no bearing holds that
    system = dy.build_system(wild, validate_inputs(20000, 4, 10))
    with pytest.raises(dy.SimulationDiverged, match=r'diverged at t=.* s: .*positions'):
        dy.simulate(system, 0.05)


def test_poincare_run_of_period_one_repeats(system, y_eq):
    y = np.concatenate([y_eq, np.zeros(6)])
    sec = np.zeros((50, 12))
    ext = np.zeros((2, 6))
    st, _ = dy.poincare_run(y, 1e-5, system.speed, 0.0, 150, 100, *system.kernel_args, sec,
                            ext)
    assert st == 0
    assert np.ptp(sec[:, 0]) < 1e-3 * (ext[1, 0] - ext[0, 0])


def test_poincare_section_is_interpolated_at_the_angle(system, y_eq):
    """The Hermite section point equals a state integrated exactly to that time."""
    w = system.speed
    y = np.concatenate([y_eq, np.zeros(6)])
    sec = np.zeros((1, 12))
    dy.poincare_run(y.copy(), 1e-5, w, 0.0, 3, 2, *system.kernel_args, sec, np.zeros((2, 6)))
    T = 3 * 2 * math.pi / w
    n = int(T / 1e-5)
    z = y.copy()
    dy.rk4_block(z, 1e-5, n, 0.0, w, 0.0, *system.kernel_args, np.empty((1, 12)), 0)
    rest = T - n * 1e-5
    dy.rk4_block(z, rest, 1, w * n * 1e-5, w, 0.0, *system.kernel_args, np.empty((1, 12)), 0)
    np.testing.assert_allclose(sec[0, :6], z[:6], rtol=0, atol=5e-12)


def test_printed_linear_model_frequencies_match_independent_check(model):
    """Notes: K_r = 2.3e8, K_b = 1.2e8 N/m per side -> 921.9, 5042.6, 5815.6 Hz."""
    f = dy.linear_natural_frequencies(model, (2.3e8, 2.3e8), (1.2e8, 1.2e8))
    np.testing.assert_allclose(f, [921.9, 5042.6, 5815.6], rtol=2e-4)


def test_lowest_mode_is_the_pendulum_of_the_ring_in_its_bore(system, y_eq):
    """Notes point 10: horizontal mode ~ sqrt(g / |y_b|) / 2 pi, whatever the stiffness."""
    f = dy.natural_frequencies(system, y_eq)
    pend = math.sqrt(9.81 / abs(y_eq[3])) / (2 * math.pi)
    assert f[0] == pytest.approx(pend, rel=0.05)
    assert f[0] < 0.5 * f[1]


def test_bad_inputs(system):
    with pytest.raises(ValueError, match='duration_s'):
        dy.simulate(system, -1.0)
    with pytest.raises(ValueError, match='start'):
        dy.simulate(system, 0.01, start='nowhere')


@pytest.mark.parametrize('rotor_name', ['lumped', 'flexible'])
def test_unbalance_phase_is_the_models(rotor_name, model):
    """``unbalance_phase`` is part of the built system, so every path (node, analysis,
    calibration) that integrates from the shaft's angle puts the unbalance there: a model with
    phase phi run from shaft angle 0 is the model without it run from angle phi."""
    from spindle_sim.core.rotor import rotor_model
    rotor = rotor_model(rotor_name)
    op = validate_inputs(9000, 4, 10)
    phi = math.radians(40.0)
    runs = []
    for m, phase0 in ((replace(model, unbalance_phase=phi), 0.0), (model, phi)):
        system = rotor.build(m, op)
        y = rotor.equilibrium(system).copy()
        out = np.empty((4000, rotor.n_state))
        status, _ = rotor.integrate(y, 1e-5, 4000, phase0, op.speed, 0.0, system, out, 1)
        assert status == 0
        runs.append(rotor.probe(out))
    scale = np.abs(runs[1] - runs[1].mean(axis=0)).max()
    assert scale > 1e-7                                           # the unbalance moves it
    assert np.abs(runs[0] - runs[1]).max() < 1e-6 * scale
    # and a different phase is a different motion
    system = rotor.build(model, op)
    y = rotor.equilibrium(system).copy()
    out = np.empty((4000, rotor.n_state))
    rotor.integrate(y, 1e-5, 4000, 0.0, op.speed, 0.0, system, out, 1)
    assert np.abs(rotor.probe(out) - runs[1]).max() > 0.1 * scale


def test_flexible_rotor_is_sized_for_the_model_it_runs(model):
    """The flexible rotor counts its modes for the model it is made for: with a light preload
    one more pair of modes falls under cutoff_hz, which the one made for this model keeps (the
    node and headless runs pass theirs); a rotor sized for the configured model keeps its own
    count at every operating point, this one included (issue 19: a retune never changes the
    system's size)."""
    from spindle_sim.core.rotor import rotor_model
    light = replace(model, preload=22.5)
    op = validate_inputs(10000, 4, 10)
    nominal = rotor_model('flexible')
    assert nominal.build(light, op).n == nominal.n_dof
    rotor = rotor_model('flexible', light)
    assert rotor.build(light, op).n == rotor.n_dof > rotor_model('flexible').n_dof

"""Analyses: spectra, exact harmonics, orbits, motion classes, sweeps; the paper's trends."""

import math

import numpy as np
import pytest

from spindle_sim.core import analysis as an
from spindle_sim.core.params import validate_inputs

FS = 1e5


def test_spectrum_amplitude_of_a_sinusoid():
    t = np.arange(100000) / FS
    f0 = 166.0                                   # exactly on a bin (1 Hz resolution)
    f, a = an.amplitude_spectrum(3e-6 * np.sin(2 * math.pi * f0 * t) + 1e-6, FS, 'hann')
    assert f[np.argmax(a)] == pytest.approx(f0)
    assert a.max() == pytest.approx(3e-6, rel=1e-9)
    off = 166.6667                                # off-bin: the flat-top window keeps the level
    _, af = an.amplitude_spectrum(3e-6 * np.sin(2 * math.pi * off * t), FS, 'flattop')
    assert af.max() == pytest.approx(3e-6, rel=2e-3)
    with pytest.raises(ValueError, match='window'):
        an.amplitude_spectrum(t, FS, 'kaiser')


def test_harmonic_fit_is_exact_for_unsynchronised_sampling():
    f_rot = 10000 / 60
    t = np.arange(37123) / FS
    x = (2e-6 * np.cos(2 * math.pi * f_rot * t + 0.3) + 0.5e-6 * np.sin(4 * math.pi * f_rot * t)
         + 0.2e-6 * np.cos(math.pi * f_rot * t) - 4e-6)
    h = an.harmonic_fit(x, FS, f_rot, (0.5, 1, 2, 3))
    assert h[1.0][0] == pytest.approx(2e-6, rel=1e-9)
    assert h[1.0][1] == pytest.approx(0.3, abs=1e-7)
    assert h[2.0][0] == pytest.approx(0.5e-6, rel=1e-9)
    assert h[0.5][0] == pytest.approx(0.2e-6, rel=1e-8)
    assert h[3.0][0] < 1e-15
    with pytest.raises(ValueError, match='shorter than one period'):
        an.harmonic_fit(x[:100], FS, f_rot, (1,))


def test_orbit_summary_of_a_circle_below_centre():
    th = np.linspace(0, 2 * math.pi, 1001)
    s = an.orbit_summary(1e-6 * np.cos(th), -4e-6 + 1e-6 * np.sin(th))
    assert s['p2p_x'] == pytest.approx(2e-6) and s['p2p_y'] == pytest.approx(2e-6)
    assert s['max_abs_y'] == pytest.approx(5e-6) and s['mean_y'] == pytest.approx(-4e-6, abs=1e-8)


def _points(seq, n=100):
    return np.array([seq(k) for k in range(n)])


def test_classify_periods_and_chaos():
    c = an.classify(_points(lambda k: (1e-6, 2e-6)), 1e-5)
    assert (c.kind, c.period, c.unsure) == ('period-1', 1, False)
    p2 = an.classify(_points(lambda k: (1e-6 * (-1) ** k, 0.0)), 1e-5)
    assert p2.kind == 'period-2'
    p4 = an.classify(_points(lambda k: (1e-6 * math.cos(math.pi * k / 2), 0.3e-6 * (k % 4))),
                     1e-5)
    assert p4.period == 4
    rng = np.random.default_rng(0)
    ch = an.classify(rng.normal(0, 1e-6, (100, 2)), 1e-5)
    assert ch.kind == 'quasi-periodic/chaotic' and ch.period is None
    # a decaying transient that settles only in the second half: period-1 but unsure
    settle = an.classify(_points(lambda k: (1e-6 * max(0.0, 1 - k / 40) * (-1) ** k, 0.0)), 1e-6)
    assert settle.unsure
    with pytest.raises(ValueError, match='section points'):
        an.classify(np.zeros((5, 2)), 1e-6)


@pytest.fixture(scope='module')
def run10k(model):
    return an.steady_run(model, validate_inputs(10000, 4, 10), duration=0.6, transient=0.3)


def test_10000_rpm_fundamental_2x_and_gravity_asymmetry(run10k):
    """Paper Fig. 12: 166.67 Hz fundamental with a 2X component; y asymmetric under gravity."""
    s = run10k.summary
    f, a = an.amplitude_spectrum(run10k.signal('x_r'), run10k.trajectory.sample_rate)
    assert abs(f[np.argmax(a)] - 166.67) < f[1]
    assert s['rotation_frequency'] == pytest.approx(166.6667, rel=1e-6)
    assert s['harmonics_y'][2.0] > 0.5 * s['harmonics_y'][1.0] > 0
    assert s['harmonics_x'][2.0] > 0.05 * s['harmonics_x'][1.0]
    assert s['max_y'] < 0 < s['max_x'] and s['min_x'] < 0     # x swings about 0, y stays below


def test_exact_1x_agrees_with_flattop_peak(run10k):
    x = run10k.signal('x_r')
    f, a = an.amplitude_spectrum(x, run10k.trajectory.sample_rate, 'flattop')
    assert a.max() == pytest.approx(run10k.summary['harmonics_x'][1.0], rel=0.01)


def test_clearance_matters_more_than_interference(model):
    """Paper Figs. 13-18: vibration grows with clearance, falls slightly with interference."""
    n = 4500
    rc = an.sweep(model, [validate_inputs(n, c, 10) for c in (0, 4, 8, 12)], n_rev=80,
                  n_skip=50)
    ri = an.sweep(model, [validate_inputs(n, 4, i) for i in (2, 10, 22)], n_rev=80, n_skip=50)
    ac, ai = rc.max_amplitude('x_r'), ri.max_amplitude('x_r')
    assert np.all(np.diff(ac) > 0)
    assert np.all(np.diff(ai) < 0) and (ai[0] - ai[-1]) < 0.05 * ai[0]
    assert (ac[-1] - ac[0]) > 20 * (ai[0] - ai[-1])
    assert np.all(np.diff(rc.max_amplitude('y_r')) > 0)     # y dominated by the sag ~ C


def test_bifurcation_route(model):
    """Fig. 9's route at C0 4 um, dI 10 um: period-1 at low speed, non-periodic motion, a
    period-doubled window, chaos again at high speed (speeds shifted, MODEL.md)."""
    speeds = np.linspace(3000, 20000, 36)
    res = an.bifurcation(model, validate_inputs(10000, 4, 10), speeds, n_rev=200, n_skip=140)
    kinds = [m.kind if m else 'diverged' for m in res.motions]
    assert all(k == 'period-1' for n, k in zip(speeds, kinds) if n < 9000)
    assert any(k == 'quasi-periodic/chaotic' for n, k in zip(speeds, kinds)
               if 10500 <= n <= 14000)
    assert any(m is not None and m.period and m.period >= 2 for n, m in zip(speeds, res.motions)
               if n >= 13500)
    assert any(k == 'quasi-periodic/chaotic' for n, k in zip(speeds, kinds) if n >= 15000)
    assert res.start == 'equilibrium' and res.sections.shape == (36, 60, 12)


def test_sweep_refuses_bad_requests(model):
    with pytest.raises(ValueError, match='section points'):
        an.sweep(model, [validate_inputs(5000, 4, 10)], n_rev=20, n_skip=10)
    with pytest.raises(ValueError, match='at least one'):
        an.sweep(model, [])
    with pytest.raises(ValueError, match='speed_rpm must be > 0'):
        an.sweep(model, [validate_inputs(0, 4, 10)], n_rev=40, n_skip=10)


def test_balance_splits_cost_evenly():
    from spindle_sim.core.dynamics import balance
    costs = 1.0 / np.linspace(1000, 20000, 400)
    g = balance(costs, 2)
    loads = [costs[row[row >= 0]].sum() for row in g]
    assert abs(loads[0] - loads[1]) < 0.01 * sum(loads)
    assert sorted(np.concatenate([row[row >= 0] for row in g])) == list(range(400))


def _kernel_samples(n_steps, dt, omega, n_rev, n_skip):
    """Which states (row i: after step i) the Poincare kernels' extrema and means take: those
    after the first ``n_skip`` revolutions up to revolution ``n_rev`` (their loop, replayed)."""
    period = 2.0 * math.pi / omega
    rev, rows = 0, []
    for i in range(n_steps):
        t = i * dt
        if rev >= n_skip:
            rows.append(i)
        while rev < n_rev and (rev + 1) * period <= t + dt:
            rev += 1
        if rev >= n_rev:
            break
    return np.array(rows)


@pytest.mark.parametrize('rotor_name, integrator', [('lumped', 'auto'), ('flexible', 'rk4')])
def test_sweep_zero_peak_is_the_time_series_own(model, rotor_name, integrator):
    """A sweep row's 0-peak about the mean, max(max - mean, mean - min), is the one computed by
    hand from the same run's time series (simulated from the same start, the same samples)."""
    from spindle_sim.features.sweeps.cli import _sweep_json
    from spindle_sim.core.rotor import rotor_model
    rotor = rotor_model(rotor_name, model, integrator)
    op = validate_inputs(10000, 4, 10)
    n_rev, n_skip, dt = 60, 30, 1e-5
    res = an.sweep(model, [op], n_rev=n_rev, n_skip=n_skip, dt=dt, threads=1, rotor=rotor)
    row = _sweep_json(res)[0]
    system = rotor.build(model, op)
    steps = int(math.ceil(n_rev * 2 * math.pi / op.speed / dt)) + 1
    tr = rotor.simulate(system, steps * dt, dt, 'equilibrium')
    xy = rotor.probe(tr.states[_kernel_samples(steps, dt, op.speed, n_rev, n_skip)])
    for j, a in enumerate('xy'):
        s = xy[:, j]
        p2p = (s.max() - s.min()) * 1e6
        assert row[f'p2p_{a}_um'] == pytest.approx(p2p, rel=1e-6)    # the same samples
        mean = s.mean()
        hand = max(s.max() - mean, mean - s.min()) * 1e6
        assert row[f'zero_peak_{a}_um'] == pytest.approx(hand, rel=1e-6)
        assert res.means[0, res.probe_index + j] == pytest.approx(mean, rel=1e-9, abs=1e-15)
        # a vibrometer's 0-peak lies between half the peak-to-peak and all of it
        assert 0.5 * p2p - 1e-5 <= row[f'zero_peak_{a}_um'] <= p2p + 1e-5   # (rounded)


@pytest.mark.parametrize('rotor_name, integrator', [('lumped', 'auto'), ('flexible', 'rk4'),
                                                    ('flexible', 'exponential')])
def test_the_mean_row_leaves_the_motion_alone(model, rotor_name, integrator):
    """A Poincare kernel called with a third (mean) row of ``extrema`` gives the same sections,
    extrema, final state, status and steps, bit for bit, as without it."""
    from spindle_sim.core import dynamics as dy
    from spindle_sim.core.flexible import exponential as expo
    from spindle_sim.core.flexible import kernels as kr
    from spindle_sim.core.flexible.model import _with_tables
    from spindle_sim.core.rotor import rotor_model
    rotor = rotor_model(rotor_name, model, integrator)
    op = validate_inputs(10000, 4, 10)
    system = rotor.build(model, op)
    start = an.starts_for([system], 'equilibrium', rotor)[0]
    n = rotor.n_dof
    runs = []
    for rows in (2, 3):
        y, sec, ext = np.array(start, dtype=float), np.zeros((10, 2 * n)), np.zeros((rows, n))
        if rotor_name == 'lumped':
            st = dy.poincare_run(y, 1e-5, op.speed, 0.0, 20, 10, *system.kernel_args, sec, ext)
        else:
            s = _with_tables(system)
            if integrator == 'exponential':
                assert rotor.runs_exponential(s, 1e-5)
                st = expo.poincare(y, 1e-5, op.speed, 0.0, 20, 10, s, rotor.modal(s), sec, ext)
            else:
                st = kr.poincare_run(y, 1e-5, op.speed, 0.0, 20, 10, *s.kernel_args, sec, ext)
        runs.append((st, y, sec, ext))
    (st2, y2, sec2, ext2), (st3, y3, sec3, ext3) = runs
    assert st2 == st3 and st2[0] == 0
    assert y2.tobytes() == y3.tobytes() and sec2.tobytes() == sec3.tobytes()
    assert ext2.tobytes() == ext3[:2].tobytes()
    assert np.all((ext3[0] <= ext3[2]) & (ext3[2] <= ext3[1]))

"""The flexible rotor's exponential Adams integrator against RK4 at 1 us (the reference)."""

import math

import numpy as np
import pytest

from spindle_sim.core.flexible import exponential as ex
from spindle_sim.core.flexible import kernels as kr
from spindle_sim.core.params import RPM, UM, OperatingPoint, load_model
from spindle_sim.core.rotor import rotor_model
from spindle_sim.engine import headless as H
from spindle_sim.engine.integrator import Integrator

DT = 1e-5


@pytest.fixture(scope='module')
def model():
    return load_model()


@pytest.fixture(scope='module')
def rotor():
    return rotor_model('flexible')


def _system(rotor, model, rpm, c, i):
    op = OperatingPoint(speed=rpm * RPM, clearance=c * UM, interference=i * UM)
    system = rotor.build(model, op)
    rest = rotor.equilibrium(system)
    return rotor.prepare(system, rest), rest


def _run(system, rest, kind, dt, duration, history=None, blocks=1):
    """Probe-end states every 10 us from the rest, by RK4 at ``dt`` or the exponential one."""
    y = rest.copy()
    n = int(round(duration / dt))
    stride = int(round(DT / dt))
    out = np.empty((n // stride, len(y)))
    if kind == 'rk4':
        st, _ = kr.rk4_block(y, dt, n, 0.0, system.speed, 0.0, *system.kernel_args, out, stride)
    else:
        per = n // blocks
        phase = 0.0
        for b in range(blocks):
            rows = out[b * per // stride:(b + 1) * per // stride]
            st, _ = ex.integrate(y, dt, per, phase, system.speed, 0.0, system, system.modal,
                                 rows, stride, history)
            assert st == 0
            phase += system.speed * per * dt
    assert st == 0
    return out


def _rms_error(a, ref):
    """RMS difference of the probe's (x, y) over the second half, relative to the orbit range."""
    h = len(ref) // 2
    rng = np.ptp(ref[h:, :2], axis=0).max()
    return np.sqrt(np.mean((a[h:, :2] - ref[h:, :2]) ** 2)) / rng


def test_weights_are_adams_bashforth_at_zero_and_exact_for_cubics():
    b = ex.adams_weights(np.array([1e-12 + 0j]))[:, 0].real * 24
    assert b == pytest.approx([55, -59, 37, -9], abs=1e-6)
    # q' = lam q + t^3 is integrated exactly (the cubic through 4 points is the forcing)
    lam, h = -3000.0 + 8000.0j, 2e-5
    beta = ex.adams_weights(np.array([lam * h]))[:, 0] * h
    t = np.arange(-3, 1) * h

    def exact(tt):      # a particular solution of q' = lam q + t^3
        return -(tt ** 3 / lam + 3 * tt ** 2 / lam ** 2 + 6 * tt / lam ** 3 + 6 / lam ** 4)

    q1 = np.exp(lam * h) * exact(0.0) + beta @ (t[::-1] ** 3)
    assert abs(q1 - exact(h)) <= 1e-12 * abs(exact(h))


# periodic operating points across the range (speed rpm, clearance um, interference um) and
# the corners of the parameter box where the model runs (RK4 at 1 us holds the rings within the
# contact table there: at 24000 rpm with a 30 um clearance it stops as diverged, both ways)
PERIODIC = [(3000, 4, 10), (6000, 4, 2), (10000, 4, 10), (10000, 15, 2), (20000, 4, 10),
            (500, 0, 0), (500, 30, 0), (500, 0, 30), (500, 30, 30), (24000, 0, 0),
            (24000, 0, 30)]


@pytest.mark.parametrize('point', PERIODIC)
def test_periodic_points_match_rk4_at_1_us(model, rotor, point):
    system, rest = _system(rotor, model, *point)
    assert isinstance(system.modal, ex.ModalForm)
    ref = _run(system, rest, 'rk4', 1e-6, 0.1)
    err = _rms_error(_run(system, rest, 'exp', DT, 0.1), ref)
    assert err <= 1e-5, err


@pytest.mark.parametrize('point', [(15000, 4, 10), (20000, 2, 20)])
def test_non_periodic_points_keep_their_statistics(model, rotor, point):
    """Where the motion is not periodic (RK4 at 10 us leaves the 1 us trajectory too), the
    orbit range and the 1X amplitudes over 1.6 s agree within a few per cent (measured: RK4 at
    10 us within 4.1 %, the exponential within 4.3 %)."""
    system, rest = _system(rotor, model, *point)
    ref = _run(system, rest, 'rk4', 1e-6, 2.0)
    exp = _run(system, rest, 'exp', DT, 2.0)
    h = len(ref) // 5
    f = system.speed / (2 * math.pi)
    t = (np.arange(len(ref)) + 1) * DT

    def stats(a):
        x = a[h:, :2]
        e = np.exp(-2j * math.pi * f * t[h:])
        return [np.ptp(x, axis=0).max(), *np.abs(2 * (x * e[:, None]).mean(axis=0))]

    assert stats(exp) == pytest.approx(stats(ref), rel=0.06)


@pytest.mark.parametrize('point, k', [((3000, 4, 10), 2), ((10000, 15, 2), 2), ((500, 0, 30), 2),
                                      ((10000, 4, 10), 1), ((20000, 4, 10), 1)])
def test_the_longer_step_is_taken_where_checked_and_matches_rk4(model, rotor, point, k):
    """The 20 us internal step with dense output where its check accepts it (through the
    rotor's integrate, as the engine runs it), refused (with the reason) where not."""
    system, rest = _system(rotor, model, *point)
    system = rotor.prepare(system, rest, DT)
    got, why = rotor.internal_step(system, DT)
    assert got == k, why
    assert (why == '') == (k > 1)
    ref = _run(system, rest, 'rk4', 1e-6, 0.1)
    y = rest.copy()
    out = np.empty((10000, len(y)))
    st, done = rotor.integrate(y, DT, 10000, 0.0, system.speed, 0.0, system, out, 1,
                               rotor.new_history())
    assert st == 0 and done == 10000
    assert _rms_error(out, ref) <= 1e-5


def test_blocks_with_a_history_continue_bit_for_bit(model, rotor):
    """Split into blocks with a History the run is the one-block run's; without one every block
    starts again (RK4 start-up) and stays close."""
    system, rest = _system(rotor, model, 10000, 4, 10)
    whole = _run(system, rest, 'exp', DT, 0.02)
    split = _run(system, rest, 'exp', DT, 0.02, history=ex.History(), blocks=20)
    restart = _run(system, rest, 'exp', DT, 0.02, history=None, blocks=20)
    e_split, e_restart = _rms_error(split, whole), _rms_error(restart, whole)
    print(e_split, e_restart)
    assert e_split < 1e-12
    assert e_split < e_restart < 1e-6


def test_a_changed_state_or_system_restarts_the_history(model, rotor):
    system, rest = _system(rotor, model, 10000, 4, 10)
    hist = ex.History()
    y = rest.copy()
    out = np.empty((100, len(y)))
    ex.integrate(y, DT, 100, 0.0, system.speed, 0.0, system, system.modal, out, 1, hist)
    assert hist.meta[0] == 4
    phase = system.speed * 100 * DT
    assert hist.arrays_for(system, system.modal.lam.size, DT, y, phase, system.speed)
    assert not hist.arrays_for(system, system.modal.lam.size, DT, y + 1e-9, phase,
                               system.speed)
    other = rotor.with_unbalance(system, 0.0)
    assert not hist.arrays_for(other, system.modal.lam.size, DT, y, phase, system.speed)
    assert not hist.arrays_for(system, system.modal.lam.size, DT, y, phase + 0.1, system.speed)


def _engine(model, integrator, fs, duration, changes):
    """Probe (x, y) every 10 us of an engine run at sample rate ``fs``; ``changes``: {time:
    parameter changes} applied at the block boundary of that time."""
    values = H.values_for(model, step_s=1.0 / fs, speed_rpm=8000.0, clearance_um=4.0,
                          interference_um=10.0, integrator=integrator,
                          spindle_acceleration_rpm_s=20000.0)
    rotor = rotor_model('flexible', model, integrator)
    integ = Integrator(values, model, rotor, H.StderrLog(False))
    total = int(round(duration * fs))
    xy = []
    done = 0
    pending = dict(changes)
    while done < total:
        for t in sorted(pending):
            if done >= round(t * fs):
                integ.apply(pending.pop(t))
        blk = integ.chunk(1, sync=True)
        xy.append(rotor.probe(blk.states, integ.station))
        done += blk.states.shape[0]
        assert blk.diverged is None
    xy = np.concatenate(xy)[:total]
    return xy[int(round(fs * DT)) - 1::int(round(fs * DT))]


def test_through_a_speed_ramp_and_a_fit_change_in_the_engine(model):
    """8000 -> 10000 rpm at 20000 rpm/s (retunes every 50 rpm), then the interference 10 -> 16
    um in its ramp steps: the exponential run at 100 kHz against RK4 at 1 MHz, same schedule.

    The transients hold ring-bore contact onsets (the contact force's kink), where no fixed step
    converges at its order: RK4 at 5 us is as far from RK4 at 1 us as RK4 at 10 us (6.1e-4 and
    5.7e-4 on the development VM), and the whole run's error of either integrator depends on
    where the onsets fall, which the machine's rounding moves (the same run with one BLAS thread
    or two: 3.9e-3 apart). So the whole run is held to the 10 us RK4 it replaces (measured
    0.024x and 0.073x on two machines; 1.4e-5 and 9.5e-6) and an absolute guard, and the
    settled motion after the last fit step to the issue's 1e-5 (measured 4.4e-7)."""
    changes = {0.02: {'speed_rpm': 10000.0}, 0.16: {'interference_um': 16.0}}
    exp = _engine(model, 'exponential', 1e5, 0.3, changes)
    rk4 = _engine(model, 'rk4', 1e5, 0.3, changes)
    ref = _engine(model, 'rk4', 1e6, 0.3, changes)
    rng = np.ptp(ref, axis=0).max()

    def err(a, since=0.0):
        k = int(round(since / DT))
        return np.sqrt(np.mean((a[k:] - ref[k:]) ** 2)) / rng
    assert err(exp) <= 0.2 * err(rk4), (err(exp), err(rk4))
    assert err(exp) <= 5e-5, err(exp)
    assert err(exp, since=0.22) <= 1e-5, err(exp, since=0.22)


def test_rk4_stays_selectable_and_the_lumped_rotor_has_only_rk4(model):
    assert rotor_model('flexible').integrator == 'exponential'
    assert rotor_model('flexible', integrator='rk4').integrator == 'rk4'
    assert rotor_model('lumped').integrator == 'rk4'
    with pytest.raises(ValueError, match="integrator='exponential': allowed auto, rk4"):
        rotor_model('lumped', integrator='exponential')
    with pytest.raises(ValueError, match='integrator'):
        H.values_for(model, rotor_model='lumped', integrator='exponential')
    rk = rotor_model('flexible', integrator='rk4')
    system, rest = _system(rk, model, 10000, 4, 10)
    assert system.modal is None                     # RK4: no modal transform made
    assert not rk.runs_exponential(system, DT)


def test_a_step_the_explicit_part_cannot_take_falls_back_to_rk4(model, rotor):
    system, rest = _system(rotor, model, 10000, 4, 10)
    assert rotor.runs_exponential(system, DT)
    big = 1.01 * ex.AB4_INTERVAL * ex.EXPLICIT_MARGIN / system.modal.residual_rate
    assert not rotor.runs_exponential(system, big)


def test_divergence_resets_and_restarts_the_history(model):
    values = H.values_for(model, speed_rpm=10000.0, clearance_um=4.0, interference_um=10.0)
    rotor = rotor_model('flexible', model)
    integ = Integrator(values, model, rotor, H.StderrLog(False))
    integ.chunk(1, sync=True)
    integ.perturb(np.full(rotor.n_state, np.nan))
    blk = integ.chunk(1, sync=True)
    assert blk.diverged and integ.divergences == 1
    blk = integ.chunk(2, sync=True)
    assert blk.diverged is None and np.isfinite(blk.states).all()


def test_poincare_sections_match_rk4(model, rotor):
    system, rest = _system(rotor, model, 10000, 4, 10)
    rk = rotor_model('flexible', integrator='rk4')
    a = rotor.run_cases([system], [rest], 40, 30, DT)
    b = rk.run_cases([system], [rest], 40, 30, DT)
    assert a[2][0] == 0 and b[2][0] == 0
    rng = np.ptp(b[0][0][:, :2], axis=0).max() + np.max(b[1][0][1, :2] - b[1][0][0, :2])
    assert np.max(np.abs(a[0][0][:, :2] - b[0][0][:, :2])) <= 1e-5 * rng
    assert rotor.orbit_size(a[1][0]) == pytest.approx(rk.orbit_size(b[1][0]), rel=1e-5)


def test_the_command_line_selects_the_integrator(capsys):
    """``simulate --integrator``: rk4 and the default agree on the orbit; exponential with the
    lumped rotor is refused naming the allowed values."""
    import json

    from spindle_sim import cli
    base = ['simulate', '--speed-rpm', '10000', '--duration-s', '0.1', '--transient-s', '0.05',
            '--json']
    runs = {}
    for integrator in ('auto', 'rk4'):
        assert cli.main(base + ['--integrator', integrator]) == 0
        runs[integrator] = json.loads(capsys.readouterr().out)
    a, b = runs['auto'], runs['rk4']
    assert a['p2p_x_um'] == pytest.approx(b['p2p_x_um'], rel=1e-4)
    assert a['harmonics_y_um']['1X'] == pytest.approx(b['harmonics_y_um']['1X'], rel=1e-4)
    assert cli.main(base + ['--rotor', 'lumped', '--integrator', 'exponential']) != 0
    err = capsys.readouterr().err
    assert "integrator='exponential'" in err and 'rk4' in err

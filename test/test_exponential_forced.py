"""The exponential integrator with the external bearing force input (bearing defects) against
RK4 at 1 us with the same held force rows: the start-up, Adams and dense-output paths, and a
run cut into blocks with a history as the engine runs it."""

from dataclasses import replace

import numpy as np
import pytest

from spindle_sim.core.bearing_faults import DefectForce, KinematicsCache, make_defect
from spindle_sim.core.flexible import exponential as ex
from spindle_sim.core.flexible import kernels as kr
from spindle_sim.core.params import RPM, UM, OperatingPoint, load_model
from spindle_sim.core.rotor import rotor_model

DT = 1e-5                      # the output (sample) period: one force row per sample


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
    return rotor.prepare(system, rest, DT), rest


def _defect_force(model, system, n, interference_um, depth_um=5.0):
    """(n, 4) rows of an outer-race defect of the front bearing (the engine's generator), one
    per sample at the system's constant speed; the pulses start at the first sample."""
    gen = DefectForce(make_defect(model, '7009C', 'outer', depth_um, 1.0),
                      lambda w: KinematicsCache(model, interference_um * UM)('left', w))
    t = np.arange(1, n + 1) * DT
    force = np.zeros((n, 4))
    force[:, :2] = gen.force(system.speed * t, np.full(n, system.speed))
    return force


def _rk4(system, rest, force, duration, dt=1e-6):
    """RK4 at ``dt``, the force rows held per sample (DT / dt steps), states every DT."""
    y = rest.copy()
    stride = int(round(DT / dt))
    n = int(round(duration / dt))
    out = np.empty((n // stride, len(y)))
    st, _ = kr.rk4_block(y, dt, n, 0.0, system.speed, 0.0, *system.kernel_args, out, stride,
                         force, stride, system.Bd)
    assert st == 0
    return out


def _expo(rotor, system, rest, force, duration, blocks=1):
    """The exponential integrator through the rotor (as the engine runs it: with a history,
    so the longer step where it was checked), in ``blocks`` calls."""
    y = rest.copy()
    n = int(round(duration / DT))
    out = np.empty((n, len(y)))
    hist = rotor.new_history()
    per = n // blocks
    for b in range(blocks):
        rows = slice(b * per, (b + 1) * per)
        f = None if force is None else force[rows]
        st, done = rotor.integrate(y, DT, per, system.speed * b * per * DT, system.speed, 0.0,
                                   system, out[rows], 1, hist, force=f)
        assert st == 0 and done == per
    return out


def _rms(a, ref, scale=None):
    """RMS difference of the probe's (x, y) over the second half, relative to ``scale`` (the
    reference orbit's range by default)."""
    h = len(ref) // 2
    rng = np.ptp(ref[h:, :2], axis=0).max() if scale is None else scale
    return float(np.sqrt(np.mean((a[h:, :2] - ref[h:, :2]) ** 2)) / rng)


def test_defect_force_matches_rk4_at_1_us(model, rotor):
    """An outer-race defect's pulses (5 um x 1 mm, ~100 N) at 10000 rpm through the rotor as the
    engine runs it: the orbit within 1e-5 of its range of RK4 at 1 us (issue 20's tolerance),
    no further off than the engine's RK4 at 10 us, and the defect's own response (forced minus
    unforced run) within 1e-3 of its range (measured 9.4e-6, 1.24e-5, 3.2e-4)."""
    system, rest = _system(rotor, model, 10000, 4, 10)
    assert isinstance(system.modal, ex.ModalForm)
    duration = 0.1
    n = int(round(duration / DT))
    force = _defect_force(model, system, n, 10)
    assert np.abs(force).max() > 10.0                    # pulses of some tens of newtons
    ref = _rk4(system, rest, force, duration)
    got = _expo(rotor, system, rest, force, duration)
    err = _rms(got, ref)
    assert err <= 1e-5
    assert err <= _rms(_rk4(system, rest, force, duration, dt=DT), ref)
    d_ref = ref - _rk4(system, rest, np.zeros((n, 4)), duration)
    d_got = got - _expo(rotor, system, rest, None, duration)
    h = n // 2
    scale = np.ptp(d_ref[h:, :2], axis=0).max()
    assert scale > 1e-2 * np.ptp(ref[h:, :2], axis=0).max()    # a response worth comparing
    assert _rms(d_got, d_ref, scale) <= 1e-3


def test_defect_force_where_the_longer_step_is_taken(model, rotor):
    """At 3000 rpm the unforced run takes the 20 us step; with a force the rotor takes 10 us
    (the longer step's check ran without the pulses): 1.0e-5 of the orbit off RK4 at 1 us
    against 5.0e-5 for RK4 at 10 us (measured). The 20 us step with dense output (a force row
    changing inside each step) is still integrated right, 1.5e-4 off (measured)."""
    system, rest = _system(rotor, model, 3000, 4, 10)
    assert rotor.internal_step(system, DT)[0] == 2
    duration = 0.1
    n = int(round(duration / DT))
    force = _defect_force(model, system, n, 10)
    ref = _rk4(system, rest, force, duration)
    got = _expo(rotor, system, rest, force, duration)
    err = _rms(got, ref)
    assert err <= 1.5e-5
    assert err <= 0.5 * _rms(_rk4(system, rest, force, duration, dt=DT), ref)
    y = rest.copy()
    dense = np.empty((n, len(y)))
    st, _ = ex.integrate(y, DT, n, 0.0, system.speed, 0.0, system, system.modal, dense, 1,
                         ex.History(), 2, force, 1)
    assert st == 0
    assert _rms(dense, ref) <= 3e-4


@pytest.mark.parametrize('k', [1, 2])
def test_a_constant_force_is_integrated_exactly(model, rotor, k):
    """A constant force pair f is integrated exactly like gravity: the forced run is the
    unforced one with Bd f added to the system's constant load (its modal image to the modal
    form's), to rounding, through the start-up, the Adams steps and (k 2) the dense output."""
    system, rest = _system(rotor, model, 3000, 4, 10)
    f = np.array([30.0, -80.0, 10.0, 40.0])
    n = 4000
    shifted = replace(system, bg=system.bg + system.Bd @ f, modal=None)
    modal = replace(system.modal, pg=system.modal.pg + system.modal.D @ f, _coef={})
    runs = []
    for sys_, mf, force in ((system, system.modal, np.tile(f, (n, 1))), (shifted, modal, None)):
        y = rest.copy()
        out = np.empty((n, len(y)))
        st, _ = ex.integrate(y, DT, n, 0.0, system.speed, 0.0, sys_, mf, out, 1, ex.History(),
                             k, force, 1)
        assert st == 0
        runs.append(out)
    scale = np.ptp(runs[1][:, :2], axis=0).max()
    assert np.abs(runs[0] - runs[1])[:, :2].max() <= 1e-9 * scale


def test_pulse_train_through_start_up_and_blocks(model, rotor):
    """A synthetic pulse train (1 kHz, 100 N half-sine pulses of 6 samples on both bearings)
    from the first sample (so the RK4 start-up steps carry it), in 20 blocks with a history:
    within 1e-5 of RK4 at 1 us; the unforced run is the integrator's own, bit for bit."""
    system, rest = _system(rotor, model, 10000, 4, 10)
    duration = 0.05
    n = int(round(duration / DT))
    force = np.zeros((n, 4))
    shape = 100.0 * np.sin(np.pi * (np.arange(6) + 0.5) / 6)
    for s0 in range(0, n - 6, 100):
        force[s0:s0 + 6, 1] = -shape
        force[s0:s0 + 6, 2] = 0.5 * shape
    ref = _rk4(system, rest, force, duration)
    got = _expo(rotor, system, rest, force, duration, blocks=20)
    assert _rms(got, ref) <= 1e-5
    one = _expo(rotor, system, rest, force, duration, blocks=1)
    assert _rms(got, one) < 1e-12                        # the history carries the blocks
    # force None: exactly the unforced kernel's samples
    free = _expo(rotor, system, rest, None, duration, blocks=20)
    y = rest.copy()
    out = np.empty_like(free)
    hist = ex.History()
    per = n // 20
    for b in range(20):
        st, _ = ex.integrate(y, DT, per, system.speed * b * per * DT, system.speed, 0.0, system,
                             system.modal, out[b * per:(b + 1) * per], 1, hist,
                             rotor.internal_step(system, DT)[0])
        assert st == 0
    assert np.array_equal(free, out)


@pytest.mark.parametrize('k', [1, 2])
def test_zero_force_is_the_unforced_run(model, rotor, k):
    """Zero rows through the forced kernel: the unforced kernel's samples, bit for bit (the
    10 us step and the 20 us one with dense output)."""
    system, rest = _system(rotor, model, 3000, 4, 10)
    n = 4000
    runs = []
    for force in (None, np.zeros((n, 4))):
        y = rest.copy()
        out = np.empty((n, len(y)))
        hist = ex.History()
        for b in range(4):
            st, _ = ex.integrate(y, DT, n // 4, system.speed * b * (n // 4) * DT, system.speed,
                                 0.0, system, system.modal, out[b * n // 4:(b + 1) * n // 4], 1,
                                 hist, k, None if force is None else force[:n // 4], 1)
            assert st == 0
        runs.append(out)
    np.testing.assert_array_equal(runs[0], runs[1])


SCENARIO = """\
name: forced-engine
duration_s: 0.2
parameters:
  speed_rpm: 10000.0
steps:
  - at_s: 0.02
    defect: {bearing: 7009C, location: outer, depth_um: 5.0, width_mm: 1.0}
"""


def test_a_defect_scenario_in_the_engine_both_integrators(model, tmp_path):
    """The engine plays a defect scenario (the defect from 0.02 s, chunks cut at the step) on
    the exponential default and on RK4, both at 100 kHz with the same force rows: within the
    RK4's own error at 10 us of each other (measured 1.6e-5 of the orbit range), and the defect's
    response (forced minus the same run without it, 2.9 % of the orbit range) within 3e-3 of
    its range (measured 5.6e-4)."""
    from spindle_sim.engine import headless as H
    from spindle_sim.engine.integrator import Integrator
    path = tmp_path / 's.yaml'
    path.write_text(SCENARIO)
    runs = {}
    for integrator in ('exponential', 'rk4'):
        for defect in (True, False):
            values = H.values_for(model, clearance_um=4.0, interference_um=10.0,
                                  integrator=integrator)
            scenario, values = H.with_scenario(model, values, str(path))
            rotor = rotor_model('flexible', model, integrator)
            integ = Integrator(values, model, rotor, H.StderrLog(False), None,
                               scenario if defect else None)
            total = int(round(0.2 * integ.fs))
            xy, done = [], 0
            while done < total:
                blk = integ.chunk(1, sync=True)
                assert blk.diverged is None
                xy.append(rotor.probe(blk.states, integ.station))
                done += blk.states.shape[0]
            runs[integrator, defect] = np.concatenate(xy)[:total]
    h = len(runs['rk4', True]) // 2
    ref = runs['rk4', True][h:]
    err = np.sqrt(np.mean((runs['exponential', True][h:] - ref) ** 2)) / np.ptp(ref, 0).max()
    assert err <= 3e-5, err
    d_ref = ref - runs['rk4', False][h:]
    d_exp = runs['exponential', True][h:] - runs['exponential', False][h:]
    scale = np.ptp(d_ref, axis=0).max()
    assert scale > 1e-2 * np.ptp(ref, axis=0).max()
    e_d = np.sqrt(np.mean((d_exp - d_ref) ** 2)) / scale
    assert e_d <= 3e-3


@pytest.mark.parametrize('k', [1, 2])
@pytest.mark.parametrize('forced', [False, True])
def test_the_probe_rows_are_the_whole_states_columns_bit_for_bit(model, rotor, k, forced):
    """integrate(..., rows=) writes only the probe's (x, y, vx, vy) per sample: the same values
    as those columns of the whole state, bit for bit, and the same end state and history, block
    after block (start-up, Adams steps, the dense output at k 2, a defect-like force pulse);
    also through a speed ramp (the gyroscopic change in N: the velocity rows every step)."""
    system, rest = _system(rotor, model, 3000, 4, 10)
    rows = rotor.probe_rows()
    n = 2000
    force = np.zeros((n, 4))
    force[300:320, 0] = 50.0                    # a pulse on the front bearing
    for alpha in (0.0, 2000.0 * RPM):
        kk = 1 if alpha else k
        runs = []
        for sel in (None, rows):
            y = rest.copy()
            out = np.empty((n, rotor.n_state if sel is None else len(sel)))
            hist = ex.History()
            for b in range(4):
                t0 = b * (n // 4) * DT
                st, _ = ex.integrate(y, DT, n // 4, system.speed * t0 + 0.5 * alpha * t0 ** 2,
                                     system.speed + alpha * t0, alpha, system, system.modal,
                                     out[b * n // 4:(b + 1) * n // 4], 1, hist, kk,
                                     force[b * n // 4:(b + 1) * n // 4] if forced else None, 1,
                                     rows=sel)
                assert st == 0
            runs.append((out, y.copy(), hist.N.copy(), hist.q.copy()))
        (full, y0, N0, q0), (part, y1, N1, q1) = runs
        assert part.shape == (n, 4)
        assert np.array_equal(full[:, list(rows)], part)
        assert np.array_equal(y0, y1) and np.array_equal(N0, N1) and np.array_equal(q0, q1)


@pytest.mark.parametrize('name,integrator', [('flexible', 'rk4'), ('lumped', 'rk4')])
def test_rows_of_the_models_that_make_every_state(model, name, integrator):
    """RK4 (flexible) and the lumped rotor make the whole state per step: ``rows`` takes those
    columns of it."""
    rot = rotor_model(name, model, integrator)
    op = OperatingPoint(speed=5000 * RPM, clearance=4 * UM, interference=10 * UM)
    system = rot.build(model, op)
    rest = rot.equilibrium(system)
    rows = rot.probe_rows()
    outs = []
    for sel in (None, rows):
        y = rest.copy()
        out = np.empty((500, rot.n_state if sel is None else 4))
        st, _ = rot.integrate(y, DT, 500, 0.0, system.speed, 0.0, system, out, 1, rows=sel)
        assert st == 0
        outs.append(out)
    assert np.array_equal(outs[0][:, list(rows)], outs[1])
    assert np.array_equal(rot.probe(outs[0]), outs[1][:, :2])
    assert np.array_equal(rot.probe_velocity(outs[0]), outs[1][:, 2:])

"""Cases of test_kernel_equivalence.py (run there in a fresh process, its own numba cache).

Each integration kernel with an optional force (``force=None``: compiled apart, its force
branches pruned) against the separate forced and unforced kernels it replaced (issue 21), kept
verbatim in :mod:`legacy_kernels`: the same states, outputs, histories, status and step counts,
bit for bit, unforced and forced, through the start-up, the Adams steps, the dense output, a
speed ramp, strides, row clamping and a divergence; and the Poincare runs.
"""

import numpy as np
import pytest

import legacy_kernels as old
from spindle_sim.core import dynamics as dy
from spindle_sim.core.flexible import exponential as ex
from spindle_sim.core.flexible import kernels as kr
from spindle_sim.core.params import RPM, UM, OperatingPoint, load_model
from spindle_sim.core.rotor import rotor_model

DT = 1e-5
# (phase0, speed factor, alpha rad/s^2, stride): constant speed, a ramp, no output
RUNS = [(0.0, 1.0, 0.0, 1), (0.3, 1.0, 0.0, 7), (0.2, 1.0, 400.0, 10), (1.1, 0.97, 0.0, 0)]


@pytest.fixture(scope='module')
def model():
    return load_model()


def _op(rpm=10000, c=4, i=10):
    return OperatingPoint(speed=rpm * RPM, clearance=c * UM, interference=i * UM)


def _force(rows, seed=0):
    """Held bearing force rows (N), with sign changes and pulses, front and rear."""
    rng = np.random.default_rng(seed)
    f = rng.normal(0.0, 20.0, (rows, 4))
    f[::5] *= 10.0
    return f


def _same(a, b):
    assert a[0] == b[0] and a[1] == b[1], (a, b)


def _eq(*pairs):
    for x, y in pairs:
        assert np.array_equal(x, y, equal_nan=True)


@pytest.fixture(scope='module')
def lumped(model):
    system = dy.build_system(model, _op())
    return system, np.concatenate([dy.static_equilibrium(system), np.zeros(6)])


@pytest.mark.parametrize('phase0, f, alpha, stride', RUNS)
def test_lumped_block(lumped, phase0, f, alpha, stride):
    system, y0 = lumped
    n = 9000                                      # past one re-sync of the shaft angle
    w = system.speed * f
    outs = [np.zeros((max(1, n // max(stride, 1)), 12)) for _ in range(4)]
    ys = [y0.copy() for _ in range(4)]
    force = _force(n // 3 - 50)                   # the last rows clamped to the last one
    a = old.lumped_rk4_block(ys[0], DT, n, phase0, w, alpha, *system.kernel_args, outs[0],
                             stride)
    b = dy.rk4_block(ys[1], DT, n, phase0, w, alpha, *system.kernel_args, outs[1], stride)
    _same(a, b)
    b = dy.rk4_block_nogil(ys[2], DT, n, phase0, w, alpha, *system.kernel_args, outs[2],
                           stride, None, 1)
    _same(a, b)
    _eq((ys[0], ys[1]), (ys[0], ys[2]), (outs[0], outs[1]), (outs[0], outs[2]))
    c = old.lumped_rk4_block_forced(ys[3], DT, n, phase0, w, alpha, *system.kernel_args,
                                    outs[3], stride, force, 3)
    y, out = y0.copy(), np.zeros_like(outs[3])
    _same(c, dy.rk4_block_nogil(y, DT, n, phase0, w, alpha, *system.kernel_args, out, stride,
                                force, 3))
    _eq((ys[3], y), (outs[3], out))
    assert not np.array_equal(ys[3], ys[0])       # the force acted


def test_lumped_divergence_and_poincare(lumped):
    system, y0 = lumped
    far = y0.copy()
    far[0] = 2e-3                                 # beyond the divergence limit
    for force in (None, _force(10)):
        ya, yb = far.copy(), far.copy()
        oa, ob = np.zeros((100, 12)), np.zeros((100, 12))
        if force is None:
            a = old.lumped_rk4_block(ya, DT, 500, 0.0, system.speed, 0.0, *system.kernel_args,
                                     oa, 1)
        else:
            a = old.lumped_rk4_block_forced(ya, DT, 500, 0.0, system.speed, 0.0,
                                            *system.kernel_args, oa, 1, force, 1)
        b = dy.rk4_block_nogil(yb, DT, 500, 0.0, system.speed, 0.0, *system.kernel_args, ob, 1,
                               force, 1)
        assert a[0] != dy.STATUS_OK
        _same(a, b)
        _eq((ya, yb), (oa, ob))
    for rows in (2, 3):
        res = []
        for run in (old.lumped_poincare_run, dy.poincare_run):
            y, sec, ext = y0.copy(), np.zeros((6, 12)), np.zeros((rows, 6))
            res.append((run(y, DT, system.speed, 0.4, 9, 3, *system.kernel_args, sec, ext),
                        y, sec, ext))
        _same(res[0][0], res[1][0])
        _eq(*zip(res[0][1:], res[1][1:]))


@pytest.fixture(scope='module')
def flexible(model):
    rotor = rotor_model('flexible', model, 'exponential')
    system = rotor.build(model, _op())
    rest = rotor.equilibrium(system)
    return rotor.prepare(system, rest, DT), rest


@pytest.mark.parametrize('phase0, f, alpha, stride', RUNS)
def test_flexible_rk4_block(flexible, phase0, f, alpha, stride):
    system, rest = flexible
    n = 5000
    w = system.speed * f
    rows = max(1, n // max(stride, 1))
    force = _force(n // 2 - 30, 1)
    for fz in (None, force):
        ya, yb = rest.copy(), rest.copy()
        oa, ob = np.zeros((rows, ya.size)), np.zeros((rows, ya.size))
        if fz is None:
            a = old.flex_rk4_block(ya, DT, n, phase0, w, alpha, *system.kernel_args, oa, stride)
            b = kr.rk4_block(yb, DT, n, phase0, w, alpha, *system.kernel_args, ob, stride)
        else:
            a = old.flex_rk4_block_forced(ya, DT, n, phase0, w, alpha, *system.kernel_args, oa,
                                          stride, fz, 2, system.Bd)
            b = kr.rk4_block(yb, DT, n, phase0, w, alpha, *system.kernel_args, ob, stride, fz,
                             2, system.Bd)
        _same(a, b)
        _eq((ya, yb), (oa, ob))


def test_flexible_rk4_divergence_and_poincare(flexible):
    system, rest = flexible
    far = rest.copy()
    far[0] = 2e-3
    for fz in (None, _force(10)):
        ya, yb = far.copy(), far.copy()
        oa, ob = np.zeros((100, ya.size)), np.zeros((100, ya.size))
        if fz is None:
            a = old.flex_rk4_block(ya, DT, 300, 0.0, system.speed, 0.0, *system.kernel_args,
                                   oa, 1)
            b = kr.rk4_block(yb, DT, 300, 0.0, system.speed, 0.0, *system.kernel_args, ob, 1)
        else:
            a = old.flex_rk4_block_forced(ya, DT, 300, 0.0, system.speed, 0.0,
                                          *system.kernel_args, oa, 1, fz, 1, system.Bd)
            b = kr.rk4_block(yb, DT, 300, 0.0, system.speed, 0.0, *system.kernel_args, ob, 1,
                             fz, 1, system.Bd)
        assert a[0] != kr.STATUS_OK
        _same(a, b)
        _eq((ya, yb), (oa, ob))
    n = rest.size // 2
    for rows in (2, 3):
        res = []
        for run in (old.flex_poincare_run, kr.poincare_run):
            y, sec, ext = rest.copy(), np.zeros((4, rest.size)), np.zeros((rows, n))
            res.append((run(y, DT, system.speed, 0.4, 6, 2, *system.kernel_args, sec, ext),
                        y, sec, ext))
        _same(res[0][0], res[1][0])
        _eq(*zip(res[0][1:], res[1][1:]))


def _old_integrate(y, dt, nsteps, phase0, omega, alpha, system, modal, out, stride, hist, dense,
                   force, hold):
    """:func:`.exponential.integrate` as it was: the unforced or the forced old kernel."""
    h = dt * dense
    mf = modal.kernel_args(h)
    hist.arrays_for(system, modal.lam.size, h, y, phase0, omega)
    if force is None:
        st, done = old.exp_block(y, h, nsteps, phase0, omega, alpha, *system.kernel_args, out,
                                 stride, mf, hist.N, hist.q, hist.meta, ex.boot_substeps(dt),
                                 modal.dense_args(h, dense))
    else:
        st, done = old.exp_block_forced(
            y, h, nsteps, phase0, omega, alpha, *system.kernel_args, out, stride, mf, hist.N,
            hist.q, hist.meta, ex.boot_substeps(dt), modal.dense_args(h, dense),
            np.ascontiguousarray(force, dtype=float), max(1, int(hold)), system.Bd,
            modal.force_args(h, dense))
    T = nsteps * dt
    hist.record(system, h, y, phase0 + omega * T + 0.5 * alpha * T * T, omega + alpha * T,
                st == dy.STATUS_OK)
    return st, done


@pytest.mark.parametrize('k', [1, 2])
@pytest.mark.parametrize('forced', [False, True])
@pytest.mark.parametrize('phase0, f, alpha, stride', RUNS)
def test_exponential_block(flexible, k, forced, phase0, f, alpha, stride):
    """Three blocks carrying the history (the first from a fresh start: the RK4 start-up),
    then a block from a state that breaks it (a fresh start again)."""
    system, rest = flexible
    modal = system.modal
    n = 3000
    rows = max(1, n // max(stride, 1))
    res = []
    for integ in (_old_integrate, ex.integrate):
        y = rest.copy()
        hist = ex.History()
        ph, w = phase0, system.speed * f
        runs = []
        for b in range(4):
            if b == 3:
                y[0] += 1e-9
            out = np.zeros((rows, y.size))
            fz = _force(n // 2 - 7, b) if forced else None
            st = integ(y, DT, n, ph, w, alpha, system, modal, out, stride, hist, k, fz, 2)
            runs.append((st, y.copy(), out, hist.N.copy(), hist.q.copy(), hist.meta.copy()))
            T = n * DT
            ph += w * T + 0.5 * alpha * T * T
            w += alpha * T
        res.append(runs)
    for a, b in zip(*res):
        _same(a[0], b[0])
        assert a[0][0] == dy.STATUS_OK
        _eq(*zip(a[1:], b[1:]))


def test_exponential_divergence_and_poincare(flexible):
    system, rest = flexible
    modal = system.modal
    far = rest.copy()
    far[0] = 2e-3
    for fz in (None, _force(10)):
        res = []
        for integ in (_old_integrate, ex.integrate):
            y, hist, out = far.copy(), ex.History(), np.zeros((300, far.size))
            st = integ(y, DT, 300, 0.0, system.speed, 0.0, system, modal, out, 1, hist, 1, fz,
                       1)
            res.append((st, y, out, hist.N, hist.q, hist.meta))
        assert res[0][0][0] != dy.STATUS_OK
        _same(res[0][0], res[1][0])
        _eq(*zip(res[0][1:], res[1][1:]))
    n = rest.size // 2
    for rows in (2, 3):
        res = []
        for run in (old.exp_poincare_run, ex.exp_poincare_run):
            y, sec, ext = rest.copy(), np.zeros((4, rest.size)), np.zeros((rows, n))
            res.append((run(y, DT, system.speed, 0.4, 6, 2, *system.kernel_args, sec, ext,
                            modal.kernel_args(DT), ex.boot_substeps(DT)), y, sec, ext))
        _same(res[0][0], res[1][0])
        _eq(*zip(res[0][1:], res[1][1:]))

"""Compiled kernels of the reduced flexible rotor: right-hand side, RK4 blocks, Poincare runs.

Reduced coordinates z (n of them; see :mod:`.model`): the first two are the shaft end's x, y,
the last four the outer rings' x_bL, y_bL, x_bR, y_bR (physical). State = z then dz/dt. With
the mass matrix already inverted into every operator (Minv = M_red^-1):

    z'' = -AK z - (AC + omega AG) z' + bg + Bu (ux, uy) + Bb (F_bore,L, F_bore,R)

AK = Minv K, AC = Minv C, AG = Minv G (gyroscopic, per rad/s of spin), bg = Minv f_gravity,
Bu the unbalance planes (each rotated by its phase and weighted by its share) and Bb the ring
columns of Minv; (ux, uy) = f (omega^2 e_phi + alpha e_phi') as in :mod:`..dynamics`, and the
bore force is the tabulated vector contact law of :func:`..clearance.table_force`.

Packed scalars ``p`` (indices I_*): unbalance f, and per support the table's c_s^2, 1 / h_s and
reach smax (as the lumped kernels).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..clearance import table_force
# CHECK (steps between divergence checks) and RESYNC (between exact re-evaluations of the shaft
# angle, here in _step_angles; the exponential kernels read kr.RESYNC) are the lumped kernels'
from ..dynamics import (CHECK, DIVERGENCE_LIMIT, FASTMATH, RESYNC, STATUS_BOUND,  # noqa: F401
                        STATUS_NAN, STATUS_OK, _hermite, _small_rotation, _start_angles,
                        _step_angles)

P_NAMES = ('unbalance', 'cs_L', 'cs2_L', 'ihs_L', 'smax_L', 'cs_R', 'cs2_R', 'ihs_R', 'smax_R')
(I_UNBALANCE, I_CS_L, I_CS2_L, I_IHS_L, I_SMAX_L, I_CS_R, I_CS2_R, I_IHS_R,
 I_SMAX_R) = range(len(P_NAMES))


@numba.njit(cache=True, inline='always', error_model='numpy', fastmath=FASTMATH)
def _rhs(y, c, s, omega, alpha, wg, p, AT, GT, bg, Bu, Bb, tab_l, tab_r, acc, dy):
    """dy/dt of the state ``y`` into ``dy``; (c, s): cos, sin of the shaft angle (Bu holds the
    unbalance phase).

    ``AT`` is (2n, n), the transpose of Minv [K, C + w G] or of Minv [K, C]; with the latter
    ``wg`` (the stage's speed) adds the gyroscopic part from ``GT`` (n, n, transposed), else
    ``wg`` is 0. Column-wise accumulation into ``acc``: 1.6x faster here than row dot products.
    """
    n = bg.shape[0]
    r = n - 4
    fu = p[I_UNBALANCE]
    ux = fu * (omega * omega * c - alpha * s)
    uy = fu * (omega * omega * s + alpha * c)
    bxl, byl = table_force(y[r], y[r + 1], 0.0, p[I_CS2_L], p[I_IHS_L], tab_l, 0.0, 0.0, bg,
                           bg, 0.0, False)
    bxr, byr = table_force(y[r + 2], y[r + 3], 0.0, p[I_CS2_R], p[I_IHS_R], tab_r, 0.0, 0.0, bg,
                           bg, 0.0, False)
    for i in range(n):
        acc[i] = (bg[i] + Bu[i, 0] * ux + Bu[i, 1] * uy + Bb[i, 0] * bxl + Bb[i, 1] * byl
                  + Bb[i, 2] * bxr + Bb[i, 3] * byr)
    for j in range(2 * n):
        yj = y[j]
        for i in range(n):
            acc[i] -= AT[j, i] * yj
    if wg != 0.0:
        for j in range(n):
            vj = wg * y[n + j]
            for i in range(n):
                acc[i] -= GT[j, i] * vj
    for i in range(n):
        dy[i] = y[n + i]
        dy[n + i] = acc[i]


@numba.njit(cache=True, error_model='numpy', fastmath=FASTMATH)
def _operator(AT, GT, omega, alpha):
    """(matrix, gyroscopic flag) for a run: with a constant speed the gyroscopic term is folded
    into the damping columns once (a third fewer products per step), under a ramp it is not."""
    if alpha != 0.0:
        return AT, 1.0
    n = GT.shape[0]
    A = AT.copy()
    for j in range(n):
        for i in range(n):
            A[n + j, i] += omega * GT[j, i]
    return A, 0.0


@numba.njit(cache=True, inline='always', error_model='numpy', fastmath=FASTMATH)
def _step(y, c0, s0, c1, s1, c2, s2, w0, w1, w2, alpha, g, dt, p, AT, GT, bg, Bu, Bb, tab_l,
          tab_r, k1, k2, k3, k4, tmp, acc):
    """One RK4 step of ``y`` in place; k1 keeps f(y) at the step's start; ``g`` 1 adds the
    gyroscopic term at each stage's speed, 0 when ``AT`` holds it already."""
    m = y.shape[0]
    h2 = 0.5 * dt
    _rhs(y, c0, s0, w0, alpha, g * w0, p, AT, GT, bg, Bu, Bb, tab_l, tab_r, acc, k1)
    for j in range(m):
        tmp[j] = y[j] + h2 * k1[j]
    _rhs(tmp, c1, s1, w1, alpha, g * w1, p, AT, GT, bg, Bu, Bb, tab_l, tab_r, acc, k2)
    for j in range(m):
        tmp[j] = y[j] + h2 * k2[j]
    _rhs(tmp, c1, s1, w1, alpha, g * w1, p, AT, GT, bg, Bu, Bb, tab_l, tab_r, acc, k3)
    for j in range(m):
        tmp[j] = y[j] + dt * k3[j]
    _rhs(tmp, c2, s2, w2, alpha, g * w2, p, AT, GT, bg, Bu, Bb, tab_l, tab_r, acc, k4)
    d = dt / 6.0
    for j in range(m):
        y[j] += d * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j])


@numba.njit(cache=True, inline='always')
def _status(y, p, n):
    r = n - 4
    big = 0.0
    for j in range(2 * n):
        if not math.isfinite(y[j]):
            return STATUS_NAN
    for j in (0, 1, r, r + 1, r + 2, r + 3):
        big = max(big, abs(y[j]))
    if big > DIVERGENCE_LIMIT:
        return STATUS_BOUND
    if (y[r] * y[r] + y[r + 1] * y[r + 1] - p[I_CS2_L] >= p[I_SMAX_L] or
            y[r + 2] * y[r + 2] + y[r + 3] * y[r + 3] - p[I_CS2_R] >= p[I_SMAX_R]):
        return STATUS_BOUND
    return STATUS_OK


@numba.njit(cache=True, inline='always')
def _work(m):
    """The work arrays of the RK4 stages for a state of ``m``: (k1, k2, k3, k4, tmp, acc)."""
    return np.empty(m), np.empty(m), np.empty(m), np.empty(m), np.empty(m), np.empty(m // 2)


@numba.njit(cache=True, inline='always')
def _extrema_start(extrema, n):
    """Min / max rows of ``extrema`` ready for :func:`_extrema_add`; returns the running sums."""
    for j in range(n):
        extrema[0, j] = math.inf
        extrema[1, j] = -math.inf
    return np.zeros(n)


@numba.njit(cache=True, inline='always')
def _extrema_add(extrema, sm, y, n):
    """The positions y[:n] into the running min, max (``extrema`` rows 0, 1) and sums ``sm``."""
    for j in range(n):
        extrema[0, j] = min(extrema[0, j], y[j])
        extrema[1, j] = max(extrema[1, j], y[j])
        sm[j] += y[j]


@numba.njit(cache=True, inline='always')
def _extrema_mean(extrema, sm, count, n):
    """The mean of each position over ``count`` samples into the third row, when it has one."""
    if extrema.shape[0] > 2:
        for j in range(n):
            extrema[2, j] = sm[j] / count if count > 0 else math.nan


@numba.njit(cache=True, inline='always', error_model='numpy', fastmath=FASTMATH)
def _held(bg, Bf, force, row, bgf):
    """bgf = bg + Bf force[row] (the RK4 steps' constant load with the held force row)."""
    f0 = force[row, 0]
    f1 = force[row, 1]
    f2 = force[row, 2]
    f3 = force[row, 3]
    for j in range(bg.shape[0]):
        bgf[j] = bg[j] + Bf[j, 0] * f0 + Bf[j, 1] * f1 + Bf[j, 2] * f2 + Bf[j, 3] * f3


@numba.njit(nogil=True, cache=True, error_model='numpy', fastmath=FASTMATH)
def rk4_block(y, dt, nsteps, phase0, omega, alpha, p, AKCT, AGT, bg, Bu, Bb, tab_l, tab_r, out,
              stride, force=None, hold=1, Bd=None):
    """Advance ``y`` in place by ``nsteps`` RK4 steps (the lumped kernel's contract: the
    shaft angle phase0 + omega t + alpha t^2 / 2, every ``stride``-th state into ``out``;
    returns (status, steps done); on failure ``y`` keeps the last good checked state).

    ``force`` (rows, 4), ``hold``: the external bearing force pair (``..dynamics`` explains
    them); ``Bd`` (n, 4) maps it to accelerations, so each row only shifts the constant term
    ``bg`` for its steps (the force is linear and held). None (the default): numba compiles the
    kernel apart with its force branch pruned, the unforced steps as before the input existed."""
    m = y.shape[0]
    n = m // 2
    k1, k2, k3, k4, tmp, acc = _work(m)
    load = bg                           # the constant term of the steps
    if force is not None:
        load = bg.copy()                # bg + Bd f of the held row
        rows = force.shape[0]
        row = -1
    AT, g = _operator(AKCT, AGT, omega, alpha)
    good = y.copy()
    count = 0
    k_out = 0
    c0, s0, ch, sh, cf, sf = _start_angles(omega, dt)
    for i in range(nsteps):
        if force is not None:
            r = min(i // hold, rows - 1)
            if r != row:
                row = r
                _held(bg, Bd, force, r, load)
        w0, c0, s0, c1, s1, c2, s2, ch, sh, cf, sf = _step_angles(i, dt, phase0, omega, alpha,
                                                                  c0, s0, ch, sh, cf, sf)
        _step(y, c0, s0, c1, s1, c2, s2, w0, w0 + 0.5 * alpha * dt, w0 + alpha * dt, alpha, g,
              dt, p, AT, AGT, load, Bu, Bb, tab_l, tab_r, k1, k2, k3, k4, tmp, acc)
        c0 = c2
        s0 = s2
        if (i + 1) % CHECK == 0 or i + 1 == nsteps:
            st = _status(y, p, n)
            if st != STATUS_OK:
                y[:] = good
                return st, i + 1
            good[:] = y
        if stride > 0:
            count += 1
            if count == stride:
                out[k_out, :] = y
                k_out += 1
                count = 0
    return STATUS_OK, nsteps


@numba.njit(nogil=True, cache=True, error_model='numpy', fastmath=FASTMATH)
def poincare_run(y, dt, omega, phase0, n_rev, n_skip, p, AKCT, AGT, bg, Bu, Bb, tab_l, tab_r,
                 section, extrema):
    """``n_rev`` revolutions at constant speed; the state at every revolution after ``n_skip``
    into ``section`` (cubic Hermite), each position's min / max into ``extrema`` (2, n), and
    when it has a third row the mean of each over the same samples (the motion is the same)."""
    m = y.shape[0]
    n = m // 2
    k1, k2, k3, k4, tmp, acc = _work(m)
    y_old = np.empty(m)
    f_old = np.empty(m)
    f_new = np.empty(m)
    AT, g = _operator(AKCT, AGT, omega, 0.0)
    sm = _extrema_start(extrema, n)
    count = 0
    period = 2.0 * math.pi / omega
    total = int(math.ceil(n_rev * period / dt)) + 1
    c0, s0, ch, sh, cf, sf = _start_angles(omega, dt)
    rev = 0
    i = 0
    for i in range(total):
        t = i * dt
        _, c0, s0, c1, s1, c2, s2, ch, sh, cf, sf = _step_angles(i, dt, phase0, omega, 0.0, c0,
                                                                 s0, ch, sh, cf, sf)
        y_old[:] = y
        _step(y, c0, s0, c1, s1, c2, s2, omega, omega, omega, 0.0, g, dt, p, AT, AGT, bg, Bu, Bb,
              tab_l, tab_r, k1, k2, k3, k4, tmp, acc)
        f_old[:] = k1
        c0 = c2
        s0 = s2
        if (i + 1) % CHECK == 0:
            st = _status(y, p, n)
            if st != STATUS_OK:
                return st, i + 1
        if rev >= n_skip:
            _extrema_add(extrema, sm, y, n)
            count += 1
        t_new = t + dt
        while rev < n_rev and (rev + 1) * period <= t_new:
            if rev >= n_skip:
                _rhs(y, c0, s0, omega, 0.0, 0.0, p, AT, AGT, bg, Bu, Bb, tab_l, tab_r, acc,
                     f_new)
                _hermite(section[rev - n_skip], ((rev + 1) * period - t) / dt, dt, y_old, f_old,
                         y, f_new)
            rev += 1
        if rev >= n_rev:
            break
    _extrema_mean(extrema, sm, count, n)
    return _status(y, p, n), min(i + 1, total)

def rhs_at(y, phase, omega, alpha, system) -> np.ndarray:
    """The compiled right-hand side at shaft angle ``phase`` (for tests)."""
    dy = np.empty_like(y)
    _rhs_at(np.asarray(y, dtype=float), math.cos(phase), math.sin(phase), omega, alpha,
            *system.kernel_args, dy)
    return dy


@numba.njit(cache=True)
def _rhs_at(y, c, s, omega, alpha, p, AKCT, AGT, bg, Bu, Bb, tab_l, tab_r, dy):
    _rhs(y, c, s, omega, alpha, omega, p, AKCT, AGT, bg, Bu, Bb, tab_l, tab_r,
         np.empty(bg.shape[0]), dy)

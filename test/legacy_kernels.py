# ruff: noqa: E501  (a verbatim copy: its lines keep their old length under longer names)
"""The integration kernels as they were before issue 21 folded the forced and unforced copies
into one kernel each (a verbatim copy, kept only for the tests): test_kernel_equivalence.py runs
them against today's kernels and requires the same numbers bit for bit.

Each function is the old one under a prefixed name (``lumped_`` for ``core/dynamics.py``,
``flex_`` for ``core/flexible/kernels.py``), with the old copies of the helpers the fold
rewrote (``_adams``, ``_dense``, ``_project``, ``_with_force``, ``_rk4_step_forced``); the
other helpers are today's, unchanged by the fold.
"""

import math

import numba
import numpy as np

from spindle_sim.core.dynamics import (CHECK, FASTMATH, I_INV_M_BL, I_INV_M_BR, I_INV_M_R, NDOF,
                                       NSTATE, RESYNC, STATUS_OK, _axpy, _rk4_step,
                                       _small_rotation, _status, _store, _tup, rhs)
from spindle_sim.core.flexible import kernels as kr
from spindle_sim.core.flexible.exponential import (MF_B, MF_CG, MF_E, MF_KC, MF_LAM, MF_P,
                                                   MF_PG, MF_PGRAV, MF_SPEED, MF_W, MF_Y, MF_YT,
                                                   _boot_step, _forced_parts, _nonlinear,
                                                   _rows, _state)
from spindle_sim.core.flexible.kernels import _held


# spindle_sim/core/flexible/exponential.py: _adams
@numba.njit(cache=True, inline='always', error_model='numpy', fastmath=FASTMATH)
def _adams(q, E, B, cg, N, head):
    """One exponential Adams step of q; history row ``head`` holds N at the step's start."""
    m = q.shape[0] // 2
    h1 = (head + 3) % 4
    h2 = (head + 2) % 4
    h3 = (head + 1) % 4
    for k in range(m):
        a = q[k]
        b = q[m + k]
        xr = E[k] * a - E[m + k] * b + cg[k]
        xi = E[k] * b + E[m + k] * a + cg[m + k]
        nr = N[head, k]
        ni = N[head, m + k]
        xr += B[0, k] * nr - B[0, m + k] * ni
        xi += B[0, k] * ni + B[0, m + k] * nr
        nr = N[h1, k]
        ni = N[h1, m + k]
        xr += B[1, k] * nr - B[1, m + k] * ni
        xi += B[1, k] * ni + B[1, m + k] * nr
        nr = N[h2, k]
        ni = N[h2, m + k]
        xr += B[2, k] * nr - B[2, m + k] * ni
        xi += B[2, k] * ni + B[2, m + k] * nr
        nr = N[h3, k]
        ni = N[h3, m + k]
        xr += B[3, k] * nr - B[3, m + k] * ni
        xi += B[3, k] * ni + B[3, m + k] * nr
        q[k] = xr
        q[m + k] = xi


# spindle_sim/core/flexible/exponential.py: _dense
@numba.njit(cache=True, inline='always', error_model='numpy', fastmath=FASTMATH)
def _dense(q, E, B, cg, N, head, j, qd):
    """The dense output theta = (j + 1) / k of the coming step into ``qd`` (as _adams)."""
    m = q.shape[0] // 2
    h1 = (head + 3) % 4
    h2 = (head + 2) % 4
    h3 = (head + 1) % 4
    for k in range(m):
        a = q[k]
        b = q[m + k]
        xr = E[j, k] * a - E[j, m + k] * b + cg[j, k]
        xi = E[j, k] * b + E[j, m + k] * a + cg[j, m + k]
        for r, hh in ((0, head), (1, h1), (2, h2), (3, h3)):
            nr = N[hh, k]
            ni = N[hh, m + k]
            xr += B[j, r, k] * nr - B[j, r, m + k] * ni
            xi += B[j, r, k] * ni + B[j, r, m + k] * nr
        qd[k] = xr
        qd[m + k] = xi


# spindle_sim/core/flexible/exponential.py: _project
@numba.njit(cache=True, inline='always', error_model='numpy', fastmath=FASTMATH)
def _project(y, W, q):
    """q = W y (``W`` (2n, 2m): W transposed, split)."""
    m2 = q.shape[0]
    for k in range(m2):
        q[k] = W[0, k] * y[0]
    for j in range(1, y.shape[0]):
        yj = y[j]
        for k in range(m2):
            q[k] += W[j, k] * yj


# spindle_sim/core/dynamics.py: _with_force
@numba.njit(cache=True, inline='always', fastmath=FASTMATH)
def _with_force(k, p, f0, f1, f2, f3):
    """dy/dt ``k`` with the bearing force pair added: rotor +f, rings -f."""
    return (k[0], k[1], k[2], k[3], k[4], k[5],
            k[6] + (f0 + f2) * p[I_INV_M_R], k[7] + (f1 + f3) * p[I_INV_M_R],
            k[8] - f0 * p[I_INV_M_BL], k[9] - f1 * p[I_INV_M_BL],
            k[10] - f2 * p[I_INV_M_BR], k[11] - f3 * p[I_INV_M_BR])


# spindle_sim/core/dynamics.py: _rk4_step_forced
@numba.njit(cache=True, inline='always', error_model='numpy', fastmath=FASTMATH)
def _rk4_step_forced(y, c0, s0, c1, s1, c2, s2, w0, w1, w2, alpha, dt, p, gc, hc, tl, tr,
                     f0, f1, f2, f3):
    h2 = 0.5 * dt
    k1 = _with_force(rhs(y, c0, s0, w0, alpha, p, gc, hc, tl, tr), p, f0, f1, f2, f3)
    k2 = _with_force(rhs(_axpy(y, h2, k1), c1, s1, w1, alpha, p, gc, hc, tl, tr), p, f0, f1,
                     f2, f3)
    k3 = _with_force(rhs(_axpy(y, h2, k2), c1, s1, w1, alpha, p, gc, hc, tl, tr), p, f0, f1,
                     f2, f3)
    k4 = _with_force(rhs(_axpy(y, dt, k3), c2, s2, w2, alpha, p, gc, hc, tl, tr), p, f0, f1,
                     f2, f3)
    d = dt / 6.0
    return _axpy(y, d, _axpy(_axpy(k1, 2.0, _axpy(k2, 1.0, k3)), 1.0, k4))


# spindle_sim/core/dynamics.py: rk4_block
@numba.njit(cache=True, error_model='numpy', fastmath=FASTMATH)
def lumped_rk4_block(y_arr, dt, nsteps, phase0, omega, alpha, p, gc, hc, tab_l, tab_r, out, stride):
    """Advance ``y_arr`` (in place) by ``nsteps`` RK4 steps.

    The shaft angle is phase0 + omega t + alpha t^2 / 2 and the speed omega + alpha t (t from
    the block start). Every ``stride``-th state after a step goes to ``out[k]`` (stride 0: none).
    Returns (status, steps_done): status 0 ok, 1 NaN, 2 displacement beyond DIVERGENCE_LIMIT;
    on failure ``y_arr`` keeps the last good checked state.
    """
    y = _tup(y_arr)
    good = y
    count = 0
    k_out = 0
    c0 = 1.0
    s0 = 0.0
    ch, sh = _small_rotation(0.5 * omega * dt)
    cf, sf = _small_rotation(omega * dt)
    for i in range(nsteps):
        t = i * dt
        w0 = omega + alpha * t
        if i % RESYNC == 0:
            ph = phase0 + omega * t + 0.5 * alpha * t * t
            c0 = math.cos(ph)
            s0 = math.sin(ph)
        if alpha != 0.0:
            # exact increments of the angle to mid-step and to the end of the step
            ch, sh = _small_rotation(0.5 * w0 * dt + 0.125 * alpha * dt * dt)
            cf, sf = _small_rotation(w0 * dt + 0.5 * alpha * dt * dt)
        c1 = c0 * ch - s0 * sh
        s1 = s0 * ch + c0 * sh
        c2 = c0 * cf - s0 * sf
        s2 = s0 * cf + c0 * sf
        y, _ = _rk4_step(y, c0, s0, c1, s1, c2, s2, w0, w0 + 0.5 * alpha * dt, w0 + alpha * dt,
                         alpha, dt, p, gc, hc, tab_l, tab_r)
        c0 = c2
        s0 = s2
        if (i + 1) % CHECK == 0 or i + 1 == nsteps:
            st = _status(y, p)
            if st != STATUS_OK:
                for j in range(NSTATE):
                    y_arr[j] = good[j]
                return st, i + 1
            good = y
        if stride > 0:
            count += 1
            if count == stride:
                _store(out, k_out, y)
                k_out += 1
                count = 0
    for j in range(NSTATE):
        y_arr[j] = y[j]
    return STATUS_OK, nsteps


# spindle_sim/core/dynamics.py: rk4_block_forced
@numba.njit(nogil=True, cache=True, error_model='numpy', fastmath=FASTMATH)
def lumped_rk4_block_forced(y_arr, dt, nsteps, phase0, omega, alpha, p, gc, hc, tab_l, tab_r, out,
                     stride, force, hold):
    """:func:`rk4_block` with the external bearing force pair ``force`` (rows, 4), each row
    held for ``hold`` steps (see above); GIL released."""
    y = _tup(y_arr)
    good = y
    count = 0
    k_out = 0
    c0 = 1.0
    s0 = 0.0
    ch, sh = _small_rotation(0.5 * omega * dt)
    cf, sf = _small_rotation(omega * dt)
    rows = force.shape[0]
    for i in range(nsteps):
        t = i * dt
        w0 = omega + alpha * t
        if i % RESYNC == 0:
            ph = phase0 + omega * t + 0.5 * alpha * t * t
            c0 = math.cos(ph)
            s0 = math.sin(ph)
        if alpha != 0.0:
            ch, sh = _small_rotation(0.5 * w0 * dt + 0.125 * alpha * dt * dt)
            cf, sf = _small_rotation(w0 * dt + 0.5 * alpha * dt * dt)
        c1 = c0 * ch - s0 * sh
        s1 = s0 * ch + c0 * sh
        c2 = c0 * cf - s0 * sf
        s2 = s0 * cf + c0 * sf
        r = min(i // hold, rows - 1)
        y = _rk4_step_forced(y, c0, s0, c1, s1, c2, s2, w0, w0 + 0.5 * alpha * dt,
                             w0 + alpha * dt, alpha, dt, p, gc, hc, tab_l, tab_r,
                             force[r, 0], force[r, 1], force[r, 2], force[r, 3])
        c0 = c2
        s0 = s2
        if (i + 1) % CHECK == 0 or i + 1 == nsteps:
            st = _status(y, p)
            if st != STATUS_OK:
                for j in range(NSTATE):
                    y_arr[j] = good[j]
                return st, i + 1
            good = y
        if stride > 0:
            count += 1
            if count == stride:
                _store(out, k_out, y)
                k_out += 1
                count = 0
    for j in range(NSTATE):
        y_arr[j] = y[j]
    return STATUS_OK, nsteps


# spindle_sim/core/dynamics.py: poincare_run
@numba.njit(cache=True, error_model='numpy', fastmath=FASTMATH)
def lumped_poincare_run(y_arr, dt, omega, phase0, n_rev, n_skip, p, gc, hc, tab_l, tab_r, section,
                 extrema):
    """Integrate ``n_rev`` revolutions at constant speed; sample once per revolution.

    ``section[k]`` gets the state interpolated (cubic Hermite) at angle phase0 + 2 pi (n_skip +
    k + 1), for revolutions after the first ``n_skip``; ``extrema`` (2, 6) the min and max of
    each position over those revolutions, and when it has a third row, the mean of each over
    the same samples (a running sum; the motion is the same either way). Returns (status,
    steps_done).
    """
    y = _tup(y_arr)
    period = 2.0 * math.pi / omega
    total = int(math.ceil(n_rev * period / dt)) + 1
    inf = math.inf
    lo = (inf, inf, inf, inf, inf, inf)
    hi = (-inf, -inf, -inf, -inf, -inf, -inf)
    sm = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    count = 0
    ch, sh = _small_rotation(0.5 * omega * dt)
    cf, sf = _small_rotation(omega * dt)
    c0 = 1.0
    s0 = 0.0
    rev = 0
    for i in range(total):
        t = i * dt
        if i % RESYNC == 0:
            c0 = math.cos(phase0 + omega * t)
            s0 = math.sin(phase0 + omega * t)
        c1 = c0 * ch - s0 * sh
        s1 = s0 * ch + c0 * sh
        c2 = c0 * cf - s0 * sf
        s2 = s0 * cf + c0 * sf
        y_old = y
        y, f_old = _rk4_step(y, c0, s0, c1, s1, c2, s2, omega, omega, omega, 0.0, dt, p, gc,
                             hc, tab_l, tab_r)
        c0 = c2
        s0 = s2
        if (i + 1) % CHECK == 0:
            st = _status(y, p)
            if st != STATUS_OK:
                return st, i + 1
        if rev >= n_skip:     # running extrema kept in registers, written once at the end
            lo = (min(lo[0], y[0]), min(lo[1], y[1]), min(lo[2], y[2]), min(lo[3], y[3]),
                  min(lo[4], y[4]), min(lo[5], y[5]))
            hi = (max(hi[0], y[0]), max(hi[1], y[1]), max(hi[2], y[2]), max(hi[3], y[3]),
                  max(hi[4], y[4]), max(hi[5], y[5]))
            sm = (sm[0] + y[0], sm[1] + y[1], sm[2] + y[2], sm[3] + y[3], sm[4] + y[4],
                  sm[5] + y[5])
            count += 1
        t_new = t + dt
        while rev < n_rev and (rev + 1) * period <= t_new:
            if rev >= n_skip:
                f_new = rhs(y, c0, s0, omega, 0.0, p, gc, hc, tab_l, tab_r)
                sfrac = ((rev + 1) * period - t) / dt
                s2_ = sfrac * sfrac
                s3_ = s2_ * sfrac
                h00 = 2 * s3_ - 3 * s2_ + 1
                h10 = (s3_ - 2 * s2_ + sfrac) * dt
                h01 = -2 * s3_ + 3 * s2_
                h11 = (s3_ - s2_) * dt
                for j in range(NSTATE):
                    section[rev - n_skip, j] = (h00 * y_old[j] + h10 * f_old[j] + h01 * y[j]
                                                + h11 * f_new[j])
            rev += 1
        if rev >= n_rev:
            break
    st = _status(y, p)
    for j in range(NSTATE):
        y_arr[j] = y[j]
    for j in range(NDOF):
        extrema[0, j] = lo[j]
        extrema[1, j] = hi[j]
        if extrema.shape[0] > 2:
            extrema[2, j] = sm[j] / count if count > 0 else math.nan
    return st, min(i + 1, total)


# spindle_sim/core/flexible/kernels.py: rk4_block
@numba.njit(nogil=True, cache=True, error_model='numpy', fastmath=FASTMATH)
def flex_rk4_block(y, dt, nsteps, phase0, omega, alpha, p, AKCT, AGT, bg, Bu, Bb, tab_l, tab_r, out,
              stride):
    """Advance ``y`` in place by ``nsteps`` RK4 steps (the lumped kernel's contract: the
    shaft angle phase0 + omega t + alpha t^2 / 2, every ``stride``-th state into ``out``;
    returns (status, steps done); on failure ``y`` keeps the last good checked state)."""
    m = y.shape[0]
    n = m // 2
    k1 = np.empty(m)
    k2 = np.empty(m)
    k3 = np.empty(m)
    k4 = np.empty(m)
    tmp = np.empty(m)
    acc = np.empty(n)
    AT, g = kr._operator(AKCT, AGT, omega, alpha)
    good = y.copy()
    count = 0
    k_out = 0
    c0 = 1.0
    s0 = 0.0
    ch, sh = _small_rotation(0.5 * omega * dt)
    cf, sf = _small_rotation(omega * dt)
    for i in range(nsteps):
        t = i * dt
        w0 = omega + alpha * t
        if i % RESYNC == 0:
            ph = phase0 + omega * t + 0.5 * alpha * t * t
            c0 = math.cos(ph)
            s0 = math.sin(ph)
        if alpha != 0.0:
            ch, sh = _small_rotation(0.5 * w0 * dt + 0.125 * alpha * dt * dt)
            cf, sf = _small_rotation(w0 * dt + 0.5 * alpha * dt * dt)
        c1 = c0 * ch - s0 * sh
        s1 = s0 * ch + c0 * sh
        c2 = c0 * cf - s0 * sf
        s2 = s0 * cf + c0 * sf
        kr._step(y, c0, s0, c1, s1, c2, s2, w0, w0 + 0.5 * alpha * dt, w0 + alpha * dt, alpha, g,
              dt, p, AT, AGT, bg, Bu, Bb, tab_l, tab_r, k1, k2, k3, k4, tmp, acc)
        c0 = c2
        s0 = s2
        if (i + 1) % CHECK == 0 or i + 1 == nsteps:
            st = kr._status(y, p, n)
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


# spindle_sim/core/flexible/kernels.py: rk4_block_forced
@numba.njit(nogil=True, cache=True, error_model='numpy', fastmath=FASTMATH)
def flex_rk4_block_forced(y, dt, nsteps, phase0, omega, alpha, p, AKCT, AGT, bg, Bu, Bb, tab_l, tab_r,
                     out, stride, force, hold, Bd):
    """:func:`rk4_block` with the external bearing force pair (``..dynamics`` explains
    ``force`` (rows, 4) and ``hold``): ``Bd`` (n, 4) maps it to accelerations, so each row only
    shifts the constant term ``bg`` for its steps (the force is linear and held)."""
    m = y.shape[0]
    n = m // 2
    k1 = np.empty(m)
    k2 = np.empty(m)
    k3 = np.empty(m)
    k4 = np.empty(m)
    tmp = np.empty(m)
    acc = np.empty(n)
    bgf = bg.copy()
    AT, g = kr._operator(AKCT, AGT, omega, alpha)
    good = y.copy()
    count = 0
    k_out = 0
    c0 = 1.0
    s0 = 0.0
    ch, sh = _small_rotation(0.5 * omega * dt)
    cf, sf = _small_rotation(omega * dt)
    rows = force.shape[0]
    row = -1
    for i in range(nsteps):
        t = i * dt
        w0 = omega + alpha * t
        r = min(i // hold, rows - 1)
        if r != row:
            row = r
            for j in range(n):
                bgf[j] = (bg[j] + Bd[j, 0] * force[r, 0] + Bd[j, 1] * force[r, 1]
                          + Bd[j, 2] * force[r, 2] + Bd[j, 3] * force[r, 3])
        if i % RESYNC == 0:
            ph = phase0 + omega * t + 0.5 * alpha * t * t
            c0 = math.cos(ph)
            s0 = math.sin(ph)
        if alpha != 0.0:
            ch, sh = _small_rotation(0.5 * w0 * dt + 0.125 * alpha * dt * dt)
            cf, sf = _small_rotation(w0 * dt + 0.5 * alpha * dt * dt)
        c1 = c0 * ch - s0 * sh
        s1 = s0 * ch + c0 * sh
        c2 = c0 * cf - s0 * sf
        s2 = s0 * cf + c0 * sf
        kr._step(y, c0, s0, c1, s1, c2, s2, w0, w0 + 0.5 * alpha * dt, w0 + alpha * dt, alpha, g,
              dt, p, AT, AGT, bgf, Bu, Bb, tab_l, tab_r, k1, k2, k3, k4, tmp, acc)
        c0 = c2
        s0 = s2
        if (i + 1) % CHECK == 0 or i + 1 == nsteps:
            st = kr._status(y, p, n)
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


# spindle_sim/core/flexible/kernels.py: poincare_run
@numba.njit(nogil=True, cache=True, error_model='numpy', fastmath=FASTMATH)
def flex_poincare_run(y, dt, omega, phase0, n_rev, n_skip, p, AKCT, AGT, bg, Bu, Bb, tab_l, tab_r,
                 section, extrema):
    """``n_rev`` revolutions at constant speed; the state at every revolution after ``n_skip``
    into ``section`` (cubic Hermite), each position's min / max into ``extrema`` (2, n), and
    when it has a third row the mean of each over the same samples (the motion is the same)."""
    m = y.shape[0]
    n = m // 2
    k1 = np.empty(m)
    k2 = np.empty(m)
    k3 = np.empty(m)
    k4 = np.empty(m)
    tmp = np.empty(m)
    y_old = np.empty(m)
    f_old = np.empty(m)
    f_new = np.empty(m)
    acc = np.empty(n)
    AT, g = kr._operator(AKCT, AGT, omega, 0.0)
    for j in range(n):
        extrema[0, j] = math.inf
        extrema[1, j] = -math.inf
    sm = np.zeros(n)
    count = 0
    period = 2.0 * math.pi / omega
    total = int(math.ceil(n_rev * period / dt)) + 1
    ch, sh = _small_rotation(0.5 * omega * dt)
    cf, sf = _small_rotation(omega * dt)
    c0 = 1.0
    s0 = 0.0
    rev = 0
    i = 0
    for i in range(total):
        t = i * dt
        if i % RESYNC == 0:
            c0 = math.cos(phase0 + omega * t)
            s0 = math.sin(phase0 + omega * t)
        c1 = c0 * ch - s0 * sh
        s1 = s0 * ch + c0 * sh
        c2 = c0 * cf - s0 * sf
        s2 = s0 * cf + c0 * sf
        y_old[:] = y
        kr._step(y, c0, s0, c1, s1, c2, s2, omega, omega, omega, 0.0, g, dt, p, AT, AGT, bg, Bu, Bb,
              tab_l, tab_r, k1, k2, k3, k4, tmp, acc)
        f_old[:] = k1
        c0 = c2
        s0 = s2
        if (i + 1) % CHECK == 0:
            st = kr._status(y, p, n)
            if st != STATUS_OK:
                return st, i + 1
        if rev >= n_skip:
            for j in range(n):
                extrema[0, j] = min(extrema[0, j], y[j])
                extrema[1, j] = max(extrema[1, j], y[j])
                sm[j] += y[j]
            count += 1
        t_new = t + dt
        while rev < n_rev and (rev + 1) * period <= t_new:
            if rev >= n_skip:
                kr._rhs(y, c0, s0, omega, 0.0, 0.0, p, AT, AGT, bg, Bu, Bb, tab_l, tab_r, acc,
                     f_new)
                sfrac = ((rev + 1) * period - t) / dt
                s2_ = sfrac * sfrac
                s3_ = s2_ * sfrac
                h00 = 2 * s3_ - 3 * s2_ + 1
                h10 = (s3_ - 2 * s2_ + sfrac) * dt
                h01 = -2 * s3_ + 3 * s2_
                h11 = (s3_ - s2_) * dt
                for j in range(m):
                    section[rev - n_skip, j] = (h00 * y_old[j] + h10 * f_old[j] + h01 * y[j]
                                                + h11 * f_new[j])
            rev += 1
        if rev >= n_rev:
            break
    if extrema.shape[0] > 2:
        for j in range(n):
            extrema[2, j] = sm[j] / count if count > 0 else math.nan
    return kr._status(y, p, n), min(i + 1, total)


# spindle_sim/core/flexible/exponential.py: exp_block
@numba.njit(nogil=True, cache=True, error_model='numpy', fastmath=FASTMATH)
def exp_block(y, dt, nsteps, phase0, omega, alpha, p, AKCT, AGT, bg, Bu, Bb, tab_l, tab_r,
              out, stride, mf, N, q, meta, boot, dense):
    """Advance ``y`` in place by ``nsteps`` exponential Adams steps (the contract of
    :func:`.kernels.rk4_block`). The history: ``N`` (4, 2m) the last four N, ``q`` (2m) the
    modal state, ``meta`` = (valid rows, row of the current step); with fewer than 4 valid rows
    the run starts with RK4 steps of dt / ``boot``. ``dense`` = (E, B, cg) of
    :meth:`ModalForm.dense_args`: with k - 1 rows, each step is k output steps long (``nsteps``
    and ``stride`` count output steps of dt / k; nsteps a multiple of k) and the states in
    between are the method's dense output. Returns (status, output steps done)."""
    Ed, Bd, cgd = dense
    kd = Ed.shape[0] + 1
    qd = np.empty(q.shape[0])
    E, B, cg, P, PG, Y, W, Kc, ws = (mf[MF_E], mf[MF_B], mf[MF_CG], mf[MF_P], mf[MF_PG],
                                     mf[MF_Y], mf[MF_W], mf[MF_KC], mf[MF_SPEED])
    YT = mf[MF_YT]
    m2 = y.shape[0]
    n = m2 // 2
    r = n - 4
    u = np.empty(P.shape[0])
    k1 = np.empty(m2)
    k2 = np.empty(m2)
    k3 = np.empty(m2)
    k4 = np.empty(m2)
    tmp = np.empty(m2)
    acc = np.empty(n)
    AT, g = kr._operator(AKCT, AGT, omega, alpha)
    good = y.copy()
    gyro = alpha != 0.0 or omega != ws
    head = meta[1]
    if meta[0] == 0:
        _project(y, W, q)
        _nonlinear(y, n, math.cos(phase0), math.sin(phase0), omega, alpha, p, tab_l, tab_r,
                   P, PG, Kc, ws, u, N, head)
        meta[0] = 1
    count = 0
    k_out = 0
    c0 = math.cos(phase0)
    s0 = math.sin(phase0)
    cf, sf = _small_rotation(omega * dt)
    booting = meta[0] < 4
    base = dt / kd                      # output step
    for i in range(nsteps // kd):
        t1 = (i + 1) * dt
        if not booting and kd > 1 and stride > 0:
            # the dense outputs inside this step (history row ``head`` is its start)
            for j in range(kd - 1):
                count += 1
                if count == stride:
                    _dense(q, Ed, Bd, cgd, N, head, j, qd)
                    _state(qd, YT, out[k_out])
                    k_out += 1
                    count = 0
        elif kd > 1 and stride > 0:
            # start-up: RK4 output steps of ``base``, the states between taken as they come
            for j in range(kd - 1):
                _boot_step(y, i * dt + j * base, base, boot, phase0, omega, alpha, p, AT, g,
                           AGT, bg, Bu, Bb, tab_l, tab_r, k1, k2, k3, k4, tmp, acc)
                count += 1
                if count == stride:
                    out[k_out, :] = y
                    k_out += 1
                    count = 0
        if booting:
            if kd > 1 and stride > 0:
                _boot_step(y, i * dt + (kd - 1) * base, base, boot, phase0, omega, alpha, p,
                           AT, g, AGT, bg, Bu, Bb, tab_l, tab_r, k1, k2, k3, k4, tmp, acc)
            else:
                _boot_step(y, i * dt, dt, boot * kd, phase0, omega, alpha, p, AT, g, AGT, bg,
                           Bu, Bb, tab_l, tab_r, k1, k2, k3, k4, tmp, acc)
            _project(y, W, q)
        else:
            _adams(q, E, B, cg, N, head)
            _rows(q, Y, r, r + 4, y)
            if gyro:
                _rows(q, Y, n, m2, y)
        # the shaft angle at the step's end
        if (i + 1) % kr.RESYNC == 0 or alpha != 0.0:
            ph = phase0 + omega * t1 + 0.5 * alpha * t1 * t1
            c0 = math.cos(ph)
            s0 = math.sin(ph)
        else:
            c_ = c0 * cf - s0 * sf
            s0 = s0 * cf + c0 * sf
            c0 = c_
        head = (head + 1) % 4
        _nonlinear(y, n, c0, s0, omega + alpha * t1, alpha, p, tab_l, tab_r, P, PG, Kc, ws, u,
                   N, head)
        if booting:
            meta[0] += 1
            booting = meta[0] < 4
        if stride > 0:
            count += 1
        done = (i + 1) * kd
        checking = done % kr.CHECK == 0 or done + kd > nsteps
        emit = stride > 0 and count == stride
        if (checking or emit) and meta[0] >= 4:
            _state(q, YT, y)
        if checking:
            st = kr._status(y, p, n)
            if st != STATUS_OK:
                y[:] = good
                meta[0] = 0
                meta[1] = head
                return st, done
            good[:] = y
        if emit:
            out[k_out, :] = y
            k_out += 1
            count = 0
    meta[1] = head
    return STATUS_OK, (nsteps // kd) * kd


# spindle_sim/core/flexible/exponential.py: exp_block_forced
@numba.njit(nogil=True, cache=True, error_model='numpy', fastmath=FASTMATH)
def exp_block_forced(y, dt, nsteps, phase0, omega, alpha, p, AKCT, AGT, bg, Bu, Bb, tab_l,
                     tab_r, out, stride, mf, N, q, meta, boot, dense, force, hold, Bf, fargs):
    """:func:`exp_block` with the external bearing force pair ``force`` (rows, 4), row r held
    over output steps [r * hold, (r + 1) * hold) (``..dynamics`` explains it; ``Bf`` the
    system's ``Bd``, (n, 4)). The start-up's RK4 steps add ``Bf f`` to their constant load, one
    output step at a time; an Adams step and its dense outputs add the force exactly
    (``fargs`` = (e1, C) of :meth:`ModalForm.force_args`, the force constant over each output
    step). The force is not part of N: the history (the contact's residual, unbalance,
    gyroscopic change) is the same as without it, a force switched on or off needs no fresh
    start."""
    Ed, Bdn, cgd = dense
    e1, C = fargs
    kd = Ed.shape[0] + 1
    qd = np.empty(q.shape[0])
    fa = np.empty((kd, q.shape[0]))
    E, B, cg, P, PG, Y, W, Kc, ws = (mf[MF_E], mf[MF_B], mf[MF_CG], mf[MF_P], mf[MF_PG],
                                     mf[MF_Y], mf[MF_W], mf[MF_KC], mf[MF_SPEED])
    YT = mf[MF_YT]
    m2 = y.shape[0]
    n = m2 // 2
    r = n - 4
    mq = q.shape[0]
    rows = force.shape[0]
    u = np.empty(P.shape[0])
    k1 = np.empty(m2)
    k2 = np.empty(m2)
    k3 = np.empty(m2)
    k4 = np.empty(m2)
    tmp = np.empty(m2)
    acc = np.empty(n)
    bgf = bg.copy()
    AT, g = kr._operator(AKCT, AGT, omega, alpha)
    good = y.copy()
    gyro = alpha != 0.0 or omega != ws
    head = meta[1]
    if meta[0] == 0:
        _project(y, W, q)
        _nonlinear(y, n, math.cos(phase0), math.sin(phase0), omega, alpha, p, tab_l, tab_r,
                   P, PG, Kc, ws, u, N, head)
        meta[0] = 1
    count = 0
    k_out = 0
    c0 = math.cos(phase0)
    s0 = math.sin(phase0)
    cf, sf = _small_rotation(omega * dt)
    booting = meta[0] < 4
    base = dt / kd                      # output step
    for i in range(nsteps // kd):
        t1 = (i + 1) * dt
        o0 = i * kd
        if booting:
            # start-up: RK4 output steps of ``base``, each with its held row
            for j in range(kd):
                _held(bg, Bf, force, min((o0 + j) // hold, rows - 1), bgf)
                _boot_step(y, i * dt + j * base, base, boot, phase0, omega, alpha, p, AT, g,
                           AGT, bgf, Bu, Bb, tab_l, tab_r, k1, k2, k3, k4, tmp, acc)
                if j < kd - 1 and stride > 0:
                    count += 1
                    if count == stride:
                        out[k_out, :] = y
                        k_out += 1
                        count = 0
            _project(y, W, q)
        else:
            _forced_parts(force, o0, kd, hold, e1, C, fa)
            if kd > 1 and stride > 0:
                # the dense outputs inside this step (history row ``head`` is its start)
                for j in range(kd - 1):
                    count += 1
                    if count == stride:
                        _dense(q, Ed, Bdn, cgd, N, head, j, qd)
                        for k in range(mq):
                            qd[k] += fa[j, k]
                        _state(qd, YT, out[k_out])
                        k_out += 1
                        count = 0
            _adams(q, E, B, cg, N, head)
            for k in range(mq):
                q[k] += fa[kd - 1, k]
            _rows(q, Y, r, r + 4, y)
            if gyro:
                _rows(q, Y, n, m2, y)
        # the shaft angle at the step's end
        if (i + 1) % kr.RESYNC == 0 or alpha != 0.0:
            ph = phase0 + omega * t1 + 0.5 * alpha * t1 * t1
            c0 = math.cos(ph)
            s0 = math.sin(ph)
        else:
            c_ = c0 * cf - s0 * sf
            s0 = s0 * cf + c0 * sf
            c0 = c_
        head = (head + 1) % 4
        _nonlinear(y, n, c0, s0, omega + alpha * t1, alpha, p, tab_l, tab_r, P, PG, Kc, ws, u,
                   N, head)
        if booting:
            meta[0] += 1
            booting = meta[0] < 4
        if stride > 0:
            count += 1
        done = (i + 1) * kd
        checking = done % kr.CHECK == 0 or done + kd > nsteps
        emit = stride > 0 and count == stride
        if (checking or emit) and meta[0] >= 4:
            _state(q, YT, y)
        if checking:
            st = kr._status(y, p, n)
            if st != STATUS_OK:
                y[:] = good
                meta[0] = 0
                meta[1] = head
                return st, done
            good[:] = y
        if emit:
            out[k_out, :] = y
            k_out += 1
            count = 0
    meta[1] = head
    return STATUS_OK, (nsteps // kd) * kd


# spindle_sim/core/flexible/exponential.py: exp_poincare_run
@numba.njit(nogil=True, cache=True, error_model='numpy', fastmath=FASTMATH)
def exp_poincare_run(y, dt, omega, phase0, n_rev, n_skip, p, AKCT, AGT, bg, Bu, Bb, tab_l,
                     tab_r, section, extrema, mf, boot):
    """:func:`.kernels.poincare_run` with the exponential Adams steps: ``n_rev`` revolutions
    at constant speed, the state at every revolution after ``n_skip`` into ``section`` (cubic
    Hermite between steps, the derivative lambda q + N in modal coordinates), each position's
    min / max into ``extrema`` (2, n), and when it has a third row the mean of each over the
    same samples (the motion is the same)."""
    E, B, cg, P, PG, Y, W, Kc, ws = (mf[MF_E], mf[MF_B], mf[MF_CG], mf[MF_P], mf[MF_PG],
                                     mf[MF_Y], mf[MF_W], mf[MF_KC], mf[MF_SPEED])
    lam = mf[MF_LAM]
    pgrav = mf[MF_PGRAV]
    m2 = y.shape[0]
    n = m2 // 2
    mm = E.shape[0]
    m = mm // 2
    N = np.zeros((4, mm))
    q = np.empty(mm)
    q_old = np.empty(mm)
    dq = np.empty(mm)
    u = np.empty(P.shape[0])
    k1 = np.empty(m2)
    k2 = np.empty(m2)
    k3 = np.empty(m2)
    k4 = np.empty(m2)
    tmp = np.empty(m2)
    acc = np.empty(n)
    y_old = np.empty(m2)
    f_old = np.empty(m2)
    f_new = np.empty(m2)
    AT, g = kr._operator(AKCT, AGT, omega, 0.0)
    for j in range(n):
        extrema[0, j] = math.inf
        extrema[1, j] = -math.inf
    sm = np.zeros(n)
    count = 0
    period = 2.0 * math.pi / omega
    total = int(math.ceil(n_rev * period / dt)) + 1
    cf, sf = _small_rotation(omega * dt)
    c0 = math.cos(phase0)
    s0 = math.sin(phase0)
    head = 0
    _project(y, W, q)
    _nonlinear(y, n, c0, s0, omega, 0.0, p, tab_l, tab_r, P, PG, Kc, ws, u, N, head)
    valid = 1
    rev = 0
    i = 0
    for i in range(total):
        t = i * dt
        t1 = t + dt
        y_old[:] = y
        q_old[:] = q
        h_old = head
        if valid < 4:
            _boot_step(y, t, dt, boot, phase0, omega, 0.0, p, AT, g, AGT, bg, Bu, Bb, tab_l,
                       tab_r, k1, k2, k3, k4, tmp, acc)
            _project(y, W, q)
        else:
            _adams(q, E, B, cg, N, head)
            _rows(q, Y, 0, m2, y)
        if (i + 1) % kr.RESYNC == 0:
            c0 = math.cos(phase0 + omega * t1)
            s0 = math.sin(phase0 + omega * t1)
        else:
            c_ = c0 * cf - s0 * sf
            s0 = s0 * cf + c0 * sf
            c0 = c_
        head = (head + 1) % 4
        _nonlinear(y, n, c0, s0, omega, 0.0, p, tab_l, tab_r, P, PG, Kc, ws, u, N, head)
        if valid < 4:
            valid += 1
        if (i + 1) % kr.CHECK == 0:
            st = kr._status(y, p, n)
            if st != STATUS_OK:
                return st, i + 1
        if rev >= n_skip:
            for j in range(n):
                extrema[0, j] = min(extrema[0, j], y[j])
                extrema[1, j] = max(extrema[1, j], y[j])
                sm[j] += y[j]
            count += 1
        while rev < n_rev and (rev + 1) * period <= t1:
            if rev >= n_skip:
                # derivatives at both ends: y' = Re(Y (lambda q + N + gravity))
                for k in range(m):
                    dq[k] = lam[k] * q_old[k] - lam[m + k] * q_old[m + k] + N[h_old, k] \
                        + pgrav[k]
                    dq[m + k] = lam[k] * q_old[m + k] + lam[m + k] * q_old[k] \
                        + N[h_old, m + k] + pgrav[m + k]
                _rows(dq, Y, 0, m2, f_old)
                for k in range(m):
                    dq[k] = lam[k] * q[k] - lam[m + k] * q[m + k] + N[head, k] + pgrav[k]
                    dq[m + k] = lam[k] * q[m + k] + lam[m + k] * q[k] + N[head, m + k] \
                        + pgrav[m + k]
                _rows(dq, Y, 0, m2, f_new)
                sfrac = ((rev + 1) * period - t) / dt
                s2_ = sfrac * sfrac
                s3_ = s2_ * sfrac
                h00 = 2 * s3_ - 3 * s2_ + 1
                h10 = (s3_ - 2 * s2_ + sfrac) * dt
                h01 = -2 * s3_ + 3 * s2_
                h11 = (s3_ - s2_) * dt
                for j in range(m2):
                    section[rev - n_skip, j] = (h00 * y_old[j] + h10 * f_old[j] + h01 * y[j]
                                                + h11 * f_new[j])
            rev += 1
        if rev >= n_rev:
            break
    if extrema.shape[0] > 2:
        for j in range(n):
            extrema[2, j] = sm[j] / count if count > 0 else math.nan
    return kr._status(y, p, n), min(i + 1, total)


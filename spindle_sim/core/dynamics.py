"""Six-degree-of-freedom rotor-bearing dynamics (paper Eq. 19, read as the notes explain).

Degrees of freedom, y up, metres: rotor (x_r, y_r), left outer ring (x_bL, y_bL), right outer
ring (x_bR, y_bR); state = 6 positions then 6 velocities. Per side s in {L, R}:

    m_r  a_r  = sum_s [-K_rs (u_r - u_bs) - C_rs (v_r - v_bs)]
                + f (w^2 e_phi + dw/dt e_phi') - m_r g e_y
    m_bs a_bs = K_rs (u_r - u_bs) + C_rs (v_r - v_bs) - C_bs v_bs + F_bore,s(u_bs) - m_bs g e_y

with e_phi = (cos phi, sin phi) the unbalance direction, phi = phi_0 + int w dt, and F_bore the
vector clearance contact force of :func:`.clearance.support_force` at the ring's instantaneous
position (it replaces the printed K_b x_b and -F_b cos(wt) terms: notes, points 2 and 4; the
printed stiffness-times-velocity terms are read as stiffness times displacement).

Integration: fixed-step classical RK4, compiled with numba (``cache=True``) into preallocated
arrays; :func:`rhs_reference` is a plain-Python copy of the right-hand side for tests.

Packed parameters: the kernels take the system as one float64 vector ``p``
(``RotorSystem.params``) whose entries are named by ``P_NAMES``, in that order. Code indexes it
only through this module's integer constants ``I_<NAME>``, NAME being the entry's name in upper
case: ``p[I_K_RL]`` is K_rL, ``p[I_SMAX_R]`` is smax_R (outside compiled code also by name, with
``P[name]`` or ``RotorSystem.get(name)``); never by a bare number. The constants are plain
module-level ints, which numba freezes into the compiled code as constants: naming costs nothing.
The entries before ``I_CS_L`` are the inputs of :func:`assemble` (SI; ``series`` is 1.0 or 0.0);
the others are derived from them, per support s in {L, R}: ``cs_s`` the free play c_s of the
support's bore (:func:`.clearance.support_table`), ``cs2_s`` = c_s^2, ``hs_s`` the width in
s = r^2 - c_s^2 of a cell of its bore-force table and ``ihs_s`` = 1 / hs_s, ``smax_s`` the table's
reach in s; ``inv_m_*`` = 1 / m_*; ``cos_phu``, ``sin_phu`` of ``phu``, the unbalance's angle
ahead of the shaft's angle reference (the kernels' phase is the shaft's angle).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numba
import numpy as np
from scipy.optimize import fsolve

from .clearance import (TABLE_REACH, fill_table, support_force, support_table,
                        table_force, table_layout)
from .params import OperatingPoint, SpindleModel


NDOF = 6
# IEEE-safe fast-math subset: FMA contraction, reciprocals, reassociation; NaN/inf kept.
FASTMATH = {'contract', 'arcp', 'reassoc', 'nsz'}
NSTATE = 12
# Index of each entry of the packed parameter vector used by the compiled kernels.
P_NAMES = ('m_r', 'm_bL', 'm_bR', 'K_rL', 'K_rR', 'C_rL', 'C_rR', 'C_bL', 'C_bR', 'clr_L',
           'clr_R', 'k', 'n', 'n_bearings', 'series', 'unbalance', 'g', 'phu', 'cs_L', 'cs_R',
           'inv_m_r', 'inv_m_bL', 'inv_m_bR', 'cs2_L', 'cs2_R', 'ihs_L', 'ihs_R', 'hs_L', 'hs_R',
           'smax_L', 'smax_R', 'cos_phu', 'sin_phu')
P = {name: i for i, name in enumerate(P_NAMES)}
(I_M_R, I_M_BL, I_M_BR, I_K_RL, I_K_RR, I_C_RL, I_C_RR, I_C_BL, I_C_BR, I_CLR_L, I_CLR_R, I_K, I_N,
 I_N_BEARINGS, I_SERIES, I_UNBALANCE, I_G, I_PHU, I_CS_L, I_CS_R, I_INV_M_R, I_INV_M_BL,
 I_INV_M_BR, I_CS2_L, I_CS2_R, I_IHS_L, I_IHS_R, I_HS_L, I_HS_R, I_SMAX_L, I_SMAX_R, I_COS_PHU,
 I_SIN_PHU) = range(len(P_NAMES))
DIVERGENCE_LIMIT = 1e-3       # m: any displacement beyond this is not a spindle any more

STATUS_OK = 0
STATUS_NAN = 1
STATUS_BOUND = 2


@dataclass(frozen=True)
class RotorSystem:
    """Everything the right-hand side needs at one operating point, SI."""

    params: np.ndarray        # packed, see P_NAMES
    gc: np.ndarray            # contact-law Chebyshev series (clearance.contact_tables)
    hc: np.ndarray
    tab_l: np.ndarray         # tabulated bore force of the left / right support
    tab_r: np.ndarray
    speed: float              # rad/s the stiffness and damping were evaluated at
    supports: tuple = ()      # SupportStiffness of (left, right), when built from a model

    def get(self, name: str) -> float:
        return float(self.params[P[name]])

    @property
    def kernel_args(self) -> tuple:
        """(p, gc, hc, tab_l, tab_r): the system arguments of the compiled kernels (:func:`rhs_at`,
        :func:`rk4_block`, :func:`rk4_block_nogil`, :func:`poincare_run`), passed as
        ``*system.kernel_args`` between the run's own leading and trailing arguments.

        gc, hc are not read on the hot path (the table stands in for the exact law) but are
        kept on purpose: see :func:`.clearance.table_force`."""
        return self.params, self.gc, self.hc, self.tab_l, self.tab_r


def assemble(values: dict, k: float, n: float, gc, hc, n_bearings: int, series: bool,
             speed: float, supports: tuple = (), tables: bool = True) -> RotorSystem:
    """Pack masses, K_r, C_r, C_b, clearances and the contact law into a RotorSystem.

    ``tables=False`` leaves the bore-force tables empty (for :func:`run_cases`, whose threads
    fill their own).
    """
    p = np.zeros(len(P_NAMES))
    vals = dict(values, k=k, n=n, n_bearings=n_bearings, series=1.0 if series else 0.0)
    for name in P_NAMES[:I_CS_L]:                         # the inputs; the rest derived here
        p[P[name]] = vals[name]
    cs_l, hs_l, tab_l = support_table(vals['clr_L'], k, n, gc, hc, n_bearings, series, tables)
    cs_r, hs_r, tab_r = support_table(vals['clr_R'], k, n, gc, hc, n_bearings, series, tables)
    p[I_CS_L], p[I_CS_R] = cs_l, cs_r
    p[I_CS2_L], p[I_CS2_R] = cs_l ** 2, cs_r ** 2
    p[I_HS_L], p[I_HS_R] = hs_l, hs_r
    p[I_IHS_L], p[I_IHS_R] = 1.0 / hs_l, 1.0 / hs_r
    p[I_SMAX_L] = hs_l * table_layout(cs_l)[1]        # the tables' reach in s = r^2 - c^2
    p[I_SMAX_R] = hs_r * table_layout(cs_r)[1]
    p[I_INV_M_R], p[I_INV_M_BL], p[I_INV_M_BR] = 1 / p[I_M_R], 1 / p[I_M_BL], 1 / p[I_M_BR]
    p[I_COS_PHU], p[I_SIN_PHU] = math.cos(p[I_PHU]), math.sin(p[I_PHU])
    return RotorSystem(params=p, gc=gc, hc=hc, tab_l=tab_l, tab_r=tab_r, speed=speed,
                       supports=supports)


def build_system(model: SpindleModel, op: OperatingPoint) -> RotorSystem:
    """Support stiffness and damping from the fit models at ``op``, packed for the kernels
    (:meth:`.lumped.LumpedRotor.build`, the one place that packs them)."""
    from .lumped import LumpedRotor
    return LumpedRotor().build(model, op)


@numba.njit(cache=True, inline='always', error_model='numpy', fastmath=FASTMATH)
def rhs(y, c, s, omega, alpha, p, gc, hc, tab_l, tab_r):
    """dy/dt as a 12-tuple for the state 12-tuple ``y``; (c, s) = (cos, sin) of the shaft's
    angle (the unbalance is ``phu`` ahead of it). Tuples stay in registers: this is the
    integrator's inner loop."""
    nb = p[I_N_BEARINGS]
    series = p[I_SERIES] > 0.5
    xr, yr, xl, yl, xR, yR = y[0], y[1], y[2], y[3], y[4], y[5]
    vxr, vyr, vxl, vyl, vxR, vyR = y[6], y[7], y[8], y[9], y[10], y[11]
    # inner-ring springs and dampers, rotor to each outer ring
    fxl = p[I_K_RL] * (xr - xl) + p[I_C_RL] * (vxr - vxl)
    fyl = p[I_K_RL] * (yr - yl) + p[I_C_RL] * (vyr - vyl)
    fxR = p[I_K_RR] * (xr - xR) + p[I_C_RR] * (vxr - vxR)
    fyR = p[I_K_RR] * (yr - yR) + p[I_C_RR] * (vyr - vyR)
    # bore contact on each outer ring (tabulated exact law)
    bxl, byl = table_force(xl, yl, p[I_CS_L], p[I_CS2_L], p[I_IHS_L], tab_l, p[I_K], p[I_N], gc,
                           hc, nb, series)
    bxR, byR = table_force(xR, yR, p[I_CS_R], p[I_CS2_R], p[I_IHS_R], tab_r, p[I_K], p[I_N], gc,
                           hc, nb, series)
    fu = p[I_UNBALANCE]
    g = p[I_G]
    cu = c * p[I_COS_PHU] - s * p[I_SIN_PHU]          # the unbalance's angle: phu ahead
    su = s * p[I_COS_PHU] + c * p[I_SIN_PHU]
    ux = fu * (omega * omega * cu - alpha * su)
    uy = fu * (omega * omega * su + alpha * cu)
    return (vxr, vyr, vxl, vyl, vxR, vyR,
            (-fxl - fxR + ux) * p[I_INV_M_R],
            (-fyl - fyR + uy) * p[I_INV_M_R] - g,
            (fxl - p[I_C_BL] * vxl + bxl) * p[I_INV_M_BL],
            (fyl - p[I_C_BL] * vyl + byl) * p[I_INV_M_BL] - g,
            (fxR - p[I_C_BR] * vxR + bxR) * p[I_INV_M_BR],
            (fyR - p[I_C_BR] * vyR + byR) * p[I_INV_M_BR] - g)


@numba.njit(cache=True, inline='always')
def _tup(a):
    return (a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8], a[9], a[10], a[11])


@numba.njit(cache=True, inline='always', fastmath=FASTMATH)
def _axpy(y, h, k):
    """y + h k for 12-tuples."""
    return (y[0] + h * k[0], y[1] + h * k[1], y[2] + h * k[2], y[3] + h * k[3],
            y[4] + h * k[4], y[5] + h * k[5], y[6] + h * k[6], y[7] + h * k[7],
            y[8] + h * k[8], y[9] + h * k[9], y[10] + h * k[10], y[11] + h * k[11])


@numba.njit(cache=True)
def rhs_exact_at(y, phase, omega, alpha, p, gc, hc, out):
    """The right-hand side with the exact contact law (no table, any penetration), into
    ``out``: for the static equilibrium and the linearisation, outside the hot loop."""
    c = math.cos(phase + p[I_PHU])                     # the unbalance's angle
    s = math.sin(phase + p[I_PHU])
    nb = p[I_N_BEARINGS]
    series = p[I_SERIES] > 0.5
    fxl = p[I_K_RL] * (y[0] - y[2]) + p[I_C_RL] * (y[6] - y[8])
    fyl = p[I_K_RL] * (y[1] - y[3]) + p[I_C_RL] * (y[7] - y[9])
    fxR = p[I_K_RR] * (y[0] - y[4]) + p[I_C_RR] * (y[6] - y[10])
    fyR = p[I_K_RR] * (y[1] - y[5]) + p[I_C_RR] * (y[7] - y[11])
    bxl, byl = support_force(y[2], y[3], p[I_CLR_L], p[I_K], p[I_N], gc, hc, nb, series)
    bxR, byR = support_force(y[4], y[5], p[I_CLR_R], p[I_K], p[I_N], gc, hc, nb, series)
    fu = p[I_UNBALANCE]
    g = p[I_G]
    for j in range(6):
        out[j] = y[6 + j]
    out[6] = (-fxl - fxR + fu * (omega * omega * c - alpha * s)) * p[I_INV_M_R]
    out[7] = (-fyl - fyR + fu * (omega * omega * s + alpha * c)) * p[I_INV_M_R] - g
    out[8] = (fxl - p[I_C_BL] * y[8] + bxl) * p[I_INV_M_BL]
    out[9] = (fyl - p[I_C_BL] * y[9] + byl) * p[I_INV_M_BL] - g
    out[10] = (fxR - p[I_C_BR] * y[10] + bxR) * p[I_INV_M_BR]
    out[11] = (fyR - p[I_C_BR] * y[11] + byR) * p[I_INV_M_BR] - g


@numba.njit(cache=True)
def rhs_at(y, phase, omega, alpha, p, gc, hc, tab_l, tab_r, out):
    """The compiled right-hand side at shaft angle ``phase`` (the unbalance ``phu`` ahead),
    into array ``out``."""
    f = rhs(_tup(y), math.cos(phase), math.sin(phase), omega, alpha, p, gc, hc, tab_l, tab_r)
    for j in range(NSTATE):
        out[j] = f[j]


def rhs_reference(t, y, system: RotorSystem, omega: float, phase0: float = 0.0,
                  alpha: float = 0.0):
    """Plain-Python right-hand side (no numba), written out again from the equations."""
    p = {name: system.params[i] for i, name in enumerate(P_NAMES)}
    phase = phase0 + p['phu'] + omega * t + 0.5 * alpha * t * t   # the unbalance's angle
    w = omega + alpha * t
    u = np.reshape(y[:NDOF], (3, 2))
    v = np.reshape(y[NDOF:], (3, 2))
    acc = np.zeros((3, 2))
    unb = p['unbalance'] * np.array([w * w * math.cos(phase) - alpha * math.sin(phase),
                                     w * w * math.sin(phase) + alpha * math.cos(phase)])
    acc[0] = unb
    for j, side in ((1, 'L'), (2, 'R')):
        f_in = p['K_r' + side] * (u[0] - u[j]) + p['C_r' + side] * (v[0] - v[j])
        acc[0] -= f_in
        r = math.hypot(*u[j])
        clr = p['clr_' + side]
        nb = p['n_bearings']
        f_bore = np.zeros(2)
        r1 = r / nb if p['series'] else r
        if r1 > clr:
            th = math.acos(clr / r1)
            mag = p['k'] * _quad_contact(r1, clr, p['n'], th)
            if not p['series']:
                mag *= nb
            f_bore = -mag * u[j] / r
        acc[j] = f_in - p['C_b' + side] * v[j] + f_bore
    masses = np.array([p['m_r'], p['m_bL'], p['m_bR']])
    acc = acc / masses[:, None]
    acc[:, 1] -= p['g']
    return np.concatenate([y[NDOF:], acc.ravel()])


def _quad_contact(r, c, n, th):
    from scipy.integrate import quad
    return quad(lambda t: (r * math.cos(t) - c) ** n * math.cos(t), -th, th, epsabs=0.0,
                epsrel=1e-12, limit=200)[0]


@numba.njit(cache=True, inline='always', error_model='numpy', fastmath=FASTMATH)
def _small_rotation(a):
    """(cos a, sin a) by Taylor series, exact to rounding for |a| < 0.05 rad."""
    a2 = a * a
    c = 1.0 - a2 / 2.0 * (1.0 - a2 / 12.0 * (1.0 - a2 / 30.0 * (1.0 - a2 / 56.0)))
    s = a * (1.0 - a2 / 6.0 * (1.0 - a2 / 20.0 * (1.0 - a2 / 42.0 * (1.0 - a2 / 72.0))))
    return c, s


@numba.njit(cache=True, inline='always', error_model='numpy', fastmath=FASTMATH)
def _rk4_step(y, c0, s0, c1, s1, c2, s2, w0, w1, w2, alpha, dt, p, gc, hc, tl, tr):
    """One classical RK4 step: (y_next, f(y)); (c_k, s_k), w_k: shaft angle and speed at
    t, t + dt/2, t + dt."""
    h2 = 0.5 * dt
    k1 = rhs(y, c0, s0, w0, alpha, p, gc, hc, tl, tr)
    k2 = rhs(_axpy(y, h2, k1), c1, s1, w1, alpha, p, gc, hc, tl, tr)
    k3 = rhs(_axpy(y, h2, k2), c1, s1, w1, alpha, p, gc, hc, tl, tr)
    k4 = rhs(_axpy(y, dt, k3), c2, s2, w2, alpha, p, gc, hc, tl, tr)
    d = dt / 6.0
    y1 = (y[0] + d * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0]),
          y[1] + d * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1]),
          y[2] + d * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2]),
          y[3] + d * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3]),
          y[4] + d * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4]),
          y[5] + d * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5]),
          y[6] + d * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6]),
          y[7] + d * (k1[7] + 2.0 * (k2[7] + k3[7]) + k4[7]),
          y[8] + d * (k1[8] + 2.0 * (k2[8] + k3[8]) + k4[8]),
          y[9] + d * (k1[9] + 2.0 * (k2[9] + k3[9]) + k4[9]),
          y[10] + d * (k1[10] + 2.0 * (k2[10] + k3[10]) + k4[10]),
          y[11] + d * (k1[11] + 2.0 * (k2[11] + k3[11]) + k4[11]))
    return y1, k1


@numba.njit(cache=True, inline='always')
def _status(y, p):
    """0 ok, 1 NaN/inf anywhere, 2 a displacement beyond DIVERGENCE_LIMIT or a ring pressed
    into its bore beyond the contact table's reach (TABLE_REACH)."""
    m = max(abs(y[0]), abs(y[1]), abs(y[2]), abs(y[3]), abs(y[4]), abs(y[5]))
    v = max(abs(y[6]), abs(y[7]), abs(y[8]), abs(y[9]), abs(y[10]), abs(y[11]))
    if not (math.isfinite(m) and math.isfinite(v)):
        return STATUS_NAN
    if m > DIVERGENCE_LIMIT:
        return STATUS_BOUND
    if (y[2] * y[2] + y[3] * y[3] - p[I_CS2_L] >= p[I_SMAX_L] or
            y[4] * y[4] + y[5] * y[5] - p[I_CS2_R] >= p[I_SMAX_R]):
        return STATUS_BOUND
    return STATUS_OK


@numba.njit(cache=True, inline='always')
def _store(arr, k, y):
    for j in range(NSTATE):
        arr[k, j] = y[j]


RESYNC = 4096     # steps between exact re-evaluations of the shaft angle
CHECK = 64        # steps between divergence checks (a NaN propagates, so none is missed)


# --- external force input ---------------------------------------------------------------------
# ``force`` (rows, 4), N: (fx, fy) on the shaft at the front (left) and the rear (right) bearing,
# reacted on that side's outer ring (an internal force pair of the bearing: a defect's load
# change, :mod:`.bearing_faults`); row r acts, constant, over steps [r * hold, (r + 1) * hold).
# A kernel of another integrator takes it the same way: one row per sample, zero-order hold.

@numba.njit(cache=True, inline='always', fastmath=FASTMATH)
def _with_force(k, p, f0, f1, f2, f3):
    """dy/dt ``k`` with the bearing force pair added: rotor +f, rings -f."""
    return (k[0], k[1], k[2], k[3], k[4], k[5],
            k[6] + (f0 + f2) * p[I_INV_M_R], k[7] + (f1 + f3) * p[I_INV_M_R],
            k[8] - f0 * p[I_INV_M_BL], k[9] - f1 * p[I_INV_M_BL],
            k[10] - f2 * p[I_INV_M_BR], k[11] - f3 * p[I_INV_M_BR])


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


@numba.njit(cache=True, inline='always', error_model='numpy', fastmath=FASTMATH)
def _start_angles(omega, dt):
    """(c0, s0, ch, sh, cf, sf) at a block's start, for :func:`_step_angles`: the shaft angle's
    (cos, sin) before the first re-sync, and its increments over half a step and a step at the
    speed ``omega``."""
    ch, sh = _small_rotation(0.5 * omega * dt)
    cf, sf = _small_rotation(omega * dt)
    return 1.0, 0.0, ch, sh, cf, sf


@numba.njit(cache=True, inline='always', error_model='numpy', fastmath=FASTMATH)
def _step_angles(i, dt, phase0, omega, alpha, c0, s0, ch, sh, cf, sf):
    """The shaft angle phase0 + omega t + alpha t^2 / 2 over step ``i`` of a block (t from the
    block's start): from (c0, s0), its (cos, sin) at the step's start carried from the step
    before (computed afresh every RESYNC steps), and the increments (ch, sh), (cf, sf) to the
    step's middle and end (recomputed every step under a ramp). Returns the speed at the step's
    start, the (cos, sin) at its start, middle and end, and the increments: (w0, c0, s0, c1, s1,
    c2, s2, ch, sh, cf, sf). Shared by the RK4 kernels of both rotor models."""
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
    return (w0, c0, s0, c0 * ch - s0 * sh, s0 * ch + c0 * sh, c0 * cf - s0 * sf,
            s0 * cf + c0 * sf, ch, sh, cf, sf)


@numba.njit(cache=True, inline='always', error_model='numpy', fastmath=FASTMATH)
def _hermite(row, sfrac, dt, y0, f0, y1, f1):
    """row[j] = the cubic Hermite interpolant, at the fraction ``sfrac`` of a step ``dt``,
    between the states ``y0``, ``y1`` at its ends with the derivatives ``f0``, ``f1`` (tuples or
    arrays): the Poincare section of both rotor models and both integrators."""
    s2_ = sfrac * sfrac
    s3_ = s2_ * sfrac
    h00 = 2 * s3_ - 3 * s2_ + 1
    h10 = (s3_ - 2 * s2_ + sfrac) * dt
    h01 = -2 * s3_ + 3 * s2_
    h11 = (s3_ - s2_) * dt
    for j in range(row.shape[0]):
        row[j] = h00 * y0[j] + h10 * f0[j] + h01 * y1[j] + h11 * f1[j]


@numba.njit(cache=True, error_model='numpy', fastmath=FASTMATH)
def rk4_block(y_arr, dt, nsteps, phase0, omega, alpha, p, gc, hc, tab_l, tab_r, out, stride,
              force=None, hold=1):
    """Advance ``y_arr`` (in place) by ``nsteps`` RK4 steps.

    The shaft angle is phase0 + omega t + alpha t^2 / 2 and the speed omega + alpha t (t from
    the block start). Every ``stride``-th state after a step goes to ``out[k]`` (stride 0: none).
    Returns (status, steps_done): status 0 ok, 1 NaN, 2 displacement beyond DIVERGENCE_LIMIT;
    on failure ``y_arr`` keeps the last good checked state.

    ``force`` (rows, 4): the external bearing force pair (see above), each row held for
    ``hold`` steps. None (the default): numba compiles the kernel apart with its force branch
    pruned, the unforced steps' arithmetic as it was before the input existed.
    """
    y = _tup(y_arr)
    good = y
    count = 0
    k_out = 0
    c0, s0, ch, sh, cf, sf = _start_angles(omega, dt)
    if force is not None:
        rows = force.shape[0]
    for i in range(nsteps):
        w0, c0, s0, c1, s1, c2, s2, ch, sh, cf, sf = _step_angles(i, dt, phase0, omega, alpha,
                                                                  c0, s0, ch, sh, cf, sf)
        if force is None:
            y, _ = _rk4_step(y, c0, s0, c1, s1, c2, s2, w0, w0 + 0.5 * alpha * dt,
                             w0 + alpha * dt, alpha, dt, p, gc, hc, tab_l, tab_r)
        else:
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


@numba.njit(nogil=True, cache=True)
def rk4_block_nogil(y_arr, dt, nsteps, phase0, omega, alpha, p, gc, hc, tab_l, tab_r, out,
                    stride, force=None, hold=1):
    """:func:`rk4_block` (same arguments, same compiled steps, the same numbers bit for bit)
    with the GIL released while it runs, so that other Python threads, e.g. a publisher, go on
    alongside the integration. Without a force it calls the kernel as a caller without the
    argument does (the same compiled specialisation, not one more)."""
    if force is None:
        return rk4_block(y_arr, dt, nsteps, phase0, omega, alpha, p, gc, hc, tab_l, tab_r, out,
                         stride)
    return rk4_block(y_arr, dt, nsteps, phase0, omega, alpha, p, gc, hc, tab_l, tab_r, out,
                     stride, force, hold)


@numba.njit(cache=True, error_model='numpy', fastmath=FASTMATH)
def poincare_run(y_arr, dt, omega, phase0, n_rev, n_skip, p, gc, hc, tab_l, tab_r, section,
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
    c0, s0, ch, sh, cf, sf = _start_angles(omega, dt)
    rev = 0
    for i in range(total):
        t = i * dt
        _, c0, s0, c1, s1, c2, s2, ch, sh, cf, sf = _step_angles(i, dt, phase0, omega, 0.0, c0,
                                                                 s0, ch, sh, cf, sf)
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
                _hermite(section[rev - n_skip], ((rev + 1) * period - t) / dt, dt, y_old,
                         f_old, y, f_new)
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

# --- static equilibrium and linearisation ------------------------------------------------------
def static_equilibrium(system: RotorSystem) -> np.ndarray:
    """Positions (6,) where gravity balances springs and bore contacts (no unbalance)."""
    p = system.params
    acc = np.empty(NSTATE)

    def residual(u):
        y = np.concatenate([u * 1e-6, np.zeros(NDOF)])
        rhs_exact_at(y, 0.0, 0.0, 0.0, system.params, system.gc, system.hc, acc)
        masses = np.array([p[I_M_R], p[I_M_R], p[I_M_BL], p[I_M_BL], p[I_M_BR], p[I_M_BR]])
        return acc[NDOF:] * masses          # net forces, N

    play = [p[i] * (p[I_N_BEARINGS] if p[I_SERIES] else 1.0) + 0.2e-6 for i in (I_CLR_L, I_CLR_R)]
    yl, yr = -play[0], -play[1]
    w = p[I_M_R] * p[I_G]
    y_rotor = 0.5 * (yl + yr) - 0.5 * w / min(p[I_K_RL], p[I_K_RR])
    u0 = np.array([0.0, y_rotor, 0.0, yl, 0.0, yr]) * 1e6
    sol, info, ok, msg = fsolve(residual, u0, full_output=True, xtol=1e-13)
    res = residual(sol)
    if np.max(np.abs(res)) > 1e-6 * w:      # fsolve's flag alone is too pessimistic here
        raise ValueError(f'static equilibrium not found: {msg} (residual {np.max(np.abs(res))} N)')
    return sol * 1e-6


def linearised_matrix(system: RotorSystem, y_eq: np.ndarray, omega: float) -> np.ndarray:
    """Jacobian (12 x 12) of the right-hand side at the state ``y_eq`` (central differences)."""
    J = np.empty((NSTATE, NSTATE))
    fp = np.empty(NSTATE)
    fm = np.empty(NSTATE)
    for j in range(NSTATE):
        h = 1e-10 if j < NDOF else 1e-6
        yp = y_eq.copy()
        ym = y_eq.copy()
        yp[j] += h
        ym[j] -= h
        rhs_exact_at(yp, 0.0, omega, 0.0, system.params, system.gc, system.hc, fp)
        rhs_exact_at(ym, 0.0, omega, 0.0, system.params, system.gc, system.hc, fm)
        J[:, j] = (fp - fm) / (2 * h)
    return J


def natural_frequencies(system: RotorSystem, y_eq: np.ndarray) -> np.ndarray:
    """Damped natural frequencies (Hz) of the linearised system at equilibrium, ascending."""
    lam = np.linalg.eigvals(linearised_matrix(system, np.concatenate([y_eq, np.zeros(NDOF)]),
                                              system.speed))
    return np.sort(np.abs(lam.imag[lam.imag > 0])) / (2 * math.pi)


def rk4_stability_factor(system: RotorSystem, y_eq: np.ndarray, dt: float) -> float:
    """max |R(lambda dt)| over the linearised eigenvalues; RK4 is stable where it is <= 1."""
    lam = np.linalg.eigvals(linearised_matrix(system, np.concatenate([y_eq, np.zeros(NDOF)]),
                                              system.speed))
    z = lam * dt
    return float(np.max(np.abs(1 + z + z ** 2 / 2 + z ** 3 / 6 + z ** 4 / 24)))


def max_stable_step(system: RotorSystem, y_eq: np.ndarray) -> float:
    """Largest dt (s) for which RK4 is stable on the linearised system (bisection)."""
    lo, hi = 0.0, 1e-3
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if rk4_stability_factor(system, y_eq, mid) <= 1.0 + 1e-12:
            lo = mid
        else:
            hi = mid
    return lo


STEP_SAFETY = 2.0   # the contact stiffens as the ring presses harder than at rest: keep margin


def undamped(system: RotorSystem) -> RotorSystem:
    """The same system without damping (for its modes alone)."""
    p = system.params.copy()
    p[[I_C_RL, I_C_RR, I_C_BL, I_C_BR]] = 0.0
    return replace(system, params=p)


def step_limits(system: RotorSystem, y_eq: np.ndarray) -> tuple[float, float]:
    """(oscillation limit, full limit): the largest stable RK4 step of the undamped linearised
    system (its modes) and of the damped one (modes and damping eigenvalues)."""
    return max_stable_step(undamped(system), y_eq), max_stable_step(system, y_eq)


def check_step(system: RotorSystem, y_eq: np.ndarray, dt: float) -> None:
    """Refuse a step the linearised system cannot take, with the reason and the limit.

    The modes get the safety factor (the bore contact stiffens beyond its static tangent when
    the ring presses harder, raising their frequencies); the damping eigenvalues, linear in the
    damping constants, must be stable at the step itself.
    """
    modes, full = step_limits(system, y_eq)
    allowed = min(modes / STEP_SAFETY, full)
    if not dt <= allowed:
        if modes / STEP_SAFETY <= full:
            f = natural_frequencies(system, y_eq)[-1]
            why = (f'the highest mode ({f:.0f} Hz) is stable up to {modes:.3g} s, with the '
                   f'safety factor {STEP_SAFETY:g} for the stiffening contact')
        else:
            why = (f'the damping (C_r = eta K_r / omega, large at low speed) is stable up to '
                   f'{full:.3g} s')
        raise ValueError(f'step_s={dt:g} is too large: {why}; allowed step up to '
                         f'{allowed:.3g} s at {system.speed * 30 / math.pi:g} rpm')


# --- running a trajectory ---------------------------------------------------------------------
class SimulationDiverged(ValueError):
    """The integration produced NaN or left the physical bounds; says when and where."""

    def __init__(self, status: int, time: float, state: np.ndarray):
        what = 'NaN/inf in the state' if status == STATUS_NAN else (
            f'a displacement beyond {DIVERGENCE_LIMIT * 1e3:g} mm or an outer ring pressed '
            f'more than {TABLE_REACH * 1e6:g} um into its bore')
        um = ', '.join(f'{v * 1e6:.4g}' for v in state[:NDOF])
        super().__init__(f'simulation diverged at t={time:.6g} s: {what}; last good positions '
                         f'(x_r, y_r, x_bL, y_bL, x_bR, y_bR) = ({um}) um')
        self.status = status
        self.time = time
        self.state = state


START_MODES = ('equilibrium', 'centre')


def initial_state(system: RotorSystem, start: str = 'equilibrium') -> np.ndarray:
    """State (12,): static equilibrium under gravity at rest, or every mass at its bore centre.

    'centre' is the start with the transient of the notes, point 9: the rotor falls by about the
    clearance and bounces before it settles.
    """
    if start == 'equilibrium':
        return np.concatenate([static_equilibrium(system), np.zeros(NDOF)])
    if start == 'centre':
        return np.zeros(NSTATE)
    raise ValueError(f'start={start!r}: allowed {", ".join(START_MODES)}')


@dataclass(frozen=True)
class Trajectory:
    """A fixed-step run: every output sample is a state of the integration, SI."""

    t: np.ndarray             # (N,) s
    states: np.ndarray        # (N, 12)
    speed: float              # rad/s
    dt: float                 # s, integration step
    stride: int               # integration steps per output sample
    phase0: float             # shaft angle at t = 0, rad (the unbalance is phu ahead)
    y_eq: np.ndarray          # static equilibrium positions (6,)
    dof_names: tuple = ('x_r', 'y_r', 'x_bL', 'y_bL', 'x_bR', 'y_bR')   # of the positions

    @property
    def sample_rate(self) -> float:
        return 1.0 / (self.dt * self.stride)

    def position(self, name: str) -> np.ndarray:
        """A position by name, m: 'x_r', 'y_r', 'x_bL', 'y_bL', 'x_bR', 'y_bR' (lumped)."""
        return self.states[:, self.dof_names.index(name)]


DOF_NAMES = ('x_r', 'y_r', 'x_bL', 'y_bL', 'x_bR', 'y_bR')


def simulate(system: RotorSystem, duration: float, dt: float = 1e-5, stride: int = 1,
             start: str | np.ndarray = 'equilibrium', phase0: float = 0.0,
             check: bool = True) -> Trajectory:
    """Integrate ``duration`` seconds at the system's speed with fixed-step RK4.

    ``start`` is 'equilibrium', 'centre' or a state (12,). Raises ValueError for a step the
    stiffest mode cannot take, SimulationDiverged (a ValueError) if the run blows up.
    """
    if not dt > 0:
        raise ValueError(f'step_s={dt!r} must be positive')
    if not duration > 0:
        raise ValueError(f'duration_s={duration!r} must be positive')
    if stride < 1:
        raise ValueError(f'stride={stride!r} must be >= 1')
    y_eq = static_equilibrium(system)
    if check:
        check_step(system, y_eq, dt)
    y = (np.concatenate([y_eq, np.zeros(NDOF)]) if isinstance(start, str) and
         start == 'equilibrium' else np.array(initial_state(system, start) if isinstance(
             start, str) else start, dtype=float))
    nsteps = int(round(duration / dt))
    nout = nsteps // stride
    out = np.empty((nout, NSTATE))
    status, done = rk4_block(y, dt, nsteps, phase0, system.speed, 0.0, *system.kernel_args,
                             out, stride)
    if status != STATUS_OK:
        raise SimulationDiverged(status, done * dt, y)
    t = (np.arange(nout) + 1) * dt * stride
    return Trajectory(t=t, states=out, speed=system.speed, dt=dt, stride=stride, phase0=phase0,
                      y_eq=y_eq)


@numba.njit(cache=True)
def fill_tables(p, gc, hc, tab_l, tab_r):
    """Fill the left and right bore-force tables of the packed system ``p`` (contact-law series
    gc, hc; cells from :func:`.clearance.table_layout` of its cs_L, cs_R): what
    :func:`assemble` does, in compiled code, for parallel runs whose threads fill their own."""
    series = p[I_SERIES] > 0.5
    fill_table(p[I_CS_L], p[I_HS_L], p[I_K], p[I_N], gc, hc, p[I_N_BEARINGS], series, tab_l)
    fill_table(p[I_CS_R], p[I_HS_R], p[I_K], p[I_N], gc, hc, p[I_N_BEARINGS], series, tab_r)


@numba.njit(cache=True, inline='always')
def _case(params, cells, gc, hc, y0, i):
    """Case ``i`` of a parallel run: its packed system, its own bore-force tables (filled on
    the thread) and a copy of its start state: (p, tab_l, tab_r, y)."""
    p = params[i]
    tab_l = np.empty((cells[i, 0], 4))
    tab_r = np.empty((cells[i, 1], 4))
    fill_tables(p, gc, hc, tab_l, tab_r)
    return p, tab_l, tab_r, y0[i].copy()


@numba.njit(cache=True, parallel=True)
def _poincare_cases(groups, params, cells, y0, dts, omegas, n_rev, n_skip, gc, hc, sections,
                    extrema, status, steps):
    """Run independent cases on parallel threads: thread g runs the cases in ``groups[g]``
    (index -1 pads), each group of about equal cost."""
    for g in numba.prange(groups.shape[0]):
        for m in range(groups.shape[1]):
            i = groups[g, m]
            if i < 0:
                break
            p, tab_l, tab_r, y = _case(params, cells, gc, hc, y0, i)
            st, done = poincare_run(y, dts[i], omegas[i], 0.0, n_rev, n_skip, p, gc, hc, tab_l,
                                    tab_r, sections[i], extrema[i])
            status[i] = st
            steps[i] = done
            if st != STATUS_OK:                 # nothing of a diverged case is a result
                sections[i][:, :] = np.nan
                extrema[i][:, :] = np.nan


@numba.njit(cache=True, parallel=True)
def _tail_cases(params, cells, y0, dt, omegas, nsteps, strides, gc, hc, out, status):
    """Continue each case from ``y0[i]`` for ``nsteps[i]`` RK4 steps (0: skip), recording every
    ``strides[i]``-th state into ``out[i]`` (phase 0 at the start: a section state)."""
    for i in numba.prange(params.shape[0]):
        if nsteps[i] == 0:
            continue
        p, tab_l, tab_r, y = _case(params, cells, gc, hc, y0, i)
        st, done = rk4_block(y, dt, nsteps[i], 0.0, omegas[i], 0.0, p, gc, hc, tab_l,
                             tab_r, out[i], strides[i])
        status[i] = st


def continue_cases(systems, starts, dt: float, nsteps, strides, threads=None):
    """Continue many cases at constant speed from ``starts`` (S, 12), in parallel: every
    ``strides[i]``-th state of ``nsteps[i]`` RK4 steps. Returns (states (S, rows, 12), status
    (S,); -1 where nothing was run). Systems may come without tables (they are filled here)."""
    S = len(systems)
    params = np.stack([s.params for s in systems])
    cells = np.array([[table_layout(s.get('cs_L'))[1], table_layout(s.get('cs_R'))[1]]
                      for s in systems], dtype=np.int64)
    omegas = np.array([s.speed for s in systems], dtype=float)
    nsteps = np.asarray(nsteps, dtype=np.int64)
    strides = np.asarray(strides, dtype=np.int64)
    rows = nsteps // strides
    out = np.zeros((S, int(rows.max(initial=1)) or 1, NSTATE))
    status = np.full(S, -1, dtype=np.int64)
    n_threads = int(threads) if threads else numba.get_num_threads()
    old = numba.get_num_threads()
    numba.set_num_threads(max(1, min(n_threads, old if not threads else n_threads)))
    try:
        _tail_cases(params, cells, np.ascontiguousarray(starts, dtype=float), float(dt),
                    omegas, nsteps, strides, systems[0].gc, systems[0].hc, out, status)
    finally:
        numba.set_num_threads(old)
    return out, status


def balance(costs, n_groups: int) -> np.ndarray:
    """Greedy longest-first partition of cases into ``n_groups`` of about equal total cost.

    Returns (n_groups, max group size) case indices, -1 padded.
    """
    groups = [[] for _ in range(n_groups)]
    load = np.zeros(n_groups)
    for i in np.argsort(-np.asarray(costs, dtype=float), kind='stable'):
        g = int(np.argmin(load))
        groups[g].append(int(i))
        load[g] += costs[i]
    out = np.full((n_groups, max(len(g) for g in groups)), -1, dtype=np.int64)
    for g, members in enumerate(groups):
        out[g, :len(members)] = members
    return out


def run_cases(systems, starts, n_rev: int, n_skip: int, dt: float = 1e-5, threads=None):
    """Poincare sections and position extrema of many (system, start) cases, on all cores.

    Returns (sections (S, n_rev - n_skip, 12), extrema (S, 3, 6): min, max and mean of each
    position over the same samples, status (S,), steps (S,)).
    Work is balanced by cost (integration steps ~ n_rev / speed, plus the table fill), each
    thread taking one group of cases of about equal cost.
    """
    if not 0 <= n_skip < n_rev:
        raise ValueError(f'n_skip={n_skip} must be in 0 to n_rev - 1 = {n_rev - 1}')
    S = len(systems)
    params = np.stack([s.params for s in systems])
    omegas = np.array([s.speed for s in systems], dtype=float)
    if np.any(omegas <= 0):
        raise ValueError('speed_rpm must be > 0 for a once-per-revolution section')
    y0 = np.stack(starts).astype(float)
    dts = np.full(S, float(dt))
    sections = np.zeros((S, n_rev - n_skip, NSTATE))
    extrema = np.zeros((S, 3, NDOF))
    status = np.zeros(S, dtype=np.int64)
    steps = np.zeros(S, dtype=np.int64)
    cells = np.array([[table_layout(s.get('cs_L'))[1], table_layout(s.get('cs_R'))[1]]
                      for s in systems], dtype=np.int64)
    # one RK4 step ~ 4 rhs; one table cell ~ 1 rhs
    cost = n_rev * 2 * math.pi / omegas / dt + cells.sum(axis=1) / 4.0
    n_threads = int(threads) if threads else numba.get_num_threads()
    groups = balance(cost, max(1, min(n_threads, S)))
    old = numba.get_num_threads()
    numba.set_num_threads(max(1, min(n_threads, old if not threads else n_threads)))
    try:
        _poincare_cases(groups, params, cells, y0, dts, omegas, n_rev, n_skip,
                        systems[0].gc, systems[0].hc, sections, extrema, status, steps)
    finally:
        numba.set_num_threads(old)
    return sections, extrema, status, steps


def linear_natural_frequencies(model: SpindleModel, K_r: tuple, K_b: tuple) -> np.ndarray:
    """Undamped natural frequencies (Hz) of Eq. (19) as printed: constant isotropic springs.

    K_r, K_b: (left, right) support stiffness, N/m. x and y decouple and repeat, so each
    frequency appears once here (the 3-DOF problem of one direction). The paper's printed
    model; the simulator's own model replaces K_b by the nonlinear bore contact.
    """
    m = np.diag([model.rotor_mass, model.outer_ring_mass_left, model.outer_ring_mass_right])
    (kl, kr), (bl, br) = K_r, K_b
    k = np.array([[kl + kr, -kl, -kr], [-kl, kl + bl, 0.0], [-kr, 0.0, kr + br]])
    w2 = np.linalg.eigvals(np.linalg.solve(m, k))
    return np.sort(np.sqrt(np.abs(w2.real))) / (2 * math.pi)
